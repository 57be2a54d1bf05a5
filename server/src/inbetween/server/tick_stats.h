// Tick timing over a window: how long ticks took and how late they started, as percentiles, for
// the periodic stats line and the Pong stats.
#pragma once

#include <cstddef>
#include <vector>

namespace inbetween::server {

// Percentile of samples by the nearest-rank method: the smallest value with at least p% of the
// samples at or below it (p in [0, 100]); 0 for no samples. Reorders samples.
double percentile(std::vector<double>& samples, double p);

// A window of per-tick samples in microseconds. The server starts a new window every stats
// interval; the figures of the last complete window are reported.
class TickWindow {
 public:
  void add(double tick_time_us, double lateness_us) {
    tick_us_.push_back(tick_time_us);
    late_us_.push_back(lateness_us);
  }
  std::size_t size() const { return tick_us_.size(); }

  struct Summary {
    double tick_p50_us = 0.0;
    double tick_p99_us = 0.0;
    double tick_max_us = 0.0;
    double lateness_p99_us = 0.0;
    std::size_t ticks = 0;
  };
  // Summarises and empties the window.
  Summary close();

 private:
  std::vector<double> tick_us_;
  std::vector<double> late_us_;
};

}  // namespace inbetween::server
