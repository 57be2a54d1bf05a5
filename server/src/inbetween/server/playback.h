// The playback clock of one subscription, on the server's tick time line. Everything is a function
// of the tick number, never of wall time, so frames are reproducible: tick N is the instant
// start + N / tick_hz, and a subscription's playback time at tick N is
//   time(N) = anchor_time + rate · (N − anchor_tick) / tick_hz   (playing)
//   time(N) = anchor_time                                        (paused)
// in clip seconds before loop mapping. A change (seek, rate, pause) takes effect at a tick: the
// anchor moves there first, so the clip time never jumps except by an explicit seek.
#pragma once

#include <cmath>
#include <cstdint>

namespace inbetween::server {

class Playback {
 public:
  Playback() = default;
  // Starts at time_s (clip seconds) on tick `tick`.
  Playback(std::uint64_t tick, double time_s, double rate, bool paused)
      : anchor_tick_(tick), anchor_time_s_(time_s), rate_(rate), paused_(paused) {}

  // The playback time at tick (≥ the anchor tick), before loop mapping.
  double time_at(std::uint64_t tick, double tick_hz) const {
    if (paused_) return anchor_time_s_;
    const double elapsed_s = double(std::int64_t(tick - anchor_tick_)) / tick_hz;
    return anchor_time_s_ + rate_ * elapsed_s;
  }

  // Moves the anchor to tick (≥ the current anchor tick), keeping the time there.
  void rebase(std::uint64_t tick, double tick_hz) {
    anchor_time_s_ = time_at(tick, tick_hz);
    anchor_tick_ = tick;
  }

  // Each applies from tick on (rebasing first).
  void seek(std::uint64_t tick, double tick_hz, double time_s) {
    rebase(tick, tick_hz);
    anchor_time_s_ = time_s;
  }
  void set_rate(std::uint64_t tick, double tick_hz, double rate) {
    rebase(tick, tick_hz);
    rate_ = rate;
  }
  void set_paused(std::uint64_t tick, double tick_hz, bool paused) {
    rebase(tick, tick_hz);
    paused_ = paused;
  }

  double rate() const { return rate_; }
  bool paused() const { return paused_; }
  std::uint64_t anchor_tick() const { return anchor_tick_; }

 private:
  std::uint64_t anchor_tick_ = 0;
  double anchor_time_s_ = 0.0;
  double rate_ = 1.0;
  bool paused_ = false;
};

// Which ticks a subscription with a send rate below the tick rate is sent on: the ticks where
// slot(N) = floor((N − first_tick) · send_hz / tick_hz) changes, so frames are spaced as evenly
// as the tick grid allows and never drift. send_hz ≤ 0 or ≥ tick_hz sends every tick.
class SendSchedule {
 public:
  SendSchedule() = default;
  SendSchedule(std::uint64_t first_tick, double send_hz, double tick_hz)
      : first_tick_(first_tick),
        ratio_(send_hz <= 0.0 || send_hz >= tick_hz ? 1.0 : send_hz / tick_hz) {}

  // True when a frame is due at tick (ticks are asked in increasing order, possibly skipping).
  bool due(std::uint64_t tick) {
    if (tick < first_tick_) return false;
    // The small epsilon keeps exact ratios (30 of 60 Hz) from losing a slot to rounding.
    const auto slot = std::int64_t(std::floor(double(tick - first_tick_) * ratio_ + 1e-9));
    if (slot <= last_slot_) return false;
    last_slot_ = slot;
    return true;
  }

  // The effective send rate for a tick rate.
  double send_hz(double tick_hz) const { return ratio_ * tick_hz; }

 private:
  std::uint64_t first_tick_ = 0;
  double ratio_ = 1.0;
  std::int64_t last_slot_ = -1;
};

}  // namespace inbetween::server
