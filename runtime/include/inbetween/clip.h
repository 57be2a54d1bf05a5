// A clip: a name, a time line and channels. A channel binds a track to a target: a joint's
// translation, rotation or scale, its morph weights, or a named float property.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "inbetween/result.h"
#include "inbetween/track.h"

namespace inbetween {

enum class TargetPath : std::uint8_t { kTranslation, kRotation, kScale, kWeights, kProperty };
const char* to_string(TargetPath path);  // glTF names: "translation", …, "weights", "property"

struct ChannelTarget {
  std::int32_t joint = 0;  // index into the skeleton
  TargetPath path = TargetPath::kTranslation;
  std::string property;  // kProperty only: for example "material.emissive_strength"
};

struct Channel {
  ChannelTarget target;
  Track track;
  // Set by Clip::make: where this channel's floats start in a pose's float array (kWeights and
  // kProperty channels only; −1 for transform channels).
  std::int32_t float_offset = -1;
};

// How a time outside the clip maps onto it.
// - kClamp: hold the first/last pose (each channel holds its own first/last key).
// - kLoop: wrap around, so end + x plays like start + x.
// - kPingPong: play forward, then backward, then forward…
enum class LoopMode : std::uint8_t { kClamp, kLoop, kPingPong };
const char* to_string(LoopMode mode);
Result<LoopMode> parse_loop_mode(std::string_view text);  // "clamp", "loop", "pingpong"

class Clip {
 public:
  Clip() = default;

  // Validates every channel against the skeleton size: joint in range, a value type that fits the
  // path (translation/scale vec3, rotation quat, weights float array, property one float), no two
  // channels on the same target. The time line is [min(0, first key), last key]: glTF viewers play
  // a clip from 0 even when its first key is later.
  static Result<Clip> make(std::string name, std::vector<Channel> channels,
                           std::size_t joint_count);

  const std::string& name() const { return name_; }
  std::span<const Channel> channels() const { return channels_; }
  float start_time() const { return start_s_; }
  float end_time() const { return end_s_; }
  float duration() const { return end_s_ - start_s_; }
  // Floats of morph weights and properties in a pose of this clip.
  std::size_t float_count() const { return float_count_; }

 private:
  std::string name_;
  std::vector<Channel> channels_;
  float start_s_ = 0.0f;
  float end_s_ = 0.0f;
  std::size_t float_count_ = 0;
};

// Maps a time in seconds (any finite value, negative too) onto the clip's time line
// [start, start + duration] by mode. A clip of zero duration maps everything to start.
double map_time(double time_s, double start_s, double duration_s, LoopMode mode);

}  // namespace inbetween
