#include "inbetween/server/metrics.h"

#include <fmt/format.h>

#include <cstdint>
#include <iterator>
#include <limits>
#include <string>

#include "inbetween/protocol/wire.h"

namespace inbetween::server {

namespace {

static_assert(std::size_t(protocol::ErrorCode::MAX) < kErrorCodeSlots,
              "ServerSnapshot::errors_sent needs a slot for every ErrorCode");

// Appends families to one string. Every family is written whole (HELP, TYPE, its samples) before
// the next, as the format requires.
class Writer {
 public:
  void family(std::string_view name, std::string_view type, std::string_view help) {
    fmt::format_to(std::back_inserter(out_), "# HELP {} {}\n# TYPE {} {}\n", name, help, name,
                   type);
  }
  void sample(std::string_view name, std::uint64_t value) {
    fmt::format_to(std::back_inserter(out_), "{} {}\n", name, value);
  }
  void sample(std::string_view name, double value) {
    fmt::format_to(std::back_inserter(out_), "{} {}\n", name, number(value));
  }
  void labelled(std::string_view name, std::string_view label, std::string_view label_value,
                std::uint64_t value) {
    fmt::format_to(std::back_inserter(out_), "{}{{{}=\"{}\"}} {}\n", name, label,
                   escape_label(label_value), value);
  }

  void gauge(std::string_view name, std::string_view help, double value) {
    family(name, "gauge", help);
    sample(name, value);
  }
  void counter(std::string_view name, std::string_view help, std::uint64_t value) {
    family(name, "counter", help);
    sample(name, value);
  }

  std::string take() { return std::move(out_); }

  // Go's ParseFloat reads what fmt writes ("0.00025", "1e-07"); the format spells the
  // infinities and NaN its own way.
  static std::string number(double value) {
    if (value != value) return "NaN";
    if (value == std::numeric_limits<double>::infinity()) return "+Inf";
    if (value == -std::numeric_limits<double>::infinity()) return "-Inf";
    return fmt::format("{}", value);
  }

 private:
  // A label value escapes backslash, double quote and line feed.
  static std::string escape_label(std::string_view text) {
    std::string escaped;
    for (const char c : text) {
      if (c == '\\' || c == '"') {
        escaped += '\\';
        escaped += c;
      } else if (c == '\n') {
        escaped += "\\n";
      } else {
        escaped += c;
      }
    }
    return escaped;
  }

  std::string out_;
};

void write_tick_histogram(Writer& w, const TickHistogram& h) {
  constexpr std::string_view kName = "inbetween_tick_duration_seconds";
  w.family(kName, "histogram",
           "Time a tick took, from waking to its frames handed to the connections, in seconds.");
  const auto& bounds = TickHistogram::kUpperBoundsS;
  for (std::size_t i = 0; i <= bounds.size(); ++i) {
    const std::string le = i < bounds.size() ? Writer::number(bounds[i]) : "+Inf";
    w.labelled("inbetween_tick_duration_seconds_bucket", "le", le, h.cumulative(i));
  }
  w.sample("inbetween_tick_duration_seconds_sum", h.sum_s);
  w.sample("inbetween_tick_duration_seconds_count", h.count);
}

void write_errors(Writer& w, const ServerSnapshot& s) {
  constexpr std::string_view kName = "inbetween_errors_total";
  w.family(kName, "counter",
           "Error messages the server sent to clients, fatal ones included, by error code.");
  for (std::size_t i = 0; i < kErrorCodeSlots; ++i) {
    // Every code the schema knows, and any other that was counted (none should be).
    if (i > std::size_t(protocol::ErrorCode::MAX) && s.errors_sent[i] == 0) continue;
    const auto code = protocol::ErrorCode(std::uint16_t(i));
    w.labelled(kName, "code", protocol::error_code_name(code), s.errors_sent[i]);
  }
}

}  // namespace

std::string render_metrics(const ServerSnapshot& s) {
  Writer w;
  write_tick_histogram(w, s.tick_duration);
  w.counter("inbetween_ticks_total", "Ticks evaluated since the server started.", s.ticks);
  w.counter("inbetween_ticks_skipped_total",
            "Ticks not evaluated because the server had fallen a whole tick behind.",
            s.ticks_skipped);

  w.gauge("inbetween_connections", "Client connections open now, TCP and WebSocket.",
          double(s.connections));
  w.gauge("inbetween_subscriptions", "Subscriptions streamed now.", double(s.subscriptions));
  w.gauge("inbetween_clips", "Clips the library serves now.", double(s.clips));
  w.gauge("inbetween_joints_per_tick",
          "What the subscriptions cost now: joints sampled per tick, against max_joints_per_tick.",
          s.joints_per_tick);
  w.gauge("inbetween_max_connection_backlog_bytes",
          "The largest unsent backlog of any connection now, in bytes.",
          double(s.max_connection_backlog_bytes));

  w.counter("inbetween_frames_sent_total", "Pose frames written to clients.", s.frames_sent);
  w.counter("inbetween_frames_dropped_total",
            "Pose frames replaced by a newer one before a slow client took them.",
            s.frames_dropped);
  w.counter("inbetween_sent_bytes_total", "Bytes written to clients, every message included.",
            s.bytes_sent);
  w.counter("inbetween_compact_delta_frames_total",
            "Compact delta frames given to subscriptions that acknowledge frames.",
            s.compact_delta_frames);
  w.counter("inbetween_compact_delta_bodies_total",
            "Compact delta bodies encoded for them (members with one base share one).",
            s.compact_delta_bodies);
  w.gauge("inbetween_compact_cached_frames",
          "Compact frames whose integers are kept now as bases for deltas.",
          double(s.compact_cached_frames));
  w.counter("inbetween_reloads_total", "Library files reloaded while serving.", s.reloads);
  w.counter("inbetween_reload_failures_total",
            "Library file reloads that failed (the previous version kept serving).",
            s.reload_failures);
  w.counter("inbetween_refused_connections_total",
            "Connections refused by the connection limits, HTTP sessions included.",
            s.refused_connections);
  w.counter("inbetween_refused_subscriptions_total",
            "Subscribe requests refused by a subscription limit or budget.",
            s.refused_subscriptions);

  constexpr std::string_view kDisconnects = "inbetween_timeout_disconnects_total";
  w.family(
      kDisconnects, "counter",
      "Connections closed by a timeout: idle (took no data), request_timeout (asked nothing).");
  w.labelled(kDisconnects, "reason", "idle", s.disconnects_idle);
  w.labelled(kDisconnects, "reason", "request_timeout", s.disconnects_request_timeout);

  write_errors(w, s);

  if (s.nats) {
    // Only a server in a NATS cluster has these (serve --nats).
    w.gauge("inbetween_characters", "Cluster characters this server owns now (serve --nats).",
            double(s.characters));
    w.gauge("inbetween_nats_peers", "Other servers of the cluster heard from (heartbeats).",
            double(s.nats_peers));
    w.counter("inbetween_nats_frames_published_total",
              "Character frames published on NATS, each once for all its watchers.",
              s.nats_frames_published);
    w.counter("inbetween_nats_publish_failures_total",
              "Character frames the NATS connection refused (disconnected, buffer full).",
              s.nats_publish_failures);
    w.counter("inbetween_nats_takeovers_total",
              "Characters this server re-created from a server that died or drained.",
              s.nats_takeovers);
  }

  w.family("inbetween_build_info", "gauge",
           "Always 1; the labels say the server's version and the protocol version it speaks.");
  const std::string protocol_version =
      fmt::format("{}.{}", protocol::kProtocolMajor, protocol::kProtocolMinor);
  w.sample(fmt::format("inbetween_build_info{{version=\"{}\",protocol=\"{}\"}}",
                       INBETWEEN_SERVER_VERSION, protocol_version),
           std::uint64_t(1));
  return w.take();
}

Readiness readiness(const ServerSnapshot& s) {
  if (s.shutting_down) return {false, "the server is shutting down"};
  if (s.clips == 0) return {false, "the library has no clip to serve"};
  return {true, {}};
}

}  // namespace inbetween::server
