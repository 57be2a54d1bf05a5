// The scalar steps of a run, inline so that each SIMD target's kernels (kernels.cpp) compile them
// into their own code: the time mapping, and a time grid's segment at the instance's time.
// Private to the batch module, as layout.h is.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>

#include "layout.h"

namespace inbetween::batch::detail {

// map_time (clip.h), bit for bit, without its fmod in the usual cases: glibc's fmod takes tens of
// nanoseconds for a time many loops into a clip, as much as sampling a few dozen joints.
//
// map_time returns start + phase with phase = fmod(local, period) (period: the duration, twice it
// for ping-pong, then mirrored), local = time − start. For local ≥ 0 take n = ⌊local / period⌋,
// here a truncated product by 1 / period below 2^29, which can miss an integer quotient by one
// either way. n · period is exact, because period has a float's 24-bit mantissa and n at most 29
// bits. If n is the true quotient, local − n · period is fmod's exact result, which is
// representable, so the subtraction is exact too; if n is off (by one or more), the difference
// falls outside [0, period) (a nonzero difference never rounds to zero, and rounding keeps it on
// its side of the representable period), and the neighbouring n is tried once. Anything else
// falls back to map_time itself. So any n below 2^29 whose phase lands in [0, period) is the
// quotient: `loops`, when given, is the quotient of the instance's previous time, tried first
// (playback stays in one loop for many frames, and the product and the two conversions it saves
// are the longest steps before a pose can start), and updated.
inline double fast_map_time(double time_s, const TimeLine& line, LoopMode mode,
                            double* loops = nullptr) {
  const double local = time_s - line.start_s;
  if (local >= 0.0 && local < line.duration_s) return line.start_s + local;  // fmod(x, y) = x
  if (mode != LoopMode::kClamp && local >= 0.0 && line.duration_s > 0.0) {
    const bool loop = mode == LoopMode::kLoop;
    const double period = loop ? line.duration_s : 2.0 * line.duration_s;
    auto from_phase = [&](double phase) {
      if (loop) return line.start_s + phase;
      return line.start_s + (phase <= line.duration_s ? phase : 2.0 * line.duration_s - phase);
    };
    if (loops != nullptr) {
      const double phase = local - *loops * period;
      if (phase >= 0.0 && phase < period) return from_phase(phase);
    }
    const double quotient = local * (loop ? line.inv_duration : line.inv_double_duration);
    if (quotient < 536870912.0) {  // 2^29
      double n = double(static_cast<std::int64_t>(quotient));
      double phase = local - n * period;
      if (phase < 0.0) {
        n -= 1.0;
        phase = local - n * period;
      } else if (phase >= period) {
        n += 1.0;
        phase = local - n * period;
      }
      if (phase >= 0.0 && phase < period) {
        if (loops != nullptr) *loops = n;
        return from_phase(phase);
      }
    }
  }
  return map_time(time_s, line.start_s, line.duration_s, mode);
}

// The same for a time line given by its start and duration (tests, and callers outside runs).
inline double fast_map_time(double time_s, float start_s, float duration_s, LoopMode mode) {
  return fast_map_time(time_s, TimeLine::of(start_s, duration_s), mode);
}

// The per-instance values of a run. whole: one thread samples the whole instance, so it may keep
// the time's loop count in the context (threads that share an instance do not).
inline InstanceRun begin_instance(const ClipLayout& layout, const SampleInstance& instance,
                                  RotationBlend blend, bool whole) {
  InstanceRun run;
  const SamplingContext::Cursors cursors = instance.context->cursors();
  run.time_s = fast_map_time(instance.time_s, layout.time_line, instance.loop,
                             whole ? cursors.loops : nullptr);
  run.time_hi = static_cast<float>(run.time_s);
  run.time_lo = static_cast<float>(run.time_s - double(run.time_hi));
  run.local = reinterpret_cast<float*>(instance.local.data());
  run.floats = instance.floats.data();
  run.lane_cursors = cursors.lanes;
  run.segments = cursors.segments;
  run.grid_cursors = cursors.grids;
  run.rotation_blend = blend;
  return run;
}

// Whether a run must write the rest-pose fields of `local` (always for Outputs::kRewritten; for
// kKept only when the context last wrote them to another output, or for another clip), and
// records that it does. Only the thread that starts an instance's run calls it.
inline bool claim_rest(Outputs outputs, const void** rest_written, const float* local) {
  if (outputs == Outputs::kKept && *rest_written == local) return false;
  *rest_written = local;
  return true;
}

// A grid's segment at clip time t (scalar, double precision, exactly as the reference evaluator
// finds the key and the segment parameter).
inline GridSample sample_grid(const Grid& grid, std::atomic<std::int32_t>& cursor, double t) {
  const float* const times = grid.times.data();
  const std::int32_t n = static_cast<std::int32_t>(grid.times.size());
  GridSample g;
  if (n == 1 || t <= times[0]) return g;
  if (t >= times[n - 1]) {
    g.k0 = g.k1 = n - 1;
    g.segment = n - 2;  // s = 0: any finite angle gives key k0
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
    k = static_cast<std::int32_t>(std::upper_bound(times, times + n, t) - times) - 1;
  }
  if (!grid.uniform) cursor.store(k, std::memory_order_relaxed);
  const double t0 = times[k];
  const double s = (t - t0) / (times[k + 1] - t0);  // the reference's parameter, bit for bit
  g.k0 = k;
  g.k1 = k + 1;
  g.segment = k;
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

}  // namespace inbetween::batch::detail
