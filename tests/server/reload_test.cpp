// Hot reload while serving: a changed file is loaded and validated completely before it replaces
// the served clips; subscribers get a new Subscribed with the new skeleton and frames of the new
// data; a broken file keeps the old version; removed clips and joints end their subscriptions.
#include <gtest/gtest.h>

#include <fstream>

#include "inbetween/gltf_export.h"
#include "inbetween/gltf_import.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

void save(const std::filesystem::path& path, const Asset& asset) {
  const Status saved = gltf::save_file(path, asset);
  ASSERT_TRUE(saved.ok()) << saved.error().message;
}

// What the server serves from a file, loaded independently.
Asset load(const std::filesystem::path& path) {
  Result<Asset> asset = gltf::load_file(path);
  EXPECT_TRUE(asset.ok()) << asset.error().message;
  return asset.ok() ? std::move(*asset) : Asset{};
}

const Clip& clip_named(const Asset& asset, const std::string& name) {
  for (const Clip& clip : asset.clips) {
    if (clip.name() == name) return clip;
  }
  ADD_FAILURE() << "no clip " << name;
  return asset.clips.front();
}

// The next event of the given kind, skipping frames; fails the test after the deadline.
std::optional<client::Event> wait_for_event(client::Client& c, client::Event::Kind kind,
                                            std::chrono::milliseconds timeout = 4s) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    Result<std::optional<client::Event>> event = c.next_event(100ms);
    if (!event) {
      ADD_FAILURE() << event.error().message;
      return std::nullopt;
    }
    if (*event && (*event)->kind == kind) return std::move(*event);
  }
  ADD_FAILURE() << "no such event within " << timeout.count() << " ms";
  return std::nullopt;
}

// Frames of the current version of subscription id, checked against clip on skeleton.
void expect_frames_match(client::Client& c, std::uint32_t id, const Clip& clip,
                         const Skeleton& skeleton, int count = 5) {
  int seen = 0;
  while (seen < count) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (frame->subscription->id != id) continue;
    ASSERT_EQ(frame->subscription.get(), c.subscription(id).get())
        << "a frame of an old version arrived after the new Subscribed";
    expect_frame_matches_reference(*frame, clip, skeleton);
    ++seen;
  }
}

struct Watched {
  explicit Watched(bool watch) {
    save(path(), exportable_asset("Rig"));
    server::ServerConfig config = test_config();
    config.watch = watch;
    config.watch_interval = 30ms;
    std::vector<std::string> problems;
    server =
        std::make_unique<TestServer>(server::ClipLibrary::load({dir.path()}, problems), config);
    EXPECT_TRUE(problems.empty());
  }
  std::filesystem::path path() const { return dir.path() / "Rig.glb"; }

  TempDir dir;
  std::unique_ptr<TestServer> server;
};

TEST(Reload, AWatchedFileThatChangesIsSwappedInForItsSubscribers) {
  Watched w(true);
  client::Client c = w.server->connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  options.rate = 1.7f;
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  const std::uint32_t id = (*sub)->id;
  EXPECT_EQ((*sub)->skeleton.joint_count(), 4u);
  const Asset v1 = load(w.path());
  expect_frames_match(c, id, clip_named(v1, "move"), v1.skeleton);

  // Version 2: another joint and other key values.
  save(w.path(), exportable_asset("Rig", 0.5f, true));
  std::optional<client::Event> resubscribed = wait_for_event(c, client::Event::Kind::kResubscribed);
  ASSERT_TRUE(resubscribed);
  const client::SubscriptionInfo& info = *resubscribed->subscription;
  EXPECT_EQ(info.id, id);
  EXPECT_TRUE(info.reloaded);
  ASSERT_EQ(info.skeleton.joint_count(), 5u);
  EXPECT_EQ(info.skeleton.joint_names()[4], "hand");
  EXPECT_EQ(info.joints.size(), 5u);
  EXPECT_EQ(info.rate, 1.7f);  // the playback carries on
  const Asset v2 = load(w.path());
  expect_frames_match(c, id, clip_named(v2, "move"), v2.skeleton);

  // A broken version: refused, version 2 keeps serving, and the log says why.
  std::ofstream(w.path(), std::ios::binary | std::ios::trunc) << "{ \"asset\": broken";
  ASSERT_TRUE(
      w.server->wait_for([](const server::ServerSnapshot& s) { return s.reload_failures == 1; }));
  EXPECT_TRUE(w.server->log().contains("failed, the previous version keeps serving"));
  expect_frames_match(c, id, clip_named(v2, "move"), v2.skeleton);
  Result<std::vector<client::ClipInfo>> clips = c.list_clips();
  ASSERT_TRUE(clips.ok());
  EXPECT_EQ(clips->size(), 2u);
  EXPECT_EQ(clips->front().joint_count, 5u);

  // Version 3 drops the clip: its subscription ends with a reason.
  Asset v3 = exportable_asset("Rig");
  v3.clips.erase(v3.clips.begin());  // only "still" is left
  save(w.path(), v3);
  std::optional<client::Event> ended = wait_for_event(c, client::Event::Kind::kSubscriptionEnded);
  ASSERT_TRUE(ended);
  EXPECT_EQ(ended->error.code, protocol::ErrorCode::ClipRemoved);
  EXPECT_EQ(ended->error.subscription_id, id);
  EXPECT_EQ(c.subscription(id), nullptr);
  EXPECT_TRUE(c.ping().ok());  // the connection is fine
}

TEST(Reload, AReloadRequestActsLikeSighupWithoutWatching) {
  Watched w(false);
  client::Client c = w.server->connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  options.joints = {"arm"};
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok());
  save(w.path(), exportable_asset("Rig", 0.25f, true));
  // Not watching: nothing happens until asked.
  for (int n = 0; n < 10; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    EXPECT_FALSE(frame->subscription->reloaded);
  }
  w.server->server().reload();
  std::optional<client::Event> resubscribed = wait_for_event(c, client::Event::Kind::kResubscribed);
  ASSERT_TRUE(resubscribed);
  // The joint subset is resolved again by name in the new skeleton.
  EXPECT_EQ(resubscribed->subscription->joints, (std::vector<std::uint32_t>{2}));
  const Asset v2 = load(w.path());
  expect_frames_match(c, (*sub)->id, clip_named(v2, "move"), v2.skeleton);
}

TEST(Reload, ASubscribedJointThatDisappearsEndsTheSubscription) {
  Watched w(true);
  save(w.path(), exportable_asset("Rig", 0.0f, true));
  ASSERT_TRUE(w.server->wait_for([](const server::ServerSnapshot& s) { return s.reloads == 1; }));
  client::Client c = w.server->connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  options.joints = {"root", "hand"};
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  save(w.path(), exportable_asset("Rig"));  // no "hand" any more
  std::optional<client::Event> ended = wait_for_event(c, client::Event::Kind::kSubscriptionEnded);
  ASSERT_TRUE(ended);
  EXPECT_EQ(ended->error.code, protocol::ErrorCode::ClipRemoved);
  EXPECT_NE(ended->error.message.find("'hand'"), std::string::npos) << ended->error.message;
}

TEST(Reload, NewFilesInAWatchedDirectoryAreServed) {
  Watched w(true);
  save(w.dir.path() / "Other.glb", exportable_asset("whatever"));
  client::Client c = w.server->connect();
  const auto deadline = std::chrono::steady_clock::now() + 4s;
  bool found = false;
  while (!found && std::chrono::steady_clock::now() < deadline) {
    Result<std::vector<client::ClipInfo>> clips = c.list_clips();
    ASSERT_TRUE(clips.ok());
    for (const auto& clip : *clips) found = found || clip.name == "Other/move";
    if (!found) std::this_thread::sleep_for(20ms);
  }
  EXPECT_TRUE(found);
}

TEST(Reload, ADeletedFileEndsItsSubscriptionsAndLeavesTheList) {
  Watched w(true);
  client::Client c = w.server->connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  std::filesystem::remove(w.path());
  std::optional<client::Event> ended = wait_for_event(c, client::Event::Kind::kSubscriptionEnded);
  ASSERT_TRUE(ended);
  EXPECT_EQ(ended->error.code, protocol::ErrorCode::ClipRemoved);
  EXPECT_EQ(ended->error.subscription_id, (*sub)->id);
  EXPECT_NE(ended->error.message.find("no longer served"), std::string::npos)
      << ended->error.message;
  Result<std::vector<client::ClipInfo>> clips = c.list_clips();
  ASSERT_TRUE(clips.ok());
  EXPECT_TRUE(clips->empty());
  EXPECT_FALSE(c.subscribe(options).ok());
  EXPECT_EQ(c.last_server_error()->code, protocol::ErrorCode::UnknownClip);
}

TEST(Reload, AFileWrittenInPlaceConvergesOnWhatIsOnDisk) {
  // A writer that truncates and writes in pieces, as editors and exporters without atomic
  // renames do: the watcher sees (and fails on) the partial file, and must still end up serving
  // the finished one.
  Watched w(true);
  const std::filesystem::path staged = w.dir.path() / "staged.bin";
  save(w.dir.path() / "v2.glb", exportable_asset("Rig", 0.5f, true));
  std::filesystem::rename(w.dir.path() / "v2.glb", staged);
  std::ifstream in(staged, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  {
    std::ofstream out(w.path(), std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), std::streamsize(bytes.size() / 3));
    out.flush();
    // Long enough for the 30 ms watcher to try the partial file.
    ASSERT_TRUE(w.server->wait_for(
        [](const server::ServerSnapshot& s) { return s.reload_failures >= 1; }, 3s));
    out.write(bytes.data() + bytes.size() / 3, std::streamsize(bytes.size() - bytes.size() / 3));
  }
  client::Client c = w.server->connect();
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  std::size_t joints = 0;
  while (joints != 5 && std::chrono::steady_clock::now() < deadline) {
    Result<std::vector<client::ClipInfo>> clips = c.list_clips();
    ASSERT_TRUE(clips.ok());
    joints = clips->empty() ? 0 : clips->front().joint_count;
    if (joints != 5) std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(joints, 5u) << "the finished file was never served";
}

}  // namespace
}  // namespace inbetween::testing
