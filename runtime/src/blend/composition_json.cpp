#include "inbetween/blend/composition_json.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace inbetween::blend {

namespace {

using Json = nlohmann::json;

constexpr std::uintmax_t kMaxFileBytes = 1 << 20;

Result<double> number(const Json& value, const char* key) {
  if (!value.is_number()) return make_error("\"", key, "\" must be a number");
  const double d = value.get<double>();
  if (!std::isfinite(d)) return make_error("\"", key, "\" must be finite");
  return d;
}

Result<std::string> text(const Json& value, const char* key) {
  if (!value.is_string()) return make_error("\"", key, "\" must be a string");
  return value.get<std::string>();
}

Status unknown_keys(const Json& object, std::initializer_list<std::string_view> known,
                    const char* what) {
  for (const auto& [key, value] : object.items()) {
    bool found = false;
    for (const std::string_view k : known) found = found || key == k;
    if (!found) return make_error("unknown key \"", key, "\" in ", what);
  }
  return {};
}

Result<Fade> parse_fade(const Json& json) {
  if (!json.is_object()) return make_error("\"fade\" must be an object");
  if (Status s = unknown_keys(json, {"start", "duration", "from", "to", "curve"}, "fade"); !s) {
    return s.error();
  }
  Fade fade;
  for (const auto& [key, value] : json.items()) {
    if (key == "curve") {
      Result<std::string> name = text(value, "curve");
      if (!name) return name.error();
      Result<FadeCurve> curve = parse_fade_curve(*name);
      if (!curve) return curve.error();
      fade.curve = *curve;
      continue;
    }
    Result<double> d = number(value, key.c_str());
    if (!d) return d.error();
    if (key == "start") fade.start_s = *d;
    if (key == "duration") fade.duration_s = *d;
    if (key == "from") fade.from = float(*d);
    if (key == "to") fade.to = float(*d);
  }
  return fade;
}

Status parse_mask(const Json& json, LayerSpec& layer) {
  if (!json.is_object()) return make_error("\"mask\" must be an object");
  if (Status s = unknown_keys(json, {"root", "joints"}, "mask"); !s) return s;
  if (json.contains("root")) {
    Result<std::string> root = text(json["root"], "root");
    if (!root) return root.error();
    layer.mask_root = *root;
  }
  if (json.contains("joints")) {
    const Json& joints = json["joints"];
    if (!joints.is_object()) return make_error("\"joints\" must map joint names to weights");
    std::vector<std::pair<std::string, float>> weights;
    for (const auto& [name, weight] : joints.items()) {
      Result<double> w = number(weight, name.c_str());
      if (!w) return w.error();
      weights.emplace_back(name, float(*w));
    }
    layer.mask_joints = std::move(weights);
  }
  return {};
}

Result<LayerSpec> parse_layer(const Json& json, LoopMode default_loop) {
  if (!json.is_object()) return make_error("a layer must be an object");
  if (Status s = unknown_keys(json,
                              {"animation", "weight", "time_offset", "rate", "loop", "mode",
                               "mask", "reference_time", "fade"},
                              "a layer");
      !s) {
    return s.error();
  }
  LayerSpec layer;
  layer.loop = default_loop;
  if (!json.contains("animation")) return make_error("\"animation\" is missing");
  for (const auto& [key, value] : json.items()) {
    if (key == "animation") {
      if (value.is_number_unsigned()) {
        layer.animation = std::to_string(value.get<std::uint64_t>());
      } else {
        Result<std::string> name = text(value, "animation");
        if (!name) return name.error();
        layer.animation = *name;
      }
    } else if (key == "loop" || key == "mode") {
      Result<std::string> name = text(value, key.c_str());
      if (!name) return name.error();
      if (key == "loop") {
        Result<LoopMode> loop = parse_loop_mode(*name);
        if (!loop) return loop.error();
        layer.loop = *loop;
      } else {
        Result<BlendMode> mode = parse_blend_mode(*name);
        if (!mode) return mode.error();
        layer.mode = *mode;
      }
    } else if (key == "mask") {
      if (Status s = parse_mask(value, layer); !s) return s.error();
    } else if (key == "fade") {
      Result<Fade> fade = parse_fade(value);
      if (!fade) return fade.error();
      layer.fade = *fade;
    } else {
      Result<double> d = number(value, key.c_str());
      if (!d) return d.error();
      if (key == "weight") layer.weight = float(*d);
      if (key == "time_offset") layer.time_offset_s = *d;
      if (key == "rate") layer.rate = float(*d);
      if (key == "reference_time") layer.reference_time_s = *d;
    }
  }
  return layer;
}

}  // namespace

Result<std::vector<LayerSpec>> parse_composition_json(std::string_view text_in,
                                                      LoopMode default_loop) {
  const Json json = Json::parse(text_in, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return make_error("not valid JSON");
  if (!json.is_object()) return make_error("a composition must be a JSON object");
  if (Status s = unknown_keys(json, {"layers"}, "the composition"); !s) return s.error();
  if (!json.contains("layers") || !json["layers"].is_array()) {
    return make_error("\"layers\" must be an array of layers");
  }
  std::vector<LayerSpec> layers;
  for (std::size_t i = 0; i < json["layers"].size(); ++i) {
    Result<LayerSpec> layer = parse_layer(json["layers"][i], default_loop);
    if (!layer) return make_error("layer ", i + 1, ": ", layer.error().message);
    layers.push_back(std::move(*layer));
  }
  if (layers.empty()) return make_error("\"layers\" is empty: a composition needs a layer");
  return layers;
}

Result<std::vector<LayerSpec>> read_composition_file(const std::filesystem::path& path,
                                                     LoopMode default_loop) {
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) return make_error(path.string(), ": ", ec.message());
  if (size > kMaxFileBytes) {
    return make_error(path.string(), ": ", size, " bytes, more than a composition's 1 MiB");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error(path.string(), ": cannot be read");
  std::ostringstream bytes;
  bytes << in.rdbuf();
  Result<std::vector<LayerSpec>> layers = parse_composition_json(bytes.str(), default_loop);
  if (!layers) return make_error(path.string(), ": ", layers.error().message);
  return layers;
}

}  // namespace inbetween::blend
