// The load generator behind `inbetween load`: opens real connections to a pose server, subscribes
// each to clips, receives every frame and measures what a fleet of clients would see — frame
// rate, sequence gaps (frames the server dropped for a slow reader), tick-to-receive latency and
// bandwidth — then asks the server for its own tick-time figures.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "inbetween/result.h"

namespace inbetween::load {

struct LoadOptions {
  std::string host = "127.0.0.1";
  std::uint16_t port = 7450;
  // Non-empty: connect over WebSocket to this path of the server's HTTP port (ws://HOST:PORT/ws),
  // one Envelope per binary message, instead of the TCP protocol.
  std::string websocket_path;
  int connections = 1;
  int subscriptions_per_connection = 1;
  // Clips to subscribe, round-robin over all subscriptions; empty: every clip the server lists.
  std::vector<std::string> clips;
  double seconds = 10.0;  // measured time, after the warm-up
  double warmup_s = 1.0;  // frames in the first warmup_s after subscribing are not counted
  double connect_timeout_s = 5.0;
  std::uint32_t max_message_bytes = 16u << 20;
  // Subscribe with the Compact encoding (protocol 1.3) instead of float32. The generator counts
  // and times frames; it does not decode their poses either way.
  bool compact = false;
  // Threads that receive (connections spread round-robin over them; at most one per
  // connection). One thread reading every socket becomes the measurement's limit near a million
  // frames a second: more let the generator keep up with what the server sends.
  int threads = 1;
  // When set, checked every 50 ms: once it reads true the measured window ends there (a Ctrl-C),
  // and the report covers the time until then. Not owned; it must outlive run_load.
  const std::atomic<bool>* stop = nullptr;
};

struct LatencySummary {
  double p50_ms = 0.0;
  double p99_ms = 0.0;
  double max_ms = 0.0;
};

// The summary of latency samples in milliseconds (reorders them; all zero when there are none).
// Shared by every load generator (TCP, WebSocket, NATS), so their reports mean the same.
LatencySummary summarize(std::vector<float>& latencies_ms);

// The server's own figures from Pong.stats at the end of the run (zero when it sent none).
struct ServerFigures {
  bool present = false;
  double tick_time_p50_us = 0.0;
  double tick_time_p99_us = 0.0;
  double tick_time_max_us = 0.0;
  // The server's totals since it started.
  std::uint64_t frames_dropped = 0;
  std::uint64_t ticks_skipped = 0;
  // The same counters' growth from the start of the measured window to its end (a Ping at each
  // end): what this run saw, whatever ran on the server before it.
  std::uint64_t frames_dropped_during_run = 0;
  std::uint64_t ticks_skipped_during_run = 0;
};

struct LoadReport {
  int connections = 0;
  int subscriptions = 0;
  double tick_hz = 0.0;
  double seconds = 0.0;  // measured wall time
  // Per subscription, the frames its sequence numbers say were sent in the measured window
  // (last − first + 1), summed; received counts those that arrived; dropped is the difference:
  // frames the server sent, or replaced unsent, that never arrived.
  std::uint64_t frames_expected = 0;
  std::uint64_t frames_received = 0;
  std::uint64_t dropped = 0;
  // Per subscription, the frames the clock says it should have had: the time from its first
  // frame in the window (or the window's start, when none came) to the window's end, times the
  // send rate its Subscribed announced, summed. A tick the server skipped leaves no sequence
  // gap, so only this count sees it: missing is frames_expected_by_clock − frames_received
  // (0 when more arrived), and includes dropped.
  std::uint64_t frames_expected_by_clock = 0;
  std::uint64_t missing = 0;
  // The run was stopped early (LoadOptions::stop); seconds is the time it did measure.
  bool interrupted = false;
  double frames_per_second = 0.0;
  double bytes_per_second = 0.0;
  LatencySummary latency;
  ServerFigures server;
};

// A progress line, called about once a second while measuring.
struct Progress {
  double elapsed_s;
  double frames_per_second;
  std::uint64_t dropped;
  double latency_p99_ms;
};

// Runs the load and blocks until it is done (warm-up + seconds). Fails when a connection cannot
// be made, the handshake or a subscription is refused, or the server closes a connection.
Result<LoadReport> run_load(const LoadOptions& options,
                            const std::function<void(const Progress&)>& on_progress = {});

// The report as one JSON object: connections, subscriptions, tick_hz, seconds, frames_expected,
// frames_received, dropped, frames_per_second, latency_ms {p50, p99, max}, bytes_per_second,
// frames_expected_by_clock, missing, interrupted, and when the server sent its figures server
// {tick_time_us {p50, p99, max}, frames_dropped, ticks_skipped (both since the server started),
// frames_dropped_during_run, ticks_skipped_during_run}.
std::string to_json(const LoadReport& report);
// A few human-readable lines.
std::string to_text(const LoadReport& report);

}  // namespace inbetween::load
