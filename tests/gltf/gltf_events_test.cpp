// Events from files: a glTF animation's extras.events and an events sidecar beside any animation
// file (read through inbetween::loader), checked and sorted onto their clips.
#include <gtest/gtest.h>

#include "gltf/gltf_test_support.h"
#include "inbetween/gltf_events.h"
#include "inbetween/gltf_import.h"
#include "inbetween/loader/load_animation_file.h"

namespace inbetween {
namespace {

using testing::GltfBuilder;
using testing::Json;

// One node translated by animation "Step" over [0, 2] s, with the given extras.
GltfBuilder one_clip(const Json& extras) {
  GltfBuilder b;
  const int times = b.add_floats({0, 2}, "SCALAR");
  const int values = b.add_floats({0, 0, 0, 1, 0, 0}, "VEC3");
  b.document["nodes"] = Json::array({{{"name", "mover"}}});
  Json animation = {
      {"name", "Step"},
      {"samplers", Json::array({{{"input", times}, {"output", values}}})},
      {"channels", Json::array({{{"sampler", 0}, {"target", {{"node", 0}, {"path", "translation"}}}}})}};
  if (!extras.is_null()) animation["extras"] = extras;
  b.document["animations"] = Json::array({animation});
  return b;
}

Result<Asset> load(const GltfBuilder& b) {
  const testing::Bytes bytes = testing::bytes_of(b.gltf_text());
  return gltf::load_memory(bytes, "test.gltf", false, {});
}

TEST(GltfEvents, ExtrasEventsLandOnTheirClipSortedByTime) {
  Result<Asset> asset = load(one_clip({{"events", Json::array({{{"time", 1.5}, {"name", "land"}},
                                                               {{"time", 0.25}, {"name", "jump"}}})}}));
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  const auto events = events_of(*asset, 0);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].name, "jump");
  EXPECT_EQ(events[0].time_s, 0.25);
  EXPECT_EQ(events[1].name, "land");
  // Other extras, and none at all, are no events.
  Result<Asset> plain = load(one_clip({{"author", "someone"}}));
  ASSERT_TRUE(plain.ok());
  EXPECT_TRUE(events_of(*plain, 0).empty());
  EXPECT_TRUE(events_of(*load(one_clip(nullptr)), 0).empty());
}

TEST(GltfEvents, BadEventsNameTheAnimationAndTheEvent) {
  auto error_of = [](const Json& events) {
    Result<Asset> asset = load(one_clip({{"events", events}}));
    return asset.ok() ? std::string("(loaded)") : asset.error().message;
  };
  EXPECT_NE(error_of(Json::array({{{"time", 3.0}, {"name", "late"}}}))
                .find("animation 0 'Step': extras.events: event 0 'late': time 3 is outside the "
                      "clip [0, 2]"),
            std::string::npos);
  EXPECT_NE(error_of(Json::array({{{"time", "soon"}, {"name", "x"}}}))
                .find("event 0: 'time' must be a finite number"),
            std::string::npos);
  EXPECT_NE(error_of(Json::array({{{"time", 1.0}}})).find("event 0: 'name' must be a string"),
            std::string::npos);
  EXPECT_NE(error_of(Json::array({{{"time", 1.0}, {"name", ""}}})).find("1 to 256 bytes"),
            std::string::npos);
  EXPECT_NE(error_of("all of them").find("events must be an array"), std::string::npos);
}

TEST(GltfEvents, ASidecarAddsEventsToTheNamedAnimations) {
  const testing::TempDir dir("gltf_events");
  const auto file = dir.write(
      "hop.gltf", one_clip({{"events", Json::array({{{"time", 1.0}, {"name", "apex"}}})}})
                      .gltf_text());
  dir.write("hop.events.json", R"({"Step": [{"time": 2.0, "name": "land"},
                                            {"time": 0.0, "name": "push"}]})");
  Result<Asset> asset = loader::load_animation_file(file);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  const auto events = events_of(*asset, 0);
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].name, "push");
  EXPECT_EQ(events[1].name, "apex");
  EXPECT_EQ(events[2].name, "land");

  dir.write("hop.events.json", R"({"Jump": [{"time": 1.0, "name": "x"}]})");
  Result<Asset> unknown = loader::load_animation_file(file);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error().message,
            (dir.path() / "hop.events.json").string() + ": hop has no animation 'Jump'");
  dir.write("hop.events.json", R"({"Step": [{"time": -1, "name": "x"}]})");
  EXPECT_NE(loader::load_animation_file(file).error().message.find("animation 'Step': event 0"),
            std::string::npos);
  dir.write("hop.events.json", "[1, 2]");
  EXPECT_NE(loader::load_animation_file(file).error().message.find("must be a JSON object"),
            std::string::npos);
}

}  // namespace
}  // namespace inbetween
