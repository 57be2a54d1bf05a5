#include "inbetween/blend/composition_json.h"

#include <gtest/gtest.h>

#include "support/temp_dir.h"

namespace inbetween::blend {
namespace {

TEST(CompositionJson, ReadsTheIssuesExample) {
  Result<std::vector<LayerSpec>> layers = parse_composition_json(
      R"({"layers": [{"animation": "Walk", "weight": 0.7},
                     {"animation": "Run", "weight": 0.3, "time_offset": 0.1, "rate": 1.0,
                      "loop": "loop"},
                     {"animation": "Survey", "mode": "additive", "weight": 0.5,
                      "mask": {"root": "b_Neck_04"}},
                     {"animation": 2, "mask": {"joints": {"a": 0.25, "b": 1}},
                      "fade": {"start": 1, "duration": 0.5, "from": 1, "to": 0,
                               "curve": "smoothstep"}}]})",
      LoopMode::kPingPong);
  ASSERT_TRUE(layers.ok()) << layers.error().message;
  ASSERT_EQ(layers->size(), 4u);
  const auto& l = *layers;
  EXPECT_EQ(l[0].animation, "Walk");
  EXPECT_EQ(l[0].weight, 0.7f);
  EXPECT_EQ(l[0].loop, LoopMode::kPingPong);  // the caller's default
  EXPECT_EQ(l[1].time_offset_s, 0.1);
  EXPECT_EQ(l[1].loop, LoopMode::kLoop);
  EXPECT_EQ(l[2].mode, BlendMode::kAdditive);
  EXPECT_EQ(l[2].mask_root, "b_Neck_04");
  EXPECT_EQ(l[3].animation, "2");
  ASSERT_TRUE(l[3].mask_joints.has_value());
  EXPECT_EQ(l[3].mask_joints->size(), 2u);
  ASSERT_TRUE(l[3].fade.has_value());
  EXPECT_EQ(l[3].fade->curve, FadeCurve::kSmoothstep);
  EXPECT_EQ(l[3].fade->from, 1.0f);
  EXPECT_EQ(l[3].fade->to, 0.0f);
  EXPECT_EQ(l[3].fade->duration_s, 0.5);
}

TEST(CompositionJson, ErrorsNameTheLayerAndTheKey) {
  auto error_of = [](const char* text) {
    Result<std::vector<LayerSpec>> r = parse_composition_json(text, LoopMode::kClamp);
    return r.ok() ? std::string("(no error)") : r.error().message;
  };
  EXPECT_EQ(error_of("{"), "not valid JSON");
  EXPECT_EQ(error_of("[]"), "a composition must be a JSON object");
  EXPECT_EQ(error_of(R"({"layers": []})"), "\"layers\" is empty: a composition needs a layer");
  EXPECT_EQ(error_of(R"({"layer": []})"), "unknown key \"layer\" in the composition");
  EXPECT_EQ(error_of(R"({"layers": [{"weight": 1}]})"), "layer 1: \"animation\" is missing");
  EXPECT_EQ(error_of(R"({"layers": [{"animation": "a"}, {"animation": "b", "wieght": 1}]})"),
            "layer 2: unknown key \"wieght\" in a layer");
  EXPECT_EQ(error_of(R"({"layers": [{"animation": "a", "weight": "heavy"}]})"),
            "layer 1: \"weight\" must be a number");
  EXPECT_EQ(error_of(R"({"layers": [{"animation": "a", "loop": "forever"}]})").rfind("layer 1: ", 0),
            0u);
  EXPECT_EQ(error_of(R"({"layers": [{"animation": "a", "mode": "multiply"}]})"),
            "layer 1: unknown blend mode 'multiply' (expected override or additive)");
  EXPECT_EQ(error_of(R"({"layers": [{"animation": "a", "mask": {"bone": "x"}}]})"),
            "layer 1: unknown key \"bone\" in mask");
  EXPECT_EQ(error_of(R"({"layers": [{"animation": "a", "fade": {"curve": "cubic"}}]})"),
            "layer 1: unknown fade curve 'cubic' (expected linear or smoothstep)");
}

TEST(CompositionJson, FilesAreNamedInErrorsAndBoundedInSize) {
  const testing::TempDir dir("composition_json");
  EXPECT_NE(read_composition_file(dir.path() / "missing.json", LoopMode::kClamp)
                .error()
                .message.find("missing.json"),
            std::string::npos);
  const auto bad = dir.write("bad.json", "{\"layers\": 3}");
  EXPECT_EQ(read_composition_file(bad, LoopMode::kClamp).error().message,
            bad.string() + ": \"layers\" must be an array of layers");
  const auto big = dir.write("big.json", std::string((1 << 20) + 1, ' '));
  EXPECT_NE(read_composition_file(big, LoopMode::kClamp).error().message.find("1 MiB"),
            std::string::npos);
}

}  // namespace
}  // namespace inbetween::blend
