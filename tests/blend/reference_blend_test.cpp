// The reference blend against hand-computed cases and the defining properties of composition.h.
#include "inbetween/blend/reference_blend.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace inbetween::blend {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

Transform make(glm::vec3 t, glm::quat q, glm::vec3 s = glm::vec3(1.0f)) { return {t, q, s}; }

glm::quat about_z(float angle) { return quat_from_axis_angle({0, 0, 1}, angle); }

LayerPose over(const Transform& pose, float weight, std::span<const float> mask = {}) {
  return {std::span(&pose, 1), weight, mask, BlendMode::kOverride, {}};
}
LayerPose add(const Transform& pose, float weight, const Transform& reference) {
  return {std::span(&pose, 1), weight, {}, BlendMode::kAdditive, std::span(&reference, 1)};
}

Transform blend_one(std::vector<LayerPose> layers, const Transform& rest = {}) {
  Transform out;
  reference_blend(layers, std::span(&rest, 1), std::span(&out, 1));
  return out;
}

TEST(ReferenceBlend, WeightsAreNormalised) {
  const Transform a = make({1, 2, 3}, about_z(0.2f), {1, 1, 2});
  const Transform b = make({3, 2, 1}, about_z(0.6f), {2, 1, 1});
  // 0.35 and 0.15 normalise to 0.7 and 0.3.
  const Transform out = blend_one({over(a, 0.35f), over(b, 0.15f)});
  EXPECT_NEAR(out.translation.x, 0.7 * 1 + 0.3 * 3, 1e-6);
  EXPECT_NEAR(out.translation.z, 0.7 * 3 + 0.3 * 1, 1e-6);
  EXPECT_NEAR(out.scale.x, 0.7 * 1 + 0.3 * 2, 1e-6);
  EXPECT_NEAR(out.scale.z, 0.7 * 2 + 0.3 * 1, 1e-6);
  // Two rotations about one axis: the normalised weighted sum of [sin(θ/2) z, cos(θ/2)] by hand.
  const double z = 0.7 * std::sin(0.1) + 0.3 * std::sin(0.3);
  const double w = 0.7 * std::cos(0.1) + 0.3 * std::cos(0.3);
  const double n = std::hypot(z, w);
  EXPECT_NEAR(out.rotation.z, z / n, 1e-7);
  EXPECT_NEAR(out.rotation.w, w / n, 1e-7);
  EXPECT_NEAR(out.rotation.x, 0.0, 1e-7);
}

TEST(ReferenceBlend, RotationsAreFlippedOntoTheFirstContributorsHemisphere) {
  const Transform a = make({}, about_z(0.2f));
  const Transform b = make({}, about_z(0.6f));
  Transform b_flipped = b;
  b_flipped.rotation = -b.rotation;  // the same rotation, other hemisphere
  const Transform expected = blend_one({over(a, 0.5f), over(b, 0.5f)});
  const Transform got = blend_one({over(a, 0.5f), over(b_flipped, 0.5f)});
  EXPECT_NEAR(glm::dot(got.rotation, expected.rotation), 1.0f, 1e-6f);
  // Halfway between 0.2 and 0.6 rad about Z, equal weights: exactly 0.4 rad.
  EXPECT_NEAR(quat_to_axis_angle(got.rotation).angle_rad, 0.4f, 1e-6f);
  // A zero-weight first layer does not set the hemisphere.
  const Transform zero = make({}, -about_z(2.0f));
  const Transform skip =
      blend_one({over(zero, 0.0f), over(b_flipped, 1.0f)});
  EXPECT_NEAR(skip.rotation.w, b_flipped.rotation.w, 1e-7f);
}

TEST(ReferenceBlend, AJointNoLayerReachesTakesTheRestPose) {
  const Transform rest = make({0, 1, 0}, about_z(1.0f), {2, 2, 2});
  const Transform a = make({5, 5, 5}, about_z(0.1f));
  const float masked_out = 0.0f;
  const Transform out = blend_one({over(a, 1.0f, std::span(&masked_out, 1))}, rest);
  EXPECT_EQ(out.translation, rest.translation);
  EXPECT_EQ(out.scale, rest.scale);
  EXPECT_EQ(out.rotation, rest.rotation);
}

TEST(ReferenceBlend, AdditiveAddsThePartialDeltaOfItsClipAgainstItsReference) {
  const Transform base = make({1, 0, 0}, about_z(0.3f), {1, 2, 3});
  const Transform reference = make({0, 1, 0}, about_z(0.5f), {2, 2, 2});
  const Transform clip = make({0, 3, 1}, about_z(1.3f), {4, 1, 2});
  for (const float w : {0.0f, 0.25f, 1.0f}) {
    const Transform out = blend_one({over(base, 1.0f),
                                     add(clip, w, reference)});
    // The delta is 0.8 rad about Z; w of it is added to the base's 0.3 rad.
    EXPECT_NEAR(quat_to_axis_angle(out.rotation).angle_rad, 0.3f + w * 0.8f, 2e-6f) << w;
    EXPECT_NEAR(out.translation.x, 1 + w * 0, 1e-6);
    EXPECT_NEAR(out.translation.y, 0 + w * 2, 1e-6);
    EXPECT_NEAR(out.translation.z, 0 + w * 1, 1e-6);
    EXPECT_NEAR(out.scale.x, 1 * (1 + w * (2.0 - 1)), 1e-6);
    EXPECT_NEAR(out.scale.y, 2 * (1 + w * (0.5 - 1)), 1e-6);
    EXPECT_NEAR(out.scale.z, 3 * (1 + w * (1.0 - 1)), 1e-6);
  }
}

// slerp(identity, d, w) takes the shortest arc: a delta of 350° about Z is −10°.
TEST(ReferenceBlend, AdditiveDeltasTakeTheShortestArc) {
  const Transform base = make({}, glm::quat(1, 0, 0, 0));
  const Transform reference = make({}, glm::quat(1, 0, 0, 0));
  const Transform clip = make({}, about_z(350.0f * kPi / 180.0f));
  const Transform out = blend_one({over(base, 1.0f),
                                   add(clip, 0.5f, reference)});
  const glm::quat expected = about_z(-5.0f * kPi / 180.0f);
  EXPECT_TRUE(same_rotation(out.rotation, expected, 1e-6f));
}

// Additive layers apply in order, each on the result of the one before: rotations compose as
// products (order matters when the axes differ).
TEST(ReferenceBlend, AdditiveLayersApplyInOrder) {
  const Transform identity = make({}, glm::quat(1, 0, 0, 0));
  const Transform x90 = make({}, quat_from_axis_angle({1, 0, 0}, kPi / 2));
  const Transform y90 = make({}, quat_from_axis_angle({0, 1, 0}, kPi / 2));
  const Transform out = blend_one(
      {over(identity, 1.0f),
       add(x90, 1.0f, identity),
       add(y90, 1.0f, identity)});
  EXPECT_TRUE(same_rotation(out.rotation, quat_mul(x90.rotation, y90.rotation), 1e-6f));
}

}  // namespace
}  // namespace inbetween::blend
