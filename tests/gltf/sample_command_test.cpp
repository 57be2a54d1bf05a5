// `inbetween sample` end to end: the built executable is run on real and generated files, and its
// stdout is parsed as JSON and checked against the format of the contract and against three.js.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "gltf/gltf_test_support.h"
#include "support/shared_data.h"

namespace inbetween {
namespace {

using testing::Json;
using testing::TempDir;
using OrderedJson = nlohmann::ordered_json;

struct RunResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string shell_quote(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) {
    if (c == '\'') {
      quoted += "'\\''";
    } else {
      quoted += c;
    }
  }
  return quoted + "'";
}

std::string read_text(const std::filesystem::path& path) {
  const testing::Bytes bytes = testing::read_bytes(path);
  return std::string(bytes.begin(), bytes.end());
}

// Runs `inbetween sample ARGS…` and captures its exit code, stdout and stderr.
RunResult run_sample(const std::vector<std::string>& args) {
  static TempDir dir("sample_command");
  static int run = 0;
  const auto out = dir.path() / ("out" + std::to_string(run));
  const auto err = dir.path() / ("err" + std::to_string(run++));
  std::string command =
      shell_quote(std::string(INBETWEEN_BINARY_DIR) + "/tools/inbetween") + " sample";
  for (const std::string& arg : args) command += " " + shell_quote(arg);
  command += " >" + shell_quote(out.string()) + " 2>" + shell_quote(err.string());
  const int status = std::system(command.c_str());
  RunResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.out = read_text(out);
  result.err = read_text(err);
  return result;
}

std::string interpolation_test() {
  return (testing::shared_data_dir() / "gltf" / "InterpolationTest" / "InterpolationTest.glb")
      .string();
}

std::string join_times(const std::vector<double>& times) {
  std::string text;
  for (const double t : times) {
    char buffer[32];
    const auto end = std::to_chars(buffer, buffer + sizeof buffer, t).ptr;
    if (!text.empty()) text += ",";
    text.append(buffer, end);
  }
  return text;
}

std::vector<std::string> keys_of(const OrderedJson& object) {
  std::vector<std::string> keys;
  for (auto it = object.begin(); it != object.end(); ++it) keys.push_back(it.key());
  return keys;
}

// The exact shape of the contract: key names and order, types, one entry per channel.
void expect_contract_shape(const OrderedJson& out, std::size_t samples, std::size_t channels) {
  EXPECT_EQ(keys_of(out), (std::vector<std::string>{"animation", "duration", "samples"}));
  EXPECT_TRUE(out["animation"].is_string());
  EXPECT_TRUE(out["duration"].is_number());
  ASSERT_TRUE(out["samples"].is_array());
  ASSERT_EQ(out["samples"].size(), samples);
  for (const OrderedJson& sample : out["samples"]) {
    EXPECT_EQ(keys_of(sample), (std::vector<std::string>{"time", "channels"}));
    EXPECT_TRUE(sample["time"].is_number());
    ASSERT_EQ(sample["channels"].size(), channels);
    for (const OrderedJson& channel : sample["channels"]) {
      EXPECT_EQ(keys_of(channel), (std::vector<std::string>{"node", "name", "path", "value"}));
      EXPECT_TRUE(channel["node"].is_number_integer());
      EXPECT_TRUE(channel["name"].is_string());
      const std::string path = channel["path"];
      EXPECT_TRUE(path == "translation" || path == "rotation" || path == "scale" ||
                  path == "weights")
          << path;
      ASSERT_TRUE(channel["value"].is_array());
      const std::size_t n = channel["value"].size();
      if (path == "rotation") {
        EXPECT_EQ(n, 4u);
      } else if (path == "translation" || path == "scale") {
        EXPECT_EQ(n, 3u);
      }
    }
  }
}

double rotation_aware_error(const Json& actual, const Json& expected, bool rotation) {
  double error = 0.0, flipped = 0.0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    error = std::max(error, std::abs(actual[i].get<double>() - expected[i].get<double>()));
    flipped = std::max(flipped, std::abs(actual[i].get<double>() + expected[i].get<double>()));
  }
  return rotation ? std::min(error, flipped) : error;
}

TEST(SampleCommand, EveryInterpolationTestClipEqualsThreeJs) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const Json oracle = Json::parse(testing::read_bytes(
      testing::shared_data_dir() / "oracle-expected" / "InterpolationTest.all.json"));
  for (const Json& animation : oracle["animations"]) {
    const std::string name = animation["name"];
    SCOPED_TRACE(name);
    const std::vector<double> times = animation["times"];
    const RunResult run =
        run_sample({interpolation_test(), "--animation", name, "--times=" + join_times(times)});
    ASSERT_EQ(run.exit_code, 0) << run.err;
    const OrderedJson out = OrderedJson::parse(run.out);
    expect_contract_shape(out, times.size(), animation["channels"].size());
    EXPECT_EQ(out["animation"], name);
    EXPECT_NEAR(out["duration"].get<double>(), animation["duration"].get<double>(), 1e-6);
    for (std::size_t k = 0; k < times.size(); ++k) {
      const OrderedJson& sample = out["samples"][k];
      EXPECT_EQ(sample["time"].get<double>(), times[k]);  // exactly the time asked for
      for (std::size_t c = 0; c < animation["channels"].size(); ++c) {
        const Json& expected = animation["channels"][c];
        const OrderedJson& channel = sample["channels"][c];
        EXPECT_EQ(channel["node"], expected["node"]);
        EXPECT_EQ(channel["path"], expected["path"]);
        const Json actual = Json::parse(channel["value"].dump());
        EXPECT_LE(
            rotation_aware_error(actual, expected["values"][k], expected["path"] == "rotation"),
            1e-5)
            << "t = " << times[k];
      }
    }
  }
}

TEST(SampleCommand, NegativeTimesInBothSpellings) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  for (const std::vector<std::string>& spelling : {std::vector<std::string>{"--times=-1,0.5"},
                                                   std::vector<std::string>{"--times", "-1,0.5"}}) {
    std::vector<std::string> args = {interpolation_test(), "--animation", "Linear Translation"};
    args.insert(args.end(), spelling.begin(), spelling.end());
    const RunResult run = run_sample(args);
    ASSERT_EQ(run.exit_code, 0) << run.err;
    const OrderedJson out = OrderedJson::parse(run.out);
    expect_contract_shape(out, 2, 1);
    EXPECT_EQ(out["samples"][0]["time"].get<double>(), -1.0);
    EXPECT_EQ(out["samples"][1]["time"].get<double>(), 0.5);
    // Before the clip, clamp holds the first key (Linear Translation starts at 0 s).
    const RunResult at_zero =
        run_sample({interpolation_test(), "--animation", "Linear Translation", "--times=0"});
    ASSERT_EQ(at_zero.exit_code, 0) << at_zero.err;
    EXPECT_EQ(out["samples"][0]["channels"][0]["value"],
              OrderedJson::parse(at_zero.out)["samples"][0]["channels"][0]["value"]);
  }
}

TEST(SampleCommand, DefaultsAreTheFirstAnimationAndThirtyUniformTimes) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const RunResult run = run_sample({interpolation_test()});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const OrderedJson out = OrderedJson::parse(run.out);
  expect_contract_shape(out, 30, 1);
  EXPECT_EQ(out["animation"], "Step Scale");
  const double duration = out["duration"];
  for (std::size_t i = 0; i < 30; ++i) {
    EXPECT_NEAR(out["samples"][i]["time"].get<double>(), duration * double(i) / 29.0, 1e-6);
  }
  EXPECT_EQ(out["samples"][29]["time"].get<double>(), out["duration"].get<double>());

  // By index and by name select the same clip.
  const RunResult by_index = run_sample({interpolation_test(), "--animation", "4"});
  const RunResult by_name =
      run_sample({interpolation_test(), "--animation", "CubicSpline Rotation"});
  ASSERT_EQ(by_index.exit_code, 0) << by_index.err;
  EXPECT_EQ(OrderedJson::parse(by_index.out)["animation"], "CubicSpline Rotation");
  EXPECT_EQ(by_index.out, by_name.out);
}

TEST(SampleCommand, LoopModes) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  // Linear Translation: keys from 0 to 1.6667 s, so its time line is [0, 1.6667].
  const std::string clip = "Linear Translation";
  auto value_at = [&](const std::string& times, const std::string& loop, std::size_t index) {
    const RunResult run =
        run_sample({interpolation_test(), "--animation", clip, "--times=" + times, "--loop", loop});
    EXPECT_EQ(run.exit_code, 0) << run.err;
    const OrderedJson out = OrderedJson::parse(run.out);
    return Json::parse(out["samples"][index]["channels"][0]["value"].dump());
  };
  const RunResult info = run_sample({interpolation_test(), "--animation", clip, "--times=0"});
  const double end = OrderedJson::parse(info.out)["duration"];
  const std::string after = join_times({end + 0.25, 0.25, end - 0.25});
  const Json loop_after = value_at(after, "loop", 0);
  EXPECT_LE(rotation_aware_error(loop_after, value_at(after, "loop", 1), false), 1e-5);
  const Json pingpong_after = value_at(after, "pingpong", 0);
  EXPECT_LE(rotation_aware_error(pingpong_after, value_at(after, "pingpong", 2), false), 1e-5);
  const Json clamp_after = value_at(after, "clamp", 0);
  EXPECT_LE(rotation_aware_error(clamp_after, value_at(join_times({end}), "clamp", 0), false),
            1e-5);
}

// Numbers are printed in the shortest form that reads back as the same float: 0.1f prints as 0.1,
// not 0.10000000149011612.
TEST(SampleCommand, ValuesArePrintedAsShortestFloats) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const RunResult run = run_sample({interpolation_test(), "--animation", "CubicSpline Rotation"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const OrderedJson out = OrderedJson::parse(run.out);
  std::size_t checked = 0;
  for (const OrderedJson& sample : out["samples"]) {
    for (const OrderedJson& v : sample["channels"][0]["value"]) {
      const double printed = v.get<double>();
      const float f = static_cast<float>(printed);
      char text[32];
      const auto end = std::to_chars(text, text + sizeof text, f).ptr;
      double shortest = 0.0;
      std::from_chars(text, end, shortest);
      EXPECT_EQ(printed, shortest) << std::string(text, end);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 30u * 4u);
}

TEST(SampleCommand, GeneratedFileWithWeights) {
  // A generated file needs no shared data: one node with a 2-target mesh and a weights channel.
  testing::GltfBuilder b;
  const int input = b.add_floats({1, 3}, "SCALAR");
  const int output = b.add_floats({0, 1, 1, 0}, "SCALAR");
  b.document["nodes"] = Json::array({{{"name", "face"}, {"mesh", 0}}});
  b.document["meshes"] = Json::array(
      {{{"primitives",
         Json::array({{{"attributes", Json::object()},
                       {"targets", Json::array({Json::object(), Json::object()})}}})}}});
  b.document["animations"] = Json::array(
      {{{"name", "Blink"},
        {"samplers", Json::array({{{"input", input}, {"output", output}}})},
        {"channels",
         Json::array({{{"sampler", 0}, {"target", {{"node", 0}, {"path", "weights"}}}}})}}});
  TempDir dir("sample_command");
  const auto file = dir.write("Face.glb", b.glb());
  const RunResult run = run_sample({file.string(), "--times=-2,0,2,5"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const OrderedJson out = OrderedJson::parse(run.out);
  expect_contract_shape(out, 4, 1);
  EXPECT_EQ(out["animation"], "Blink");
  EXPECT_EQ(out["duration"].get<double>(), 3.0);  // time line [0, 3]: the clip starts at 0
  const OrderedJson& samples = out["samples"];
  EXPECT_EQ(samples[0]["channels"][0]["name"], "face");
  EXPECT_EQ(samples[0]["channels"][0]["node"], 0);
  EXPECT_EQ(samples[0]["channels"][0]["path"], "weights");
  // Held before the first key (1 s), halfway at 2 s, held after the last (3 s).
  EXPECT_EQ(samples[0]["channels"][0]["value"], OrderedJson::parse("[0.0, 1.0]"));
  EXPECT_EQ(samples[1]["channels"][0]["value"], OrderedJson::parse("[0.0, 1.0]"));
  EXPECT_EQ(samples[2]["channels"][0]["value"], OrderedJson::parse("[0.5, 0.5]"));
  EXPECT_EQ(samples[3]["channels"][0]["value"], OrderedJson::parse("[1.0, 0.0]"));
}

void expect_failure(const std::vector<std::string>& args, const std::string& piece) {
  const RunResult run = run_sample(args);
  EXPECT_NE(run.exit_code, 0);
  EXPECT_TRUE(run.out.empty()) << run.out;
  EXPECT_NE(run.err.find(piece), std::string::npos) << "stderr: " << run.err;
}

TEST(SampleCommand, ErrorsGoToStderrWithANonZeroExit) {
  TempDir dir("sample_command");
  testing::GltfBuilder b;
  const int input = b.add_floats({0, 1}, "SCALAR");
  const int output = b.add_floats({0, 0, 0, 1, 1, 1}, "VEC3");
  b.document["nodes"] = Json::array({Json::object()});
  b.document["animations"] = Json::array(
      {{{"samplers", Json::array({{{"input", input}, {"output", output}}})},
        {"channels",
         Json::array({{{"sampler", 0}, {"target", {{"node", 0}, {"path", "translation"}}}}})}}});
  const std::string good = dir.write("Good.glb", b.glb()).string();
  testing::Bytes truncated = b.glb();
  truncated.resize(truncated.size() / 2);
  const std::string broken = dir.write("Broken.glb", truncated).string();

  ASSERT_EQ(run_sample({good, "--times=0.5"}).exit_code, 0);
  expect_failure({(dir.path() / "missing.glb").string()}, "missing.glb: no such file");
  expect_failure({broken}, "Broken.glb: truncated GLB");
  expect_failure({good, "--animation", "Dance"}, "no animation 'Dance'");
  expect_failure({good, "--animation", "1"}, "no animation '1'");
  expect_failure({good, "--times=1,,x"}, "time 2 is empty");
  expect_failure({good, "--times=1,x"}, "time 2 ('x') is not a finite number");
  expect_failure({good, "--times=nan"}, "is not a finite number");
  expect_failure({good, "--times="}, "--times");
  expect_failure({good, "--loop", "bounce"}, "unknown loop mode 'bounce'");
  expect_failure({}, "FILE");
}

TEST(SampleCommand, ExternalBuffersOutsideTheFilesFolderNeedTheFlag) {
  // The buffer lives in a folder beside the glTF's, named by "../OTHER/data.bin".
  testing::GltfBuilder b;
  const int input = b.add_floats({0, 1}, "SCALAR");
  const int output = b.add_floats({0, 0, 0, 1, 2, 3}, "VEC3");
  b.document["nodes"] = Json::array({Json::object()});
  b.document["animations"] = Json::array(
      {{{"samplers", Json::array({{{"input", input}, {"output", output}}})},
        {"channels",
         Json::array({{{"sampler", 0}, {"target", {{"node", 0}, {"path", "translation"}}}}})}}});
  TempDir library("sample_command");
  TempDir outside("sample_command_outside");
  outside.write("data.bin", b.bin);
  const std::string uri = "../" + outside.path().filename().string() + "/data.bin";
  b.document["buffers"] = Json::array({{{"byteLength", b.bin.size()}, {"uri", uri}}});
  const std::string file = library.write("Scene.gltf", b.document.dump()).string();
  expect_failure({file}, "Scene.gltf: buffer 0: uri '" + uri + "' resolves to");
  const RunResult run = run_sample({file, "--times=1", "--allow-external-resources"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(OrderedJson::parse(run.out)["samples"][0]["channels"][0]["value"],
            OrderedJson::parse("[1.0, 2.0, 3.0]"));
}

}  // namespace
}  // namespace inbetween
