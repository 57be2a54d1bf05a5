// The offline half of the batch evaluator: a Clip and its Skeleton compiled once into an
// immutable structure-of-arrays sampling layout, shared by every instance that plays the clip.
//
// Layout (details in runtime/src/batch/layout.h): tracks are grouped by kind (vec3, quaternion,
// scalar float), interpolation and key times into blocks of up to 16 lanes, the widest SIMD
// width (a smaller block is stored only as wide as its lanes); a block's keys are stored key
// after key, component row after component row, so 4, 8 or 16 tracks are interpolated by one
// instruction. Tracks whose keys never change (translations and scales: up to rounding noise,
// CompileOptions::static_tolerance) are not sampled: their value is written with the rest pose.
// Keys may be stored as 16-bit integers (CompileOptions::quantize). Tracks that share one array of
// key times (the usual case: exporters bake every channel at a fixed rate) share one time grid;
// when a grid is uniformly spaced the key index is computed, not searched. Rotation keys of linear
// and nlerp tracks are put on one hemisphere at build time (each key negated where needed so
// consecutive keys have a non-negative dot product, decided in double precision as the reference
// decides it), and whether each key was negated is kept (in the lowest bit of its w, so at no
// cost in bytes) so results equal the reference evaluator's component for component, not just as
// rotations. Linear rotations on a grid also store each segment's angle (θ², one float per
// segment), so that SLERP at run time is three short polynomials, with no arc cosine and no
// normalisation. Tracks with key times of their own are stored as per-track [time, value]
// records and keep a cursor and their current segment in the SamplingContext. Float arrays
// (morph weights) are split into one lane per component. Cubic tracks store each key's value with
// its two tangents already scaled by the key intervals.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "inbetween/clip.h"
#include "inbetween/result.h"
#include "inbetween/skeleton.h"

namespace inbetween::batch {

namespace detail {
struct ClipLayout;
}  // namespace detail

// What the compiled keys cost. A "key" is one key of one track as the source Clip holds it (a
// morph-weight track of 8 targets with 30 keys counts 30 keys).
struct KeyStorage {
  std::size_t track_keys = 0;  // keys over all tracks of the source clip
  // Bytes of sampling data: values, tangents, key times, lane padding, quantized keys' decoding
  // ranges and constant tracks' values (not the small fixed-size headers or the rest pose).
  std::size_t bytes = 0;
  // Bytes the same keys take as raw floats: per key one time plus its value floats (plus two
  // tangents per value float for cubic tracks).
  std::size_t raw_float_bytes = 0;
  double bytes_per_key() const { return track_keys ? double(bytes) / double(track_keys) : 0.0; }
  double raw_bytes_per_key() const {
    return track_keys ? double(raw_float_bytes) / double(track_keys) : 0.0;
  }
};

// Options for compile(); defaults are right for almost every clip.
struct CompileOptions {
  // Tracks whose key times are shared by fewer than this many tracks of the same kind and
  // interpolation are sampled with per-track cursors instead of a shared grid (each grid costs a
  // key search per instance and run), unless those key times are a grid for other tracks
  // already. Each weight of a morph-weight array counts as a track. Range
  // 1..16 (values outside are clamped).
  int min_grid_tracks = 4;
  // Stores the keys of translation, scale and rotation tracks on shared key times (step and
  // linear vec3 tracks; step, linear and nlerp rotations) as 16-bit integers instead of floats:
  // about half the bytes. Rotation components are rounded to steps of 1/32767, so a sampled
  // rotation is within 0.01° of the float keys' result (tests/batch checks it); translation and
  // scale components are normalised to the range of each component over its track's keys, so a
  // sampled value is within 1e-4 of that range (7.6e-6 by construction) plus float rounding.
  // Cubic tracks, float arrays and tracks with key times of their own stay float.
  bool quantize = false;
  // A step or linear translation or scale track whose keys all lie, component by component,
  // within this of the midpoint of their range (relative to its magnitude above 1) is held at that
  // midpoint and not sampled. Exporters that bake every channel leave a few float steps of
  // rounding noise in channels that do not move (CesiumMan: 37 of its 38 translations and
  // scales, spread up to 1.4e-6), and sampling them costs as much as real motion. The error this
  // adds is at most the tolerance, a tenth of the evaluator's 1e-5 (tests/batch checks both).
  // 0 holds only tracks whose keys are equal bit for bit. Rotations and float arrays are held
  // only when bit for bit constant.
  float static_tolerance = 1e-6f;
};

class CompiledClip {
 public:
  // Compiles clip for skeleton (every channel's joint must be a joint of skeleton). The result is
  // immutable and thread-safe to share: any number of instances on any threads may sample it at
  // once. Fails with a message when the clip does not fit the skeleton or a track is too long
  // (more than 2^24 keys).
  static Result<std::shared_ptr<const CompiledClip>> compile(const Clip& clip,
                                                             const Skeleton& skeleton,
                                                             const CompileOptions& options = {});

  ~CompiledClip();
  CompiledClip(const CompiledClip&) = delete;
  CompiledClip& operator=(const CompiledClip&) = delete;

  const std::string& name() const;
  // Size of the local-transform output: the skeleton's joint count.
  std::size_t joint_count() const;
  // Size of the float output: Clip::float_count() (morph weights and properties at each channel's
  // Channel::float_offset).
  std::size_t float_count() const;
  // The clip's time line in seconds, as Clip::start_time() / duration().
  float start_time() const;
  float duration() const;
  KeyStorage storage() const;
  // A process-unique id, never reused; contexts use it to notice that they changed clips.
  std::uint64_t id() const;

  // Internal: the sampling layout, for the kernels.
  const detail::ClipLayout& layout() const { return *layout_; }

 private:
  explicit CompiledClip(std::unique_ptr<const detail::ClipLayout> layout);
  std::unique_ptr<const detail::ClipLayout> layout_;
};

}  // namespace inbetween::batch
