// Shared checks for the batch tests: run the batch sampler on every SIMD target and compare
// with the scalar reference evaluator.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "inbetween/batch/batch.h"
#include "inbetween/pose.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween::batch::testing {

// The tolerances of issue 3: 1e-5 for translations, scales and floats (relative for magnitudes
// above 1), 5e-5 per rotation component.
inline constexpr float kValueTolerance = 1e-5f;
inline constexpr float kRotationTolerance = 5e-5f;

// Runs the body once per SIMD target available here, with that target forced.
class EveryTarget : public ::testing::TestWithParam<SimdTarget> {
 protected:
  void SetUp() override { ASSERT_TRUE(force_simd_target(GetParam()).ok()); }
  void TearDown() override { reset_simd_target(); }
};

inline std::string target_name(const ::testing::TestParamInfo<SimdTarget>& info) {
  return to_string(info.param);
}

#define INBETWEEN_EVERY_TARGET(suite)                                                         \
  INSTANTIATE_TEST_SUITE_P(Targets, suite,                                                    \
                           ::testing::ValuesIn(::inbetween::batch::available_simd_targets()), \
                           ::inbetween::batch::testing::target_name)

inline bool close(float batch, float reference, float tolerance) {
  return std::abs(batch - reference) <= tolerance * std::max(1.0f, std::abs(reference));
}

// Compares a batch pose with the reference's, field by field; returns the number of mismatches
// (reported through gtest with `where`, at most a few per call).
inline int compare_pose(const Pose& reference, std::span<const Transform> local,
                        std::span<const float> floats, const std::string& where) {
  int failures = 0;
  auto report = [&](const std::string& what, std::size_t index, float got, float want) {
    if (++failures <= 3) {
      ADD_FAILURE() << where << ": " << what << " [" << index << "] batch " << got << " reference "
                    << want << " (diff " << got - want << ")";
    }
  };
  for (std::size_t j = 0; j < reference.local.size(); ++j) {
    const Transform& r = reference.local[j];
    const Transform& b = local[j];
    for (int c = 0; c < 3; ++c) {
      if (!close(b.translation[c], r.translation[c], kValueTolerance)) {
        report("translation joint", j, b.translation[c], r.translation[c]);
      }
      if (!close(b.scale[c], r.scale[c], kValueTolerance)) {
        report("scale joint", j, b.scale[c], r.scale[c]);
      }
    }
    for (int c = 0; c < 4; ++c) {
      if (!(std::abs(b.rotation[c] - r.rotation[c]) <= kRotationTolerance)) {
        report("rotation joint", j, b.rotation[c], r.rotation[c]);
      }
    }
  }
  for (std::size_t i = 0; i < reference.floats.size(); ++i) {
    if (!close(floats[i], reference.floats[i], kValueTolerance)) {
      report("float", i, floats[i], reference.floats[i]);
    }
  }
  return failures;
}

}  // namespace inbetween::batch::testing
