// The batch sampler's own time mapping (runtime/src/batch/sampling_steps.h) must be map_time
// (clip.h) bit for bit: it skips fmod where it can prove the same result.
#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <random>

#include "inbetween/clip.h"
#include "sampling_steps.h"

namespace inbetween::batch {
namespace {

TEST(FastMapTime, IsMapTimeBitForBit) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> start(-2.0f, 2.0f);
  std::uniform_real_distribution<float> duration(0.001f, 10.0f);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // Which of fast_map_time's ways each case takes (its own conditions, restated): inside the
  // clip, the fmod-free loop, or the fall-back to map_time (clamped, negative, or too many
  // periods away). The cases must reach all three, and the exact period boundaries where a
  // rounded quotient would go wrong, or bit-for-bit equality proves less than it says.
  long inside = 0, looped = 0, fallen_back = 0, on_a_boundary = 0;
  for (int i = 0; i < 200000; ++i) {
    const float s = i % 7 == 0 ? 0.0f : start(rng);
    const float d = i % 11 == 0 ? 1.0f / 30.0f : duration(rng);
    // Times within the clip, on exact multiples of the duration, a few and very many loops away,
    // and negative.
    double t;
    switch (i % 6) {
      case 0:
        t = s + d * unit(rng);
        break;
      case 1:
        t = s + double(d) * double(int(unit(rng) * 1000));
        break;
      case 2:
        t = s + d * (unit(rng) * 20 - 10);
        break;
      case 3:
        t = s + unit(rng) * 1e6;
        break;
      case 4:
        t = s + std::ldexp(unit(rng), int(unit(rng) * 60));
        break;
      default:
        t = -unit(rng) * 1e4;
        break;
    }
    for (LoopMode mode : {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong}) {
      const double want = map_time(t, s, d, mode);
      const double got = detail::fast_map_time(t, s, d, mode);
      ASSERT_EQ(std::bit_cast<std::uint64_t>(got), std::bit_cast<std::uint64_t>(want))
          << "time " << t << " start " << s << " duration " << d << " mode " << to_string(mode)
          << ": " << got << " vs " << want;
      const double local = t - double(s);
      if (local >= 0.0 && local < double(d)) {
        ++inside;
      } else if (mode != LoopMode::kClamp && local >= 0.0 &&
                 local / (mode == LoopMode::kLoop ? double(d) : 2.0 * double(d)) < 536870912.0) {
        ++looped;
        if (want == double(s)) ++on_a_boundary;
      } else {
        ++fallen_back;
      }
    }
  }
  EXPECT_GT(inside, 50000);
  EXPECT_GT(looped, 100000);
  EXPECT_GT(fallen_back, 100000);
  EXPECT_GT(on_a_boundary, 10000);
  // A clip of zero duration maps everything to its start.
  EXPECT_EQ(detail::fast_map_time(5.0, 1.0f, 0.0f, LoopMode::kLoop), 1.0);
}

TEST(FastMapTime, WithThePreviousTimesLoopCountIsStillMapTimeBitForBit) {
  // A whole-instance run passes the loop count of the instance's previous time (kept in its
  // context), which fast_map_time tries first. Whatever that count is, the result must be
  // map_time's: forward playback over many loops (exact period boundaries included), backward,
  // seeks near and far, and stale counts from another clip.
  std::mt19937 rng(15);
  std::uniform_real_distribution<float> start(-2.0f, 2.0f);
  std::uniform_real_distribution<float> duration(0.001f, 10.0f);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  long reused = 0, calls = 0;
  for (int c = 0; c < 400; ++c) {
    const float s = c % 5 == 0 ? 0.0f : start(rng);
    const float d = c % 7 == 0 ? 1.0f / 30.0f : duration(rng);
    const detail::TimeLine line = detail::TimeLine::of(s, d);
    for (LoopMode mode : {LoopMode::kLoop, LoopMode::kPingPong}) {
      const double period = mode == LoopMode::kLoop ? double(d) : 2.0 * double(d);
      double loops = c % 3 == 0 ? unit(rng) * 1e6 : 0.0;  // sometimes a stale count
      auto check = [&](double t) {
        const double before = loops;
        const double want = map_time(t, s, d, mode);
        const double got = detail::fast_map_time(t, line, mode, &loops);
        ASSERT_EQ(std::bit_cast<std::uint64_t>(got), std::bit_cast<std::uint64_t>(want))
            << "time " << t << " start " << s << " duration " << d << " mode " << to_string(mode)
            << " loops " << before << ": " << got << " vs " << want;
        const double local = t - double(s);
        if (local >= double(d) && loops == before && local - before * period >= 0.0 &&
            local - before * period < period) {
          ++reused;
        }
        ++calls;
      };
      const double step = period / (5.0 + 60.0 * unit(rng));
      for (int f = 0; f < 400; ++f) check(double(s) + f * step);                 // forward
      for (int k = 0; k < 40; ++k) check(double(s) + double(d) * k);             // on boundaries
      for (int f = 400; f > 0; --f) check(double(s) + f * step);                 // backward
      for (int f = 0; f < 40; ++f) check(double(s) + unit(rng) * 1e4 * period);  // seeks
      for (int f = 0; f < 40; ++f) check(double(s) + unit(rng) * 3.0 * period);
    }
  }
  // Most playback frames take the remembered count.
  EXPECT_GT(reused, calls / 2);
}

}  // namespace
}  // namespace inbetween::batch
