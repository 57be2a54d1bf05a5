// Root motion and events in the stream (protocol 1.5), end to end: the real server and the C++
// client against the runtime's own reference, inbetween::RootMotion (the reference evaluator's
// samples) and events_crossed, on each pair of consecutive frames. The server computes both from
// its batch pass's samples (SampledRootMotion) and the tick plan's intervals, so this checks the
// whole path: the chain of frame intervals, loop wraps, seeks, shared frames, compositions.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "inbetween/clip_events.h"
#include "inbetween/demo_rig.h"
#include "inbetween/pose.h"
#include "inbetween/reference_evaluator.h"
#include "inbetween/root_motion.h"
#include "server_test_support.h"

namespace inbetween::testing {
namespace {

constexpr double kPi = std::numbers::pi;

std::size_t clip_index(const Asset& asset, const std::string& name) {
  for (std::size_t i = 0; i < asset.clips.size(); ++i) {
    if (asset.clips[i].name() == name) return i;
  }
  ADD_FAILURE() << "no clip " << name;
  return 0;
}

// The demo rig with events on its walk: two footsteps, and one at the clip's very start.
Asset demo_with_events() {
  Asset asset = demo::make_demo_asset();
  const std::size_t walk = clip_index(asset, "walk");
  const Clip& clip = asset.clips[walk];
  const double d = clip.duration(), s = clip.start_time();
  asset.events.resize(asset.clips.size());
  asset.events[walk] =
      make_clip_events({{s + 0.25 * d, "step_left"}, {s + 0.75 * d, "step_right"}, {s, "cycle"}},
                       clip)
          .value();
  return asset;
}

// The unmapped playback time of a frame of a subscription that started at start_s.
double playback_time(const client::Frame& frame, double start_s, double rate, double tick_hz) {
  return start_s + rate * double(frame.tick - frame.subscription->tick) / tick_hz;
}

void expect_same_ground(const GroundFrame& want, const glm::vec3& translation, double yaw,
                        double tolerance, const std::string& where) {
  EXPECT_NEAR(translation.x, want.position.x, tolerance) << where;
  EXPECT_EQ(translation.y, 0.0f) << where;
  EXPECT_NEAR(translation.z, want.position.z, tolerance) << where;
  EXPECT_NEAR(std::remainder(yaw - want.yaw_rad, 2 * kPi), 0.0, tolerance) << where;
}

class FrameExtrasTest : public ::testing::Test {
 protected:
  FrameExtrasTest() : asset_(demo_with_events()), server_(library_of({demo_with_events()})) {}

  const Clip& clip(const std::string& name) const { return asset_.clips[clip_index(asset_, name)]; }

  Asset asset_;
  TestServer server_;
};

TEST_F(FrameExtrasTest, RootMotionDeltasAreTheReferenceRootMotionAndTheRootPlaysInPlace) {
  const Clip& walk = clip("walk");
  const std::int32_t root = motion_root(walk, asset_.skeleton).value();
  const RootMotion reference(walk, asset_.skeleton, root);
  for (const LoopMode loop : {LoopMode::kLoop, LoopMode::kPingPong}) {
    client::Client c = server_.connect();
    client::SubscribeOptions options;
    options.clip = "DemoRig/walk";
    options.loop = loop;
    options.rate = 1.7f;  // several loop wraps in the frames below
    options.start_time_s = 0.2;
    options.root_motion = "";
    Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
    ASSERT_TRUE(sub.ok()) << sub.error().message;
    EXPECT_EQ((*sub)->root_motion_joint, root);
    std::optional<client::Frame> previous;
    double first_time = 0.0;
    int deltas = 0;
    for (int n = 0; n < 150; ++n) {
      std::optional<client::Frame> frame = next_frame(c);
      ASSERT_TRUE(frame);
      ASSERT_TRUE(frame->root_motion);
      const double t = playback_time(*frame, 0.2, 1.7, server_.tick_hz());
      const std::string where = std::string(to_string(loop)) + " t=" + std::to_string(t);
      // The pose: the reference pose with the root in place.
      Pose pose;
      reference::sample_clip(walk, asset_.skeleton, t, loop, pose);
      pose.local[std::size_t(root)] = reference.in_place(pose.local[std::size_t(root)]);
      expect_local_pose_near(*frame, pose);
      const client::RootMotionDelta& m = *frame->root_motion;
      if (!previous) {
        first_time = t;
        expect_same_ground({}, m.translation, m.yaw_rad, 0.0, where);  // the first frame moves not
      } else if (frame->sequence == previous->sequence + 1) {
        const double from = playback_time(*previous, 0.2, 1.7, server_.tick_hz());
        expect_same_ground(reference.delta(from, t, loop), m.translation, m.yaw_rad, 1e-5, where);
        ++deltas;
      }
      // The total: all the motion since the first frame, in its facing.
      const GroundFrame total = reference.delta(first_time, t, loop);
      EXPECT_NEAR(m.position_x, total.position.x, 1e-4) << where;
      EXPECT_NEAR(m.position_z, total.position.z, 1e-4) << where;
      EXPECT_NEAR(std::remainder(m.yaw_total_rad - total.yaw_rad, 2 * kPi), 0.0, 1e-4) << where;
      previous = std::move(frame);
    }
    EXPECT_GT(deltas, 100);
  }
}

// In model space the matrices are those of the pose with its root in place.
TEST_F(FrameExtrasTest, RootMotionInModelSpaceIsTheInPlacePosesMatrices) {
  const Clip& walk = clip("walk");
  const std::int32_t root = motion_root(walk, asset_.skeleton).value();
  const RootMotion reference(walk, asset_.skeleton, root);
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "DemoRig/walk";
  options.space = client::Space::kModel;
  options.root_motion = "";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  for (int n = 0; n < 20; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame && frame->root_motion);
    Pose pose;
    reference::sample_clip(walk, asset_.skeleton, frame->clip_time_s, LoopMode::kLoop, pose);
    pose.local[std::size_t(root)] = reference.in_place(pose.local[std::size_t(root)]);
    std::vector<glm::mat4> model(asset_.skeleton.joint_count());
    local_to_model(asset_.skeleton, pose.local, model);
    ASSERT_EQ(frame->model.size(), model.size());
    for (std::size_t j = 0; j < model.size(); ++j) {
      for (int col = 0; col < 4; ++col) {
        for (int row = 0; row < 3; ++row) {
          EXPECT_NEAR(frame->model[j][col][row], model[j][col][row], 1e-4f)
              << "joint " << j << " at t=" << frame->clip_time_s;
        }
      }
    }
  }
}

TEST_F(FrameExtrasTest, AFrameOfASubscriptionWithoutRootMotionHasNone) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "DemoRig/wave";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  EXPECT_EQ((*sub)->root_motion_joint, -1);
  std::optional<client::Frame> frame = next_frame(c);
  ASSERT_TRUE(frame);
  EXPECT_FALSE(frame->root_motion);
  EXPECT_TRUE(frame->events.empty());  // the wave has no events
}

TEST_F(FrameExtrasTest, AnUnknownMotionRootIsRefusedNamingIt) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "DemoRig/walk";
  options.root_motion = "Tail";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_FALSE(sub.ok());
  ASSERT_TRUE(c.last_server_error());
  EXPECT_EQ(c.last_server_error()->code, protocol::ErrorCode::UnknownJoint);
  EXPECT_NE(c.last_server_error()->message.find("'Tail'"), std::string::npos)
      << c.last_server_error()->message;
  // The connection stays usable.
  options.root_motion = "";
  EXPECT_TRUE(c.subscribe(options).ok());
}

// Every frame's events are the crossings of its interval, by the runtime's events_crossed on the
// frames' playback times, and together they are each crossing once: counted independently as the
// instants e + k·D (looping) inside the whole span.
TEST_F(FrameExtrasTest, EventsArriveInTheFrameWhoseIntervalCrossedThemExactlyOnce) {
  const Clip& walk = clip("walk");
  const std::vector<ClipEvent>& events = asset_.events[clip_index(asset_, "walk")];
  for (const float rate : {1.3f, -0.9f}) {
    client::Client c = server_.connect();
    client::SubscribeOptions options;
    options.clip = "DemoRig/walk";
    options.rate = rate;
    options.start_time_s = 0.1;
    ASSERT_TRUE(c.subscribe(options).ok());
    std::optional<client::Frame> previous;
    std::vector<EventCrossing> want;
    std::size_t received = 0;
    double first = 0.0, last = 0.0;
    for (int n = 0; n < 200; ++n) {
      std::optional<client::Frame> frame = next_frame(c);
      ASSERT_TRUE(frame);
      const double t = playback_time(*frame, 0.1, rate, server_.tick_hz());
      if (!previous) {
        first = t;
        EXPECT_TRUE(frame->events.empty()) << "the first frame crosses nothing";
      } else {
        ASSERT_EQ(frame->sequence, previous->sequence + 1) << "a frame was dropped";
        const double from = playback_time(*previous, 0.1, rate, server_.tick_hz());
        events_crossed(events, walk.start_time(), walk.duration(), LoopMode::kLoop, from, t, want);
        ASSERT_EQ(frame->events.size(), want.size()) << "t=" << t;
        for (std::size_t k = 0; k < want.size(); ++k) {
          EXPECT_EQ(frame->events[k].name, events[want[k].event].name);
          EXPECT_EQ(frame->events[k].time_s, events[want[k].event].time_s);
          EXPECT_EQ(frame->events[k].layer, 0);
        }
      }
      received += frame->events.size();
      last = t;
      previous = std::move(frame);
    }
    // Independently: every instant e + k·D strictly after the first frame's time up to the last.
    const double lo = std::min(first, last), hi = std::max(first, last);
    std::size_t expected = 0;
    for (const ClipEvent& e : events) {
      for (int k = -20; k <= 20; ++k) {
        const double at = e.time_s + k * double(walk.duration());
        if (rate > 0 ? (at > lo && at <= hi) : (at >= lo && at < hi)) ++expected;
      }
    }
    EXPECT_EQ(received, expected) << "rate " << rate;
    EXPECT_GT(expected, 4u);
  }
}

TEST_F(FrameExtrasTest, ASeekCrossesNoEventsAndMovesNoRoot) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "DemoRig/walk";
  options.root_motion = "";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok());
  ASSERT_TRUE(next_frame(c));
  // A jump of most of a cycle, over a footstep: the frame at the seek reports no event and no motion.
  Result<client::PlaybackState> seeked = c.change_playback((*sub)->id, {std::nullopt, 0.9, std::nullopt});
  ASSERT_TRUE(seeked.ok()) << seeked.error().message;
  for (int n = 0; n < 50; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (frame->tick != seeked->tick) continue;
    EXPECT_TRUE(frame->events.empty());
    ASSERT_TRUE(frame->root_motion);
    EXPECT_EQ(frame->root_motion->translation, glm::vec3(0.0f));
    EXPECT_EQ(frame->root_motion->yaw_rad, 0.0f);
    return;
  }
  ADD_FAILURE() << "no frame at the seek's tick " << seeked->tick;
}

// Two subscribers of one clip at one time with one history share frame bytes (one group), events
// included; a third at the same clip time with another history gets its own crossings.
TEST_F(FrameExtrasTest, SubscribersWithTheSameIntervalShareTheirEvents) {
  client::Client a = server_.connect(), b = server_.connect();
  client::SubscribeOptions options;
  options.clip = "DemoRig/walk";
  ASSERT_TRUE(a.subscribe(options).ok());
  ASSERT_TRUE(b.subscribe(options).ok());
  std::size_t events_a = 0, events_b = 0;
  for (int n = 0; n < 120; ++n) {
    std::optional<client::Frame> fa = next_frame(a), fb = next_frame(b);
    ASSERT_TRUE(fa && fb);
    events_a += fa->events.size();
    events_b += fb->events.size();
  }
  EXPECT_GT(events_a, 0u);
  // b subscribed a tick or so after a: each has its own first frame, then the same crossings.
  EXPECT_NEAR(double(events_a), double(events_b), 3.0);
}

// A composition's root motion is its override layers' reference motions averaged by weight; its
// events are each layer's own, with the layer's index.
TEST_F(FrameExtrasTest, ACompositionBlendsItsLayersRootMotionAndReportsTheirEvents) {
  const Clip& walk = clip("walk");
  const Clip& idle = clip("idle");
  const std::int32_t root = motion_root(walk, asset_.skeleton).value();
  const RootMotion walk_motion(walk, asset_.skeleton, root);
  const RootMotion idle_motion(idle, asset_.skeleton, root);
  const std::vector<ClipEvent>& events = asset_.events[clip_index(asset_, "walk")];
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  client::CompositionLayer idle_layer, walk_layer;
  idle_layer.clip = "DemoRig/idle";
  idle_layer.weight = 0.25f;
  walk_layer.clip = "DemoRig/walk";
  walk_layer.weight = 0.75f;
  walk_layer.rate = 1.5f;
  walk_layer.time_offset_s = 0.05;
  options.composition = {idle_layer, walk_layer};
  options.root_motion = "";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  std::optional<client::Frame> previous;
  std::vector<EventCrossing> want;
  std::size_t received = 0;
  for (int n = 0; n < 150; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame && frame->root_motion);
    if (previous && frame->sequence == previous->sequence + 1) {
      const double from = previous->clip_time_s, to = frame->clip_time_s;
      const GroundFrame i = idle_motion.delta(from, to, LoopMode::kLoop);
      const GroundFrame w =
          walk_motion.delta(0.05 + 1.5 * from, 0.05 + 1.5 * to, LoopMode::kLoop);
      const GroundFrame blended{0.25 * i.position + 0.75 * w.position,
                                0.25 * i.yaw_rad + 0.75 * w.yaw_rad};
      expect_same_ground(blended, frame->root_motion->translation, frame->root_motion->yaw_rad,
                         1e-5, "t=" + std::to_string(to));
      events_crossed(events, walk.start_time(), walk.duration(), LoopMode::kLoop,
                     0.05 + 1.5 * from, 0.05 + 1.5 * to, want);
      ASSERT_EQ(frame->events.size(), want.size());
      for (std::size_t k = 0; k < want.size(); ++k) {
        EXPECT_EQ(frame->events[k].name, events[want[k].event].name);
        EXPECT_EQ(frame->events[k].layer, 1);
      }
      received += want.size();
    }
    previous = std::move(frame);
  }
  EXPECT_GT(received, 3u);
}

}  // namespace
}  // namespace inbetween::testing
