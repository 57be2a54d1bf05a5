#include "inbetween/clip.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <string>
#include <tuple>
#include <vector>

namespace inbetween {

const char* to_string(TargetPath path) {
  switch (path) {
    case TargetPath::kTranslation: return "translation";
    case TargetPath::kRotation: return "rotation";
    case TargetPath::kScale: return "scale";
    case TargetPath::kWeights: return "weights";
    case TargetPath::kProperty: return "property";
  }
  return "?";
}

const char* to_string(LoopMode mode) {
  switch (mode) {
    case LoopMode::kClamp: return "clamp";
    case LoopMode::kLoop: return "loop";
    case LoopMode::kPingPong: return "pingpong";
  }
  return "?";
}

Result<LoopMode> parse_loop_mode(std::string_view text) {
  if (text == "clamp") return LoopMode::kClamp;
  if (text == "loop") return LoopMode::kLoop;
  if (text == "pingpong") return LoopMode::kPingPong;
  return make_error("unknown loop mode '", text, "' (expected clamp, loop or pingpong)");
}

namespace {

Status check_channel(const Channel& channel, std::size_t index, std::size_t joint_count) {
  const ChannelTarget& target = channel.target;
  const Track& track = channel.track;
  if (target.joint < 0 || std::size_t(target.joint) >= joint_count) {
    return make_error("channel ", index, ": joint ", target.joint, " is out of range for ",
                      joint_count, " joints");
  }
  if (track.key_count() == 0) return make_error("channel ", index, ": the track has no keys");
  bool fits = false;
  switch (target.path) {
    case TargetPath::kTranslation:
    case TargetPath::kScale: fits = track.type() == ValueType::kVec3; break;
    case TargetPath::kRotation: fits = track.type() == ValueType::kQuat; break;
    case TargetPath::kWeights: fits = track.type() == ValueType::kFloat; break;
    case TargetPath::kProperty:
      fits = track.type() == ValueType::kFloat && track.components() == 1;
      if (target.property.empty()) {
        return make_error("channel ", index, ": a property channel needs a property name");
      }
      break;
  }
  if (!fits) {
    return make_error("channel ", index, ": a ", to_string(track.type()), " track with ",
                      track.components(), " components cannot drive ", to_string(target.path));
  }
  return {};
}

}  // namespace

Result<Clip> Clip::make(std::string name, std::vector<Channel> channels,
                        std::size_t joint_count) {
  Clip clip;
  float first = 0.0f;  // min(0, first key of any channel)
  float last = 0.0f;   // last key of any channel (0 for a clip without channels)
  std::size_t floats = 0;
  for (std::size_t i = 0; i < channels.size(); ++i) {
    Channel& channel = channels[i];
    if (Status s = check_channel(channel, i, joint_count); !s) {
      return make_error("clip '", name, "': ", s.error().message);
    }
    first = std::min(first, channel.track.start_time());
    last = i == 0 ? channel.track.end_time() : std::max(last, channel.track.end_time());
    channel.float_offset = -1;
    if (channel.target.path == TargetPath::kWeights ||
        channel.target.path == TargetPath::kProperty) {
      channel.float_offset = static_cast<std::int32_t>(floats);
      floats += channel.track.components();
    }
  }
  // Two channels on one target, found by sorting (a file may hold very many channels). The
  // property name only tells targets apart on property channels; elsewhere it is unused, and a
  // stray name must not hide a second channel on the same joint and path.
  std::vector<std::size_t> order(channels.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  auto key = [&](std::size_t i) {
    const ChannelTarget& t = channels[i].target;
    static const std::string kNone;
    return std::tie(t.joint, t.path, t.path == TargetPath::kProperty ? t.property : kNone);
  };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
  for (std::size_t k = 1; k < order.size(); ++k) {
    if (key(order[k - 1]) == key(order[k])) {
      const ChannelTarget& t = channels[order[k]].target;
      return make_error("clip '", name, "': channels ", order[k - 1], " and ", order[k],
                        " both drive joint ", t.joint, " ", to_string(t.path));
    }
  }
  clip.name_ = std::move(name);
  clip.channels_ = std::move(channels);
  clip.start_s_ = first;
  clip.end_s_ = last;
  clip.float_count_ = floats;
  return clip;
}

double map_time(double time_s, double start_s, double duration_s, LoopMode mode) {
  assert(std::isfinite(time_s));
  if (!(duration_s > 0.0)) return start_s;
  const double local = time_s - start_s;
  switch (mode) {
    case LoopMode::kClamp:
      return start_s + std::clamp(local, 0.0, duration_s);
    case LoopMode::kLoop: {
      double phase = std::fmod(local, duration_s);
      if (phase < 0.0) phase += duration_s;
      return start_s + phase;
    }
    case LoopMode::kPingPong: {
      double phase = std::fmod(local, 2.0 * duration_s);
      if (phase < 0.0) phase += 2.0 * duration_s;
      return start_s + (phase <= duration_s ? phase : 2.0 * duration_s - phase);
    }
  }
  return start_s;
}

}  // namespace inbetween
