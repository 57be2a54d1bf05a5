// Hot reload of a composition subscription: a file that changes resolves every layer again (a
// Subscribed with reason Reloaded, the new skeleton, frames of the new data, checked against the
// reference blend of the file as loaded independently); a file that loses a layer's clip ends
// the subscription with ClipRemoved naming the layer.
#include <gtest/gtest.h>

#include "inbetween/blend/composition.h"
#include "inbetween/blend/reference_blend.h"
#include "inbetween/gltf_export.h"
#include "inbetween/gltf_import.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

void save(const std::filesystem::path& path, const Asset& asset) {
  const Status saved = gltf::save_file(path, asset);
  ASSERT_TRUE(saved.ok()) << saved.error().message;
}

Asset load(const std::filesystem::path& path) {
  Result<Asset> asset = gltf::load_file(path);
  EXPECT_TRUE(asset.ok()) << asset.error().message;
  return asset.ok() ? std::move(*asset) : Asset{};
}

// Rig/move at 0.6 blended with Rig/still at 0.4, for the reference.
blend::Composition move_and_still(const Asset& asset) {
  std::vector<blend::LayerSpec> specs(2);
  specs[0].animation = "move";
  specs[0].weight = 0.6f;
  specs[1].animation = "still";
  specs[1].weight = 0.4f;
  Result<blend::Composition> composition = blend::resolve(specs, asset);
  EXPECT_TRUE(composition.ok()) << composition.error().message;
  return std::move(*composition);
}

std::optional<client::Event> wait_for_event(client::Client& c, client::Event::Kind kind) {
  const auto deadline = std::chrono::steady_clock::now() + 4s;
  while (std::chrono::steady_clock::now() < deadline) {
    Result<std::optional<client::Event>> event = c.next_event(100ms);
    if (!event) {
      ADD_FAILURE() << event.error().message;
      return std::nullopt;
    }
    if (*event && (*event)->kind == kind) return std::move(*event);
  }
  ADD_FAILURE() << "no such event within 4 s";
  return std::nullopt;
}

// Frames of the subscription's current version against the reference blend of asset.
void expect_blend_frames(client::Client& c, std::uint32_t id, const Asset& asset) {
  const blend::Composition composition = move_and_still(asset);
  for (int seen = 0; seen < 5;) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (frame->subscription.get() != c.subscription(id).get()) continue;
    blend::ComposedPose want;
    blend::reference_sample_composition(composition, asset, frame->clip_time_s, want);
    ASSERT_EQ(frame->local.size(), want.local.size());
    for (std::size_t j = 0; j < want.local.size(); ++j) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(frame->local[j].translation[k], want.local[j].translation[k], 1e-5f);
      }
      for (int k = 0; k < 4; ++k) {
        EXPECT_NEAR(frame->local[j].rotation[k], want.local[j].rotation[k], 1e-5f);
      }
    }
    ++seen;
  }
}

TEST(CompositionReload, EveryLayerIsResolvedAgainOrTheSubscriptionEnds) {
  TempDir dir;
  const std::filesystem::path path = dir.path() / "Rig.glb";
  save(path, exportable_asset("Rig"));
  server::ServerConfig config = test_config();
  config.watch = true;
  config.watch_interval = 30ms;
  std::vector<std::string> problems;
  TestServer server(server::ClipLibrary::load({dir.path()}, problems), config);
  ASSERT_TRUE(problems.empty());
  client::Client c = server.connect();
  client::SubscribeOptions options;
  options.composition.resize(2);
  options.composition[0].clip = "Rig/move";
  options.composition[0].weight = 0.6f;
  options.composition[1].clip = "Rig/still";
  options.composition[1].weight = 0.4f;
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  const std::uint32_t id = (*sub)->id;
  expect_blend_frames(c, id, load(path));

  // Version 2: another joint and other key values; both layers follow.
  save(path, exportable_asset("Rig", 0.5f, true));
  std::optional<client::Event> resubscribed = wait_for_event(c, client::Event::Kind::kResubscribed);
  ASSERT_TRUE(resubscribed);
  EXPECT_TRUE(resubscribed->subscription->reloaded);
  EXPECT_EQ(resubscribed->subscription->skeleton.joint_count(), 5u);
  ASSERT_EQ(resubscribed->subscription->composition.size(), 2u);
  EXPECT_EQ(resubscribed->subscription->composition[1].weight, 0.4f);
  expect_blend_frames(c, id, load(path));

  // Version 3 has no "move": the composition cannot be played any more.
  Asset v3 = exportable_asset("Rig");
  v3.clips.erase(v3.clips.begin());
  save(path, v3);
  std::optional<client::Event> ended = wait_for_event(c, client::Event::Kind::kSubscriptionEnded);
  ASSERT_TRUE(ended);
  EXPECT_EQ(ended->error.code, protocol::ErrorCode::ClipRemoved);
  EXPECT_EQ(ended->error.subscription_id, id);
  EXPECT_NE(ended->error.message.find("layer 1: no clip named 'Rig/move'"), std::string::npos)
      << ended->error.message;
  EXPECT_TRUE(c.ping().ok());
}

}  // namespace
}  // namespace inbetween::testing
