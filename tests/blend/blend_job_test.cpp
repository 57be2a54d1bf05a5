// BlendJob against the double-precision reference blend, on every SIMD target, over seeded random
// poses, weights, masks and layer mixes, and joint counts that leave every kind of tail.
#include "inbetween/blend/blend_job.h"

#include <gtest/gtest.h>

#include <random>

#include "inbetween/batch/simd_target.h"
#include "inbetween/blend/reference_blend.h"

namespace inbetween::blend {
namespace {

class EveryTarget : public ::testing::TestWithParam<batch::SimdTarget> {
 protected:
  void SetUp() override { ASSERT_TRUE(batch::force_simd_target(GetParam()).ok()); }
  void TearDown() override { batch::reset_simd_target(); }
};

// The float path against double: sums of up to 5 products of unit-range values.
constexpr float kTolerance = 2e-6f;

struct RandomLayers {
  std::vector<std::vector<Transform>> poses, references;
  std::vector<std::vector<float>> masks;
  std::vector<BlendLayer> layers;
  std::vector<LayerPose> reference_layers;
};

Transform random_transform(std::mt19937& rng) {
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f), positive(0.25f, 2.0f);
  glm::quat q(unit(rng), unit(rng), unit(rng), unit(rng));
  q = glm::normalize(q);
  return {{3 * unit(rng), 3 * unit(rng), 3 * unit(rng)}, q,
          {positive(rng), positive(rng), positive(rng)}};
}

RandomLayers make_layers(std::mt19937& rng, std::size_t joints, std::size_t count,
                         bool with_additive) {
  RandomLayers r;
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  r.poses.resize(count);
  r.references.resize(count);
  r.masks.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    for (std::size_t j = 0; j < joints; ++j) {
      r.poses[i].push_back(random_transform(rng));
      r.references[i].push_back(random_transform(rng));
    }
    // Some layers masked, with zero weights on some joints; some at weight 0.
    if (i % 2 == 1) {
      for (std::size_t j = 0; j < joints; ++j) {
        r.masks[i].push_back(rng() % 3 == 0 ? 0.0f : unit(rng));
      }
    }
    BlendLayer layer;
    layer.local = r.poses[i];
    layer.weight = rng() % 5 == 0 ? 0.0f : unit(rng);
    layer.joint_weights = r.masks[i];
    layer.mode = with_additive && i > 0 && rng() % 2 ? BlendMode::kAdditive : BlendMode::kOverride;
    if (layer.mode == BlendMode::kAdditive) layer.reference = r.references[i];
    r.layers.push_back(layer);
    r.reference_layers.push_back(
        {layer.local, layer.weight, layer.joint_weights, layer.mode, layer.reference});
  }
  return r;
}

BlendLayer over(std::span<const Transform> pose, float weight, std::span<const float> mask = {}) {
  return {pose, weight, mask, BlendMode::kOverride, {}};
}

void expect_close(const Transform& got, const Transform& want, float tolerance,
                  const std::string& where) {
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(got.translation[k], want.translation[k],
                tolerance * std::max(1.0f, std::abs(want.translation[k])))
        << where;
    EXPECT_NEAR(got.scale[k], want.scale[k], tolerance * std::max(1.0f, std::abs(want.scale[k])))
        << where;
  }
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(got.rotation[k], want.rotation[k], tolerance) << where << " rotation " << k;
  }
}

// BlendJob against the reference over every joint count and layer count given, with random
// poses, weights and masks (and additive layers when asked).
void expect_blend_equals_reference(std::mt19937& rng, std::initializer_list<std::size_t> joint_counts,
                                   std::initializer_list<std::size_t> layer_counts,
                                   bool with_additive, float tolerance) {
  for (const std::size_t joints : joint_counts) {
    for (const std::size_t count : layer_counts) {
      RandomLayers r = make_layers(rng, joints, count, with_additive);
      std::vector<Transform> rest, out(joints), want(joints);
      for (std::size_t j = 0; j < joints; ++j) rest.push_back(random_transform(rng));
      const BlendJob job{r.layers, rest, out};
      ASSERT_TRUE(job.validate().ok());
      job.run();
      reference_blend(r.reference_layers, rest, want);
      for (std::size_t j = 0; j < joints; ++j) {
        expect_close(out[j], want[j], tolerance,
                     std::to_string(joints) + " joints, " + std::to_string(count) +
                         " layers, joint " + std::to_string(j));
      }
    }
  }
}

TEST_P(EveryTarget, OverrideLayersEqualTheReference) {
  std::mt19937 rng(7);
  expect_blend_equals_reference(rng, {1, 2, 3, 4, 5, 7, 8, 15, 16, 17, 64, 67}, {1, 2, 3, 5},
                                false, kTolerance);
}

// Scales multiply through each additive layer, rotations through a partial slerp: 1e-5.
TEST_P(EveryTarget, AdditiveLayersEqualTheReference) {
  std::mt19937 rng(11);
  expect_blend_equals_reference(rng, {1, 5, 16, 33}, {2, 3, 4}, true, 1e-5f);
}

// Every joint count from 1 to 67 (every tail after whole blocks of 2, 4 or 8 joints), with the
// layers the kernel takes different paths for: all unmasked (every joint reached, the first
// layer every joint's hemisphere), a masked first layer (per-joint hemispheres, some joints left
// to the rest pose), an unmasked layer at weight 0 first, masks that leave out whole blocks (the
// kernel skips those), and additive layers on top of each.
TEST_P(EveryTarget, EveryJointCountAndLayerPathEqualsTheReference) {
  std::mt19937 rng(19);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  for (std::size_t joints = 1; joints <= 67; ++joints) {
    std::vector<std::vector<Transform>> poses(4), references(4);
    for (std::size_t i = 0; i < 4; ++i) {
      for (std::size_t j = 0; j < joints; ++j) {
        poses[i].push_back(random_transform(rng));
        references[i].push_back(random_transform(rng));
      }
    }
    std::vector<float> mask, sparse_mask, upper_body, striped;
    for (std::size_t j = 0; j < joints; ++j) {
      mask.push_back(unit(rng));
      sparse_mask.push_back(j % 3 == 1 ? 0.0f : unit(rng));
      upper_body.push_back(j < joints / 2 ? 1.0f : 0.0f);
      // Zero over runs of 8 joints from a multiple of 8: whole blocks on every target.
      striped.push_back((j / 8) % 2 == 1 ? 0.0f : unit(rng));
    }
    std::vector<Transform> rest;
    for (std::size_t j = 0; j < joints; ++j) rest.push_back(random_transform(rng));
    const BlendLayer additive{poses[3], 0.7f, mask, BlendMode::kAdditive, references[3]};
    const BlendLayer unmasked_additive{poses[2], 0.4f, {}, BlendMode::kAdditive, references[2]};
    const std::vector<std::pair<std::string, std::vector<BlendLayer>>> cases = {
        {"unmasked", {over(poses[0], 0.6f), over(poses[1], 0.9f)}},
        {"unmasked then masked", {over(poses[0], 0.6f), over(poses[1], 0.9f, mask)}},
        {"masked first", {over(poses[0], 0.8f, sparse_mask), over(poses[1], 0.5f, mask)}},
        {"masked only", {over(poses[0], 0.8f, sparse_mask)}},
        {"weight 0 first",
         {over(poses[2], 0.0f), over(poses[0], 0.3f), over(poses[1], 0.2f, mask)}},
        {"additive",
         {over(poses[0], 0.6f), over(poses[1], 0.9f, mask), additive, unmasked_additive}},
        {"masked first, additive", {over(poses[0], 0.8f, sparse_mask), additive}},
        {"additive only", {unmasked_additive, additive}},
        {"upper body", {over(poses[0], 0.6f), over(poses[1], 0.9f, upper_body)}},
        {"striped first", {over(poses[0], 0.8f, striped), over(poses[1], 0.4f, upper_body)}},
        {"striped additive",
         {over(poses[0], 0.6f),
          {poses[3], 0.8f, striped, BlendMode::kAdditive, references[3]},
          {poses[2], 0.5f, upper_body, BlendMode::kAdditive, references[2]}}},
    };
    for (const auto& [name, layers] : cases) {
      std::vector<LayerPose> reference_layers;
      bool with_additive = false;
      for (const BlendLayer& l : layers) {
        reference_layers.push_back({l.local, l.weight, l.joint_weights, l.mode, l.reference});
        with_additive = with_additive || l.mode == BlendMode::kAdditive;
      }
      std::vector<Transform> out(joints), want(joints);
      const BlendJob job{layers, rest, out};
      ASSERT_TRUE(job.validate().ok());
      job.run();
      reference_blend(reference_layers, rest, want);
      for (std::size_t j = 0; j < joints; ++j) {
        expect_close(out[j], want[j], with_additive ? 1e-5f : kTolerance,
                     name + ", " + std::to_string(joints) + " joints, joint " + std::to_string(j));
      }
    }
  }
}

// Partial rotations over the whole range of angles (to a half-turn and its opposite sign), small
// ones where sin θ / θ matters, and none at all (reference equal to the clip).
TEST_P(EveryTarget, AdditiveRotationsOfEveryAngleEqualTheReference) {
  constexpr std::size_t kJoints = 64;
  std::vector<Transform> base(kJoints), clip(kJoints), reference(kJoints), rest(kJoints);
  std::vector<float> mask(kJoints);
  for (std::size_t j = 0; j < kJoints; ++j) {
    const float angle = j == 0 ? 0.0f : j < 8 ? 1e-4f * float(j) : 6.2831853f * float(j) / kJoints;
    base[j].rotation = quat_from_axis_angle({0.3f, -1.0f, 0.5f}, 0.01f * float(j));
    reference[j].rotation = quat_from_axis_angle({1.0f, 2.0f, 3.0f}, 0.5f);
    clip[j].rotation = quat_mul(reference[j].rotation, quat_from_axis_angle({-2, 1, 1}, angle));
    if (j % 2 == 1) clip[j].rotation = -clip[j].rotation;
    mask[j] = float(j % 5) / 4.0f;
  }
  for (const float weight : {1.0f, 0.5f, 0.05f}) {
    const BlendLayer layers[] = {over(base, 1.0f),
                                 {clip, weight, mask, BlendMode::kAdditive, reference}};
    std::vector<Transform> out(kJoints), want(kJoints);
    BlendJob{layers, rest, out}.run();
    reference_blend(std::vector<LayerPose>{{base, 1.0f, {}, BlendMode::kOverride, {}},
                                           {clip, weight, mask, BlendMode::kAdditive, reference}},
                    rest, want);
    for (std::size_t j = 0; j < kJoints; ++j) {
      expect_close(out[j], want[j], 1e-5f,
                   "weight " + std::to_string(weight) + ", joint " + std::to_string(j));
    }
  }
}

// Opposite quaternions of one rotation blend to that rotation, not to a zero sum.
TEST_P(EveryTarget, OppositeSignsOfOneRotationBlendToIt) {
  std::vector<Transform> a(8), b(8), rest(8), out(8);
  for (std::size_t j = 0; j < 8; ++j) {
    a[j].rotation = quat_from_axis_angle({1, 2, 3}, 0.1f * float(j + 1));
    b[j].rotation = -a[j].rotation;
  }
  const BlendLayer layers[] = {over(a, 0.5f), over(b, 0.5f)};
  const BlendJob job{layers, rest, out};
  job.run();
  for (std::size_t j = 0; j < 8; ++j) {
    EXPECT_TRUE(same_rotation(out[j].rotation, a[j].rotation, 1e-6f)) << j;
  }
}

TEST_P(EveryTarget, JointsNoLayerReachesTakeTheRestPose) {
  std::mt19937 rng(3);
  std::vector<Transform> pose(9), rest(9), out(9);
  for (Transform& t : pose) t = random_transform(rng);
  for (Transform& t : rest) t = random_transform(rng);
  const std::vector<float> mask = {1, 0, 1, 0, 0, 1, 0, 0, 0};
  const BlendLayer layers[] = {over(pose, 1.0f, mask)};
  BlendJob{layers, rest, out}.run();
  for (std::size_t j = 0; j < 9; ++j) {
    const Transform& want = mask[j] > 0 ? pose[j] : rest[j];
    // A lone contributor comes back to within an ulp or two (the normalisation's reciprocal
    // is an estimate refined once); the rest pose exactly.
    expect_close(out[j], want, mask[j] > 0 ? 3e-7f : 0.0f, "joint " + std::to_string(j));
  }
}

INSTANTIATE_TEST_SUITE_P(Targets, EveryTarget,
                         ::testing::ValuesIn(batch::available_simd_targets()),
                         [](const ::testing::TestParamInfo<batch::SimdTarget>& param) {
                           return std::string(batch::to_string(param.param));
                         });

TEST(BlendJob, ValidateNamesWhatIsWrong) {
  std::vector<Transform> pose(4), short_pose(3), rest(4), out(4);
  const std::vector<float> bad_mask = {1, 2, 1, 1};
  auto message = [&](std::vector<BlendLayer> layers, std::span<Transform> output) {
    const Status s = BlendJob{layers, rest, output}.validate();
    return s.ok() ? std::string() : s.error().message;
  };
  EXPECT_EQ(message({over(pose, 1.0f)}, out), "");
  EXPECT_NE(message({over(short_pose, 1.0f)}, out).find("layer 0 has 3 joints"), std::string::npos);
  EXPECT_NE(message({over(pose, 1.5f)}, out).find("weight 1.5"), std::string::npos);
  EXPECT_NE(message({over(pose, 1.0f, bad_mask)}, out).find("joint 1 has weight 2"),
            std::string::npos);
  EXPECT_NE(message({{pose, 1.0f, {}, BlendMode::kAdditive, {}}}, out).find("reference pose"),
            std::string::npos);
  EXPECT_NE(message({over(pose, 1.0f)}, pose).find("overlaps layer 0"), std::string::npos);
  EXPECT_NE(message({over(pose, 1.0f)}, std::span(out).first(2)).find("rest pose has 4"),
            std::string::npos);
}

}  // namespace
}  // namespace inbetween::blend
