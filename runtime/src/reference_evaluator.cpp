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
// rotation), then sin-weight by the angle θ between them. θ comes from atan2 of the chord and
// the sum, which stays accurate for tiny and near-π angles where acos(a·b) would not. Below a
// tiny angle the weights would divide 0 by 0, so lerp (normalised) is used, which is exact to
// double precision there.
void slerp(const double* a, const double* b_in, double s, std::span<double> out) {
  double dot = 0.0;
  for (int i = 0; i < 4; ++i) dot += a[i] * b_in[i];
  const double sign = dot < 0.0 ? -1.0 : 1.0;
  double b[4], diff2 = 0.0, sum2 = 0.0;
  for (int i = 0; i < 4; ++i) {
    b[i] = sign * b_in[i];
    diff2 += (b[i] - a[i]) * (b[i] - a[i]);
    sum2 += (b[i] + a[i]) * (b[i] + a[i]);
  }
  const double theta = 2.0 * std::atan2(std::sqrt(diff2), std::sqrt(sum2));
  const double sin_theta = std::sin(theta);
  double wa = 1.0 - s, wb = s;
  if (sin_theta > 1e-9) {
    wa = std::sin((1.0 - s) * theta) / sin_theta;
    wb = std::sin(s * theta) / sin_theta;
  }
  for (int i = 0; i < 4; ++i) out[i] = wa * a[i] + wb * b[i];
  normalize4(out);
}

}  // namespace

void sample_track(const Track& track, double time_s, std::span<double> out) {
  const int c = track.components();
  assert(out.size() == std::size_t(c));
  // A NaN time would pass every comparison below and index past the keys.
  assert(std::isfinite(time_s));
  const std::span<const float> times = track.times();
  const std::span<const float> values = track.values();
  const std::size_t keys = times.size();
  const bool quat = track.type() == ValueType::kQuat;

  // Key k in double precision. A rotation key is read as the double-precision normalisation of
  // the stored float key, so every rotation this evaluator returns is unit length to double
  // precision, and SLERP runs on exactly unit quaternions.
  auto load_key = [&](std::size_t k, std::span<double> dst) {
    for (int i = 0; i < c; ++i) dst[i] = values[k * c + i];
    if (quat) normalize4(dst);
  };
  if (keys == 1 || time_s <= times.front()) return load_key(0, out);
  if (time_s >= times.back()) return load_key(keys - 1, out);

  // The segment [k, k+1] with times[k] <= t < times[k+1].
  const std::size_t k = std::upper_bound(times.begin(), times.end(), time_s) - times.begin() - 1;
  const double t0 = times[k], t1 = times[k + 1];
  const double dt = t1 - t0;
  const double s = (time_s - t0) / dt;
  const Interpolation mode = track.interpolation();
  if (mode == Interpolation::kStep) return load_key(k, out);

  if (quat) {
    double a[4], b[4];
    load_key(k, a);
    load_key(k + 1, b);
    switch (mode) {
      case Interpolation::kStep:
      case Interpolation::kLinear:
        return slerp(a, b, s, out);
      case Interpolation::kNlerp: {
        double dot = 0.0;
        for (int i = 0; i < 4; ++i) dot += a[i] * b[i];
        const double sign = dot < 0.0 ? -1.0 : 1.0;
        for (int i = 0; i < 4; ++i) out[i] = lerp(a[i], sign * b[i], s);
        return normalize4(out);
      }
      case Interpolation::kCubic: {
        const float* out_tangent = track.out_tangents().data() + k * 4;
        const float* in_tangent = track.in_tangents().data() + (k + 1) * 4;
        for (int i = 0; i < 4; ++i) {
          out[i] = hermite<double>(a[i], dt * out_tangent[i], b[i], dt * in_tangent[i], s);
        }
        return normalize4(out);
      }
    }
  }

  const float* a = values.data() + k * c;
  const float* b = values.data() + (k + 1) * c;
  if (mode == Interpolation::kCubic) {
    const float* out_tangent = track.out_tangents().data() + k * c;
    const float* in_tangent = track.in_tangents().data() + (k + 1) * c;
    for (int i = 0; i < c; ++i) {
      out[i] = hermite<double>(a[i], dt * out_tangent[i], b[i], dt * in_tangent[i], s);
    }
    return;
  }
  // kLinear (kNlerp is refused for anything but rotations when the track is built).
  for (int i = 0; i < c; ++i) out[i] = lerp<double>(a[i], b[i], s);
}

void sample_track(const Track& track, double time_s, std::span<float> out) {
  // Fixed types fit on the stack; only float arrays (morph weights) of more than four use the heap.
  double small[4];
  std::vector<double> large;
  std::span<double> wide;
  if (out.size() <= 4) {
    wide = std::span<double>(small, out.size());
  } else {
    large.resize(out.size());
    wide = large;
  }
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
