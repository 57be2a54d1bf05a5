#include "inbetween/reference_evaluator.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <vector>

#include "inbetween/interpolation.h"

namespace inbetween::reference {

namespace {

void normalize4(std::span<double> q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& c : q) c /= n;
}

// Shortest-arc SLERP of unit quaternions a and b: negate b when a·b < 0 (q and −q are the same
// rotation), then sin-weight by the angle between them. Below a tiny angle sin θ underflows the
// weights, so lerp (normalised) is used, which is exact to double precision there.
void slerp(const float* a, const float* b, double s, std::span<double> out) {
  double dot = 0.0;
  for (int i = 0; i < 4; ++i) dot += double(a[i]) * b[i];
  const double sign = dot < 0.0 ? -1.0 : 1.0;
  dot = std::min(1.0, dot * sign);
  const double theta = std::acos(dot);
  const double sin_theta = std::sin(theta);
  double wa = 1.0 - s, wb = s;
  if (sin_theta > 1e-9) {
    wa = std::sin((1.0 - s) * theta) / sin_theta;
    wb = std::sin(s * theta) / sin_theta;
  }
  for (int i = 0; i < 4; ++i) out[i] = wa * a[i] + wb * sign * b[i];
  normalize4(out);
}

}  // namespace

void sample_track(const Track& track, double time_s, std::span<double> out) {
  const int c = track.components();
  assert(out.size() == std::size_t(c));
  const std::span<const float> times = track.times();
  const std::span<const float> values = track.values();
  const std::size_t keys = times.size();

  auto copy_key = [&](std::size_t k) {
    for (int i = 0; i < c; ++i) out[i] = values[k * c + i];
  };
  if (keys == 1 || time_s <= times.front()) return copy_key(0);
  if (time_s >= times.back()) return copy_key(keys - 1);

  // The segment [k, k+1] with times[k] <= t < times[k+1].
  const std::size_t k = std::upper_bound(times.begin(), times.end(), time_s) - times.begin() - 1;
  const double t0 = times[k], t1 = times[k + 1];
  const double dt = t1 - t0;
  const double s = (time_s - t0) / dt;
  const float* a = values.data() + k * c;
  const float* b = values.data() + (k + 1) * c;
  const bool quat = track.type() == ValueType::kQuat;

  switch (track.interpolation()) {
    case Interpolation::kStep:
      return copy_key(k);
    case Interpolation::kLinear:
      if (quat) return slerp(a, b, s, out);
      for (int i = 0; i < c; ++i) out[i] = lerp<double>(a[i], b[i], s);
      return;
    case Interpolation::kNlerp: {
      double dot = 0.0;
      for (int i = 0; i < 4; ++i) dot += double(a[i]) * b[i];
      const double sign = dot < 0.0 ? -1.0 : 1.0;
      for (int i = 0; i < 4; ++i) out[i] = lerp<double>(a[i], sign * b[i], s);
      return normalize4(out);
    }
    case Interpolation::kCubic: {
      const float* out_tangent = track.out_tangents().data() + k * c;
      const float* in_tangent = track.in_tangents().data() + (k + 1) * c;
      for (int i = 0; i < c; ++i) {
        out[i] = hermite<double>(a[i], dt * out_tangent[i], b[i], dt * in_tangent[i], s);
      }
      if (quat) normalize4(out);
      return;
    }
  }
}

void sample_track(const Track& track, double time_s, std::span<float> out) {
  std::vector<double> wide(out.size());
  sample_track(track, time_s, wide);
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = static_cast<float>(wide[i]);
}

void sample_clip(const Clip& clip, const Skeleton& skeleton, double time_s, LoopMode mode,
                 Pose& pose) {
  const double t = map_time(time_s, clip.start_time(), clip.duration(), mode);
  pose.local.assign(skeleton.rest_pose().begin(), skeleton.rest_pose().end());
  pose.floats.assign(clip.float_count(), 0.0f);
  double v[4];
  for (const Channel& channel : clip.channels()) {
    const Track& track = channel.track;
    Transform& joint = pose.local[channel.target.joint];
    switch (channel.target.path) {
      case TargetPath::kTranslation:
        sample_track(track, t, std::span<double>(v, 3));
        joint.translation = glm::vec3(glm::dvec3(v[0], v[1], v[2]));
        break;
      case TargetPath::kScale:
        sample_track(track, t, std::span<double>(v, 3));
        joint.scale = glm::vec3(glm::dvec3(v[0], v[1], v[2]));
        break;
      case TargetPath::kRotation:
        sample_track(track, t, std::span<double>(v, 4));
        joint.rotation = glm::quat(float(v[3]), float(v[0]), float(v[1]), float(v[2]));
        break;
      case TargetPath::kWeights:
      case TargetPath::kProperty:
        sample_track(track, t,
                     std::span<float>(pose.floats).subspan(channel.float_offset,
                                                           track.components()));
        break;
    }
  }
}

}  // namespace inbetween::reference
