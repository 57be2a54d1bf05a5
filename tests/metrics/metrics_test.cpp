// render_metrics and readiness against hand-set snapshots, read back with the tests' own reader
// of the text format (prometheus_text.h); and the tick histogram's buckets against hand counts.
#include "inbetween/server/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "inbetween/protocol/wire.h"
#include "metrics/prometheus_text.h"

namespace inbetween::testing {
namespace {

using server::ServerSnapshot;
using server::TickHistogram;

// A snapshot whose every figure is different, so a figure written under the wrong name shows.
ServerSnapshot distinct_snapshot() {
  ServerSnapshot s;
  s.ticks = 1001;
  s.ticks_skipped = 1002;
  s.last_tick = 1003;
  s.connections = 1004;
  s.subscriptions = 1005;
  s.frames_sent = 1006;
  s.frames_dropped = 1007;
  s.bytes_sent = 10'000'000'008;  // over 2^32
  s.max_connection_backlog_bytes = 1009;
  s.clips = 1010;
  s.reloads = 1011;
  s.reload_failures = 1012;
  s.disconnects_idle = 1013;
  s.disconnects_request_timeout = 1014;
  s.refused_connections = 1015;
  s.refused_subscriptions = 1016;
  s.joints_per_tick = 1017.25;
  s.compact_delta_frames = 1018;
  s.compact_delta_bodies = 1019;
  s.compact_cached_frames = 1020;
  s.errors_sent[std::size_t(protocol::ErrorCode::MalformedMessage)] = 3;
  s.errors_sent[std::size_t(protocol::ErrorCode::UnknownClip)] = 7;
  s.tick_duration.observe(0.002);
  return s;
}

PromText rendered(const ServerSnapshot& s) {
  PromText text = parse_prom_text(server::render_metrics(s));
  EXPECT_TRUE(text.errors.empty()) << ::testing::PrintToString(text.errors);
  return text;
}

TEST(RenderMetrics, EverySampleHasHelpAndTypeBeforeIt) {
  const PromText text = rendered(distinct_snapshot());
  ASSERT_FALSE(text.samples.empty());
  const std::set<std::string> types = {"counter", "gauge", "histogram", "summary", "untyped"};
  std::string current;  // the family whose samples are being read
  std::set<std::string> finished;
  for (const PromSample& s : text.samples) {
    const std::string family = family_of(text, s.name);
    ASSERT_TRUE(text.families.contains(family)) << s.name << " has no HELP or TYPE";
    const PromFamily& f = text.families.at(family);
    EXPECT_GT(f.help_line, 0u) << family << " has no HELP";
    EXPECT_FALSE(f.help.empty()) << family;
    EXPECT_GT(f.type_line, 0u) << family << " has no TYPE";
    EXPECT_TRUE(types.contains(f.type)) << family << ": " << f.type;
    EXPECT_LT(f.type_line, s.line) << "TYPE of " << family << " after its sample";
    EXPECT_TRUE(family.starts_with("inbetween_")) << family;
    if (f.type == "counter") {
      EXPECT_TRUE(s.name.ends_with("_total")) << s.name;
    }
    // A family's samples are together: none comes back after another family's.
    if (family != current) {
      EXPECT_FALSE(finished.contains(family)) << family << " is split";
      if (!current.empty()) finished.insert(current);
      current = family;
    }
  }
  // And every declared family has samples.
  for (const auto& [name, f] : text.families) {
    const bool used =
        std::any_of(text.samples.begin(), text.samples.end(),
                    [&](const PromSample& s) { return family_of(text, s.name) == name; });
    EXPECT_TRUE(used) << name << " is declared without a sample";
  }
}

TEST(RenderMetrics, FiguresMatchTheSnapshot) {
  const ServerSnapshot s = distinct_snapshot();
  const PromText text = rendered(s);
  const std::map<std::string, double> expected = {
      {"inbetween_ticks_total", 1001},
      {"inbetween_ticks_skipped_total", 1002},
      {"inbetween_connections", 1004},
      {"inbetween_subscriptions", 1005},
      {"inbetween_frames_sent_total", 1006},
      {"inbetween_frames_dropped_total", 1007},
      {"inbetween_sent_bytes_total", 10'000'000'008.0},
      {"inbetween_max_connection_backlog_bytes", 1009},
      {"inbetween_clips", 1010},
      {"inbetween_reloads_total", 1011},
      {"inbetween_reload_failures_total", 1012},
      {"inbetween_refused_connections_total", 1015},
      {"inbetween_refused_subscriptions_total", 1016},
      {"inbetween_joints_per_tick", 1017.25},
      {"inbetween_compact_delta_frames_total", 1018},
      {"inbetween_compact_delta_bodies_total", 1019},
      {"inbetween_compact_cached_frames", 1020},
  };
  for (const auto& [name, value] : expected) {
    const std::optional<double> got = text.value(name);
    ASSERT_TRUE(got.has_value()) << name;
    EXPECT_EQ(*got, value) << name;
  }
  EXPECT_EQ(text.families.at("inbetween_ticks_total").type, "counter");
  EXPECT_EQ(text.families.at("inbetween_connections").type, "gauge");
  EXPECT_EQ(text.value("inbetween_timeout_disconnects_total", {{"reason", "idle"}}), 1013);
  EXPECT_EQ(text.value("inbetween_timeout_disconnects_total", {{"reason", "request_timeout"}}),
            1014);
  const std::string version =
      std::to_string(protocol::kProtocolMajor) + "." + std::to_string(protocol::kProtocolMinor);
  bool build_info = false;
  for (const PromSample& sample : text.samples) {
    if (sample.name != "inbetween_build_info") continue;
    build_info = true;
    EXPECT_EQ(sample.value, 1.0);
    EXPECT_EQ(sample.labels.at("protocol"), version);
    EXPECT_FALSE(sample.labels.at("version").empty());
  }
  EXPECT_TRUE(build_info);
}

TEST(RenderMetrics, ErrorsByCodeListEveryCodeOfTheSchema) {
  const PromText text = rendered(distinct_snapshot());
  EXPECT_EQ(text.value("inbetween_errors_total", {{"code", "MalformedMessage"}}), 3);
  EXPECT_EQ(text.value("inbetween_errors_total", {{"code", "UnknownClip"}}), 7);
  // The generated enum's own names, 0 for those never sent.
  std::size_t listed = 0;
  for (const protocol::ErrorCode code : protocol::EnumValuesErrorCode()) {
    const std::string name = protocol::EnumNameErrorCode(code);
    const std::optional<double> v = text.value("inbetween_errors_total", {{"code", name}});
    ASSERT_TRUE(v.has_value()) << name;
    if (code != protocol::ErrorCode::MalformedMessage && code != protocol::ErrorCode::UnknownClip) {
      EXPECT_EQ(*v, 0.0) << name;
    }
    ++listed;
  }
  const auto errors =
      std::count_if(text.samples.begin(), text.samples.end(),
                    [](const PromSample& s) { return s.name == "inbetween_errors_total"; });
  EXPECT_EQ(std::size_t(errors), listed);
}

TEST(RenderMetrics, HistogramBucketsAreCumulativeAndEndWithInfEqualToCount) {
  ServerSnapshot s;
  // Hand-placed: 50 µs and exactly 100 µs in le=0.0001 (le is inclusive), 300 µs in le=0.0005,
  // 20 ms in le=0.025, 1 s above every bound.
  for (const double d : {0.00005, 0.0001, 0.0003, 0.02, 1.0}) s.tick_duration.observe(d);
  s.ticks = 5;
  const PromText text = rendered(s);
  EXPECT_EQ(text.families.at("inbetween_tick_duration_seconds").type, "histogram");
  const std::vector<std::pair<double, double>> expected = {
      {0.0001, 2}, {0.00025, 2}, {0.0005, 3}, {0.001, 3}, {0.0025, 3},
      {0.005, 3},  {0.01, 3},    {0.025, 4},  {0.05, 4},  {HUGE_VAL, 5}};
  std::vector<std::pair<double, double>> buckets;
  for (const PromSample& sample : text.samples) {
    if (sample.name != "inbetween_tick_duration_seconds_bucket") continue;
    const std::optional<double> le = parse_prom_number(sample.labels.at("le"));
    ASSERT_TRUE(le.has_value()) << sample.labels.at("le");
    buckets.emplace_back(*le, sample.value);
  }
  EXPECT_EQ(buckets, expected);
  for (std::size_t i = 1; i < buckets.size(); ++i) {
    EXPECT_LT(buckets[i - 1].first, buckets[i].first);
    EXPECT_LE(buckets[i - 1].second, buckets[i].second);
  }
  EXPECT_EQ(text.value("inbetween_tick_duration_seconds_count"), 5);
  EXPECT_EQ(buckets.back().second, *text.value("inbetween_tick_duration_seconds_count"));
  EXPECT_NEAR(*text.value("inbetween_tick_duration_seconds_sum"), 1.02045, 1e-12);
}

TEST(RenderMetrics, EmptySnapshotIsWellFormed) {
  const PromText text = rendered(ServerSnapshot{});
  EXPECT_EQ(text.value("inbetween_tick_duration_seconds_bucket", {{"le", "+Inf"}}), 0);
  EXPECT_EQ(text.value("inbetween_tick_duration_seconds_count"), 0);
  EXPECT_EQ(text.value("inbetween_tick_duration_seconds_sum"), 0);
  EXPECT_EQ(text.value("inbetween_frames_sent_total"), 0);
}

TEST(TickHistogram, BoundsAreInclusiveAndNanGoesToInf) {
  TickHistogram h;
  h.observe(TickHistogram::kUpperBoundsS[3]);
  h.observe(std::nextafter(TickHistogram::kUpperBoundsS[3], 1.0));
  h.observe(std::nan(""));
  EXPECT_EQ(h.counts[3], 1u);
  EXPECT_EQ(h.counts[4], 1u);
  EXPECT_EQ(h.counts.back(), 1u);
  EXPECT_EQ(h.cumulative(2), 0u);
  EXPECT_EQ(h.cumulative(3), 1u);
  EXPECT_EQ(h.cumulative(TickHistogram::kUpperBoundsS.size()), 3u);
  EXPECT_EQ(h.count, 3u);
}

TEST(Readiness, NeedsAClipAndNoShutdown) {
  ServerSnapshot s;
  server::Readiness r = server::readiness(s);
  EXPECT_FALSE(r.ready);
  EXPECT_EQ(r.reason, "the library has no clip to serve");
  s.clips = 1;
  r = server::readiness(s);
  EXPECT_TRUE(r.ready);
  EXPECT_TRUE(r.reason.empty());
  s.shutting_down = true;
  r = server::readiness(s);
  EXPECT_FALSE(r.ready);
  EXPECT_EQ(r.reason, "the server is shutting down");
}

}  // namespace
}  // namespace inbetween::testing
