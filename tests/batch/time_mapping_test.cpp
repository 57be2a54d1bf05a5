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

}  // namespace
}  // namespace inbetween::batch
