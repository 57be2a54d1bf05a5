#include "inbetween/track.h"

#include <cmath>
#include <string>

#include "inbetween/interpolation.h"

namespace inbetween {

int components_of(ValueType type) {
  switch (type) {
    case ValueType::kFloat: return 1;
    case ValueType::kVec2: return 2;
    case ValueType::kVec3: return 3;
    case ValueType::kVec4: return 4;
    case ValueType::kQuat: return 4;
  }
  return 1;
}

const char* to_string(ValueType type) {
  switch (type) {
    case ValueType::kFloat: return "float";
    case ValueType::kVec2: return "vec2";
    case ValueType::kVec3: return "vec3";
    case ValueType::kVec4: return "vec4";
    case ValueType::kQuat: return "quat";
  }
  return "?";
}

const char* to_string(Interpolation interpolation) {
  switch (interpolation) {
    case Interpolation::kStep: return "step";
    case Interpolation::kLinear: return "linear";
    case Interpolation::kNlerp: return "nlerp";
    case Interpolation::kCubic: return "cubic";
  }
  return "?";
}

namespace {

std::string where(const TrackOptions& options) {
  return options.context.empty() ? std::string("track") : options.context;
}

// Resolves the component count: fixed types must match theirs, kFloat accepts any count ≥ 1.
Result<int> resolve_components(ValueType type, int requested, const TrackOptions& options) {
  const int fixed = components_of(type);
  if (requested == 0) return fixed;
  if (type == ValueType::kFloat ? requested < 1 : requested != fixed) {
    return make_error(where(options), ": ", to_string(type), " values cannot have ", requested,
                      " components");
  }
  return requested;
}

Status check_times(std::span<const float> times, const TrackOptions& options) {
  if (times.empty()) return make_error(where(options), ": a track needs at least one key");
  for (std::size_t k = 0; k < times.size(); ++k) {
    if (!std::isfinite(times[k])) {
      return make_error(where(options), ": key ", k, " has a non-finite time (", times[k], ")");
    }
    if (k > 0 && times[k] == times[k - 1]) {
      return make_error(where(options), ": keys ", k - 1, " and ", k, " have the same time (",
                        times[k], " s); key times must be strictly increasing, without duplicates");
    }
    if (k > 0 && !(times[k] > times[k - 1])) {
      return make_error(where(options), ": key times must be strictly increasing, but key ", k,
                        " (", times[k], " s) comes before key ", k - 1, " (", times[k - 1],
                        " s)");
    }
  }
  return {};
}

Status check_finite(std::span<const float> values, int components, const char* what,
                    const TrackOptions& options) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      return make_error(where(options), ": ", what, " of key ", i / components, " component ",
                        i % components, " is not finite (", values[i], ")");
    }
  }
  return {};
}

Status check_size(std::span<const float> values, std::size_t key_count, int components,
                  const char* what, const TrackOptions& options) {
  if (values.size() != key_count * components) {
    return make_error(where(options), ": expected ", key_count * components, " floats of ", what,
                      " for ", key_count, " keys of ", components, " components, got ",
                      values.size());
  }
  return {};
}

// Normalises every quaternion key in place; see NonUnitQuatPolicy.
Status normalize_quats(std::span<float> values, const TrackOptions& options) {
  for (std::size_t k = 0; k * 4 < values.size(); ++k) {
    float* q = values.data() + k * 4;
    const double norm =
        std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2] +
                  double(q[3]) * q[3]);
    if (!(norm > 1e-6)) {
      return make_error(where(options), ": rotation key ", k, " is a zero quaternion");
    }
    if (std::abs(norm - 1.0) > kQuatUnitTolerance) {
      if (options.non_unit_quat == NonUnitQuatPolicy::kRefuse) {
        return make_error(where(options), ": rotation key ", k, " is not a unit quaternion (norm ",
                          norm, ")");
      }
      if (options.warnings) {
        options.warnings->push_back(
            make_error(where(options), ": rotation key ", k, " normalised (norm was ", norm, ")")
                .message);
      }
    }
    for (int c = 0; c < 4; ++c) q[c] = static_cast<float>(q[c] / norm);
  }
  return {};
}

}  // namespace

Result<Track> Track::make(ValueType type, Interpolation interpolation,
                          std::span<const float> times, std::span<const float> values,
                          int components, const TrackOptions& options) {
  if (interpolation == Interpolation::kCubic) {
    return make_error(where(options),
                      ": cubic tracks need tangents; use make_hermite, make_catmull_rom or "
                      "make_bezier");
  }
  if (interpolation == Interpolation::kNlerp && type != ValueType::kQuat) {
    return make_error(where(options), ": nlerp applies to rotations only, not ", to_string(type));
  }
  Result<int> n = resolve_components(type, components, options);
  if (!n) return n.error();
  if (Status s = check_times(times, options); !s) return s.error();
  if (Status s = check_size(values, times.size(), *n, "values", options); !s) return s.error();
  if (Status s = check_finite(values, *n, "value", options); !s) return s.error();

  Track track;
  track.type_ = type;
  track.interpolation_ = interpolation;
  track.components_ = *n;
  track.times_.assign(times.begin(), times.end());
  track.values_.assign(values.begin(), values.end());
  if (type == ValueType::kQuat) {
    if (Status s = normalize_quats(track.values_, options); !s) return s.error();
  }
  return track;
}

Result<Track> Track::make_hermite(ValueType type, std::span<const float> times,
                                  std::span<const float> values,
                                  std::span<const float> in_tangents,
                                  std::span<const float> out_tangents, int components,
                                  const TrackOptions& options) {
  Result<int> n = resolve_components(type, components, options);
  if (!n) return n.error();
  if (Status s = check_times(times, options); !s) return s.error();
  for (auto [data, what] : {std::pair{values, "values"}, std::pair{in_tangents, "in-tangents"},
                            std::pair{out_tangents, "out-tangents"}}) {
    if (Status s = check_size(data, times.size(), *n, what, options); !s) return s.error();
    if (Status s = check_finite(data, *n, what, options); !s) return s.error();
  }

  Track track;
  track.type_ = type;
  track.interpolation_ = Interpolation::kCubic;
  track.components_ = *n;
  track.times_.assign(times.begin(), times.end());
  track.values_.assign(values.begin(), values.end());
  track.in_tangents_.assign(in_tangents.begin(), in_tangents.end());
  track.out_tangents_.assign(out_tangents.begin(), out_tangents.end());
  if (type == ValueType::kQuat) {
    if (Status s = normalize_quats(track.values_, options); !s) return s.error();
  }
  return track;
}

Result<Track> Track::make_catmull_rom(ValueType type, std::span<const float> times,
                                      std::span<const float> values, EndTangents ends,
                                      int components, const TrackOptions& options) {
  Result<int> n = resolve_components(type, components, options);
  if (!n) return n.error();
  if (Status s = check_times(times, options); !s) return s.error();
  if (Status s = check_size(values, times.size(), *n, "values", options); !s) return s.error();
  if (Status s = check_finite(values, *n, "value", options); !s) return s.error();

  const std::size_t keys = times.size();
  const int c = *n;
  // Tangents are differences of neighbouring keys. For rotations those only mean something when
  // the keys are unit length and on one hemisphere (q and −q are the same rotation but lie far
  // apart in 4D), so quaternion keys are normalised and aligned with their predecessor first.
  std::vector<float> aligned;
  if (type == ValueType::kQuat) {
    aligned.assign(values.begin(), values.end());
    if (Status s = normalize_quats(aligned, options); !s) return s.error();
    for (std::size_t k = 1; k < keys; ++k) {
      float* q = aligned.data() + k * 4;
      const float* p = q - 4;
      if (p[0] * q[0] + p[1] * q[1] + p[2] * q[2] + p[3] * q[3] < 0.0f) {
        for (int i = 0; i < 4; ++i) q[i] = -q[i];
      }
    }
    values = aligned;
  }
  std::vector<float> tangents(values.size(), 0.0f);
  auto slope = [&](std::size_t a, std::size_t b, int i) {
    return static_cast<float>((double(values[b * c + i]) - values[a * c + i]) /
                              (double(times[b]) - times[a]));
  };
  for (std::size_t k = 0; k < keys; ++k) {
    for (int i = 0; i < c; ++i) {
      float& t = tangents[k * c + i];
      if (k > 0 && k + 1 < keys) {
        t = slope(k - 1, k + 1, i);
      } else if (ends == EndTangents::kOneSided && keys > 1) {
        t = k == 0 ? slope(0, 1, i) : slope(keys - 2, keys - 1, i);
      }
    }
  }
  return make_hermite(type, times, values, tangents, tangents, c, options);
}

Result<Track> Track::make_bezier(ValueType type, std::span<const float> times,
                                 std::span<const float> values,
                                 std::span<const float> in_handles,
                                 std::span<const float> out_handles, int components,
                                 const TrackOptions& options) {
  Result<int> n = resolve_components(type, components, options);
  if (!n) return n.error();
  if (Status s = check_times(times, options); !s) return s.error();
  for (auto [data, what] : {std::pair{values, "values"}, std::pair{in_handles, "in-handles"},
                            std::pair{out_handles, "out-handles"}}) {
    if (Status s = check_size(data, times.size(), *n, what, options); !s) return s.error();
    if (Status s = check_finite(data, *n, what, options); !s) return s.error();
  }

  // Handles are per unit parameter of their segment; Hermite tangents here are per second, so
  // divide by the segment's duration.
  const std::size_t keys = times.size();
  const int c = *n;
  std::vector<float> in(values.size(), 0.0f), out(values.size(), 0.0f);
  for (std::size_t k = 0; k + 1 < keys; ++k) {
    const double dt = double(times[k + 1]) - times[k];
    for (int i = 0; i < c; ++i) {
      out[k * c + i] = static_cast<float>(
          bezier_start_tangent<double>(values[k * c + i], out_handles[k * c + i]) / dt);
      in[(k + 1) * c + i] = static_cast<float>(
          bezier_end_tangent<double>(in_handles[(k + 1) * c + i], values[(k + 1) * c + i]) / dt);
    }
  }
  return make_hermite(type, times, values, in, out, c, options);
}

namespace {
template <class V, int N>
std::vector<float> flatten_vec(std::span<const V> v) {
  std::vector<float> out;
  out.reserve(v.size() * N);
  for (const V& x : v) {
    for (int i = 0; i < N; ++i) out.push_back(x[i]);
  }
  return out;
}
}  // namespace

std::vector<float> flatten(std::span<const float> v) { return {v.begin(), v.end()}; }
std::vector<float> flatten(std::span<const glm::vec2> v) { return flatten_vec<glm::vec2, 2>(v); }
std::vector<float> flatten(std::span<const glm::vec3> v) { return flatten_vec<glm::vec3, 3>(v); }
std::vector<float> flatten(std::span<const glm::vec4> v) { return flatten_vec<glm::vec4, 4>(v); }
std::vector<float> flatten(std::span<const glm::quat> v) {
  std::vector<float> out;
  out.reserve(v.size() * 4);
  for (const glm::quat& q : v) out.insert(out.end(), {q.x, q.y, q.z, q.w});
  return out;
}

}  // namespace inbetween
