// SIMD target selection: what is available agrees with what the CPU reports, and forcing works.
#include "inbetween/batch/simd_target.h"

#include <gtest/gtest.h>

#include <algorithm>

namespace inbetween::batch {
namespace {

bool has(const std::vector<SimdTarget>& targets, SimdTarget t) {
  return std::find(targets.begin(), targets.end(), t) != targets.end();
}

TEST(SimdTarget, AvailableTargetsMatchTheCpu) {
  const std::vector<SimdTarget> targets = available_simd_targets();
  ASSERT_FALSE(targets.empty());
  EXPECT_EQ(targets.back(), SimdTarget::kScalar);
#if defined(__x86_64__)
  // GCC's own CPU detection as the independent check (AVX-512 also needs the OS to save its
  // state, which GCC checks too).
  EXPECT_EQ(has(targets, SimdTarget::kSse4), bool(__builtin_cpu_supports("sse4.2")));
  EXPECT_EQ(has(targets, SimdTarget::kAvx2),
            __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"));
  EXPECT_EQ(has(targets, SimdTarget::kAvx512),
            __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw"));
  EXPECT_FALSE(has(targets, SimdTarget::kNeon));
#elif defined(__aarch64__)
  // Advanced SIMD (NEON) is part of every ARMv8-A CPU: the NEON kernels must run, x86's never.
  EXPECT_TRUE(has(targets, SimdTarget::kNeon));
  EXPECT_FALSE(has(targets, SimdTarget::kSse4) || has(targets, SimdTarget::kAvx2) ||
               has(targets, SimdTarget::kAvx512));
#endif
}

TEST(SimdTarget, ForceAndReset) {
  const SimdTarget best = active_simd_target();
  for (SimdTarget t : available_simd_targets()) {
    ASSERT_TRUE(force_simd_target(t).ok());
    EXPECT_EQ(active_simd_target(), t);
  }
#if defined(__x86_64__)
  const Status neon = force_simd_target(SimdTarget::kNeon);
  ASSERT_FALSE(neon.ok());
  EXPECT_EQ(neon.error().message,
            "SIMD target neon is not available on this machine or not compiled in");
#endif
  reset_simd_target();
  EXPECT_EQ(active_simd_target(), best);
}

TEST(SimdTarget, NamesRoundTrip) {
  for (SimdTarget t : {SimdTarget::kScalar, SimdTarget::kSse4, SimdTarget::kAvx2,
                       SimdTarget::kAvx512, SimdTarget::kNeon}) {
    EXPECT_EQ(*parse_simd_target(to_string(t)), t);
  }
  EXPECT_FALSE(parse_simd_target("mmx").ok());
}

}  // namespace
}  // namespace inbetween::batch
