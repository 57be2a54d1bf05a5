// Keyframe tracks: keys <time, value> with strictly increasing times, built and validated once.
//
// A Track stores its values as flat floats (components per key), which is how glTF stores them
// and how the batch evaluator wants them. Every cubic mode (explicit Hermite tangents,
// Catmull-Rom, Bézier handles, glTF CUBICSPLINE) is converted at build time into one form: a
// Hermite segment per key pair with an out-tangent at its start key and an in-tangent at its end
// key, both in value units per second. Evaluating segment k at local parameter s ∈ [0, 1] with
// Δt = t[k+1] − t[k] is then
//   C(s) = h00(s)·P[k] + h10(s)·Δt·out[k] + h01(s)·P[k+1] + h11(s)·Δt·in[k+1]
// (see interpolation.h). This is exactly glTF's CUBICSPLINE definition.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include "inbetween/result.h"

namespace inbetween {

// What a key's value means. kFloat tracks may carry several independent floats per key (morph
// weights: one per target); every other type has a fixed component count.
enum class ValueType : std::uint8_t { kFloat, kVec2, kVec3, kVec4, kQuat };

// How values between keys are computed.
// - kStep: the value of the key at or before t.
// - kLinear: component-wise lerp; for kQuat tracks, SLERP on the shortest arc.
// - kNlerp: kQuat only; component-wise lerp on the shortest arc, then normalised (cheaper than
//   SLERP, not constant speed).
// - kCubic: Hermite segments with per-key in/out tangents (all cubic sources convert to this);
//   for kQuat tracks the result is normalised, as glTF requires.
enum class Interpolation : std::uint8_t { kStep, kLinear, kNlerp, kCubic };

// The component count of a fixed-size type (kFloat: 1).
int components_of(ValueType type);
const char* to_string(ValueType type);
const char* to_string(Interpolation interpolation);

// Rotation keys must be unit quaternions. Every key is normalised when the track is built (so the
// runtime can trust |q| = 1); a key whose norm is off by more than kQuatUnitTolerance is either
// normalised with a warning (the default, as most exporters write slightly denormalised keys) or
// refused. A zero, NaN or infinite quaternion is always refused.
enum class NonUnitQuatPolicy { kNormalizeWithWarning, kRefuse };
inline constexpr float kQuatUnitTolerance = 1e-3f;

struct TrackOptions {
  NonUnitQuatPolicy non_unit_quat = NonUnitQuatPolicy::kNormalizeWithWarning;
  // Where warnings are appended (may be null: warnings are then dropped).
  std::vector<std::string>* warnings = nullptr;
  // Prefix for error and warning messages, for example "animation 'Walk' channel 3".
  std::string context;
};

// Catmull-Rom tangents at the first and last key, which have only one neighbour.
// - kZero: zero tangents, the classic slow-in/slow-out.
// - kOneSided: the slope of the first/last segment, so motion keeps its speed at the ends.
enum class EndTangents { kZero, kOneSided };

class Track {
 public:
  Track() = default;

  ValueType type() const { return type_; }
  Interpolation interpolation() const { return interpolation_; }
  // Floats per key: 1 to 4 for fixed types, any count ≥ 1 for kFloat arrays.
  int components() const { return components_; }
  std::size_t key_count() const { return times_.size(); }

  // Key times in seconds, strictly increasing, finite.
  std::span<const float> times() const { return times_; }
  // key_count() × components() values, key after key; quaternions as x, y, z, w, unit length.
  std::span<const float> values() const { return values_; }
  // kCubic only (empty otherwise): tangents in value units per second, same layout as values().
  std::span<const float> in_tangents() const { return in_tangents_; }
  std::span<const float> out_tangents() const { return out_tangents_; }

  float start_time() const { return times_.front(); }
  float end_time() const { return times_.back(); }
  // The values of key k.
  std::span<const float> value(std::size_t k) const {
    return std::span<const float>(values_).subspan(k * components_, components_);
  }

  // The builders below are the only way to make a non-empty Track; each validates its input:
  // at least one key, strictly increasing finite times, finite values and tangents, matching
  // array sizes, a mode allowed for the type, and unit quaternions (see NonUnitQuatPolicy).

  // kStep, kLinear or kNlerp keys from flat values (key_count × components floats).
  static Result<Track> make(ValueType type, Interpolation interpolation,
                            std::span<const float> times, std::span<const float> values,
                            int components = 0, const TrackOptions& options = {});

  // Hermite keys with explicit in/out tangents per key (value units per second). This is also
  // the glTF CUBICSPLINE form: glTF stores [in-tangent, value, out-tangent] per key with tangents
  // per second and scales them by the key interval when evaluating, as this track does.
  static Result<Track> make_hermite(ValueType type, std::span<const float> times,
                                    std::span<const float> values,
                                    std::span<const float> in_tangents,
                                    std::span<const float> out_tangents, int components = 0,
                                    const TrackOptions& options = {});

  // Catmull-Rom with tangents computed from the neighbours. For non-uniform key times the tangent
  // at key k is the central difference (P[k+1] − P[k−1]) / (t[k+1] − t[k−1]) per second; with
  // uniform spacing h that is (P[k+1] − P[k−1]) / 2 per key interval, the classic formula.
  // Quaternion keys are normalised and each is negated where needed to lie on the hemisphere of
  // its predecessor before tangents are taken (the stored keys are those aligned ones).
  static Result<Track> make_catmull_rom(ValueType type, std::span<const float> times,
                                        std::span<const float> values, EndTangents ends,
                                        int components = 0, const TrackOptions& options = {});

  // Cubic Bézier segments given as value handles: out_handles[k] is the second control point of
  // segment k (after key k), in_handles[k] the third control point of segment k−1 (before key k).
  // The handles of the first key's in-side and the last key's out-side are ignored. Converted to
  // Hermite by C'(0) = 3(B1 − B0), C'(1) = 3(B3 − B2) per unit parameter.
  static Result<Track> make_bezier(ValueType type, std::span<const float> times,
                                   std::span<const float> values,
                                   std::span<const float> in_handles,
                                   std::span<const float> out_handles, int components = 0,
                                   const TrackOptions& options = {});

 private:
  ValueType type_ = ValueType::kFloat;
  Interpolation interpolation_ = Interpolation::kStep;
  int components_ = 1;
  std::vector<float> times_;
  std::vector<float> values_;
  std::vector<float> in_tangents_;
  std::vector<float> out_tangents_;
};

// Flattens typed values: float → 1, vecN → N, quat → x, y, z, w.
std::vector<float> flatten(std::span<const float> v);
std::vector<float> flatten(std::span<const glm::vec2> v);
std::vector<float> flatten(std::span<const glm::vec3> v);
std::vector<float> flatten(std::span<const glm::vec4> v);
std::vector<float> flatten(std::span<const glm::quat> v);

template <class T> inline constexpr ValueType kValueTypeOf = ValueType::kFloat;
template <> inline constexpr ValueType kValueTypeOf<glm::vec2> = ValueType::kVec2;
template <> inline constexpr ValueType kValueTypeOf<glm::vec3> = ValueType::kVec3;
template <> inline constexpr ValueType kValueTypeOf<glm::vec4> = ValueType::kVec4;
template <> inline constexpr ValueType kValueTypeOf<glm::quat> = ValueType::kQuat;

// Typed convenience for code that builds tracks (tests, the demo rig): one value per key.
template <class T>
Result<Track> make_track(Interpolation interpolation, std::span<const float> times,
                         std::span<const T> values, const TrackOptions& options = {}) {
  return Track::make(kValueTypeOf<T>, interpolation, times, flatten(values), 0, options);
}

}  // namespace inbetween
