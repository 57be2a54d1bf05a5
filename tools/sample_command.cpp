// `inbetween sample FILE [--animation NAME|INDEX] [--times T1,T2,…] [--loop clamp|loop|pingpong]
//                  [--bvh-scale S] [--allow-external-resources] [--composition FILE.json]
//                  [--root-motion [--root-joint NAME]]`
//
// Samples one animation of a glTF (.gltf/.glb) or BVH (.bvh) file with the scalar reference
// evaluator and prints one JSON object to stdout — the contract other tools rely on:
//   {"animation": NAME, "duration": SECONDS,
//    "samples": [{"time": T, "channels": [{"node": INDEX, "name": NODE_NAME,
//                 "path": "translation"|"rotation"|"scale"|"weights", "value": [numbers]}]}]}
// - One channel entry per animated channel, in the file's channel order; rotations are [x, y, z, w]
//   (glTF order); weights have one value per morph target. node is the glTF node index, or for a
//   BVH file the joint's index in file order (End Sites are not joints). A BVH file has one
//   animation, named after the file's stem; --bvh-scale multiplies its offsets and positions
//   (0.01: centimetres to metres). A glTF's external buffer files must lie inside its folder
//   unless --allow-external-resources (for trusted files only).
// - duration is the clip's time line length, [min(0, first key), last key], as glTF viewers use.
// - Times are seconds on the file's own time line, any real number (write negative ones as
//   --times=-1,0.5 or --times -1,0.5), printed back exactly as given. Each is mapped onto the clip
//   by --loop (default clamp: every channel holds its first/last key outside its range). Without
//   --times, 30 uniform times over the clip's time line, both ends included, rounded to float.
// - Values are float results printed in the shortest form that reads back as the same float.
// - --composition FILE.json samples a composition of the file's animations instead (layers with
//   weights, masks, additive layers and fades; see inbetween/blend/composition_json.h), blended by
//   the reference blend at each time, seconds on the composition's time line: one channel per
//   (node, path) any layer animates, in the order the layers first animate them. animation is the
//   composition file's stem, duration its first layer's clip duration; --loop is the loop mode
//   of every layer that names none.
// - --root-motion [--root-joint NAME] takes the motion root's ground motion out (see
//   inbetween/root_motion.h: X, Z and yaw about Y, in its parent's space): its channels print in
//   place, and each sample gets "root_motion": {"joint": NAME, "translation": [x, 0, z], "yaw":
//   RADIANS}, the motion since the previous time of the list in the facing at that time (zero for
//   the first), continuous across loops.
// Errors go to stderr with exit code 1, and then nothing is printed to stdout.
#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <span>
#include <string_view>
#include <vector>

#include "command_registry.h"
#include "inbetween/blend/composition_json.h"
#include "inbetween/blend/reference_blend.h"
#include "inbetween/loader/load_animation_file.h"
#include "inbetween/reference_evaluator.h"
#include "inbetween/root_motion.h"

namespace inbetween::tools {

namespace {

constexpr int kDefaultSampleCount = 30;

struct SampleArguments {
  std::string file;
  std::string animation;
  std::string times;
  bool times_given = false;  // --times was on the command line (an empty list is an error)
  std::string loop = "clamp";
  float bvh_scale = 1.0f;
  bool allow_external_resources = false;
  std::string composition;  // a composition file, instead of --animation
  bool root_motion = false;
  std::string root_joint;  // empty: motion_root's choice
};

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "inbetween sample: %s\n", message.c_str());
  throw CLI::RuntimeError(1);
}

// "T1,T2,…": every item a finite decimal number, surrounding spaces allowed.
Result<std::vector<double>> parse_times(std::string_view text) {
  std::vector<double> times;
  std::size_t start = 0;
  for (std::size_t item = 0;; ++item) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    std::string_view token = text.substr(start, comma - start);
    while (!token.empty() && token.front() == ' ') token.remove_prefix(1);
    while (!token.empty() && token.back() == ' ') token.remove_suffix(1);
    const std::string shown(token);
    if (!token.empty() && token.front() == '+') token.remove_prefix(1);
    double value = 0.0;
    const auto result = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty()) {
      return make_error("bad --times '", text, "': time ", item + 1, " is empty");
    }
    if (result.ec != std::errc() || result.ptr != token.data() + token.size() ||
        !std::isfinite(value)) {
      return make_error("bad --times '", text, "': time ", item + 1, " ('", shown,
                        "') is not a finite number");
    }
    times.push_back(value);
    if (comma == text.size()) break;
    start = comma + 1;
  }
  return times;
}

// The double whose shortest decimal form is the shortest decimal form of f, so that the JSON
// (printed by nlohmann-json with the shortest round-trip form of a double) shows "0.1" for 0.1f
// and still reads back as f.
double shortest_float(float f) {
  char text[32];
  const auto written = std::to_chars(text, text + sizeof text, f);
  double d = f;
  std::from_chars(text, written.ptr, d);
  return d;
}

// The default times: 30 uniform times over [start, end], rounded to float so that the printed
// time (shortest float form) is exactly the time sampled and the last one is the end.
std::vector<double> default_sample_times(double start, double end) {
  std::vector<double> times;
  for (int i = 0; i < kDefaultSampleCount; ++i) {
    const double t = i == kDefaultSampleCount - 1
                         ? end
                         : start + (end - start) * i / (kDefaultSampleCount - 1);
    times.push_back(static_cast<float>(t));
  }
  return times;
}

nlohmann::ordered_json json_numbers(std::span<const float> values) {
  nlohmann::ordered_json numbers = nlohmann::ordered_json::array();
  for (const float v : values) numbers.push_back(shortest_float(v));
  return numbers;
}

nlohmann::ordered_json channel_json(const Skeleton& skeleton, const ChannelTarget& target,
                                    nlohmann::ordered_json value) {
  nlohmann::ordered_json entry;
  entry["node"] = target.joint;
  entry["name"] = skeleton.joint_names()[std::size_t(target.joint)];
  entry["path"] = to_string(target.path);
  entry["value"] = std::move(value);
  return entry;
}

void print_samples(const std::string& animation, float duration,
                   nlohmann::ordered_json samples) {
  nlohmann::ordered_json out;
  out["animation"] = animation;
  out["duration"] = shortest_float(duration);
  out["samples"] = std::move(samples);
  // Names come from the file; replace invalid UTF-8 rather than fail after all the work.
  std::cout << out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) << '\n';
  std::cout.flush();
}

// `sample --composition`: the blended pose of the file's layers at each time.
void sample_composition(const SampleArguments& args, const Asset& asset, LoopMode default_loop,
                        std::vector<double> times) {
  Result<std::vector<blend::LayerSpec>> specs =
      blend::read_composition_file(args.composition, default_loop);
  if (!specs) fail(specs.error().message);
  Result<blend::Composition> composition = blend::resolve(*specs, asset);
  if (!composition) fail(args.composition + ": " + composition.error().message);
  const Clip& base = asset.clips[composition->layers.front().clip_index];
  const bool default_times = times.empty();
  if (default_times) times = default_sample_times(0.0, base.duration());

  // Every (node, path) any layer animates, first seen first.
  std::vector<ChannelTarget> targets;
  for (const blend::Layer& layer : composition->layers) {
    for (const Channel& channel : asset.clips[layer.clip_index].channels()) {
      bool seen = false;
      for (const ChannelTarget& t : targets) {
        seen = seen || (t.joint == channel.target.joint && t.path == channel.target.path &&
                        t.property == channel.target.property);
      }
      if (!seen) targets.push_back(channel.target);
    }
  }
  nlohmann::ordered_json samples = nlohmann::ordered_json::array();
  blend::ComposedPose pose;
  for (const double time_s : times) {
    blend::reference_sample_composition(*composition, asset, time_s, pose);
    nlohmann::ordered_json channels = nlohmann::ordered_json::array();
    for (const ChannelTarget& target : targets) {
      const Transform& local = pose.local[std::size_t(target.joint)];
      std::vector<float> value;
      switch (target.path) {
        case TargetPath::kTranslation:
          value = {local.translation.x, local.translation.y, local.translation.z};
          break;
        case TargetPath::kRotation:
          value = {local.rotation.x, local.rotation.y, local.rotation.z, local.rotation.w};
          break;
        case TargetPath::kScale:
          value = {local.scale.x, local.scale.y, local.scale.z};
          break;
        case TargetPath::kWeights:
        case TargetPath::kProperty:
          for (const blend::FloatTarget& f : pose.floats) {
            if (f.target.joint == target.joint && f.target.path == target.path &&
                f.target.property == target.property) {
              value = f.values;
            }
          }
          break;
      }
      channels.push_back(channel_json(asset.skeleton, target, json_numbers(value)));
    }
    nlohmann::ordered_json sample;
    sample["time"] = default_times ? shortest_float(static_cast<float>(time_s)) : time_s;
    sample["channels"] = std::move(channels);
    samples.push_back(std::move(sample));
  }
  print_samples(std::filesystem::path(args.composition).stem().string(), base.duration(),
                std::move(samples));
}

void run_sample(const SampleArguments& args) {
  Result<LoopMode> loop = parse_loop_mode(args.loop);
  if (!loop) fail(loop.error().message);

  std::vector<double> times;
  if (args.times_given) {
    Result<std::vector<double>> parsed = parse_times(args.times);
    if (!parsed) fail(parsed.error().message);
    times = std::move(*parsed);
  }

  loader::LoadOptions load_options;
  load_options.bvh.scale = args.bvh_scale;
  load_options.gltf.allow_external_resources = args.allow_external_resources;
  Result<Asset> asset = loader::load_animation_file(args.file, load_options);
  if (!asset) fail(asset.error().message);
  if (asset->clips.empty()) fail(args.file + " has no animations");
  if (!args.composition.empty()) {
    sample_composition(args, *asset, *loop, std::move(times));
    return;
  }
  std::size_t clip_index = 0;
  if (!args.animation.empty()) {
    Result<std::size_t> found = find_clip(*asset, args.animation);
    if (!found) fail(found.error().message);
    clip_index = *found;
  }
  const Clip& clip = asset->clips[clip_index];
  const Skeleton& skeleton = asset->skeleton;

  const bool default_times = times.empty();
  if (default_times) times = default_sample_times(clip.start_time(), clip.end_time());

  // --root-motion: the root's channels in place, its ground motion as a delta per sample.
  std::optional<RootMotion> root_motion;
  std::int32_t root = -1;
  if (args.root_motion) {
    Result<std::int32_t> found = motion_root(clip, skeleton, args.root_joint);
    if (!found) fail("--root-motion: " + found.error().message);
    root = *found;
    root_motion.emplace(clip, skeleton, root);
  }

  nlohmann::ordered_json samples = nlohmann::ordered_json::array();
  std::vector<double> value;
  std::vector<float> rounded;
  for (std::size_t i = 0; i < times.size(); ++i) {
    const double time_s = times[i];
    const double clip_time = map_time(time_s, clip.start_time(), clip.duration(), *loop);
    // The root's sampled transform, when its channels are printed in place.
    Transform root_local = root >= 0 ? skeleton.rest_pose()[std::size_t(root)] : Transform{};
    if (root_motion) {
      for (const Channel& channel : clip.channels()) {
        if (channel.target.joint != root) continue;
        value.resize(std::size_t(channel.track.components()));
        reference::sample_track(channel.track, clip_time, value);
        if (channel.target.path == TargetPath::kTranslation) {
          root_local.translation = {float(value[0]), float(value[1]), float(value[2])};
        } else if (channel.target.path == TargetPath::kRotation) {
          root_local.rotation =
              glm::quat(float(value[3]), float(value[0]), float(value[1]), float(value[2]));
        }
      }
      root_local = root_motion->in_place(root_local);
    }
    nlohmann::ordered_json channels = nlohmann::ordered_json::array();
    for (const Channel& channel : clip.channels()) {
      value.resize(std::size_t(channel.track.components()));
      reference::sample_track(channel.track, clip_time, value);
      rounded.clear();
      for (const double v : value) rounded.push_back(static_cast<float>(v));
      if (channel.target.joint == root && channel.target.path == TargetPath::kTranslation) {
        rounded = {root_local.translation.x, root_local.translation.y, root_local.translation.z};
      } else if (channel.target.joint == root && channel.target.path == TargetPath::kRotation) {
        rounded = {root_local.rotation.x, root_local.rotation.y, root_local.rotation.z,
                   root_local.rotation.w};
      }
      channels.push_back(channel_json(skeleton, channel.target, json_numbers(rounded)));
    }
    nlohmann::ordered_json sample;
    sample["time"] = default_times ? shortest_float(static_cast<float>(time_s)) : time_s;
    sample["channels"] = std::move(channels);
    if (root_motion) {
      const GroundFrame d =
          i == 0 ? GroundFrame{} : root_motion->delta(times[i - 1], time_s, *loop);
      nlohmann::ordered_json motion;
      motion["joint"] = skeleton.joint_names()[std::size_t(root)];
      motion["translation"] = json_numbers(std::vector<float>{
          float(d.position.x), float(d.position.y), float(d.position.z)});
      motion["yaw"] = shortest_float(float(d.yaw_rad));
      sample["root_motion"] = std::move(motion);
    }
    samples.push_back(std::move(sample));
  }
  print_samples(clip.name(), clip.duration(), std::move(samples));
}

const CommandRegistration kSampleRegistration([](CLI::App& app) {
  auto args = std::make_shared<SampleArguments>();
  CLI::App* command = app.add_subcommand(
      "sample",
      "Sample an animation of a glTF (.gltf/.glb) or BVH (.bvh) file and print it as JSON");
  command->add_option("FILE", args->file, "The .gltf, .glb or .bvh file")->required();
  command->add_option("--animation", args->animation,
                      "Animation name or index (default: the first)");
  CLI::Option* times =
      command->add_option("--times", args->times,
                          "Comma-separated times in seconds on the file's time line, e.g. "
                          "--times=-1,0.5 (default: 30 uniform times over the clip)");
  command->add_option("--loop", args->loop, "Time mapping: clamp (default), loop or pingpong");
  command->add_option("--bvh-scale", args->bvh_scale,
                      "BVH files: multiply offsets and positions by this (default 1; 0.01 turns "
                      "centimetres into metres)");
  command->add_flag("--allow-external-resources", args->allow_external_resources,
                    "glTF files: let buffer URIs name files outside the file's folder (trusted "
                    "files only)");
  command
      ->add_option("--composition", args->composition,
                   "Sample a composition of the file's animations, written as JSON (layers with "
                   "weights, masks, additive layers, fades) instead of one animation")
      ->excludes("--animation");
  command->add_flag("--root-motion", args->root_motion,
                    "Print the root's channels in place and its ground motion (X, Z, yaw) since "
                    "the previous time as root_motion in each sample")
      ->excludes("--composition");
  command->add_option("--root-joint", args->root_joint,
                      "The joint whose motion --root-motion takes out (default: the highest "
                      "joint the animation translates)");
  command->callback([args, times] {
    args->times_given = times->count() > 0;
    run_sample(*args);
  });
});

}  // namespace

}  // namespace inbetween::tools
