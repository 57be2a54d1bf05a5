// Seeded random clips and skeletons for the batch evaluator's property tests: every value type a
// clip can hold, every interpolation (cubic built through Hermite, Catmull-Rom and Bézier keys),
// shared uniform and non-uniform key grids, per-track key times, single-key tracks, morph-weight
// arrays and float properties.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <random>
#include <string>
#include <vector>

#include "inbetween/clip.h"
#include "inbetween/math.h"
#include "inbetween/skeleton.h"
#include "inbetween/track.h"

namespace inbetween::batch::testing {

// Test sizes shrink under AddressSanitizer, which makes the reference evaluator much slower.
#if defined(__SANITIZE_ADDRESS__)
inline constexpr int kScale = 4;
#else
inline constexpr int kScale = 1;
#endif

using Rng = std::mt19937;

inline float uniform(Rng& rng, float lo, float hi) {
  return std::uniform_real_distribution<float>(lo, hi)(rng);
}
inline int uniform_int(Rng& rng, int lo, int hi) {
  return std::uniform_int_distribution<int>(lo, hi)(rng);
}
inline bool chance(Rng& rng, double p) { return std::bernoulli_distribution(p)(rng); }

// A uniformly distributed unit quaternion (normalised 4D Gaussian), as glm::quat.
inline glm::quat random_rotation(Rng& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  for (;;) {
    const glm::vec4 v(n(rng), n(rng), n(rng), n(rng));
    const float len = glm::length(v);
    if (len > 1e-3f) return glm::quat(v.w / len, v.x / len, v.y / len, v.z / len);
  }
}

inline std::vector<float> uniform_times(Rng& rng, int keys) {
  const float start = chance(rng, 0.5) ? 0.0f : uniform(rng, -0.5f, 0.5f);
  const float step = uniform(rng, 0.01f, 0.2f);
  std::vector<float> times(static_cast<std::size_t>(keys));
  for (int k = 0; k < keys; ++k) times[std::size_t(k)] = start + float(k) * step;
  return times;
}

inline std::vector<float> random_times(Rng& rng, int keys) {
  std::vector<float> times(static_cast<std::size_t>(keys));
  float t = uniform(rng, -0.5f, 0.5f);
  for (float& time : times) {
    time = t;
    t += uniform(rng, 0.002f, 0.3f);
  }
  return times;
}

// Rotation keys: random, or deliberately awkward pairs (180° apart: dot product exactly or
// nearly 0; the same rotation negated: dot −1; nearly equal keys).
inline std::vector<float> rotation_keys(Rng& rng, int keys, bool same_hemisphere) {
  std::vector<float> values;
  glm::quat q = random_rotation(rng);
  for (int k = 0; k < keys; ++k) {
    if (k > 0) {
      const int kind = uniform_int(rng, 0, 5);
      if (kind == 0) {
        q = glm::quat(q.z, -q.y, q.x, -q.w);  // dot with the previous key is exactly 0
      } else if (kind == 1) {
        q = -q;
      } else if (kind == 2) {
        q = glm::normalize(q * glm::angleAxis(uniform(rng, -1e-3f, 1e-3f), glm::vec3(0, 0, 1)));
      } else {
        q = random_rotation(rng);
      }
    }
    glm::quat stored = q;
    if (same_hemisphere && !values.empty()) {
      const float* prev = values.data() + values.size() - 4;
      if (prev[0] * q.x + prev[1] * q.y + prev[2] * q.z + prev[3] * q.w < 0.0f) stored = -q;
    }
    values.insert(values.end(), {stored.x, stored.y, stored.z, stored.w});
  }
  return values;
}

inline std::vector<float> random_values(Rng& rng, std::size_t count, float lo, float hi) {
  std::vector<float> v(count);
  for (float& x : v) x = uniform(rng, lo, hi);
  return v;
}

// A random track of `type` with `components` floats per key on the given key times.
inline Track random_track(Rng& rng, ValueType type, int components, Interpolation interpolation,
                          const std::vector<float>& times) {
  const int keys = static_cast<int>(times.size());
  const bool quat = type == ValueType::kQuat;
  const std::size_t floats = std::size_t(keys) * std::size_t(components);
  // Cubic rotations stay on one hemisphere with small tangents, as exporters write them, so the
  // curve never passes near zero (where normalising it would be ill-conditioned for any
  // evaluator).
  std::vector<float> values = quat
                                  ? rotation_keys(rng, keys, interpolation == Interpolation::kCubic)
                                  : random_values(rng, floats, -5.0f, 5.0f);
  const float tangent = quat ? 0.5f : 5.0f;
  Result<Track> track = Track{};
  if (interpolation != Interpolation::kCubic) {
    track = Track::make(type, interpolation, times, values, components);
  } else {
    switch (uniform_int(rng, 0, 2)) {
      case 0: {
        const std::vector<float> in = random_values(rng, floats, -tangent, tangent);
        const std::vector<float> out = random_values(rng, floats, -tangent, tangent);
        track = Track::make_hermite(type, times, values, in, out, components);
        break;
      }
      case 1:
        track = Track::make_catmull_rom(
            type, times, values, chance(rng, 0.5) ? EndTangents::kZero : EndTangents::kOneSided,
            components);
        break;
      default: {
        std::vector<float> in = values, out = values;
        const float h = quat ? 0.02f : 0.5f;
        for (float& x : in) x += uniform(rng, -h, h);
        for (float& x : out) x += uniform(rng, -h, h);
        track = Track::make_bezier(type, times, values, in, out, components);
        break;
      }
    }
  }
  EXPECT_TRUE(track.ok()) << (track.ok() ? "" : track.error().message);
  return std::move(*track);
}

struct RandomAsset {
  Skeleton skeleton;
  Clip clip;
};

struct RandomClipOptions {
  int min_joints = 1;
  int max_joints = 10;
  int max_keys = 12;
  double channel_chance = 0.7;  // per joint and path
};

inline Interpolation random_interpolation(Rng& rng, bool quat) {
  const int n = uniform_int(rng, 0, quat ? 3 : 2);
  if (n == 0) return Interpolation::kStep;
  if (n == 1) return Interpolation::kLinear;
  if (n == 2) return Interpolation::kCubic;
  return Interpolation::kNlerp;
}

// n joints "j0", "j1", …, a binary tree (joint j's parent is (j − 1) / 2), identity rest pose.
inline Skeleton tree_skeleton(int joints) {
  std::vector<std::string> names;
  std::vector<std::int32_t> parents;
  for (int j = 0; j < joints; ++j) {
    names.push_back("j" + std::to_string(j));
    parents.push_back(j == 0 ? kNoParent : (j - 1) / 2);
  }
  return *Skeleton::make(names, parents, std::vector<Transform>(std::size_t(joints)));
}

inline RandomAsset random_asset(Rng& rng, const RandomClipOptions& options = {}) {
  const int joints = uniform_int(rng, options.min_joints, options.max_joints);
  std::vector<std::string> names;
  std::vector<std::int32_t> parents;
  std::vector<Transform> rest;
  // Parents in a random order, so some come after their children (as glTF allows).
  std::vector<int> order(static_cast<std::size_t>(joints));
  for (int j = 0; j < joints; ++j) order[std::size_t(j)] = j;
  std::shuffle(order.begin(), order.end(), rng);
  parents.assign(std::size_t(joints), kNoParent);
  for (int i = 1; i < joints; ++i) {
    if (chance(rng, 0.9))
      parents[std::size_t(order[std::size_t(i)])] = order[std::size_t(uniform_int(rng, 0, i - 1))];
  }
  for (int j = 0; j < joints; ++j) {
    names.push_back("joint" + std::to_string(j));
    Transform t;
    t.translation = glm::vec3(uniform(rng, -2, 2), uniform(rng, -2, 2), uniform(rng, -2, 2));
    t.rotation = random_rotation(rng);
    t.scale = glm::vec3(uniform(rng, 0.5f, 2), uniform(rng, 0.5f, 2), uniform(rng, 0.5f, 2));
    rest.push_back(t);
  }
  Result<Skeleton> skeleton = Skeleton::make(names, parents, rest);
  EXPECT_TRUE(skeleton.ok());

  // A few shared grids, so that several tracks have identical key times.
  std::vector<std::vector<float>> grids;
  for (int g = uniform_int(rng, 1, 3); g > 0; --g) {
    const int keys = uniform_int(rng, 1, options.max_keys);
    grids.push_back(chance(rng, 0.6) ? uniform_times(rng, keys) : random_times(rng, keys));
  }
  auto times_for = [&]() {
    if (chance(rng, 0.6)) return grids[std::size_t(uniform_int(rng, 0, int(grids.size()) - 1))];
    const int keys = uniform_int(rng, 1, options.max_keys);
    return chance(rng, 0.5) ? uniform_times(rng, keys) : random_times(rng, keys);
  };

  std::vector<Channel> channels;
  for (int j = 0; j < joints; ++j) {
    for (TargetPath path : {TargetPath::kTranslation, TargetPath::kRotation, TargetPath::kScale}) {
      if (!chance(rng, options.channel_chance)) continue;
      const bool quat = path == TargetPath::kRotation;
      Channel c;
      c.target.joint = j;
      c.target.path = path;
      c.track = random_track(rng, quat ? ValueType::kQuat : ValueType::kVec3, quat ? 4 : 3,
                             random_interpolation(rng, quat), times_for());
      channels.push_back(std::move(c));
    }
  }
  if (chance(rng, 0.4)) {
    Channel c;
    c.target.joint = uniform_int(rng, 0, joints - 1);
    c.target.path = TargetPath::kWeights;
    const int targets = uniform_int(rng, 1, 6);
    c.track = random_track(rng, ValueType::kFloat, targets, random_interpolation(rng, false),
                           times_for());
    channels.push_back(std::move(c));
  }
  for (int p = uniform_int(rng, 0, 2); p > 0; --p) {
    Channel c;
    c.target.joint = uniform_int(rng, 0, joints - 1);
    c.target.path = TargetPath::kProperty;
    c.target.property = "material.p" + std::to_string(p);
    c.track =
        random_track(rng, ValueType::kFloat, 1, random_interpolation(rng, false), times_for());
    channels.push_back(std::move(c));
  }
  Result<Clip> clip = Clip::make("random", std::move(channels), std::size_t(joints));
  EXPECT_TRUE(clip.ok()) << (clip.ok() ? "" : clip.error().message);
  return {std::move(*skeleton), std::move(*clip)};
}

// Times that probe a clip: exact key times, the doubles just around them, random times inside,
// before and after, and far outside (loops of many cycles, negative times).
inline std::vector<double> probe_times(Rng& rng, const Clip& clip, int count) {
  std::vector<double> times;
  const double start = clip.start_time();
  const double duration = std::max(1e-3, double(clip.duration()));
  for (int i = 0; i < count; ++i) {
    const int kind = uniform_int(rng, 0, 5);
    if (kind <= 1 && !clip.channels().empty()) {
      const Channel& c =
          clip.channels()[std::size_t(uniform_int(rng, 0, int(clip.channels().size()) - 1))];
      const double key =
          c.track.times()[std::size_t(uniform_int(rng, 0, int(c.track.key_count()) - 1))];
      const int side = uniform_int(rng, -1, 1);
      times.push_back(side == 0 ? key : std::nextafter(key, side < 0 ? -1e9 : 1e9));
    } else if (kind <= 3) {
      times.push_back(start + duration * double(uniform(rng, -0.1f, 1.1f)));
    } else if (kind == 4) {
      times.push_back(start + duration * double(uniform(rng, -3.0f, 4.0f)));
    } else {
      times.push_back(start + double(uniform(rng, -1000.0f, 1000.0f)));
    }
  }
  return times;
}

}  // namespace inbetween::batch::testing
