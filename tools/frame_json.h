// The JSON line of one frame, shared by `client watch --json` and `client replay --json` so a
// replayed recording diffs cleanly against a live stream:
//   {"clip": NAME, "sequence": N, "clip_time": T, "joints": [{"name": NAME,
//    "translation": [x,y,z], "rotation": [x,y,z,w], "scale": [x,y,z]}, …]}
// float32 values are printed by their shortest text ("0.1", not "0.10000000149011612").
#pragma once

#include <charconv>
#include <cstdlib>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "inbetween/math.h"

namespace inbetween::tools {

// The shortest text that reads back as f ("0.1" for 0.1f, "4" for 4.0f).
inline std::string float_text(float f) {
  char text[32];
  const auto written = std::to_chars(text, text + sizeof text, f);
  return std::string(text, written.ptr);
}

// The double whose shortest form is float_text(f), so nlohmann-json prints "0.1".
inline double tidy(float f) { return std::strtod(float_text(f).c_str(), nullptr); }

// name_of(k): the name of the frame's k-th joint.
template <class NameOf>
std::string frame_json_line(const std::string& clip, std::uint64_t sequence, double clip_time_s,
                            std::span<const Transform> local, NameOf name_of) {
  nlohmann::ordered_json joints = nlohmann::ordered_json::array();
  for (std::size_t k = 0; k < local.size(); ++k) {
    const Transform& t = local[k];
    nlohmann::ordered_json joint;
    joint["name"] = name_of(k);
    joint["translation"] = {tidy(t.translation.x), tidy(t.translation.y), tidy(t.translation.z)};
    joint["rotation"] = {tidy(t.rotation.x), tidy(t.rotation.y), tidy(t.rotation.z),
                         tidy(t.rotation.w)};
    joint["scale"] = {tidy(t.scale.x), tidy(t.scale.y), tidy(t.scale.z)};
    joints.push_back(std::move(joint));
  }
  nlohmann::ordered_json out;
  out["clip"] = clip;
  out["sequence"] = sequence;
  out["clip_time"] = clip_time_s;
  out["joints"] = std::move(joints);
  return out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

}  // namespace inbetween::tools
