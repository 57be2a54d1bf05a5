// The steps of a run that are not SIMD kernels: a time grid's segment at the instance's time, and
// the rest-pose fields that no channel animates. Runtime code, kept out of the offline builder
// (compiled_clip.cpp).
#include <algorithm>
#include <atomic>
#include <cstring>

#include "layout.h"

namespace inbetween::batch::detail {

GridSample sample_grid(const Grid& grid, std::atomic<std::int32_t>& cursor, double t) {
  const std::vector<float>& times = grid.times;
  const std::int32_t n = static_cast<std::int32_t>(times.size());
  GridSample g;
  if (n == 1 || t <= times.front()) return g;
  if (t >= times.back()) {
    g.k0 = g.k1 = n - 1;
    return g;
  }
  // Here times[0] < t < times[n − 1]: find k with times[k] ≤ t < times[k + 1].
  std::int32_t k;
  if (grid.uniform) {
    // t > times[0] = start here, so the product is ≥ 0 and truncation is the floor.
    k = static_cast<std::int32_t>(std::min((t - grid.start_s) * grid.inv_step, double(n - 2)));
  } else {
    k = std::clamp(cursor.load(std::memory_order_relaxed), std::int32_t{0}, n - 2);
  }
  // Walk a few keys from the guess (forward playback crosses at most one or two), else search.
  constexpr int kMaxWalk = 4;
  int walked = 0;
  while (t < times[k] && walked < kMaxWalk) --k, ++walked;
  while (t >= times[k + 1] && walked < kMaxWalk) ++k, ++walked;
  if (t < times[k] || t >= times[k + 1]) {
    k = static_cast<std::int32_t>(std::upper_bound(times.begin(), times.end(), t) - times.begin()) -
        1;
  }
  if (!grid.uniform) cursor.store(k, std::memory_order_relaxed);
  const double t0 = times[k];
  const double s = (t - t0) * grid.inv_dt[std::size_t(k)];
  g.k0 = k;
  g.k1 = k + 1;
  g.s = static_cast<float>(s);
  if (!grid.cubic) return g;
  const double s2 = s * s;
  const double s3 = s2 * s;
  g.h00 = static_cast<float>(2.0 * s3 - 3.0 * s2 + 1.0);
  g.h10 = static_cast<float>(s3 - 2.0 * s2 + s);
  g.h01 = static_cast<float>(-2.0 * s3 + 3.0 * s2);
  g.h11 = static_cast<float>(s3 - s2);
  return g;
}

void copy_rest(const ClipLayout& layout, float* local) {
  const float* image = layout.rest_image.data();
  for (const RestSpan& span : layout.rest_spans) {
    std::memcpy(local + span.offset, image + span.offset, sizeof(float) * std::size_t(span.count));
  }
}

void copy_rest_exact(const ClipLayout& layout, float* local) {
  for (const RestRun& run : layout.rest) {
    std::memcpy(local + run.offset, run.values, sizeof(float) * std::size_t(run.count));
  }
}

}  // namespace inbetween::batch::detail
