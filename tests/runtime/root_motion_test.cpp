// Root motion against hand-computed cases (a root walking 1 m forward while turning 90° per
// cycle) and its defining property: the delta over an interval is the composition of the deltas
// over any split of it, across loop wraps too.
#include "inbetween/root_motion.h"

#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "inbetween/reference_evaluator.h"

namespace inbetween {
namespace {

constexpr double kPi = std::numbers::pi;

// Joint 0 "Root" (child 1 "Spine"): over [0, 1] s it moves linearly from the origin to (1, 0.2, 0)
// (0.2 up) and yaws from 0 to 90° (SLERP about Y).
struct Walker {
  Skeleton skeleton =
      Skeleton::make({"Root", "Spine"}, {kNoParent, 0}, {Transform{}, Transform{}}).value();
  Clip clip = make();
  static Clip make() {
    const std::vector<float> times = {0.0f, 1.0f};
    const std::vector<float> translations = {0, 0, 0, 1, 0.2f, 0};
    const float h = float(std::sin(kPi / 4)), c = float(std::cos(kPi / 4));
    const std::vector<float> rotations = {0, 0, 0, 1, 0, h, 0, c};
    std::vector<Channel> channels(2);
    channels[0].target = {0, TargetPath::kTranslation, ""};
    channels[0].track =
        Track::make(ValueType::kVec3, Interpolation::kLinear, times, translations).value();
    channels[1].target = {0, TargetPath::kRotation, ""};
    channels[1].track =
        Track::make(ValueType::kQuat, Interpolation::kLinear, times, rotations).value();
    return Clip::make("walk", std::move(channels), 2).value();
  }
};

TEST(RootMotion, YawIsTheTwistAboutUp) {
  const glm::dquat yaw(std::cos(0.35), 0, std::sin(0.35), 0);    // 0.7 rad about Y
  const glm::dquat pitch(std::cos(0.15), std::sin(0.15), 0, 0);  // 0.3 rad about X
  EXPECT_NEAR(yaw_of(yaw), 0.7, 1e-12);
  EXPECT_NEAR(yaw_of(yaw * pitch), 0.7, 1e-12);
  EXPECT_NEAR(yaw_of(-(yaw * pitch)), 0.7, 1e-12);  // q and −q are one rotation
  EXPECT_EQ(yaw_of(glm::dquat(0, 1, 0, 0)), 0.0);   // a half turn about X has no twist
}

TEST(RootMotion, TheMotionRootIsTheHighestTranslatedJointUnlessNamed) {
  const Walker w;
  EXPECT_EQ(motion_root(w.clip, w.skeleton).value(), 0);
  EXPECT_EQ(motion_root(w.clip, w.skeleton, "Spine").value(), 1);
  EXPECT_FALSE(motion_root(w.clip, w.skeleton, "Tail").ok());
}

TEST(RootMotion, LoopsAccumulateTheCycleTurnedByTheYawSoFar) {
  const Walker w;
  const RootMotion motion(w.clip, w.skeleton, 0);
  // One cycle: 1 m forward (+X at the start's facing), a quarter turn.
  GroundFrame one = motion.delta(0.0, 1.0, LoopMode::kLoop);
  EXPECT_NEAR(one.position.x, 1.0, 1e-12);
  EXPECT_NEAR(one.position.z, 0.0, 1e-12);
  EXPECT_EQ(one.position.y, 0.0);  // height stays in the pose
  EXPECT_NEAR(one.yaw_rad, kPi / 2, 1e-12);
  // Two cycles: the second metre goes along the turned facing, R_y(90°)·(1, 0, 0) = (0, 0, −1).
  GroundFrame two = motion.delta(0.0, 2.0, LoopMode::kLoop);
  EXPECT_NEAR(two.position.x, 1.0, 1e-12);
  EXPECT_NEAR(two.position.z, -1.0, 1e-12);
  EXPECT_NEAR(std::abs(two.yaw_rad), kPi, 1e-12);
  // Half a cycle into the third, seen from the start of the second: the cycle's own first half.
  GroundFrame part = motion.delta(1.0, 2.5, LoopMode::kLoop);
  const GroundFrame expected = compose(motion.delta(0.0, 1.0, LoopMode::kLoop),
                                       motion.delta(0.0, 0.5, LoopMode::kLoop));
  EXPECT_NEAR(part.position.x, expected.position.x, 1e-12);
  EXPECT_NEAR(part.position.z, expected.position.z, 1e-12);
  EXPECT_NEAR(part.yaw_rad, expected.yaw_rad, 1e-12);
  // Clamp stops at the end; ping-pong comes back to where it started.
  EXPECT_NEAR(motion.delta(0.0, 5.0, LoopMode::kClamp).position.x, 1.0, 1e-12);
  const GroundFrame back = motion.delta(0.0, 2.0, LoopMode::kPingPong);
  EXPECT_NEAR(back.position.x, 0.0, 1e-12);
  EXPECT_NEAR(back.yaw_rad, 0.0, 1e-12);
}

TEST(RootMotion, DeltasComposeOverAnySplitAndDoNotJumpAtTheWrap) {
  const Walker w;
  const RootMotion motion(w.clip, w.skeleton, 0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> time(-3.0, 3.0);
  for (const LoopMode mode : {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong}) {
    for (int trial = 0; trial < 100; ++trial) {
      const double a = time(rng), b = time(rng), c = time(rng);
      const GroundFrame whole = motion.delta(a, c, mode);
      const GroundFrame split = compose(motion.delta(a, b, mode), motion.delta(b, c, mode));
      EXPECT_NEAR(whole.position.x, split.position.x, 1e-9) << to_string(mode);
      EXPECT_NEAR(whole.position.z, split.position.z, 1e-9) << to_string(mode);
      EXPECT_NEAR(std::remainder(whole.yaw_rad - split.yaw_rad, 2 * kPi), 0.0, 1e-9);
    }
  }
  // Across the loop's wrap a 20 ms step is 10 ms of the old cycle (1 cm along parent +X) and
  // 10 ms of the new one (1 cm along the turned +X), 1.8° of yaw: no jump back to the start.
  const GroundFrame wrap = motion.delta(0.99, 1.01, LoopMode::kLoop);
  EXPECT_NEAR(glm::length(wrap.position), std::hypot(0.01, 0.01), 1e-4);
  EXPECT_NEAR(wrap.yaw_rad, 0.02 * kPi / 2, 1e-9);
}

TEST(RootMotion, InPlaceKeepsHeightPitchAndRollAndTakesGroundAndYawFromTheStart) {
  const Walker w;
  const RootMotion motion(w.clip, w.skeleton, 0);
  Transform moved;
  moved.translation = {0.5f, 0.1f, -0.3f};
  // Yaw 1 rad, then a pitch of 0.4 rad.
  moved.rotation = quat_mul(quat_from_axis_angle({0, 1, 0}, 1.0f),
                            quat_from_axis_angle({1, 0, 0}, 0.4f));
  const Transform still = motion.in_place(moved);
  EXPECT_EQ(still.translation.x, 0.0f);
  EXPECT_EQ(still.translation.y, 0.1f);
  EXPECT_EQ(still.translation.z, 0.0f);
  EXPECT_NEAR(yaw_of(glm::dquat(still.rotation)), 0.0, 1e-6);
  // What is left is the pitch alone.
  EXPECT_TRUE(same_rotation(still.rotation, quat_from_axis_angle({1, 0, 0}, 0.4f), 1e-6f));
}

// The server's way (SampledRootMotion, from root transforms sampled at the mapped clip times)
// against RootMotion's (its own sampling, whole loops from the playback times), over chains of
// frames that cross wraps forward and backward.
TEST(SampledRootMotion, EqualsRootMotionOverChainsOfFrames) {
  const Walker w;
  const RootMotion motion(w.clip, w.skeleton, 0);
  auto root_at = [&](double playback_s, LoopMode mode) {
    Pose pose;
    reference::sample_clip(w.clip, w.skeleton, playback_s, mode, pose);
    return pose.local[0];
  };
  const SampledRootMotion sampled(root_at(w.clip.start_time(), LoopMode::kClamp),
                                  root_at(w.clip.end_time(), LoopMode::kClamp));
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> step(-0.4, 0.7);
  for (const LoopMode mode : {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong}) {
    double from = -1.3;
    for (int frame = 0; frame < 200; ++frame) {
      const double to = from + step(rng);
      const double from_clip = map_time(from, w.clip.start_time(), w.clip.duration(), mode);
      const double to_clip = map_time(to, w.clip.start_time(), w.clip.duration(), mode);
      const std::int64_t loops =
          mode == LoopMode::kLoop ? loops_between(from, from_clip, to, to_clip, w.clip.duration())
                                  : 0;
      const GroundFrame got = sampled.delta(sampled.within_loop(root_at(from, mode)), loops,
                                            sampled.within_loop(root_at(to, mode)));
      const GroundFrame want = motion.delta(from, to, mode);
      ASSERT_NEAR(got.position.x, want.position.x, 1e-6) << to_string(mode) << " " << from;
      ASSERT_NEAR(got.position.z, want.position.z, 1e-6) << to_string(mode) << " " << from;
      ASSERT_NEAR(std::remainder(got.yaw_rad - want.yaw_rad, 2 * kPi), 0.0, 1e-6);
      from = to;
    }
  }
  // And in place alike.
  const Transform moved = root_at(0.37, LoopMode::kClamp);
  const Transform a = motion.in_place(moved), b = sampled.in_place(moved);
  EXPECT_EQ(a.translation, b.translation);
  EXPECT_TRUE(same_rotation(a.rotation, b.rotation, 1e-7f));
}

}  // namespace
}  // namespace inbetween
