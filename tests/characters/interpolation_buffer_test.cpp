#include "inbetween/characters/interpolation_buffer.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace inbetween::characters {
namespace {

// A pose stream with a closed form: joint j translates along x at speed (j + 1) m/s and rotates
// about a fixed axis at (j + 1) rad/s. Interpolating two frames of it must give the closed form
// back exactly (up to float rounding): lerp is exact for linear motion, SLERP for constant-speed
// rotation about a fixed axis.
constexpr std::size_t kJoints = 4;
const glm::vec3 kAxis = glm::normalize(glm::vec3(1.0f, 2.0f, 3.0f));

Transform expected(std::size_t j, double t) {
  Transform x;
  x.translation = glm::vec3(float(double(j + 1) * t), 0.0f, 0.0f);
  x.rotation = glm::angleAxis(float(double(j + 1) * t), kAxis);
  x.scale = glm::vec3(1.0f + 0.1f * float(t));
  return x;
}

Snapshot frame(std::uint64_t sequence, double t) {
  Snapshot s;
  s.sequence = sequence;
  s.server_time_s = t;
  s.clip_time_s = t;
  for (std::size_t j = 0; j < kJoints; ++j) s.joints.push_back(expected(j, t));
  return s;
}

void expect_pose(std::span<const Transform> pose, double t, float tolerance) {
  for (std::size_t j = 0; j < kJoints; ++j) {
    const Transform e = expected(j, t);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(pose[j].translation[i], e.translation[i], tolerance) << "joint " << j;
      EXPECT_NEAR(pose[j].scale[i], e.scale[i], tolerance) << "joint " << j;
    }
    EXPECT_TRUE(same_rotation(pose[j].rotation, e.rotation, tolerance))
        << "joint " << j << " at t=" << t;
  }
}

TEST(InterpolationBuffer, EmptyLeavesOutputUntouched) {
  InterpolationBuffer buffer(kJoints);
  std::vector<Transform> out(kJoints);
  out[0].translation = glm::vec3(7.0f);
  EXPECT_EQ(buffer.sample(1.0, out), PlayoutState::kEmpty);
  EXPECT_EQ(out[0].translation.x, 7.0f);
}

TEST(InterpolationBuffer, InterpolatesBetweenFramesToTheClosedForm) {
  InterpolationBuffer buffer(kJoints);
  const double tick = 1.0 / 60.0;
  for (int n = 0; n < 10; ++n) buffer.push(frame(n, n * tick));
  std::vector<Transform> out(kJoints);
  double clip_time = 0.0;
  for (double t = 0.0; t < 9 * tick; t += tick / 7.0) {
    ASSERT_EQ(buffer.sample(t, out, &clip_time), PlayoutState::kInterpolating) << t;
    expect_pose(out, t, 2e-5f);
    EXPECT_NEAR(clip_time, t, 1e-9);
  }
}

TEST(InterpolationBuffer, OutOfOrderFramesAreSortedAndDuplicatesIgnored) {
  InterpolationBuffer buffer(kJoints);
  const double tick = 0.1;
  for (int n : {0, 2, 1, 4, 3, 3, 5}) buffer.push(frame(n, n * tick));
  EXPECT_EQ(buffer.size(), 6u);
  std::vector<Transform> out(kJoints);
  ASSERT_EQ(buffer.sample(0.25, out), PlayoutState::kInterpolating);
  expect_pose(out, 0.25, 2e-5f);
}

TEST(InterpolationBuffer, LostFrameIsBridgedAndCounted) {
  InterpolationBuffer buffer(kJoints);
  const double tick = 0.1;
  for (int n : {0, 1, 3, 4}) buffer.push(frame(n, n * tick));  // frame 2 lost
  EXPECT_EQ(buffer.stats().frames_lost, 1u);
  std::vector<Transform> out(kJoints);
  ASSERT_EQ(buffer.sample(0.2, out), PlayoutState::kInterpolating);
  expect_pose(out, 0.2, 2e-5f);  // linear motion: bridging two ticks is still exact
}

TEST(InterpolationBuffer, RunsDryHoldsNewestAndCountsOneEventPerStall) {
  InterpolationBuffer buffer(kJoints);
  buffer.push(frame(0, 0.0));
  buffer.push(frame(1, 0.1));
  std::vector<Transform> out(kJoints);
  EXPECT_EQ(buffer.sample(0.05, out), PlayoutState::kInterpolating);
  EXPECT_EQ(buffer.sample(0.15, out), PlayoutState::kDry);
  expect_pose(out, 0.1, 1e-6f);
  EXPECT_EQ(buffer.sample(0.20, out), PlayoutState::kDry);
  EXPECT_EQ(buffer.stats().dry_events, 1u);
  EXPECT_EQ(buffer.stats().dry_samples, 2u);
  buffer.push(frame(2, 0.2));
  buffer.push(frame(3, 0.3));
  EXPECT_EQ(buffer.sample(0.25, out), PlayoutState::kInterpolating);
  EXPECT_EQ(buffer.sample(0.35, out), PlayoutState::kDry);
  EXPECT_EQ(buffer.stats().dry_events, 2u);
}

TEST(InterpolationBuffer, FramesOlderThanPlayoutAreLate) {
  InterpolationBuffer buffer(kJoints);
  buffer.push(frame(0, 0.0));
  buffer.push(frame(2, 0.2));
  std::vector<Transform> out(kJoints);
  (void)buffer.sample(0.15, out);
  buffer.push(frame(1, 0.1));  // its time has been played, but it brackets 0.16 better than 0.0
  EXPECT_EQ(buffer.stats().frames_late, 1u);
  ASSERT_EQ(buffer.sample(0.16, out), PlayoutState::kInterpolating);
  expect_pose(out, 0.16, 2e-5f);
  buffer.push(frame(0, 0.05));  // older than the left bracket (0.1): useless
  EXPECT_EQ(buffer.stats().frames_late, 2u);
  EXPECT_EQ(buffer.size(), 2u);
}

TEST(InterpolationBuffer, AfterAStallLateFramesBracketThePlayoutTime) {
  InterpolationBuffer buffer(kJoints);
  std::vector<Transform> out(kJoints);
  buffer.push(frame(0, 0.0));
  EXPECT_EQ(buffer.sample(0.3, out), PlayoutState::kDry);  // stalled: 0.1…0.4 arrive late
  for (int n = 1; n <= 4; ++n) buffer.push(frame(n, n * 0.1));
  ASSERT_EQ(buffer.sample(0.35, out), PlayoutState::kInterpolating);
  expect_pose(out, 0.35, 2e-5f);  // between 0.3 and 0.4, not across the stall from 0.0
}

TEST(InterpolationBuffer, WaitingBeforeOldestShowsOldest) {
  InterpolationBuffer buffer(kJoints);
  buffer.push(frame(5, 0.5));
  buffer.push(frame(6, 0.6));
  std::vector<Transform> out(kJoints);
  EXPECT_EQ(buffer.sample(0.1, out), PlayoutState::kWaiting);
  expect_pose(out, 0.5, 1e-6f);
}

TEST(InterpolationBuffer, CapacityBoundsMemory) {
  InterpolationBuffer buffer(kJoints, 8);
  for (int n = 0; n < 100; ++n) buffer.push(frame(n, n * 0.01));
  EXPECT_EQ(buffer.size(), 8u);
}

TEST(SlerpShortest, ConstantSpeedAndShortestArc) {
  const glm::quat a = glm::angleAxis(0.3f, kAxis);
  const glm::quat b = glm::angleAxis(2.9f, kAxis);
  for (float s = 0.0f; s <= 1.0f; s += 0.125f) {
    EXPECT_TRUE(same_rotation(slerp_shortest(a, b, s), glm::angleAxis(0.3f + 2.6f * s, kAxis),
                              2e-6f));
    // −b is the same rotation: the result must not change.
    EXPECT_TRUE(same_rotation(slerp_shortest(a, -b, s), slerp_shortest(a, b, s), 2e-6f));
  }
}

TEST(ServerClock, TracksTheLeastDelayedFrame) {
  // Server clock = local + 100 s; network delay 1–20 ms, random. The estimate must be within the
  // minimum delay of the truth and never ahead of it.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> delay(0.001, 0.020);
  ServerClock clock(2.0);
  double min_delay = 1.0;
  for (int n = 0; n < 600; ++n) {
    const double server = 100.0 + n / 60.0;
    const double d = delay(rng);
    min_delay = std::min(min_delay, d);
    clock.observe(server, server - 100.0 + d);
  }
  const double local = 10.0 + 0.5;
  const double error = clock.server_now(local) - (local + 100.0);
  EXPECT_LE(error, 0.0);
  EXPECT_GE(error, -0.002);  // 600 random delays: the least is within 2 ms of 1 ms
}

TEST(ServerClock, ForgetsOldSamplesSoItFollowsDrift) {
  ServerClock clock(1.0);
  clock.observe(10.0, 0.0);  // offset 10
  clock.observe(10.5, 2.0);  // offset 8.5, two seconds later: the old one has left the window
  EXPECT_NEAR(clock.server_now(3.0), 11.5, 1e-12);
}

}  // namespace
}  // namespace inbetween::characters
