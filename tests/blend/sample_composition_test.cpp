// `inbetween sample FILE --composition FILE.json`, the built executable end to end, against
// `inbetween sample` of the single clips (an independent path: the plain sampler, no blend).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "support/run_command.h"
#include "support/shared_data.h"
#include "support/temp_dir.h"

namespace inbetween {
namespace {

using nlohmann::json;

std::string quoted(const std::string& text) { return "'" + text + "'"; }
const std::string kTool = std::string(INBETWEEN_BINARY_DIR) + "/tools/inbetween";

struct SampleRun {
  int exit_code;
  json out;
  std::string error;
};

SampleRun sample(const testing::TempDir& dir, const std::string& args) {
  const std::string err = (dir.path() / "stderr").string();
  const testing::CommandResult r =
      testing::run_command(quoted(kTool) + " sample " + args + " 2>" + quoted(err));
  SampleRun run{r.exit_code, json(), ""};
  if (r.exit_code == 0) run.out = json::parse(r.out);
  const testing::CommandResult e = testing::run_command("cat " + quoted(err));
  run.error = e.out;
  return run;
}

std::string demo_file(const testing::TempDir& dir) {
  const testing::CommandResult r =
      testing::run_command(quoted(kTool) + " demo --out " + quoted(dir.path().string()));
  EXPECT_EQ(r.exit_code, 0);
  return r.out.substr(0, r.out.find('\n'));
}

// The channel entry of (node name, path) in one sample.
const json* channel(const json& sample, const std::string& name, const std::string& path) {
  for (const json& c : sample["channels"]) {
    if (c["name"] == name && c["path"] == path) return &c;
  }
  return nullptr;
}

TEST(SampleComposition, OneLayerPrintsWhatSamplePrintsForItsClip) {
  const testing::TempDir dir("sample_composition");
  const std::string glb = demo_file(dir);
  const auto composition =
      dir.write("wave_only.json", R"({"layers": [{"animation": "wave"}]})");
  const SampleRun blended = sample(dir, quoted(glb) + " --composition " +
                                      quoted(composition.string()) + " --times 0,0.4,1.7");
  const SampleRun plain = sample(dir, quoted(glb) + " --animation wave --times 0,0.4,1.7");
  ASSERT_EQ(blended.exit_code, 0) << blended.error;
  ASSERT_EQ(plain.exit_code, 0) << plain.error;
  EXPECT_EQ(blended.out["animation"], "wave_only");
  EXPECT_EQ(blended.out["duration"], plain.out["duration"]);
  ASSERT_EQ(blended.out["samples"].size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const json& b = blended.out["samples"][i];
    const json& p = plain.out["samples"][i];
    EXPECT_EQ(b["time"], p["time"]);
    ASSERT_EQ(b["channels"].size(), p["channels"].size());
    for (const json& c : p["channels"]) {
      const json* other = channel(b, c["name"], c["path"]);
      ASSERT_NE(other, nullptr) << c["name"];
      for (std::size_t k = 0; k < c["value"].size(); ++k) {
        EXPECT_NEAR((*other)["value"][k].get<double>(), c["value"][k].get<double>(), 2e-7)
            << c["name"] << " " << c["path"];
      }
    }
  }
}

TEST(SampleComposition, TranslationsAreTheWeightedAverageOfTheLayersClips) {
  const testing::TempDir dir("sample_composition");
  const std::string glb = demo_file(dir);
  const auto composition = dir.write(
      "mix.json", R"({"layers": [{"animation": "walk", "weight": 0.75, "loop": "loop"},
                                  {"animation": "idle", "weight": 0.25, "rate": 0.5,
                                   "time_offset": 1.0, "loop": "loop"}]})");
  const SampleRun blended =
      sample(dir, quoted(glb) + " --composition " + quoted(composition.string()) + " --times 0.3");
  // The layers' own times: walk at 0.3, idle at 1.0 + 0.5 · 0.3 = 1.15.
  const SampleRun walk = sample(dir, quoted(glb) + " --animation walk --times 0.3");
  const SampleRun idle = sample(dir, quoted(glb) + " --animation idle --times 1.15");
  ASSERT_EQ(blended.exit_code, 0) << blended.error;
  const json* hips = channel(blended.out["samples"][0], "Hips", "translation");
  const json* walk_hips = channel(walk.out["samples"][0], "Hips", "translation");
  ASSERT_NE(hips, nullptr);
  ASSERT_NE(walk_hips, nullptr);
  const json* idle_hips = channel(idle.out["samples"][0], "Hips", "translation");
  for (std::size_t k = 0; k < 3; ++k) {
    // A joint idle does not animate contributes its rest translation (the rig's Hips rest: 0.95 m
    // up), as a sampled pose of idle would.
    const double rest[3] = {0.0, 0.95, 0.0};
    const double idle_value = idle_hips ? (*idle_hips)["value"][k].get<double>() : rest[k];
    EXPECT_NEAR((*hips)["value"][k].get<double>(),
                0.75 * (*walk_hips)["value"][k].get<double>() + 0.25 * idle_value, 1e-6);
  }
}

TEST(SampleComposition, BadCompositionsAreClearErrors) {
  const testing::TempDir dir("sample_composition");
  const std::string glb = demo_file(dir);
  const auto unknown = dir.write("jump.json", R"({"layers": [{"animation": "jump"}]})");
  SampleRun run = sample(dir, quoted(glb) + " --composition " + quoted(unknown.string()));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.error.find("layer 1: no animation 'jump'"), std::string::npos) << run.error;
  const auto neck = dir.write("neck.json",
                              R"({"layers": [{"animation": "walk", "mask": {"root": "Tail"}}]})");
  run = sample(dir, quoted(glb) + " --composition " + quoted(neck.string()));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.error.find("'Tail'"), std::string::npos) << run.error;
  run = sample(dir, quoted(glb) + " --animation walk --composition " + quoted(neck.string()));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.error.find("excludes"), std::string::npos) << run.error;
}

// The issue's example on the Fox: Survey added on the neck changes the neck and head only.
TEST(SampleComposition, TheFoxWalksRunsAndSurveysWithItsNeck) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const testing::TempDir dir("sample_composition");
  const std::string fox = (testing::shared_data_dir() / "gltf" / "Fox" / "Fox.glb").string();
  const auto two = dir.write("two.json", R"({"layers": [{"animation": "Walk", "weight": 0.7},
      {"animation": "Run", "weight": 0.3, "time_offset": 0.1, "rate": 1.0, "loop": "loop"}]})");
  const auto three = dir.write("three.json", R"({"layers": [{"animation": "Walk", "weight": 0.7},
      {"animation": "Run", "weight": 0.3, "time_offset": 0.1, "rate": 1.0, "loop": "loop"},
      {"animation": "Survey", "mode": "additive", "weight": 0.5,
       "mask": {"root": "b_Neck_04"}}]})");
  const SampleRun a = sample(dir, quoted(fox) + " --composition " + quoted(two.string()) +
                                " --times 0.25,0.6 --loop loop");
  const SampleRun b = sample(dir, quoted(fox) + " --composition " + quoted(three.string()) +
                                " --times 0.25,0.6 --loop loop");
  ASSERT_EQ(a.exit_code, 0) << a.error;
  ASSERT_EQ(b.exit_code, 0) << b.error;
  int changed = 0;
  for (std::size_t i = 0; i < 2; ++i) {
    for (const json& c : b.out["samples"][i]["channels"]) {
      const json* before = channel(a.out["samples"][i], c["name"], c["path"]);
      const std::string name = c["name"];
      const bool in_neck = name.find("Neck") != std::string::npos ||
                           name.find("Head") != std::string::npos ||
                           name.find("Ear") != std::string::npos ||
                           name.find("Jaw") != std::string::npos ||
                           name.find("Eye") != std::string::npos ||
                           name.find("Nose") != std::string::npos;
      if (before == nullptr) continue;  // a channel only Survey animates
      if (c["value"] != (*before)["value"]) {
        ++changed;
        EXPECT_TRUE(in_neck) << name << " changed outside the neck mask";
      }
    }
  }
  EXPECT_GT(changed, 0);
}

}  // namespace
}  // namespace inbetween
