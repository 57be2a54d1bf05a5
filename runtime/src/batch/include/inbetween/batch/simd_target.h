// Which SIMD instruction set the batch evaluator runs on, chosen at run time.
//
// The kernels are compiled once per target with Highway's foreach_target mechanism (see
// runtime/src/batch/kernels.cpp for why Highway rather than a dispatch of our own). At first use
// the best target the CPU and OS support is chosen; INBETWEEN_SIMD_TARGET=scalar|sse4|avx2|avx512|
// neon in the environment, or force_simd_target(), picks another one (tests run every target).
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "inbetween/result.h"

namespace inbetween::batch {

// kScalar is Highway's portable fallback (plain C++, no intrinsics: one lane per vector with GCC
// before 12.3, emulated 128-bit vectors otherwise); it runs anywhere.
enum class SimdTarget : std::uint8_t { kScalar, kSse4, kAvx2, kAvx512, kNeon };

// "scalar", "sse4", "avx2", "avx512", "neon".
const char* to_string(SimdTarget target);
Result<SimdTarget> parse_simd_target(std::string_view text);

// The targets compiled into this binary that this machine can run, best first. Never empty:
// kScalar is always there.
std::vector<SimdTarget> available_simd_targets();

// The target that jobs use now.
SimdTarget active_simd_target();

// Makes every later job run on `target` (an error when it is not available here). Process-wide:
// call it while no job is running, for example at start-up or between tests.
Status force_simd_target(SimdTarget target);

// Back to the best available target (or the one INBETWEEN_SIMD_TARGET names).
void reset_simd_target();

}  // namespace inbetween::batch
