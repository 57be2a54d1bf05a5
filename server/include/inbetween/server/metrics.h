// What the HTTP port's /metrics, /healthz and /readyz answer (http_session.cpp), as pure
// functions of a ServerSnapshot so that they can be tested without a server.
#pragma once

#include <string>
#include <string_view>

#include "inbetween/server/server.h"

namespace inbetween::server {

// The Content-Type of the Prometheus text exposition format, version 0.0.4.
inline constexpr std::string_view kMetricsContentType = "text/plain; version=0.0.4; charset=utf-8";

// The snapshot in the Prometheus text format 0.0.4: every family with its # HELP and # TYPE
// lines, names prefixed inbetween_, base units (seconds, bytes), counters ending in _total. The
// families: the tick-time histogram inbetween_tick_duration_seconds; gauges of connections,
// subscriptions, clips, joints per tick and the largest connection backlog; counters of ticks,
// skipped ticks, frames sent and dropped, bytes sent, reloads and failed ones, refused connections
// and subscriptions, timeout disconnects by reason, errors sent by code (every code of the schema
// is listed, 0 included, so a rate never starts from a missing series); and inbetween_build_info.
std::string render_metrics(const ServerSnapshot& snapshot);

// Whether the server should be sent traffic (/readyz): it serves at least one clip and is not
// shutting down. reason says why not, in a sentence, when ready is false.
struct Readiness {
  bool ready = false;
  std::string reason;
};
Readiness readiness(const ServerSnapshot& snapshot);

}  // namespace inbetween::server
