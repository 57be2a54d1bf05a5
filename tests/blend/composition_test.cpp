#include "inbetween/blend/composition.h"

#include <gtest/gtest.h>

#include <cmath>

#include "inbetween/blend/reference_blend.h"
#include "inbetween/demo_rig.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween::blend {
namespace {

const Asset& demo() {
  static const Asset asset = demo::make_demo_asset();
  return asset;
}

std::size_t joint(const char* name) { return std::size_t(demo().skeleton.find_joint(name)); }

TEST(JointMask, SubtreeIsTheJointAndEveryJointBelowIt) {
  Result<JointMask> mask = mask_of_subtree(demo().skeleton, "LeftUpperArm");
  ASSERT_TRUE(mask.ok()) << mask.error().message;
  const Skeleton& skeleton = demo().skeleton;
  for (std::size_t j = 0; j < skeleton.joint_count(); ++j) {
    // Independent check: walk up the parents looking for the root.
    bool below = false;
    for (std::int32_t k = std::int32_t(j); k != kNoParent; k = skeleton.parents()[std::size_t(k)]) {
      below = below || skeleton.joint_names()[std::size_t(k)] == "LeftUpperArm";
    }
    EXPECT_EQ(mask->weights[j], below ? 1.0f : 0.0f) << skeleton.joint_names()[j];
  }
  EXPECT_EQ(mask->weights[joint("LeftHandPinky3")], 1.0f);
  EXPECT_EQ(mask->weights[joint("RightHandPinky3")], 0.0f);
  EXPECT_EQ(mask->weights[joint("LeftShoulder")], 0.0f);
}

TEST(JointMask, NamedJointsKeepTheirWeightsAndBadOnesAreNamed) {
  const std::vector<std::pair<std::string, float>> joints = {{"Neck", 0.5f}, {"Head", 1.0f}};
  Result<JointMask> mask = mask_of_joints(demo().skeleton, joints);
  ASSERT_TRUE(mask.ok());
  EXPECT_EQ(mask->weights[joint("Neck")], 0.5f);
  EXPECT_EQ(mask->weights[joint("Head")], 1.0f);
  EXPECT_EQ(mask->weights[joint("Hips")], 0.0f);

  const std::vector<std::pair<std::string, float>> unknown = {{"Tail", 1.0f}};
  Result<JointMask> bad = mask_of_joints(demo().skeleton, unknown);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("'Tail'"), std::string::npos);
  const std::vector<std::pair<std::string, float>> heavy = {{"Neck", 1.5f}};
  EXPECT_FALSE(mask_of_joints(demo().skeleton, heavy).ok());
  const std::vector<std::pair<std::string, float>> twice = {{"Neck", 1.0f}, {"Neck", 0.5f}};
  EXPECT_FALSE(mask_of_joints(demo().skeleton, twice).ok());
  EXPECT_FALSE(mask_of_subtree(demo().skeleton, "Tail").ok());
}

TEST(Fade, RampsBetweenItsWeightsOnItsCurve) {
  const Fade linear{1.0, 2.0, 0.0f, 1.0f, FadeCurve::kLinear};
  EXPECT_EQ(linear.weight_at(0.0), 0.0f);
  EXPECT_EQ(linear.weight_at(1.0), 0.0f);
  EXPECT_FLOAT_EQ(linear.weight_at(1.5), 0.25f);
  EXPECT_FLOAT_EQ(linear.weight_at(2.0), 0.5f);
  EXPECT_EQ(linear.weight_at(3.0), 1.0f);
  EXPECT_EQ(linear.weight_at(9.0), 1.0f);
  // Smoothstep: same ends and midpoint, zero slope at both ends (3x² − 2x³).
  const Fade smooth{1.0, 2.0, 0.0f, 1.0f, FadeCurve::kSmoothstep};
  EXPECT_FLOAT_EQ(smooth.weight_at(2.0), 0.5f);
  EXPECT_FLOAT_EQ(smooth.weight_at(1.5), 0.25f * 0.25f * (3.0f - 2.0f * 0.25f));
  const double h = 1e-4;
  EXPECT_NEAR((smooth.weight_at(1.0 + h) - smooth.weight_at(1.0)) / h, 0.0, 1e-3);
  EXPECT_NEAR((smooth.weight_at(3.0) - smooth.weight_at(3.0 - h)) / h, 0.0, 1e-3);
  // A zero duration is a cut.
  const Fade cut{1.0, 0.0, 1.0f, 0.0f, FadeCurve::kLinear};
  EXPECT_EQ(cut.weight_at(0.999), 1.0f);
  EXPECT_EQ(cut.weight_at(1.0), 0.0f);
}

TEST(Fade, ACrossfadesWeightsSumToOneThroughout) {
  for (const FadeCurve curve : {FadeCurve::kLinear, FadeCurve::kSmoothstep}) {
    const Crossfade x = crossfade(0.5, 0.3, curve);
    for (double t = 0.0; t < 1.2; t += 0.01) {
      EXPECT_NEAR(x.out.weight_at(t) + x.in.weight_at(t), 1.0f, 1e-6f) << t;
    }
    EXPECT_EQ(x.in.weight_at(0.5), 0.0f);
    EXPECT_EQ(x.in.weight_at(0.8), 1.0f);
  }
}

TEST(Layer, ClipTimeIsOffsetPlusRateTimesTimeMappedByItsLoopMode) {
  const Clip& walk = demo().clips[0];  // 1.0 s
  Layer layer;
  layer.time_offset_s = 0.25;
  layer.rate = 2.0f;
  layer.loop = LoopMode::kLoop;
  EXPECT_DOUBLE_EQ(layer.clip_time(walk, 0.0), 0.25);
  EXPECT_DOUBLE_EQ(layer.clip_time(walk, 0.5), 0.25);  // 1.25 wraps
  layer.loop = LoopMode::kClamp;
  EXPECT_DOUBLE_EQ(layer.clip_time(walk, 0.5), 1.0);
  layer.loop = LoopMode::kPingPong;
  EXPECT_DOUBLE_EQ(layer.clip_time(walk, 0.5), 0.75);
}

TEST(Resolve, NamesLayersAndWhatIsWrong) {
  std::vector<LayerSpec> specs(2);
  specs[0].animation = "walk";
  specs[1].animation = "1";  // an index names "wave"
  specs[1].mask_root = "Neck";
  specs[1].mode = BlendMode::kAdditive;
  Result<Composition> ok = resolve(specs, demo());
  ASSERT_TRUE(ok.ok()) << ok.error().message;
  EXPECT_EQ(ok->layers[1].clip_index, 1u);
  EXPECT_EQ(ok->layers[1].mask.weights[joint("Head")], 1.0f);

  auto error_of = [&](auto change) {
    std::vector<LayerSpec> bad = specs;
    change(bad[1]);
    Result<Composition> r = resolve(bad, demo());
    return r.ok() ? std::string() : r.error().message;
  };
  EXPECT_NE(error_of([](LayerSpec& l) { l.animation = "jump"; }).find("layer 2: no animation 'jump'"),
            std::string::npos);
  EXPECT_NE(error_of([](LayerSpec& l) { l.weight = 1.5f; }).find("weight"), std::string::npos);
  EXPECT_NE(error_of([](LayerSpec& l) { l.rate = NAN; }).find("rate"), std::string::npos);
  EXPECT_NE(error_of([](LayerSpec& l) { l.mask_root = "Tail"; }).find("'Tail'"),
            std::string::npos);
  EXPECT_NE(error_of([](LayerSpec& l) { l.fade = Fade{0.0, -1.0}; }).find("fade"),
            std::string::npos);
  EXPECT_FALSE(resolve({}, demo()).ok());
}

// A composition of one full-weight layer is that clip, sampled at the layer's time.
TEST(ReferenceComposition, OneLayerIsItsClip) {
  const Asset& asset = demo();
  std::vector<LayerSpec> specs(1);
  specs[0].animation = "wave";
  specs[0].time_offset_s = 0.4;
  specs[0].rate = 0.5f;
  Result<Composition> composition = resolve(specs, asset);
  ASSERT_TRUE(composition.ok());
  ComposedPose composed;
  Pose expected;
  for (const double t : {0.0, 0.7, 2.9, 7.3}) {
    reference_sample_composition(*composition, asset, t, composed);
    reference::sample_clip(asset.clips[1], asset.skeleton, 0.4 + 0.5 * t, LoopMode::kLoop,
                           expected);
    for (std::size_t j = 0; j < asset.skeleton.joint_count(); ++j) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(composed.local[j].translation[k], expected.local[j].translation[k], 1e-6);
        EXPECT_NEAR(composed.local[j].scale[k], expected.local[j].scale[k], 1e-6);
      }
      EXPECT_TRUE(same_rotation(composed.local[j].rotation, expected.local[j].rotation, 1e-6f));
    }
  }
}

// walk 0.7 + idle 0.3: translations are the weighted average of the two clips' (checked
// against the reference evaluator's samples of each clip, averaged here by hand); a neck mask on
// a third, additive layer leaves every other joint as the override blend made it.
TEST(ReferenceComposition, WeightsAverageAndAMaskKeepsItsLayerToItsJoints) {
  const Asset& asset = demo();
  std::vector<LayerSpec> specs(2);
  specs[0].animation = "walk";
  specs[0].weight = 0.7f;
  specs[1].animation = "idle";
  specs[1].weight = 0.3f;
  Result<Composition> two = resolve(specs, asset);
  ASSERT_TRUE(two.ok());
  specs.push_back({});
  specs[2].animation = "wave";
  specs[2].mode = BlendMode::kAdditive;
  specs[2].weight = 0.5f;
  specs[2].mask_root = "Neck";
  Result<Composition> three = resolve(specs, asset);
  ASSERT_TRUE(three.ok());

  const double t = 0.37;
  Pose walk, idle;
  reference::sample_clip(asset.clips[0], asset.skeleton, t, LoopMode::kLoop, walk);
  reference::sample_clip(asset.clips[2], asset.skeleton, t, LoopMode::kLoop, idle);
  ComposedPose blended, layered;
  reference_sample_composition(*two, asset, t, blended);
  reference_sample_composition(*three, asset, t, layered);
  const std::size_t neck = joint("Neck"), head = joint("Head"), hips = joint("Hips");
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(blended.local[hips].translation[k],
                0.7 * walk.local[hips].translation[k] + 0.3 * idle.local[hips].translation[k],
                1e-6);
  }
  for (std::size_t j = 0; j < asset.skeleton.joint_count(); ++j) {
    if (j == neck || j == head || asset.skeleton.parents()[j] == std::int32_t(head)) continue;
    EXPECT_EQ(layered.local[j].rotation, blended.local[j].rotation) << j;
  }
  // The wave moves the head: the additive layer changed it.
  EXPECT_FALSE(same_rotation(layered.local[head].rotation, blended.local[head].rotation, 1e-4f));
}

}  // namespace
}  // namespace inbetween::blend
