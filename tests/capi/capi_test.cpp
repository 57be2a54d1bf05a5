// The C API (libinbetween.so) against independent references: local sampling against the scalar
// reference evaluator on the demo rig written to a .glb, remote poses against the same evaluator
// on the clips a real in-process server serves over loopback, and every error path's status and
// message. The test links the shared library as an engine would; the references come from the
// static libraries, which the library's hidden symbols never meet.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "inbetween/demo_rig.h"
#include "inbetween/gltf_export.h"
#include "inbetween/gltf_import.h"
#include "inbetween/inbetween.h"
#include "inbetween/pose.h"
#include "inbetween/reference_evaluator.h"
#include "support/running_server.h"
#include "support/temp_dir.h"

namespace inbetween {
namespace {

constexpr float kTranslationTolerance = 1e-5f;  // sample_job.h's bound for magnitudes up to ~10
constexpr float kRotationTolerance = 5e-5f;

// The demo rig as a .glb, opened through the C API, and the same file through the importer.
class CapiLibrary : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = (dir_.path() / "DemoRig.glb").string();
    ASSERT_TRUE(gltf::save_file(path_, demo::make_demo_asset()).ok());
    Result<Asset> asset = gltf::load_file(path_);
    ASSERT_TRUE(asset.ok()) << asset.error().message;
    asset_ = std::move(*asset);
    ASSERT_EQ(inbetween_library_open(path_.c_str(), &library_), INBETWEEN_OK)
        << inbetween_last_error();
  }
  void TearDown() override { inbetween_library_close(library_); }

  std::uint32_t clip_index(const char* name) {
    std::uint32_t clip = 0;
    EXPECT_EQ(inbetween_library_find_clip(library_, name, &clip), INBETWEEN_OK)
        << inbetween_last_error();
    return clip;
  }

  testing::TempDir dir_{"capi"};
  std::string path_;
  Asset asset_;
  inbetween_library* library_ = nullptr;
};

void expect_near(const inbetween_transform& got, const Transform& want, const std::string& what) {
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(got.translation[i], want.translation[i], kTranslationTolerance) << what;
    EXPECT_NEAR(got.scale[i], want.scale[i], kTranslationTolerance) << what;
  }
  // q and -q are one rotation.
  const float sign = got.rotation[0] * want.rotation.x + got.rotation[1] * want.rotation.y +
                                 got.rotation[2] * want.rotation.z +
                                 got.rotation[3] * want.rotation.w <
                             0.0f
                         ? -1.0f
                         : 1.0f;
  const float want_rotation[4] = {want.rotation.x, want.rotation.y, want.rotation.z,
                                  want.rotation.w};
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(sign * got.rotation[i], want_rotation[i], kRotationTolerance) << what;
  }
}

TEST(CapiVersion, HeaderAndLibraryAgree) {
  EXPECT_EQ(inbetween_abi_version(), INBETWEEN_ABI_VERSION);
  EXPECT_STREQ(inbetween_version(), INBETWEEN_PROJECT_VERSION);
  EXPECT_STREQ(inbetween_status_name(INBETWEEN_ERROR_FILE), "INBETWEEN_ERROR_FILE");
}

TEST_F(CapiLibrary, ClipsAndSkeletonAreTheFilesOwn) {
  std::uint32_t count = 0;
  ASSERT_EQ(inbetween_library_clip_count(library_, &count), INBETWEEN_OK);
  ASSERT_EQ(count, asset_.clips.size());
  for (std::uint32_t c = 0; c < count; ++c) {
    char name[64];
    ASSERT_EQ(inbetween_clip_name(library_, c, name, sizeof name, nullptr), INBETWEEN_OK);
    EXPECT_EQ(name, asset_.clips[c].name());
    inbetween_clip_info info{};
    ASSERT_EQ(inbetween_clip_get_info(library_, c, &info), INBETWEEN_OK);
    EXPECT_EQ(info.duration_s, asset_.clips[c].duration());
    EXPECT_EQ(info.channel_count, asset_.clips[c].channels().size());
    EXPECT_EQ(info.joint_count, asset_.skeleton.joint_count());
  }
  std::uint32_t joints = 0;
  ASSERT_EQ(inbetween_library_joint_count(library_, &joints), INBETWEEN_OK);
  ASSERT_EQ(joints, asset_.skeleton.joint_count());
  std::vector<std::int32_t> parents(joints);
  std::vector<inbetween_transform> rest(joints);
  ASSERT_EQ(inbetween_library_skeleton(library_, parents.data(), rest.data(), joints),
            INBETWEEN_OK);
  for (std::uint32_t j = 0; j < joints; ++j) {
    EXPECT_EQ(parents[j], asset_.skeleton.parents()[j]);
    expect_near(rest[j], asset_.skeleton.rest_pose()[j], "rest of joint " + std::to_string(j));
    size_t length = 0;
    ASSERT_EQ(inbetween_library_joint_name(library_, j, nullptr, 0, &length), INBETWEEN_OK);
    std::string name(length, '\0');
    ASSERT_EQ(inbetween_library_joint_name(library_, j, name.data(), length + 1, nullptr),
              INBETWEEN_OK);
    EXPECT_EQ(name, asset_.skeleton.joint_names()[j]);
  }
}

TEST_F(CapiLibrary, ManyInstancesInOneCallEqualTheReferenceEvaluator) {
  // Instances of every clip, every loop mode, at seeded random times in and around the clips.
  const inbetween_loop_mode modes[] = {INBETWEEN_LOOP_CLAMP, INBETWEEN_LOOP_LOOP,
                                       INBETWEEN_LOOP_PINGPONG};
  const LoopMode reference_modes[] = {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong};
  std::mt19937 random(13);
  std::uniform_real_distribution<double> time(-1.0, 5.0);
  constexpr std::size_t kInstances = 150;  // more than one internal chunk of 64
  std::vector<inbetween_instance*> instances;
  std::vector<double> times;
  std::vector<std::size_t> clips, mode_of;
  for (std::size_t k = 0; k < kInstances; ++k) {
    const std::size_t clip = k % asset_.clips.size(), mode = (k / 3) % 3;
    inbetween_instance* instance = nullptr;
    ASSERT_EQ(inbetween_instance_create(library_, std::uint32_t(clip), modes[mode], &instance),
              INBETWEEN_OK)
        << inbetween_last_error();
    instances.push_back(instance);
    times.push_back(time(random));
    clips.push_back(clip);
    mode_of.push_back(mode);
  }
  const std::size_t stride = asset_.skeleton.joint_count();
  std::vector<inbetween_transform> out(kInstances * stride);
  // Twice: the second call starts from the cursors the first left (frame-to-frame coherence).
  for (int round = 0; round < 2; ++round) {
    ASSERT_EQ(inbetween_sample(instances.data(), times.data(), kInstances, out.data(), stride,
                               out.size(), nullptr, 0, 0),
              INBETWEEN_OK)
        << inbetween_last_error();
    for (std::size_t k = 0; k < kInstances; ++k) {
      Pose pose;
      reference::sample_clip(asset_.clips[clips[k]], asset_.skeleton, times[k],
                             reference_modes[mode_of[k]], pose);
      for (std::size_t j = 0; j < stride; ++j) {
        expect_near(out[k * stride + j], pose.local[j],
                    "instance " + std::to_string(k) + " joint " + std::to_string(j) + " at " +
                        std::to_string(times[k]));
      }
      times[k] += 0.05;
    }
  }
  for (inbetween_instance* instance : instances) inbetween_instance_destroy(instance);
}

TEST_F(CapiLibrary, ChannelsEqualTheReferenceTrackSamplesExactly) {
  const std::uint32_t clip = clip_index("walk");
  const Clip& reference_clip = asset_.clips[clip];
  inbetween_clip_info info{};
  ASSERT_EQ(inbetween_clip_get_info(library_, clip, &info), INBETWEEN_OK);
  std::size_t floats = 0;
  for (std::uint32_t c = 0; c < info.channel_count; ++c) {
    inbetween_channel channel{};
    ASSERT_EQ(inbetween_clip_channel(library_, clip, c, &channel), INBETWEEN_OK);
    EXPECT_EQ(channel.joint, std::uint32_t(reference_clip.channels()[c].target.joint));
    EXPECT_STREQ(inbetween_channel_path_name(channel.path),
                 to_string(reference_clip.channels()[c].target.path));
    floats += channel.components;
  }
  std::vector<float> values(floats);
  for (const double t : {-0.5, 0.0, 0.3, 0.77, 5.0}) {
    ASSERT_EQ(inbetween_clip_sample_channels(library_, clip, t, INBETWEEN_LOOP_LOOP, values.data(),
                                             values.size()),
              INBETWEEN_OK);
    const double clip_time =
        map_time(t, reference_clip.start_time(), reference_clip.duration(), LoopMode::kLoop);
    std::size_t at = 0;
    for (const Channel& channel : reference_clip.channels()) {
      std::vector<double> want(std::size_t(channel.track.components()));
      reference::sample_track(channel.track, clip_time, want);
      for (const double w : want) EXPECT_EQ(values[at++], static_cast<float>(w)) << t;
    }
  }
}

TEST_F(CapiLibrary, BadArgumentsAreClearErrorsAndWriteNothing) {
  inbetween_library* none = nullptr;
  EXPECT_EQ(inbetween_library_open((dir_.path() / "missing.glb").c_str(), &none),
            INBETWEEN_ERROR_FILE);
  EXPECT_NE(std::string(inbetween_last_error()).find("missing.glb"), std::string::npos)
      << inbetween_last_error();
  EXPECT_EQ(none, nullptr);

  std::uint32_t clip = 0;
  EXPECT_EQ(inbetween_library_find_clip(library_, "run", &clip), INBETWEEN_ERROR_NOT_FOUND);
  EXPECT_NE(std::string(inbetween_last_error()).find("'walk'"), std::string::npos)
      << inbetween_last_error();
  EXPECT_EQ(inbetween_library_find_clip(library_, "1", &clip), INBETWEEN_OK);
  EXPECT_EQ(clip, 1u);

  char small[3];
  size_t length = 0;
  EXPECT_EQ(inbetween_clip_name(library_, clip_index("walk"), small, sizeof small, &length),
            INBETWEEN_ERROR_BUFFER_TOO_SMALL);
  EXPECT_EQ(length, 4u);
  EXPECT_STREQ(small, "wa");
  EXPECT_EQ(inbetween_clip_name(library_, 99, small, sizeof small, nullptr),
            INBETWEEN_ERROR_INVALID_ARGUMENT);

  inbetween_instance* instance = nullptr;
  ASSERT_EQ(inbetween_instance_create(library_, 0, INBETWEEN_LOOP_LOOP, &instance), INBETWEEN_OK);
  EXPECT_EQ(inbetween_instance_create(library_, 0, inbetween_loop_mode(3), &instance),
            INBETWEEN_ERROR_INVALID_ARGUMENT);
  const std::size_t joints = asset_.skeleton.joint_count();
  std::vector<inbetween_transform> out(2 * joints);
  std::memset(out.data(), 0x7f, out.size() * sizeof(inbetween_transform));
  const std::vector<inbetween_transform> untouched = out;
  inbetween_instance* two[] = {instance, instance};
  const double times[] = {0.1, std::nan("")};
  // A stride smaller than the skeleton, a buffer too small for two, a time that is not finite.
  EXPECT_EQ(inbetween_sample(two, times, 1, out.data(), joints - 1, out.size(), nullptr, 0, 0),
            INBETWEEN_ERROR_BUFFER_TOO_SMALL);
  EXPECT_EQ(inbetween_sample(two, times, 2, out.data(), joints, joints, nullptr, 0, 0),
            INBETWEEN_ERROR_BUFFER_TOO_SMALL);
  EXPECT_EQ(inbetween_sample(two, times, 2, out.data(), joints, out.size(), nullptr, 0, 0),
            INBETWEEN_ERROR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(inbetween_last_error()).find("instance 1"), std::string::npos)
      << inbetween_last_error();
  EXPECT_EQ(std::memcmp(out.data(), untouched.data(), out.size() * sizeof(inbetween_transform)), 0);
  inbetween_instance_destroy(instance);
  inbetween_library_close(nullptr);  // allowed, does nothing
}

// Polls until a frame arrives, for at most two seconds.
bool poll_fresh(inbetween_connection* connection, std::uint32_t subscription,
                inbetween_frame_info& info, std::vector<inbetween_transform>& transforms) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (std::chrono::steady_clock::now() < deadline) {
    int fresh = 0;
    const inbetween_status status =
        inbetween_poll(connection, subscription, &fresh, &info, transforms.data(),
                       transforms.size(), nullptr, 0, nullptr, 0);
    EXPECT_EQ(status, INBETWEEN_OK) << inbetween_last_error();
    if (status != INBETWEEN_OK) return false;
    if (fresh) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

TEST(CapiRemote, FramesOfAPausedSubscriptionEqualTheReferencePose) {
  testing::RunningServer server;
  inbetween_connection* connection = nullptr;
  ASSERT_EQ(inbetween_connect(server.address().c_str(), nullptr, &connection), INBETWEEN_OK)
      << inbetween_last_error();
  std::uint32_t count = 0;
  ASSERT_EQ(inbetween_list_clips(connection, &count), INBETWEEN_OK) << inbetween_last_error();
  std::vector<std::string> names;
  for (std::uint32_t k = 0; k < count; ++k) {
    char name[64];
    inbetween_remote_clip_info info{};
    ASSERT_EQ(inbetween_listed_clip(connection, k, name, sizeof name, nullptr, &info),
              INBETWEEN_OK);
    names.emplace_back(name);
    EXPECT_EQ(info.joint_count, 58u);
  }
  EXPECT_EQ(names, (std::vector<std::string>{"DemoRig/idle", "DemoRig/walk", "DemoRig/wave"}));

  inbetween_subscribe_options options;
  inbetween_subscribe_options_init(&options);
  options.clip = "DemoRig/walk";
  options.paused = 1;
  options.start_time_s = 0.4;
  std::uint32_t sub = 0;
  ASSERT_EQ(inbetween_subscribe(connection, &options, &sub), INBETWEEN_OK)
      << inbetween_last_error();
  std::uint32_t joints = 0;
  ASSERT_EQ(inbetween_subscription_joint_count(connection, sub, &joints, nullptr), INBETWEEN_OK);
  ASSERT_EQ(joints, 58u);

  const Asset demo = demo::make_demo_asset();
  const Clip* walk = nullptr;
  for (const Clip& clip : demo.clips) walk = clip.name() == "walk" ? &clip : walk;
  ASSERT_NE(walk, nullptr);
  for (std::uint32_t j = 0; j < joints; ++j) {
    char name[64];
    std::int32_t parent = 0;
    ASSERT_EQ(inbetween_subscription_joint(connection, sub, j, name, sizeof name, nullptr, &parent,
                                           nullptr),
              INBETWEEN_OK);
    EXPECT_EQ(name, demo.skeleton.joint_names()[j]);
    EXPECT_EQ(parent, demo.skeleton.parents()[j]);
  }

  std::vector<inbetween_transform> transforms(joints);
  inbetween_frame_info info{};
  ASSERT_TRUE(poll_fresh(connection, sub, info, transforms));
  EXPECT_EQ(info.joint_count, joints);
  EXPECT_NEAR(info.clip_time_s, 0.4, 1e-9);
  Pose pose;
  reference::sample_clip(*walk, demo.skeleton, 0.4, LoopMode::kLoop, pose);
  for (std::uint32_t j = 0; j < joints; ++j) {
    expect_near(transforms[j], pose.local[j], "joint " + std::to_string(j));
  }

  // A seek shows in the frames that follow; a second poll without a new frame is not fresh.
  inbetween_playback_change change{};
  change.set_time = 1;
  change.time_s = 0.9;
  ASSERT_EQ(inbetween_change_playback(connection, sub, &change), INBETWEEN_OK)
      << inbetween_last_error();
  bool seen = false;
  for (int k = 0; k < 50 && !seen; ++k) {
    ASSERT_TRUE(poll_fresh(connection, sub, info, transforms));
    seen = std::abs(info.clip_time_s - 0.9) < 1e-9;
  }
  EXPECT_TRUE(seen);
  reference::sample_clip(*walk, demo.skeleton, 0.9, LoopMode::kLoop, pose);
  expect_near(transforms[0], pose.local[0], "root after the seek");

  ASSERT_EQ(inbetween_unsubscribe(connection, sub), INBETWEEN_OK) << inbetween_last_error();
  int fresh = 0;
  EXPECT_EQ(inbetween_poll(connection, sub, &fresh, &info, transforms.data(), transforms.size(),
                           nullptr, 0, nullptr, 0),
            INBETWEEN_ERROR_NOT_FOUND);
  inbetween_disconnect(connection);
}

TEST(CapiRemote, ServerRefusalsAndBadAddressesAreClearErrors) {
  testing::RunningServer server;
  inbetween_connection* connection = nullptr;
  EXPECT_EQ(inbetween_connect("localhost:notaport", nullptr, &connection),
            INBETWEEN_ERROR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(inbetween_last_error()).find("notaport"), std::string::npos);
  ASSERT_EQ(inbetween_connect(server.address().c_str(), nullptr, &connection), INBETWEEN_OK);
  inbetween_subscribe_options options;
  inbetween_subscribe_options_init(&options);
  options.clip = "DemoRig/nope";
  std::uint32_t sub = 0;
  // The message was set on the connection's thread and must reach this one.
  EXPECT_EQ(inbetween_subscribe(connection, &options, &sub), INBETWEEN_ERROR_SERVER);
  EXPECT_NE(std::string(inbetween_last_error()).find("DemoRig/nope"), std::string::npos)
      << inbetween_last_error();
  inbetween_disconnect(connection);
}

TEST(CapiRemote, ANewServerOnTheSamePortResumesTheSubscription) {
  auto first = std::make_unique<testing::RunningServer>();
  const std::uint16_t port = first->port();
  inbetween_connection* connection = nullptr;
  inbetween_connect_options connect{};
  connect.connect_timeout_ms = 500;
  ASSERT_EQ(inbetween_connect(first->address().c_str(), &connect, &connection), INBETWEEN_OK);
  inbetween_subscribe_options options;
  inbetween_subscribe_options_init(&options);
  options.clip = "DemoRig/wave";
  std::uint32_t sub = 0;
  ASSERT_EQ(inbetween_subscribe(connection, &options, &sub), INBETWEEN_OK);
  std::vector<inbetween_transform> transforms(58);
  inbetween_frame_info info{};
  ASSERT_TRUE(poll_fresh(connection, sub, info, transforms));
  EXPECT_EQ(info.reconnects, 0u);
  first.reset();
  testing::RunningServer second(testing::RunningServer::on_port(port));
  ASSERT_EQ(second.port(), port);
  bool reconnected = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!reconnected && std::chrono::steady_clock::now() < deadline) {
    // No frame while the server is away is expected; the poll itself must not fail.
    (void)poll_fresh(connection, sub, info, transforms);
    reconnected = info.reconnects == 1;
  }
  EXPECT_TRUE(reconnected);
  inbetween_disconnect(connection);
}

}  // namespace
}  // namespace inbetween
