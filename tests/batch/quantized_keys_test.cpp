// CompileOptions::quantize and the layout choices of issue 15, against the scalar reference
// evaluator on the float keys, on every SIMD target:
// - quantized keys: every rotation within 0.01° of the reference, every translation and scale
//   component within 1e-4 of its track component's range (plus float rounding), on seeded random
//   clips and on every real clip of the shared data;
// - float keys of the real clips (constant tracks folded into the rest pose, narrow blocks, small
//   groups joining a grid) to the usual tolerances;
// - key storage: float ≤ raw float keys, quantized ≤ float, and ≤ ozz-animation's raw figures of
//   the table for its six clips.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "batch_test_support.h"
#include "inbetween/gltf_import.h"
#include "random_clip.h"
#include "support/shared_data.h"

namespace inbetween::batch {
namespace {

using testing::compare_pose;
using testing::kScale;
using testing::Rng;

class QuantizedKeysTest : public testing::EveryTarget {};
INBETWEEN_EVERY_TARGET(QuantizedKeysTest);

constexpr double kMaxRotationDeg = 0.01;
constexpr double kMaxRangeFraction = 1e-4;

// The angle between two rotations, in degrees (q and −q are the same rotation).
double angle_deg(const glm::quat& a, const glm::quat& b) {
  glm::dvec4 p(a.x, a.y, a.z, a.w), q(b.x, b.y, b.z, b.w);
  p = glm::normalize(p), q = glm::normalize(q);
  if (glm::dot(p, q) < 0.0) q = -q;
  return 4.0 * std::atan2(glm::length(p - q), glm::length(p + q)) * 57.29577951308232;
}

// Per Transform float (joint · 10 + field): the range of that component over its track's keys.
std::map<std::size_t, double> component_ranges(const Clip& clip) {
  std::map<std::size_t, double> ranges;
  for (const Channel& channel : clip.channels()) {
    const TargetPath path = channel.target.path;
    if (path != TargetPath::kTranslation && path != TargetPath::kScale) continue;
    const Track& track = channel.track;
    const std::size_t field = path == TargetPath::kTranslation ? 0 : 7;
    for (int c = 0; c < 3; ++c) {
      double lo = 1e300, hi = -1e300;
      for (std::size_t k = 0; k < track.key_count(); ++k) {
        lo = std::min(lo, double(track.value(k)[std::size_t(c)]));
        hi = std::max(hi, double(track.value(k)[std::size_t(c)]));
      }
      ranges[std::size_t(channel.target.joint) * 10 + field + std::size_t(c)] = hi - lo;
    }
  }
  return ranges;
}

// Compares a pose sampled from quantized keys with the reference on the float keys: the bounds of
// CompileOptions::quantize. Returns the number of mismatches (the first few reported).
int compare_quantized(const Clip& clip, const Pose& reference, std::span<const Transform> local,
                      std::span<const float> floats, const std::string& where,
                      double* worst_deg = nullptr) {
  const std::map<std::size_t, double> ranges = component_ranges(clip);
  int failures = 0;
  for (std::size_t j = 0; j < reference.local.size(); ++j) {
    const double deg = angle_deg(local[j].rotation, reference.local[j].rotation);
    if (worst_deg != nullptr) *worst_deg = std::max(*worst_deg, deg);
    if (!(deg <= kMaxRotationDeg) && ++failures <= 3) {
      ADD_FAILURE() << where << ": rotation of joint " << j << " is " << deg << "° off";
    }
    const float* got = &local[j].translation.x;
    const float* want = &reference.local[j].translation.x;
    for (std::size_t field : {0u, 1u, 2u, 7u, 8u, 9u}) {
      const auto range = ranges.find(j * 10 + field);
      const double allowed =
          (range == ranges.end() ? 0.0 : kMaxRangeFraction * range->second) +
          testing::kValueTolerance * std::max(1.0, std::abs(double(want[field])));
      if (!(std::abs(double(got[field]) - want[field]) <= allowed) && ++failures <= 3) {
        ADD_FAILURE() << where << ": joint " << j << " float " << field << " batch " << got[field]
                      << " reference " << want[field] << " (allowed " << allowed << ")";
      }
    }
  }
  // Float arrays are never quantized: the usual tolerance.
  for (std::size_t i = 0; i < reference.floats.size(); ++i) {
    if (!testing::close(floats[i], reference.floats[i], testing::kValueTolerance)) ++failures;
  }
  return failures;
}

// Compiles clip with float or quantized keys, samples it at each time with one context (cursors
// carry over) and compares every pose with the reference: the usual tolerances for float keys,
// CompileOptions::quantize's bounds for quantized ones. Stops at the first time that fails.
int check_times(const Clip& clip, const Skeleton& skeleton, bool quantize,
                std::span<const double> times, LoopMode mode, const std::string& where,
                int min_grid_tracks = 4, double* worst_deg = nullptr) {
  CompileOptions options;
  options.quantize = quantize;
  options.min_grid_tracks = min_grid_tracks;
  auto compiled = CompiledClip::compile(clip, skeleton, options);
  EXPECT_TRUE(compiled.ok()) << compiled.error().message;
  if (!compiled) return 1;
  SamplingContext context(**compiled);
  std::vector<Transform> local((*compiled)->joint_count());
  std::vector<float> floats((*compiled)->float_count());
  Pose reference;
  for (const double t : times) {
    sample(**compiled, context, t, mode, local, floats);
    reference::sample_clip(clip, skeleton, t, mode, reference);
    const std::string at = where + (quantize ? " quantized" : " float") + " time " +
                           std::to_string(t) + " mode " + to_string(mode);
    const int failures = quantize ? compare_quantized(clip, reference, local, floats, at, worst_deg)
                                  : compare_pose(reference, local, floats, at);
    if (failures > 0) return failures;
  }
  return 0;
}

TEST_P(QuantizedKeysTest, RandomClipsStayWithinTheBounds) {
  Rng rng(1515);
  const int clips = 800 / kScale;
  const LoopMode modes[] = {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong};
  int failures = 0;
  for (int c = 0; c < clips && failures == 0; ++c) {
    const testing::RandomAsset asset = testing::random_asset(rng);
    const std::vector<double> times = testing::probe_times(rng, asset.clip, 12);
    failures += check_times(asset.clip, asset.skeleton, true, times, modes[c % 3],
                            "clip " + std::to_string(c), c % 2 == 0 ? 1 : 4);
  }
}

// Tracks whose keys never change are not sampled: their value is written with the rest pose.
// Here half the tracks of each clip are made constant (cubic ones with zero tangents, so they
// are constant too; one cubic track with tangents keeps its lane), and a rotation's key is not
// exactly unit length, so its constant value must be the reference's normalisation of it.
TEST_P(QuantizedKeysTest, ConstantTracksSampleAsTheReference) {
  Rng rng(77);
  for (int c = 0; c < 200 / kScale; ++c) {
    const testing::RandomAsset random = testing::random_asset(rng);
    std::vector<Channel> channels(random.clip.channels().begin(), random.clip.channels().end());
    for (std::size_t i = 0; i < channels.size(); i += 2) {
      const Track& t = channels[i].track;
      if (t.type() == ValueType::kFloat) continue;
      const std::size_t n = t.key_count();
      std::vector<float> values;
      for (std::size_t k = 0; k < n; ++k) {
        values.insert(values.end(), t.value(0).begin(), t.value(0).end());
      }
      if (t.type() == ValueType::kQuat) {
        for (std::size_t k = 0; k < n; ++k) values[k * 4 + 3] *= 1.0001f;
      }
      const bool keep_tangents = i % 4 == 2;
      std::vector<float> in(t.in_tangents().begin(), t.in_tangents().end());
      std::vector<float> out(t.out_tangents().begin(), t.out_tangents().end());
      if (!keep_tangents) {
        std::fill(in.begin(), in.end(), 0.0f);
        std::fill(out.begin(), out.end(), 0.0f);
      }
      const std::vector<float> times(t.times().begin(), t.times().end());
      Result<Track> constant = t.interpolation() == Interpolation::kCubic
                                   ? Track::make_hermite(t.type(), times, values, in, out)
                                   : Track::make(t.type(), t.interpolation(), times, values);
      ASSERT_TRUE(constant.ok()) << constant.error().message;
      channels[i].track = std::move(*constant);
    }
    Result<Clip> made = Clip::make("constant", std::move(channels), random.skeleton.joint_count());
    ASSERT_TRUE(made.ok()) << made.error().message;
    const Clip& clip = *made;
    const std::vector<double> times = testing::probe_times(rng, clip, 8);
    for (const bool quantize : {false, true}) {
      ASSERT_EQ(check_times(clip, random.skeleton, quantize, times, LoopMode::kLoop,
                            "clip " + std::to_string(c)),
                0);
    }
  }
}

// Every animation of every shared glTF model and the CMU mocap clip.
struct RealClips {
  std::vector<Asset> assets;
  std::vector<std::pair<std::string, std::pair<std::size_t, std::size_t>>>
      clips;  // name → asset, clip
};

RealClips load_real_clips() {
  RealClips real;
  const std::filesystem::path dir = inbetween::testing::shared_data_dir();
  std::vector<std::filesystem::path> files;
  for (const auto& model : std::filesystem::directory_iterator(dir / "gltf")) {
    if (!model.is_directory()) continue;
    for (const auto& file : std::filesystem::directory_iterator(model.path())) {
      const std::string ext = file.path().extension().string();
      if (ext == ".glb" || ext == ".gltf") files.push_back(file.path());
    }
  }
  std::sort(files.begin(), files.end());
  files.push_back(dir / "mocap-gltf" / "cmu_02_01.glb");
  for (const auto& file : files) {
    Result<Asset> asset = gltf::load_file(file);
    EXPECT_TRUE(asset.ok()) << asset.error().message;
    if (!asset) continue;
    real.assets.push_back(std::move(*asset));
  }
  for (std::size_t a = 0; a < real.assets.size(); ++a) {
    for (std::size_t c = 0; c < real.assets[a].clips.size(); ++c) {
      real.clips.push_back({real.assets[a].name + "/" + real.assets[a].clips[c].name(), {a, c}});
    }
  }
  return real;
}

TEST_P(QuantizedKeysTest, RealClipsFloatAndQuantizedMatchTheReference) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const RealClips real = load_real_clips();
  ASSERT_GE(real.clips.size(), 15u);  // 13 Khronos animations with InterpolationTest's 9, + mocap
  Rng rng(9);
  for (const auto& [name, where] : real.clips) {
    const Asset& asset = real.assets[where.first];
    const Clip& clip = asset.clips[where.second];
    double worst_deg = 0.0;
    // Playback at 60 Hz over two loops, then random seeks.
    std::vector<double> times;
    for (int f = 0; f < int(2 * 60 * clip.duration()) + 2; ++f) times.push_back(f / 60.0);
    for (const double t : testing::probe_times(rng, clip, 40)) times.push_back(t);
    for (const bool quantize : {false, true}) {
      EXPECT_EQ(
          check_times(clip, asset.skeleton, quantize, times, LoopMode::kLoop, name, 4, &worst_deg),
          0);
    }
    RecordProperty(name + " quantized worst degrees", std::to_string(worst_deg));
  }
}

TEST(QuantizedKeys, RealClipStorage) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const RealClips real = load_real_clips();
  // ozz-animation 0.16's raw (no key reduction) bytes per clip, issue 15's table.
  const std::map<std::string, std::size_t> ozz_raw = {
      {"Fox/Survey", 17337},  {"Fox/Walk", 4792},       {"Fox/Run", 6143},
      {"CesiumMan/0", 25847}, {"RiggedFigure/0", 1392}, {"cmu_02_01/take", 113168}};
  std::size_t checked_against_ozz = 0;
  for (const auto& [name, where] : real.clips) {
    const Asset& asset = real.assets[where.first];
    const Clip& clip = asset.clips[where.second];
    CompileOptions quantized;
    quantized.quantize = true;
    const KeyStorage f = (*CompiledClip::compile(clip, asset.skeleton))->storage();
    const KeyStorage q = (*CompiledClip::compile(clip, asset.skeleton, quantized))->storage();
    // Float arrays (AnimatedMorphCube's two weights) on key times of their own keep a record per
    // component, each with its time: more than the array's raw keys, which store a time once.
    if (clip.float_count() == 0) {
      EXPECT_LE(f.bytes, f.raw_float_bytes) << name << " float keys";
    }
    EXPECT_LE(q.bytes, f.bytes) << name << " quantized keys";
    if (const auto ozz = ozz_raw.find(name); ozz != ozz_raw.end()) {
      EXPECT_LE(q.bytes, ozz->second) << name << " quantized against ozz raw";
      ++checked_against_ozz;
    }
  }
  EXPECT_EQ(checked_against_ozz, ozz_raw.size());
}

}  // namespace
}  // namespace inbetween::batch
