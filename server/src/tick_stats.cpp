#include "inbetween/server/tick_stats.h"

#include <algorithm>
#include <cmath>

namespace inbetween::server {

double percentile(std::vector<double>& samples, double p) {
  if (samples.empty()) return 0.0;
  // Nearest rank: the ceil(p/100 · n)-th smallest value (1-based), at least the first.
  const double n = double(samples.size());
  std::size_t rank = std::size_t(std::ceil(p / 100.0 * n));
  rank = std::clamp<std::size_t>(rank, 1, samples.size());
  auto nth = samples.begin() + std::ptrdiff_t(rank - 1);
  std::nth_element(samples.begin(), nth, samples.end());
  return *nth;
}

TickWindow::Summary TickWindow::close() {
  Summary summary;
  summary.ticks = tick_us_.size();
  if (!tick_us_.empty()) {
    summary.tick_max_us = *std::max_element(tick_us_.begin(), tick_us_.end());
    summary.tick_p50_us = percentile(tick_us_, 50.0);
    summary.tick_p99_us = percentile(tick_us_, 99.0);
    summary.lateness_p99_us = percentile(late_us_, 99.0);
  }
  tick_us_.clear();
  late_us_.clear();
  return summary;
}

}  // namespace inbetween::server
