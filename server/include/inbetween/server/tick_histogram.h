// How long ticks take, as a cumulative histogram with fixed buckets: what /metrics exposes as
// inbetween_tick_duration_seconds (metrics.h). Unlike the stats window (tick_stats.h), which is
// emptied every stats interval, it counts every tick since the server started, so a scraper can
// take rates and quantiles over any range of its own.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace inbetween::server {

struct TickHistogram {
  // The buckets' upper bounds in seconds, ascending (Prometheus' `le`; the +Inf bucket is
  // implicit). From 0.1 ms, an idle server's tick, to 50 ms, three ticks at 60 Hz.
  static constexpr std::array<double, 9> kUpperBoundsS = {0.0001, 0.00025, 0.0005, 0.001, 0.0025,
                                                          0.005,  0.01,    0.025,  0.05};

  // counts[i]: the ticks that took at most kUpperBoundsS[i] and more than the bound before it;
  // counts[kUpperBoundsS.size()]: those over the last bound.
  std::array<std::uint64_t, kUpperBoundsS.size() + 1> counts{};
  double sum_s = 0.0;       // the durations added up, in seconds
  std::uint64_t count = 0;  // ticks observed

  // Counts one tick of duration_s seconds: a few compares and three adds, no allocation, so the
  // tick can call it every time. A NaN lands in the +Inf bucket.
  void observe(double duration_s) {
    std::size_t bucket = 0;
    while (bucket < kUpperBoundsS.size() && !(duration_s <= kUpperBoundsS[bucket])) ++bucket;
    ++counts[bucket];
    sum_s += duration_s;
    ++count;
  }

  // Ticks that took at most kUpperBoundsS[bucket] (bucket < kUpperBoundsS.size()), or all of
  // them for bucket == kUpperBoundsS.size() (the +Inf bucket, equal to count).
  std::uint64_t cumulative(std::size_t bucket) const {
    std::uint64_t total = 0;
    for (std::size_t i = 0; i <= bucket && i < counts.size(); ++i) total += counts[i];
    return total;
  }
};

}  // namespace inbetween::server
