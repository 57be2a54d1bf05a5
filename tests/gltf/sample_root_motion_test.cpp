// `inbetween sample --root-motion`, end to end on a generated file: a root that walks 1 m along +X
// per 1 s cycle and bobs 0.1 m, so every delta is computable by hand.
#include <gtest/gtest.h>

#include "gltf/gltf_test_support.h"
#include "support/run_command.h"

namespace inbetween {
namespace {

using testing::GltfBuilder;
using testing::Json;

std::string quoted(const std::string& text) { return "'" + text + "'"; }

std::string walker_file(const testing::TempDir& dir) {
  GltfBuilder b;
  const int times = b.add_floats({0, 0.5f, 1}, "SCALAR");
  const int values = b.add_floats({0, 1, 0, 0.5f, 1.1f, 0, 1, 1, 0}, "VEC3");
  b.document["nodes"] = Json::array({{{"name", "Hips"}, {"children", {1}}}, {{"name", "Leg"}}});
  b.document["animations"] = Json::array(
      {{{"name", "walk"},
        {"samplers", Json::array({{{"input", times}, {"output", values}}})},
        {"channels",
         Json::array({{{"sampler", 0}, {"target", {{"node", 0}, {"path", "translation"}}}}})}}});
  return dir.write("walker.gltf", b.gltf_text()).string();
}

Json run_sample(const testing::TempDir& dir, const std::string& args, int expected_exit = 0) {
  const std::string tool = std::string(INBETWEEN_BINARY_DIR) + "/tools/inbetween";
  const testing::CommandResult r = testing::run_command(
      quoted(tool) + " sample " + args + " 2>" + quoted((dir.path() / "err").string()));
  EXPECT_EQ(r.exit_code, expected_exit) << r.out;
  return r.exit_code == 0 ? Json::parse(r.out) : Json();
}

TEST(SampleRootMotion, RootChannelsPlayInPlaceAndTheMotionComesAsDeltas) {
  const testing::TempDir dir("sample_root_motion");
  const std::string file = walker_file(dir);
  const Json out =
      run_sample(dir, quoted(file) + " --root-motion --loop loop --times 0,0.5,1.25,1.5");
  ASSERT_EQ(out["samples"].size(), 4u);
  const double expected_dx[] = {0.0, 0.5, 0.75, 0.25};  // 0→0.5, 0.5→1.25 (wraps), 1.25→1.5
  const double expected_height[] = {1.0, 1.1, 1.05, 1.1};
  for (std::size_t i = 0; i < 4; ++i) {
    const Json& sample = out["samples"][i];
    const Json& motion = sample["root_motion"];
    EXPECT_EQ(motion["joint"], "Hips");
    EXPECT_NEAR(motion["translation"][0].get<double>(), expected_dx[i], 1e-6) << i;
    EXPECT_EQ(motion["translation"][1].get<double>(), 0.0);
    EXPECT_NEAR(motion["translation"][2].get<double>(), 0.0, 1e-7);
    EXPECT_NEAR(motion["yaw"].get<double>(), 0.0, 1e-7);
    // In place: X and Z stay at the start's, the bob stays in the pose.
    const Json& value = sample["channels"][0]["value"];
    EXPECT_EQ(value[0].get<double>(), 0.0);
    EXPECT_NEAR(value[1].get<double>(), expected_height[i], 1e-6);
    EXPECT_EQ(value[2].get<double>(), 0.0);
  }
  // Without the flag nothing changes: the root moves and there is no root_motion.
  const Json plain = run_sample(dir, quoted(file) + " --loop loop --times 0.5");
  EXPECT_NEAR(plain["samples"][0]["channels"][0]["value"][0].get<double>(), 0.5, 1e-6);
  EXPECT_FALSE(plain["samples"][0].contains("root_motion"));
}

TEST(SampleRootMotion, ARootThatIsNotThereIsAClearError) {
  const testing::TempDir dir("sample_root_motion");
  const std::string file = walker_file(dir);
  run_sample(dir, quoted(file) + " --root-motion --root-joint Tail", 1);
  const testing::CommandResult err = testing::run_command("cat " + quoted((dir.path() / "err").string()));
  EXPECT_NE(err.out.find("--root-motion: the skeleton has no joint 'Tail'"), std::string::npos)
      << err.out;
}

}  // namespace
}  // namespace inbetween
