// The load generator over a NATS cluster (`inbetween load --nats URL`): creates characters
// through the servers' queue group (so they spread over the cluster), subscribes watchers to each
// character's frames over several NATS connections, and measures what they receive — frames,
// sequence gaps, latency and bandwidth — into the report `inbetween load` prints for TCP. Latency
// is PoseFrame.time_ns (the owner's CLOCK_MONOTONIC) against this process's: meaningful only when
// both run on the same host.
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "inbetween/load/load_generator.h"
#include "inbetween/result.h"

namespace inbetween::nats {

struct NatsLoadOptions {
  std::string servers = "nats://127.0.0.1:4222";  // one URL or several, comma-separated
  std::string prefix = "inbetween";
  int characters = 1;              // created, and removed at the end
  int watchers_per_character = 1;  // NATS subscriptions to each character's frames
  // NATS connections the watchers are spread over, round-robin (besides the one that creates
  // the characters).
  int connections = 4;
  // Clips of the characters, round-robin; empty: every clip the cluster lists.
  std::vector<std::string> clips;
  bool compact = false;   // create the characters with the Compact encoding
  double seconds = 10.0;  // measured time, after the warm-up
  double warmup_s = 1.0;  // frames in the first warmup_s after subscribing are not counted
  double connect_timeout_s = 5.0;
  std::uint32_t max_message_bytes = 16u << 20;
  // As LoadOptions::stop: read every 50 ms, true ends the measured window early. Not owned.
  const std::atomic<bool>* stop = nullptr;
};

// Runs the load and blocks until it is done. connections in the report counts the watchers'
// NATS connections, subscriptions the watchers; the server figures are absent (NATS has no
// Ping to a pose server). Fails when NATS cannot be reached, a create is refused or a character
// cannot be described.
Result<load::LoadReport> run_nats_load(
    const NatsLoadOptions& options,
    const std::function<void(const load::Progress&)>& on_progress = {});

}  // namespace inbetween::nats
