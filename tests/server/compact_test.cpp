// Compact subscriptions end to end: the real server, the C++ client's decoder, and the reference
// evaluator as the independent truth. Checked: the Subscribed layout's ranges hold every value
// the reference evaluator gives over the clip (cubic overshoot between keys included, which the
// test rig's cubic rotation and the demo's splines exercise), decoded frames are within the
// codec's documented bounds of the reference pose, and subscribers of one frame (a shared
// encoding) each decode it with their own id and an unbroken sequence.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <utility>
#include <vector>
#include <glm/gtc/quaternion.hpp>

#include "inbetween/demo_rig.h"
#include "inbetween/protocol/compact_codec.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

double angle_between_rad(const glm::quat& a, const glm::quat& b) {
  const double d = std::min(1.0, std::fabs(double(glm::dot(glm::normalize(a), glm::normalize(b)))));
  return 2.0 * std::acos(d);
}

class CompactTest : public ::testing::Test {
 protected:
  CompactTest() : server_(demo_and_rig()), rig_(make_test_asset("Rig")) {}

  client::SubscribeOptions compact(const std::string& clip, float rate = 1.0f) const {
    client::SubscribeOptions options;
    options.clip = clip;
    options.rate = rate;
    options.encoding = client::Encoding::kCompact;
    return options;
  }

  TestServer server_;
  Asset rig_;
};

TEST_F(CompactTest, RangesHoldEveryReferenceValueOfTheClip) {
  const Asset demo = demo::make_demo_asset();
  client::Client c = server_.connect();
  struct Case {
    std::string name;
    const Clip* clip;
    const Skeleton* skeleton;
  };
  const std::vector<Case> cases = {{"Rig/move", &rig_.clips[0], &rig_.skeleton},
                                   {"DemoRig/walk", &demo.clips[0], &demo.skeleton}};
  ASSERT_EQ(demo.clips[0].name(), "walk");
  for (const Case& k : cases) {
    Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(compact(k.name));
    ASSERT_TRUE(sub.ok()) << sub.error().message;
    ASSERT_EQ((*sub)->encoding, client::Encoding::kCompact);
    ASSERT_TRUE((*sub)->compact.has_value());
    const protocol::CompactScheme& scheme = *(*sub)->compact;
    ASSERT_EQ(scheme.joint_count(), k.skeleton->joint_count());
    // 5,001 reference samples, not on the server's sampling grid (a prime step).
    const double start = k.clip->start_time(), duration = k.clip->duration();
    for (int i = 0; i <= 5000; ++i) {
      const double t = start + duration * double(i) / 5000.0;
      const Pose pose = reference_pose(*k.clip, *k.skeleton, t);
      for (std::size_t j = 0; j < scheme.joint_count(); ++j) {
        for (int a = 0; a < 3; ++a) {
          const protocol::AxisRange& tr = scheme.translation[j];
          const protocol::AxisRange& sc = scheme.scale[j];
          // A constant axis is one value (extent 0): the sampler's, to its tolerance.
          EXPECT_GE(pose.local[j].translation[a], tr.min[a] - kPositionTolerance)
              << k.name << " joint " << j << " axis " << a << " t=" << t;
          EXPECT_LE(pose.local[j].translation[a], tr.min[a] + tr.extent[a] + kPositionTolerance)
              << k.name << " joint " << j << " axis " << a << " t=" << t;
          EXPECT_GE(pose.local[j].scale[a], sc.min[a] - kPositionTolerance);
          EXPECT_LE(pose.local[j].scale[a], sc.min[a] + sc.extent[a] + kPositionTolerance);
        }
      }
    }
  }
}

TEST_F(CompactTest, DecodedFramesAreWithinTheBoundsOfTheReferencePose) {
  client::Client c = server_.connect();
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub =
      c.subscribe(compact("Rig/move", 3.0f));
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  const protocol::CompactScheme& scheme = *(*sub)->compact;
  const double rotation_bound =
      protocol::rotation_error_bound_rad(scheme.rotation_bits) + 2.0 * kRotationTolerance;
  for (int n = 0; n < 60; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    EXPECT_EQ(frame->sequence, std::uint64_t(n));
    const Pose pose = reference_pose(rig_.clips[0], rig_.skeleton, frame->clip_time_s);
    ASSERT_EQ(frame->local.size(), 4u);
    for (std::size_t j = 0; j < 4; ++j) {
      const Transform& got = frame->local[j];
      const Transform& want = pose.local[j];
      EXPECT_LE(angle_between_rad(got.rotation, want.rotation), rotation_bound) << "joint " << j;
      for (int a = 0; a < 3; ++a) {
        const double bound_t =
            protocol::axis_error_bound(scheme.translation[j], scheme.translation_bits) +
            kPositionTolerance;
        const double bound_s =
            protocol::axis_error_bound(scheme.scale[j], scheme.scale_bits) + kPositionTolerance;
        EXPECT_NEAR(got.translation[a], want.translation[a], bound_t) << "joint " << j;
        EXPECT_NEAR(got.scale[a], want.scale[a], bound_s) << "joint " << j;
      }
    }
    ASSERT_EQ(frame->floats.size(), pose.floats.size());
    for (std::size_t i = 0; i < pose.floats.size(); ++i) {
      EXPECT_NEAR(frame->floats[i], pose.floats[i], kPositionTolerance);
    }
  }
}

// On a pool of two threads the frames no delta pass needs are encoded on the pool, each thread
// with its own buffers and scratch (Server::Impl::encode_pending); those of an acknowledging
// client stay on the I/O thread. Both kinds, at many distinct clip times a tick, decode to within
// the codec's bounds of the reference pose, and every stream is whole and in order.
TEST(CompactThreads, FramesEncodedOnTheWorkerPoolAreWithinTheBoundsOfTheReferencePose) {
  server::ServerConfig config = test_config();
  config.threads = 2;
  TestServer server(demo_and_rig(), config);
  const Asset rig = make_test_asset("Rig");
  std::vector<client::Client> clients;
  for (const bool acks : {false, true}) {
    client::ClientOptions options;
    options.client_name = acks ? "acks" : "no acks";
    options.connect_timeout = 3s;
    options.request_timeout = 3s;
    options.acknowledge_compact_frames = acks;
    Result<client::Client> c = client::Client::connect(server.address(), options);
    ASSERT_TRUE(c.ok()) << c.error().message;
    clients.push_back(std::move(*c));
    for (int i = 0; i < 8; ++i) {
      client::SubscribeOptions sub;
      sub.clip = "Rig/move";
      sub.start_time_s = 0.037 * i;
      sub.rate = 0.5f + 0.25f * float(i % 4);
      sub.encoding = client::Encoding::kCompact;
      ASSERT_TRUE(clients.back().subscribe(sub).ok());
    }
  }
  std::map<std::pair<int, std::uint32_t>, std::uint64_t> last_sequence;
  for (int n = 0; n < 160; ++n) {
    const int which = n % 2;
    std::optional<client::Frame> frame = next_frame(clients[std::size_t(which)]);
    ASSERT_TRUE(frame);
    const client::SubscriptionInfo& info = *frame->subscription;
    const auto key = std::make_pair(which, info.id);
    if (last_sequence.count(key)) {
      ASSERT_GT(frame->sequence, last_sequence[key]);
    }
    last_sequence[key] = frame->sequence;
    const protocol::CompactScheme& scheme = *info.compact;
    const double rotation_bound =
        protocol::rotation_error_bound_rad(scheme.rotation_bits) + 2.0 * kRotationTolerance;
    const Pose pose = reference_pose(rig.clips[0], rig.skeleton, frame->clip_time_s);
    ASSERT_EQ(frame->local.size(), 4u);
    for (std::size_t j = 0; j < 4; ++j) {
      EXPECT_LE(angle_between_rad(frame->local[j].rotation, pose.local[j].rotation),
                rotation_bound)
          << "joint " << j;
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(frame->local[j].translation[a], pose.local[j].translation[a],
                    protocol::axis_error_bound(scheme.translation[j], scheme.translation_bits) +
                        kPositionTolerance)
            << "joint " << j;
      }
    }
  }
  EXPECT_EQ(last_sequence.size(), 16u);
}

TEST_F(CompactTest, SubscribersOfOneFrameEachGetItWithTheirOwnIdAndSequence) {
  // Four subscriptions of the demo walk in one pipelined burst, and a float32 one: the compact
  // ones mostly share frames (same clip time), and every stream stays whole.
  client::Client c = server_.connect();
  std::vector<std::uint32_t> ids;
  for (int i = 0; i < 4; ++i) {
    Result<std::shared_ptr<const client::SubscriptionInfo>> sub =
        c.subscribe(compact("DemoRig/walk"));
    ASSERT_TRUE(sub.ok()) << sub.error().message;
    ids.push_back((*sub)->id);
  }
  client::SubscribeOptions plain;
  plain.clip = "DemoRig/walk";
  ASSERT_TRUE(c.subscribe(plain).ok());
  std::map<std::uint32_t, std::uint64_t> next_sequence;
  const Asset demo = demo::make_demo_asset();
  for (int n = 0; n < 150; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    const std::uint32_t id = frame->subscription->id;
    EXPECT_EQ(frame->sequence, next_sequence[id]) << "subscription " << id;
    next_sequence[id] = frame->sequence + 1;
    const Pose pose = reference_pose(demo.clips[0], demo.skeleton, frame->clip_time_s);
    ASSERT_EQ(frame->local.size(), pose.local.size());
    for (std::size_t j = 0; j < pose.local.size(); ++j) {
      EXPECT_LE(angle_between_rad(frame->local[j].rotation, pose.local[j].rotation),
                protocol::rotation_error_bound_rad(protocol::kCompactRotationBits) + 1e-4);
    }
  }
  EXPECT_EQ(next_sequence.size(), 5u);
}

// The demo walk's joints that never turn (fingers, eyes) are fixed rotations, sent once and no
// bits in frames; a subscription of some joints gets the clip's scheme of those joints, fixed
// rotations included, and its frames decode to the reference pose of those joints.
TEST_F(CompactTest, AJointSelectionGetsTheSchemeOfItsJointsFixedRotationsIncluded) {
  const Asset demo = demo::make_demo_asset();
  client::Client c = server_.connect();
  Result<std::shared_ptr<const client::SubscriptionInfo>> full = c.subscribe(compact("DemoRig/walk"));
  ASSERT_TRUE(full.ok()) << full.error().message;
  const protocol::CompactScheme& all = *(*full)->compact;
  std::size_t fixed = 0;
  for (std::size_t k = 0; k < all.joint_count(); ++k) fixed += all.is_fixed(k) ? 1 : 0;
  EXPECT_GT(fixed, 10u);
  ASSERT_TRUE(c.unsubscribe((*full)->id).ok());

  client::SubscribeOptions some = compact("DemoRig/walk");
  some.joints = {"LeftHandIndex2", "Hips", "Head"};
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(some);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  const protocol::CompactScheme& scheme = *(*sub)->compact;
  ASSERT_EQ(scheme.joint_count(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    const std::uint32_t j = (*sub)->joints[k];
    EXPECT_EQ(scheme.is_fixed(k), all.is_fixed(j)) << some.joints[k];
    EXPECT_EQ(scheme.translation[k].min, all.translation[j].min) << some.joints[k];
    EXPECT_EQ(scheme.translation[k].extent, all.translation[j].extent) << some.joints[k];
  }
  EXPECT_TRUE(scheme.is_fixed(0)) << "a finger joint of the walk never turns";
  for (int n = 0; n < 30; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (frame->subscription->id != (*sub)->id) continue;
    const Pose pose = reference_pose(demo.clips[0], demo.skeleton, frame->clip_time_s);
    ASSERT_EQ(frame->local.size(), 3u);
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_LE(angle_between_rad(frame->local[k].rotation,
                                  pose.local[(*sub)->joints[k]].rotation),
                protocol::rotation_error_bound_rad(protocol::kCompactRotationBits) + 1e-4)
          << some.joints[k];
    }
  }
}

TEST_F(CompactTest, CompactNeedsLocalSpace) {
  client::Client c = server_.connect();
  client::SubscribeOptions options = compact("Rig/move");
  options.space = client::Space::kModel;
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_FALSE(sub.ok());
  EXPECT_NE(sub.error().message.find("Compact encoding needs space local"), std::string::npos)
      << sub.error().message;
}

}  // namespace
}  // namespace inbetween::testing
