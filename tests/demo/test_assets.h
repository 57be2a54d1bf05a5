// Small hand-built assets and a temporary directory, shared by the export and round-trip tests.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "inbetween/asset.h"
#include "inbetween/math.h"
#include "support/temp_dir.h"

namespace inbetween::testing_assets {

using testing::TempDir;

template <class T>
T expect_ok(Result<T> result) {
  EXPECT_TRUE(result.ok()) << result.error().message;
  return std::move(result).value();
}

inline Channel make_channel(std::int32_t joint, TargetPath path, Track track) {
  Channel channel;
  channel.target.joint = joint;
  channel.target.path = path;
  channel.track = std::move(track);
  return channel;
}

// Two joints ("Root" with the identity rest pose, "Child" with a non-trivial one) and two clips
// that use every interpolation mode and every exportable path. Channel order of clip "modes",
// with the glTF interpolation each must become:
//   0 Root translation   kStep                      → STEP
//   1 Root rotation      kLinear (SLERP)            → LINEAR
//   2 Root scale         kCubic, explicit Hermite   → CUBICSPLINE (keys start at 0.25 s)
//   3 Child rotation     kNlerp                     → LINEAR (glTF has no nlerp)
//   4 Child translation  kCubic from Bézier handles → CUBICSPLINE
//   5 Child scale        kCubic with a single key   → LINEAR (CUBICSPLINE needs two keys)
//   6 Child weights      kStep, 3 morph targets     → STEP
//   7 Root weights       kLinear, 3 morph targets   → LINEAR
// Clip "weights": Child weights as kCubic (Catmull-Rom, 3 targets) and Child rotation as kCubic
// (Catmull-Rom on quaternions), at non-uniform times.
inline Asset make_mode_asset() {
  Asset asset;
  asset.name = "Modes";
  Transform child;
  child.translation = {0.1f, 1.25f, -0.3f};
  child.rotation = quat_from_axis_angle({1.0f, 2.0f, 3.0f}, 0.7f);
  child.scale = {1.0f, 2.0f, 0.5f};
  asset.skeleton =
      expect_ok(Skeleton::make({"Root", "Child"}, {kNoParent, 0}, {Transform{}, child}));

  const glm::quat qa = quat_from_axis_angle({0.0f, 1.0f, 0.0f}, 0.3f);
  const glm::quat qb = quat_from_axis_angle({1.0f, 0.0f, 1.0f}, 2.1f);
  const glm::quat qc = quat_from_axis_angle({0.3f, -1.0f, 0.2f}, -2.9f);
  const std::vector<float> t3 = {0.0f, 0.4f, 1.3f};
  std::vector<Channel> modes;
  modes.push_back(
      make_channel(0, TargetPath::kTranslation,
                   expect_ok(Track::make(ValueType::kVec3, Interpolation::kStep, t3,
                                         std::vector<float>{0, 0, 0, 1, 2, 3, -1, 0.5f, 0.25f}))));
  modes.push_back(make_channel(
      0, TargetPath::kRotation,
      expect_ok(make_track<glm::quat>(Interpolation::kLinear, t3, std::vector{qa, qb, qc}))));
  const std::vector<float> scale_times = {0.25f, 0.5f, 1.5f};
  modes.push_back(make_channel(
      0, TargetPath::kScale,
      expect_ok(Track::make_hermite(ValueType::kVec3, scale_times,
                                    std::vector<float>{1, 1, 1, 2, 1, 0.5f, 1, 3, 1},
                                    std::vector<float>{9, 9, 9, 1, -2, 0.5f, 0, 0.3f, 4},
                                    std::vector<float>{0.5f, -1, 2, 3, 0, 1, 9, 9, 9}))));
  modes.push_back(make_channel(1, TargetPath::kRotation,
                               expect_ok(make_track<glm::quat>(
                                   Interpolation::kNlerp, {t3.data(), 2}, std::vector{qb, qa}))));
  const std::vector<float> t4 = {0.0f, 0.2f, 0.9f, 1.0f};
  modes.push_back(
      make_channel(1, TargetPath::kTranslation,
                   expect_ok(Track::make_bezier(
                       ValueType::kVec3, t4, std::vector<float>{0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 1},
                       std::vector<float>{0, 0, 0, 0.8f, -0.1f, 0, 1.1f, 0.7f, 0, 0, 0.9f, 1.2f},
                       std::vector<float>{0.2f, 0.1f, 0, 1.2f, 0.1f, 0, 0.9f, 1.3f, 0, 0, 0, 0}))));
  const float one_time[] = {0.7f};
  const float one_value[] = {1.5f, 1.5f, 1.5f}, zero_tangent[] = {0.0f, 0.0f, 0.0f};
  modes.push_back(make_channel(1, TargetPath::kScale,
                               expect_ok(Track::make_hermite(ValueType::kVec3, one_time, one_value,
                                                             zero_tangent, zero_tangent))));
  modes.push_back(make_channel(
      1, TargetPath::kWeights,
      expect_ok(Track::make(ValueType::kFloat, Interpolation::kStep, t3,
                            std::vector<float>{0, 0, 1, 0.5f, 0.25f, 0, 1, 1, 1}, 3))));
  modes.push_back(
      make_channel(0, TargetPath::kWeights,
                   expect_ok(Track::make(ValueType::kFloat, Interpolation::kLinear, t3,
                                         std::vector<float>{1, 0, 0, 0, 1, 0, 0, 0.3f, 1}, 3))));
  asset.clips.push_back(expect_ok(Clip::make("modes", std::move(modes), 2)));

  std::vector<Channel> weights;
  const std::vector<float> t5 = {0.0f, 0.1f, 0.35f, 0.9f, 2.0f};
  weights.push_back(
      make_channel(1, TargetPath::kWeights,
                   expect_ok(Track::make_catmull_rom(
                       ValueType::kFloat, t5,
                       std::vector<float>{0, 0, 0, 1, 0, 0.2f, 0.5f, 0.5f, 0.1f, 0, 1, 0, 0, 0, 0},
                       EndTangents::kOneSided, 3))));
  weights.push_back(make_channel(
      1, TargetPath::kRotation,
      expect_ok(Track::make_catmull_rom(
          ValueType::kQuat, t5,
          flatten(std::span<const glm::quat>(std::vector{qa, qb, qc, qa, glm::quat(1, 0, 0, 0)})),
          EndTangents::kZero))));
  asset.clips.push_back(expect_ok(Clip::make("weights", std::move(weights), 2)));
  return asset;
}

}  // namespace inbetween::testing_assets
