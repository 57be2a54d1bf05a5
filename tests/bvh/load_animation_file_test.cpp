// The one entry point for every animation format (inbetween::loader), and `inbetween sample` and
// `inbetween serve` (the built executable, end to end) on BVH files.
#include "inbetween/loader/load_animation_file.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "support/run_command.h"
#include "support/shared_data.h"
#include "bvh/walk_bvh.h"
#include "support/temp_dir.h"

namespace inbetween {
namespace {

TEST(LoadAnimationFile, ChoosesTheFormatByExtensionInAnyCase) {
  using loader::FileFormat;
  EXPECT_EQ(loader::format_of("a/Fox.glb"), FileFormat::kGltf);
  EXPECT_EQ(loader::format_of("Fox.GLTF"), FileFormat::kGltf);
  EXPECT_EQ(loader::format_of("02_01.bvh"), FileFormat::kBvh);
  EXPECT_EQ(loader::format_of("02_01.BvH"), FileFormat::kBvh);
  EXPECT_EQ(loader::format_of("notes.txt"), FileFormat::kUnknown);
  EXPECT_EQ(loader::format_of("bvh"), FileFormat::kUnknown);
  EXPECT_TRUE(loader::is_animation_file("x.Bvh"));
  EXPECT_TRUE(loader::is_animation_file("x.glb"));
  EXPECT_FALSE(loader::is_animation_file("x.bin"));
}

TEST(LoadAnimationFile, LoadsBvhWithItsOptionsAndEverythingElseAsGltf) {
  const testing::TempDir dir("loader");
  loader::LoadOptions options;
  options.bvh.scale = 2.0f;
  Result<Asset> asset = loader::load_animation_file(dir.write("walk.BVH", kWalk), options);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  ASSERT_EQ(asset->clips.size(), 1u);
  EXPECT_EQ(asset->clips[0].name(), "walk");
  EXPECT_EQ(asset->skeleton.rest_pose()[0].translation, glm::vec3(0, 2, 0));  // scaled OFFSET
  // The same text under a glTF name goes to the glTF importer, which refuses it.
  Result<Asset> as_gltf = loader::load_animation_file(dir.write("walk.gltf", kWalk), options);
  ASSERT_FALSE(as_gltf.ok());
  EXPECT_EQ(as_gltf.error().message.rfind("walk.gltf", 0), 0u) << as_gltf.error().message;
  if (testing::shared_data_present()) {
    Result<Asset> glb =
        loader::load_animation_file(testing::shared_data_dir() / "mocap-gltf" / "cmu_02_01.glb");
    ASSERT_TRUE(glb.ok()) << glb.error().message;
    EXPECT_EQ(glb->clips[0].name(), "take");
  }
}

std::string quoted(const std::string& text) { return "'" + text + "'"; }

TEST(LoadAnimationFile, SampleCommandPrintsABvhClipWithItsScale) {
  const testing::TempDir dir("bvh_sample");
  const auto file = dir.write("walk.bvh", kWalk);
  const std::string inbetween = std::string(INBETWEEN_BINARY_DIR) + "/tools/inbetween";
  const testing::CommandResult run = testing::run_command(
      quoted(inbetween) + " sample " + quoted(file.string()) + " --times 0,0.5 --bvh-scale 0.5 2>" +
      quoted((dir.path() / "err").string()));
  ASSERT_EQ(run.exit_code, 0) << run.out;
  const nlohmann::json out = nlohmann::json::parse(run.out);
  EXPECT_EQ(out["animation"], "walk");
  EXPECT_EQ(out["duration"], 1.0);
  const nlohmann::json& at0 = out["samples"][0]["channels"];
  ASSERT_EQ(at0.size(), 2u);
  EXPECT_EQ(at0[0]["name"], "Hips");
  EXPECT_EQ(at0[0]["path"], "translation");
  EXPECT_EQ(at0[0]["value"], nlohmann::json::array({0.5, 1.0, 1.5}));  // (1, 2, 3) × 0.5
  EXPECT_EQ(at0[1]["path"], "rotation");
  EXPECT_EQ(at0[1]["value"], nlohmann::json::array({0.0, 0.0, 0.0, 1.0}));
  // Halfway: translation (2, 2, 2) × 0.5, rotation 45° about Z = (0, 0, sin 22.5°, cos 22.5°).
  const nlohmann::json& mid = out["samples"][1]["channels"];
  EXPECT_EQ(mid[0]["value"], nlohmann::json::array({1.0, 1.0, 1.0}));
  EXPECT_NEAR(mid[1]["value"][2].get<double>(), 0.38268343, 1e-6);
  EXPECT_NEAR(mid[1]["value"][3].get<double>(), 0.92387953, 1e-6);

  // A broken file: exit code 1, the message names the file and the line, nothing on stdout.
  const auto broken = dir.write("broken.bvh", std::string(kWalk.substr(0, kWalk.size() - 3)));
  const testing::CommandResult failed = testing::run_command(
      quoted(inbetween) + " sample " + quoted(broken.string()) + " 2>&1 >/dev/null");
  EXPECT_EQ(failed.exit_code, 1);
  EXPECT_NE(failed.out.find("broken.bvh line 15: frame 2 has 3 values"), std::string::npos)
      << failed.out;
}

TEST(LoadAnimationFile, ServeRefusesAScaleThatIsNotPositive) {
  // Refused while reading the options, before the server starts (`timeout` bounds the test if
  // it ever did start).
  const testing::TempDir dir("bvh_serve_scale");
  dir.write("walk.bvh", kWalk);
  const std::string inbetween = std::string(INBETWEEN_BINARY_DIR) + "/tools/inbetween";
  for (const char* scale : {"0", "-1", "x"}) {
    const testing::CommandResult run = testing::run_command(
        "timeout 20 " + quoted(inbetween) + " serve --listen 127.0.0.1:0 --library " +
        quoted(dir.path().string()) + " --bvh-scale " + scale + " 2>&1");
    EXPECT_NE(run.exit_code, 0) << scale << ": " << run.out;
    EXPECT_NE(run.exit_code, 124) << scale << ": the server started";  // timeout's exit status
    EXPECT_NE(run.out.find("--bvh-scale"), std::string::npos) << run.out;
  }
}

}  // namespace
}  // namespace inbetween
