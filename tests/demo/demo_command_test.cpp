// `inbetween demo`, run as a real process: what it writes, what it prints, how it fails, and the
// `scripts/run` pipeline (`inbetween demo` then `inbetween sample … --animation walk`), whose
// numbers must be the reference evaluator's on the in-memory demo asset.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "demo/test_assets.h"
#include "inbetween/demo_mesh.h"
#include "inbetween/demo_rig.h"
#include "inbetween/reference_evaluator.h"
#include "support/run_command.h"

namespace inbetween {
namespace {

using testing_assets::TempDir;

// `inbetween ARGUMENTS`: its stdout captured; stderr goes to the test log.
testing::CommandResult run(const std::string& arguments) {
  return testing::run_command(std::string("'") + INBETWEEN_TOOL + "' " + arguments);
}

std::string read_file(const std::filesystem::path& path) {
  std::ifstream file(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(file)), {});
}

TEST(DemoCommand, WritesDemoRigGlbIntoANewDirectoryAndPrintsItsPath) {
  const TempDir dir;
  const std::filesystem::path out = dir.path() / "nested" / "demo";
  const testing::CommandResult r = run("demo --out '" + out.string() + "'");
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out, (out / "DemoRig.glb").string() + "\n");
  const std::string bytes = read_file(out / "DemoRig.glb");
  ASSERT_GE(bytes.size(), 12u);
  EXPECT_EQ(bytes.substr(0, 4), "glTF");
  // The library with its body, exactly as the server serves it.
  const std::vector<std::uint8_t>& served = demo::demo_glb();
  EXPECT_EQ(bytes, std::string(served.begin(), served.end()));
  // Running it again replaces the file with the same bytes (the demo is deterministic).
  ASSERT_EQ(run("demo --out '" + out.string() + "'").exit_code, 0);
  EXPECT_EQ(read_file(out / "DemoRig.glb"), bytes);
}

TEST(DemoCommand, WritesEmbeddedGltfOnRequest) {
  const TempDir dir;
  const testing::CommandResult r = run("demo --out '" + dir.path().string() + "' --format gltf");
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out, (dir.path() / "DemoRig.gltf").string() + "\n");
  const auto json = nlohmann::json::parse(read_file(dir.path() / "DemoRig.gltf"));
  EXPECT_EQ(json["asset"]["version"], "2.0");
  // A node per joint, then the skinned body's node, which draws the one mesh with the one skin.
  const std::size_t joints = demo::make_demo_asset().skeleton.joint_count();
  ASSERT_EQ(json["nodes"].size(), joints + 1);
  EXPECT_EQ(json["nodes"][joints]["name"], "DemoRigBody");
  EXPECT_EQ(json["nodes"][joints]["mesh"], 0);
  EXPECT_EQ(json["nodes"][joints]["skin"], 0);
  EXPECT_EQ(json["skins"][0]["joints"].size(), joints);
  EXPECT_EQ(json["buffers"][0]["uri"].get<std::string>().rfind("data:", 0), 0u);
}

TEST(DemoCommand, FailsWithoutStdoutWhenTheDirectoryCannotBeMade) {
  const TempDir dir;
  std::ofstream(dir.path() / "file") << "not a directory";
  const testing::CommandResult r =
      run("demo --out '" + (dir.path() / "file").string() + "' 2>/dev/null");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(run("demo --out '" + dir.path().string() + "' --format obj 2>/dev/null").exit_code, 0);
  EXPECT_NE(run("demo 2>/dev/null").exit_code, 0) << "--out is required";
}

TEST(DemoCommand, SampledWalkEqualsTheReferenceEvaluatorOnTheInMemoryAsset) {
  if (!INBETWEEN_HAS_SAMPLE_COMMAND) GTEST_SKIP() << "this tree has no `inbetween sample` yet";
  const TempDir dir;
  ASSERT_EQ(run("demo --out '" + dir.path().string() + "'").exit_code, 0);
  const testing::CommandResult r =
      run("sample '" + (dir.path() / "DemoRig.glb").string() + "' --animation walk");
  ASSERT_EQ(r.exit_code, 0);
  const auto json = nlohmann::json::parse(r.out);
  EXPECT_EQ(json["animation"], "walk");

  const Asset asset = demo::make_demo_asset();
  const Clip& walk = asset.clips.at(0);
  ASSERT_EQ(walk.name(), "walk");
  EXPECT_NEAR(json["duration"].get<double>(), walk.duration(), 1e-6);
  ASSERT_FALSE(json["samples"].empty());
  std::vector<double> expected;
  for (const auto& sample : json["samples"]) {
    const double t = sample["time"].get<double>();
    ASSERT_EQ(sample["channels"].size(), walk.channels().size());
    for (std::size_t i = 0; i < walk.channels().size(); ++i) {
      const Channel& channel = walk.channels()[i];
      const auto& entry = sample["channels"][i];
      EXPECT_EQ(entry["node"].get<int>(), channel.target.joint);
      EXPECT_EQ(entry["name"], asset.skeleton.joint_names()[channel.target.joint]);
      EXPECT_EQ(entry["path"], to_string(channel.target.path));
      expected.resize(std::size_t(channel.track.components()));
      reference::sample_track(channel.track, t, expected);
      ASSERT_EQ(entry["value"].size(), expected.size());
      for (std::size_t c = 0; c < expected.size(); ++c) {
        EXPECT_NEAR(entry["value"][c].get<double>(), expected[c], 1e-6) << "t=" << t;
      }
    }
  }
}

}  // namespace
}  // namespace inbetween
