// How `client watch` and `client replay` print a frame: both go through FramePrinter, so a
// replayed recording prints exactly what watching the same stream printed, and the two diff.
//
// JSON (--json), one object per line, keys in this order:
//   {"clip": NAME, "sequence": N, "clip_time": T, "joints": [JOINT, …], "tick": N,
//    "time_ns": N, "floats": {NAME: VALUE, …}}
// JOINT is {"name": NAME, "translation": [x,y,z], "rotation": [x,y,z,w], "scale": [x,y,z]} in
// local space, and {"name": NAME, "matrix": [c0, c1, c2, c3]} in model space (the protocol's
// Affine: four columns of three, c3 the joint's position). tick and time_ns are PoseFrame's (the
// tick, and the server's monotonic clock at its instant, in nanoseconds); floats names each
// morph weight and float property by Subscribed.float_names ({} when the clip has none).
// float32 values are printed by their shortest text ("0.1", not "0.10000000149011612").
// (1.5) A root-motion frame adds "root_motion": {"joint": NAME, "translation": [x, 0, z], "yaw":
// RADIANS, "position": [X, 0, Z], "heading": RADIANS} (the motion since the previous frame as
// `sample --root-motion` prints it, then the sum of every frame's), and a frame that crossed
// events adds "events": [{"name": NAME, "time": T, "layer": N}, …], both after "floats".
//
// Text, one line per frame:
//   CLIP  seq N  tick N  clip T s  J joints  JOINT t(x, y, z) r(x, y, z, w)  floats NAME=V …
// JOINT is the one that moved most since the previous line (the first joint on the first line),
// or every joint when the frame carries only some of the skeleton (`--joints`); in model space
// it shows p(x, y, z), the joint's position. "floats …" appears when the clip has any;
// "motion d(x, z) yaw Y  at (X, Z) heading H" with root motion; "events NAME@T …" when crossed.
#pragma once

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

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

// One frame to print, whatever it came from (a live Client frame or a recording). The spans are
// not owned and need only live for the call.
struct PrintedFrame {
  std::string_view clip;
  std::uint64_t sequence = 0;
  std::uint64_t tick = 0;
  std::int64_t time_ns = 0;  // the server's monotonic clock at the tick's instant
  double clip_time_s = 0.0;
  std::span<const std::string> joint_names;  // one per carried joint, in frame order
  std::size_t skeleton_joint_count = 0;      // more than joint_names.size(): a subset
  std::span<const Transform> local;          // local space: one per joint (else empty)
  std::span<const glm::mat4> model;          // model space: one per joint (else empty)
  std::span<const std::string> float_names;  // one per floats entry
  std::span<const float> floats;
  // (1.5) A root-motion frame's motion and root joint.
  struct Motion {
    std::string_view joint;
    glm::vec3 translation{0.0f};
    float yaw_rad = 0.0f;
    double position_x = 0.0, position_z = 0.0, heading_rad = 0.0;
  };
  std::optional<Motion> root_motion;
  // (1.5) Events crossed since the previous frame.
  struct Event {
    std::string_view name;
    double time_s = 0.0;
    unsigned layer = 0;
  };
  std::span<const Event> events;
};

namespace detail {

// How far joint k moved between two frames, in one rough figure: the rotation's angle in
// radians plus the translation's and the scale's change in scene units (local space), or the
// change of the matrix's four columns (model space). Good enough to pick the joint to show.
inline float local_change(const Transform& a, const Transform& b) {
  const float dot = std::min(1.0f, std::abs(glm::dot(a.rotation, b.rotation)));
  return 2.0f * std::acos(dot) + glm::length(a.translation - b.translation) +
         glm::length(a.scale - b.scale);
}

inline float model_change(const glm::mat4& a, const glm::mat4& b) {
  float change = 0.0f;
  for (int c = 0; c < 4; ++c) change += glm::length(glm::vec3(a[c]) - glm::vec3(b[c]));
  return change;
}

// The index of the element of now that differs most from its counterpart in before (0 when
// before is not the same size, as on the first frame).
template <class T, class Change>
std::size_t most_changed(std::span<const T> now, const std::vector<T>& before, Change change) {
  std::size_t best = 0;
  if (before.size() != now.size()) return best;
  float most = -1.0f;
  for (std::size_t k = 0; k < now.size(); ++k) {
    const float c = change(now[k], before[k]);
    if (c > most) {
      most = c;
      best = k;
    }
  }
  return best;
}

inline nlohmann::ordered_json triple(const glm::vec3& v) {
  return {tidy(v.x), tidy(v.y), tidy(v.z)};
}

}  // namespace detail

// The JSON line of one frame (the format above), without the newline.
inline std::string frame_json_line(const PrintedFrame& f) {
  nlohmann::ordered_json joints = nlohmann::ordered_json::array();
  for (std::size_t k = 0; k < f.joint_names.size(); ++k) {
    nlohmann::ordered_json joint;
    joint["name"] = f.joint_names[k];
    if (k < f.local.size()) {
      const Transform& t = f.local[k];
      joint["translation"] = detail::triple(t.translation);
      joint["rotation"] = {tidy(t.rotation.x), tidy(t.rotation.y), tidy(t.rotation.z),
                           tidy(t.rotation.w)};
      joint["scale"] = detail::triple(t.scale);
    } else if (k < f.model.size()) {
      const glm::mat4& m = f.model[k];
      joint["matrix"] = {detail::triple(m[0]), detail::triple(m[1]), detail::triple(m[2]),
                         detail::triple(m[3])};
    }
    joints.push_back(std::move(joint));
  }
  nlohmann::ordered_json floats = nlohmann::ordered_json::object();
  for (std::size_t k = 0; k < f.floats.size() && k < f.float_names.size(); ++k) {
    floats[f.float_names[k]] = tidy(f.floats[k]);
  }
  nlohmann::ordered_json out;
  out["clip"] = f.clip;
  out["sequence"] = f.sequence;
  out["clip_time"] = f.clip_time_s;
  out["joints"] = std::move(joints);
  out["tick"] = f.tick;
  out["time_ns"] = f.time_ns;
  out["floats"] = std::move(floats);
  if (f.root_motion) {
    const PrintedFrame::Motion& m = *f.root_motion;
    nlohmann::ordered_json motion;
    motion["joint"] = m.joint;
    motion["translation"] = detail::triple(m.translation);
    motion["yaw"] = tidy(m.yaw_rad);
    motion["position"] = {m.position_x, 0.0, m.position_z};
    motion["heading"] = m.heading_rad;
    out["root_motion"] = std::move(motion);
  }
  if (!f.events.empty()) {
    nlohmann::ordered_json events = nlohmann::ordered_json::array();
    for (const PrintedFrame::Event& e : f.events) {
      events.push_back({{"name", e.name}, {"time", e.time_s}, {"layer", e.layer}});
    }
    out["events"] = std::move(events);
  }
  return out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

// Prints frames of one stream in order, as JSON or text. Text remembers the previous frame to
// find the joint that moved most, so one printer serves one stream from its first frame on.
class FramePrinter {
 public:
  explicit FramePrinter(bool json) : json_(json) {}

  // The line for f, without the newline.
  std::string line(const PrintedFrame& f) {
    if (json_) return frame_json_line(f);
    char buffer[256];
    std::snprintf(buffer, sizeof buffer, "%.*s  seq %llu  tick %llu  clip %.3f s  %zu joints",
                  int(f.clip.size()), f.clip.data(), static_cast<unsigned long long>(f.sequence),
                  static_cast<unsigned long long>(f.tick), f.clip_time_s, f.joint_names.size());
    std::string text = buffer;
    const bool subset = f.joint_names.size() < f.skeleton_joint_count;
    std::size_t first = 0, last = 0;  // the joints to show: [first, last)
    if (!f.local.empty()) {
      first = subset ? 0 : detail::most_changed(f.local, previous_local_, detail::local_change);
      last = subset ? f.local.size() : first + 1;
    } else if (!f.model.empty()) {
      first = subset ? 0 : detail::most_changed(f.model, previous_model_, detail::model_change);
      last = subset ? f.model.size() : first + 1;
    }
    for (std::size_t k = first; k < last && k < f.joint_names.size(); ++k) {
      if (!f.local.empty()) {
        const Transform& t = f.local[k];
        std::snprintf(buffer, sizeof buffer, " t(%.3f, %.3f, %.3f) r(%.3f, %.3f, %.3f, %.3f)",
                      t.translation.x, t.translation.y, t.translation.z, t.rotation.x, t.rotation.y,
                      t.rotation.z, t.rotation.w);
      } else {
        const glm::vec4& p = f.model[k][3];
        std::snprintf(buffer, sizeof buffer, " p(%.3f, %.3f, %.3f)", p.x, p.y, p.z);
      }
      text += "  " + f.joint_names[k] + buffer;
    }
    if (!f.floats.empty()) {
      text += "  floats";
      for (std::size_t k = 0; k < f.floats.size() && k < f.float_names.size(); ++k) {
        std::snprintf(buffer, sizeof buffer, "=%.3f", f.floats[k]);
        text += " " + f.float_names[k] + buffer;
      }
    }
    if (f.root_motion) {
      const PrintedFrame::Motion& m = *f.root_motion;
      std::snprintf(buffer, sizeof buffer, "  motion d(%.4f, %.4f) yaw %.4f  at (%.3f, %.3f) heading %.3f",
                    m.translation.x, m.translation.z, m.yaw_rad, m.position_x, m.position_z,
                    m.heading_rad);
      text += buffer;
    }
    if (!f.events.empty()) {
      text += "  events";
      for (const PrintedFrame::Event& e : f.events) {
        std::snprintf(buffer, sizeof buffer, "@%.3f", e.time_s);
        text += " " + std::string(e.name) + buffer;
      }
    }
    previous_local_.assign(f.local.begin(), f.local.end());
    previous_model_.assign(f.model.begin(), f.model.end());
    return text;
  }

 private:
  bool json_;
  std::vector<Transform> previous_local_;
  std::vector<glm::mat4> previous_model_;
};

}  // namespace inbetween::tools
