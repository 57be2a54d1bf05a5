// The compiled sampling layout behind CompiledClip (private to the batch module).
//
// A clip's tracks become lanes: a vec3 track (translation, scale) is one lane of 3 rows, a
// rotation one lane of 4 rows, and every component of a float array (morph weights, properties)
// one lane of 1 row. A vec3 or rotation track whose keys never change gets no lane: its value is
// written with the rest pose (ClipLayout::rest_image). Lanes of one kind, interpolation and time
// source are grouped into blocks of up to kLanes. A grid block's keys are stored key after key,
// row after row, lane after lane:
//   keys[(key · rows + row) · lane_stride + lane]
// so one load gives a row of up to 16 lanes at one key; lane_stride is the block's lane count
// rounded up to a multiple of 4 (1 or 2 for the smallest), so a block of three tracks is not
// padded to 16. Linear rotation blocks stored as floats also store each segment's θ² after their
// keys (Block::angles). Cubic blocks
// have 3 × components rows per key: the value, then M0 = Δt_after · out-tangent (start tangent
// of the segment the key begins), then M1 = Δt_before · in-tangent (end tangent of the segment
// the key ends).
//
// Rotation keys of kLinear and kNlerp blocks are put on one hemisphere: key k is stored negated
// when needed so that stored keys k and k + 1 have a non-negative dot product, decided in double
// precision exactly as the reference decides its per-pair negation (which matters for keys 180°
// apart, where float rounding could decide the other way). Whether a stored key is negated is
// kept in the lowest mantissa bit of its w (at most one unit in the last place of w, about 6e-8):
// the kernel reads it for free with the key and negates the result back, so results equal the
// reference's component for component, and no extra byte is stored.
//
// Quantized grid blocks (CompileOptions::quantize; step and linear vec3 tracks, step, linear and
// nlerp rotations): every value is 16 bits, laid out like the floats above.
// - Rotation components c ∈ [−1, 1] are stored as the int16 round(c · 32767); w is rounded to the
//   nearest integer of the parity that is the hemisphere flag (its lowest bit, as for floats), so
//   a component is off by at most 1/32767 ≈ 3.1e-5 and a key by at most 0.0036° as a rotation.
// - vec3 components are normalised per lane and row to the range of that component over the
//   track's keys: the uint16 q decodes to offset + q · scale, scale = (max − min) / 65535, so a
//   value is off by at most half a step, (max − min) / 131070 ≈ 7.6e-6 of the range, plus float
//   rounding.
//
// Time sources:
// - kGrid: every lane shares one array of key times (a Grid). The key index and the segment
//   parameter are computed once per instance and grid, in double precision exactly like the
//   reference evaluator, then broadcast.
// - kFree: each lane has its own key times. Its keys are stored as records [time, rows…]
//   (Block::lane_base). When the lanes have about as many keys each (no more than a quarter of
//   padding), key after key, the block's lanes side by side: lanes then read records close to
//   each other's, and playback walks through the block's keys as one forward stream, which the
//   hardware prefetches, instead of one stream per lane. Otherwise lane after lane, so that no
//   lane is padded to the longest. Gathers fetch one row of 16 lanes. Each lane has a cursor in the
//   SamplingContext, which also caches the lane's current segment (both key times, the time of
//   the key after, and both keys, laid out like a grid block's key rows), so a frame that crosses
//   no key reads nothing from the clip and one that does gathers only the new keys.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "inbetween/batch/sample_job.h"
#include "inbetween/batch/sampling_context.h"
#include "inbetween/batch/simd_target.h"
#include "inbetween/clip.h"
#include "inbetween/math.h"
#include "inbetween/skeleton.h"
#include "inbetween/track.h"

namespace inbetween::batch::detail {

// The layout's lane count: the widest float vector (AVX-512). Narrower targets run a block as
// 2 (AVX2) or 4 (SSE4, NEON, scalar) groups of lanes.
inline constexpr int kLanes = 16;
inline constexpr std::size_t kAlignment = 64;

// A Transform as floats: translation at 0, rotation (x, y, z, w) at 3, scale at 7.
inline constexpr int kTransformFloats = 10;
inline constexpr int kTranslationOffset = 0;
inline constexpr int kRotationOffset = 3;
inline constexpr int kScaleOffset = 7;

enum class LaneKind : std::uint8_t { kVec3, kQuat, kScalar };
enum class TimeSource : std::uint8_t { kGrid, kFree };

inline int components_of(LaneKind kind) {
  return kind == LaneKind::kVec3 ? 3 : kind == LaneKind::kQuat ? 4 : 1;
}

// Key times shared by many lanes.
struct Grid {
  std::vector<float> times;  // strictly increasing
  bool uniform = false;      // spacing within a quarter step of start + k · step
  double start_s = 0.0;
  double inv_step = 0.0;  // uniform grids: 1 / step, in keys per second
  bool cubic = false;     // some block on this grid is cubic (needs the Hermite basis)
};

struct alignas(kAlignment) Block {
  // Where lane l writes: for kVec3 and kQuat an index into the Transform array seen as floats
  // (joint · 10 + field offset), for kScalar an index into the float output.
  std::int32_t out_index[kLanes];
  // kFree: each lane's key count (padding lanes: 1).
  std::int32_t lane_keys[kLanes];
  // kFree: where each lane's key records start in `keys` (floats). A record is the key's time
  // then its rows: 1 + rows floats. Key k of lane l is record (k << key_shift) · (1 + rows) +
  // lane_base[l]: lane after lane (key_shift 0), or key after key with 2^key_shift lanes side by
  // side (the block's lane count rounded up to a power of two).
  std::int32_t lane_base[kLanes];

  LaneKind kind = LaneKind::kVec3;
  Interpolation interpolation = Interpolation::kStep;
  TimeSource time_source = TimeSource::kGrid;
  std::uint8_t lane_count = 0;  // valid lanes, 1..kLanes, lanes [0, lane_count)
  // Lane l writes at out_index[0] + l · stride (stride 10 for transforms: consecutive joints;
  // 1 for floats: consecutive floats), so the kernel needs no per-lane index.
  bool strided = false;
  // Blocks from this one on (itself included) that have the same kind, interpolation, time
  // source and grid (and, for kFree blocks, `strided`): one kernel call samples them all.
  std::int32_t run_length = 1;
  std::int32_t rows = 0;            // floats per lane per key
  std::int32_t key_count = 0;       // keys stored per lane (kFree: the largest lane key count)
  std::int32_t grid = -1;           // kGrid: index into ClipLayout::grids
  std::int32_t cursor_offset = 0;   // kFree: this block's first lane cursor in the context
  std::int32_t segment_offset = 0;  // kFree: its cached segments in the context (floats)
  std::int32_t search_step = 0;  // kFree: the largest power of two ≤ key_count − 1 (0: one key)
  std::int32_t key_shift = 0;    // kFree: see lane_base
  // kGrid: floats (or 16-bit values) from one lane of a key row to the same lane of the next row:
  // keys[(key · rows + row) · lane_stride + lane]. 1, 2, or the lane count rounded up to a
  // multiple of 4, so a block of a few tracks is not padded to 16 lanes. A kernel group loads
  // Lanes(d) values from a row even when lane_stride is smaller; the lanes past lane_count read
  // the next rows (or the arena's slack), compute garbage and are never stored.
  std::int32_t lane_stride = kLanes;
  // kGrid, CompileOptions::quantize: the keys are 16-bit integers (layout.h's header says how).
  bool quantized = false;
  // Into the layout's arena (64-byte aligned; a block in it is not). Quantized blocks: `keys` holds
  // the decoding parameters of vec3 lanes (offset rows then scale rows, rows × lane_stride floats
  // each; none for rotations) and `qkeys` the 16-bit keys.
  const float* keys = nullptr;
  const std::uint16_t* qkeys = nullptr;
  // Float kGrid blocks of kLinear rotations: θ² per segment, angles[k · lane_stride + lane] for
  // the segment from key k to k + 1 (θ = acos of the keys' dot product on one hemisphere), so that
  // SLERP's weights need no arc cosine (kernels.cpp). After the keys in the arena; else null.
  const float* angles = nullptr;
};

// Fields of one joint that no channel animates, copied from the rest pose each run.
struct RestRun {
  std::int32_t offset = 0;  // into the Transform array seen as floats
  std::int32_t count = 0;   // 1..10
  float values[kTransformFloats] = {};
};

// A stretch of the Transform array (seen as floats) that a run fills from the rest image. Spans
// cover every float no channel writes, and may cover animated floats between them too, which the
// kernels then overwrite: one copy of a few hundred bytes is cheaper than a dozen of 12.
struct RestSpan {
  std::int32_t offset = 0;
  std::int32_t count = 0;
};

// A clip's time line, with the reciprocals that let fast_map_time (sampling_steps.h) multiply
// where map_time divides.
struct TimeLine {
  double start_s = 0.0;
  double duration_s = 0.0;
  double inv_duration = 0.0;         // 1 / duration (0 for an empty clip)
  double inv_double_duration = 0.0;  // 1 / (2 · duration): ping-pong's period
  static TimeLine of(float start_s, float duration_s) {
    TimeLine line;
    line.start_s = start_s;
    line.duration_s = duration_s;
    if (duration_s > 0.0f) {
      line.inv_duration = 1.0 / line.duration_s;
      line.inv_double_duration = 1.0 / (2.0 * line.duration_s);
    }
    return line;
  }
};

struct AlignedFree {
  void operator()(float* p) const { ::operator delete[](p, std::align_val_t(kAlignment)); }
};

struct ClipLayout {
  std::string name;
  std::size_t joint_count = 0;
  std::size_t float_count = 0;
  TimeLine time_line;  // the clip's start and duration (Clip's floats, as doubles)
  std::uint64_t id = 0;
  KeyStorage storage;

  std::vector<Grid> grids;
  std::vector<Block> blocks;  // grid blocks first, ordered by grid; then free blocks
  // The fields no channel writes, exactly (for threads that share an instance), …
  std::vector<RestRun> rest;
  // … and the same as a few larger copies from rest_image (joint_count × 10 floats: the rest pose,
  // with constant tracks' values in place), for a thread that then samples every block.
  std::vector<float> rest_image;
  std::vector<RestSpan> rest_spans;
  std::size_t lane_cursor_count = 0;  // kFree lanes (16 per free block)
  // Floats of cached segments per context: per free block, kLanes × (3 times + 2 keys of rows).
  std::size_t segment_floats = 0;
  std::unique_ptr<float[], AlignedFree> arena;
  std::size_t arena_floats = 0;
};

// The segment of a grid at one time, shared by all its blocks.
struct GridSample {
  std::int32_t k0 = 0;       // key at or before the time
  std::int32_t k1 = 0;       // the next key (k0 itself when the time is at or past the last key)
  std::int32_t segment = 0;  // the segment whose angles SLERP reads: k0, or the last at the end
  float s = 0.0f;            // segment parameter in [0, 1)
  float h00 = 1.0f, h10 = 0.0f, h01 = 0.0f, h11 = 0.0f;  // Hermite basis at s
};

// What the kernels need about one instance.
struct InstanceRun {
  double time_s = 0.0;   // mapped onto the clip's time line
  float time_hi = 0.0f;  // time_s ≈ time_hi + time_lo, for exact comparisons in float
  float time_lo = 0.0f;
  float* local = nullptr;   // Transform array as floats
  float* floats = nullptr;  // float outputs
  std::int32_t* lane_cursors = nullptr;
  float* segments = nullptr;
  std::atomic<std::int32_t>* grid_cursors = nullptr;
  RotationBlend rotation_blend = RotationBlend::kSlerp;
};

// One SIMD target's kernels.
struct KernelTable {
  // Samples one whole instance on the calling thread: binds its context, writes the rest pose,
  // samples every block.
  void (*sample_instance)(const SampleInstance& instance, RotationBlend blend, Outputs outputs);
  // Samples blocks [first, last) of layout for one instance (a pool's share of it).
  void (*sample_blocks)(const ClipLayout& layout, std::size_t first, std::size_t last,
                        const InstanceRun& run);
  // model[j] = model[parent] · to_matrix(local[j]) in evaluation order.
  void (*local_to_model)(const Skeleton& skeleton, const Transform* local, glm::mat4* model);
};

// The kernels of the active target (simd_target.cpp).
const KernelTable& active_kernels();
// The kernels of one target, or null when it is not compiled in or the CPU cannot run it
// (kernels.cpp).
const KernelTable* kernels_for(SimdTarget target);

// Makes context's cursors belong to layout: when they belonged to another clip, every
// per-track-cursor lane is marked empty. Called on the thread that starts a run, before any
// thread samples the instance (an instance split across threads shares its context). Inline: every
// run starts with it, and it is one comparison when the clip is the same.
inline void bind_context(SamplingContext& context, const ClipLayout& layout) {
  const SamplingContext::Cursors cursors = context.cursors();
  if (*cursors.clip_id == layout.id) return;
  // Cursors and cached segments of another clip mean nothing here: −1 marks a lane's cache empty.
  std::fill_n(cursors.lanes, layout.lane_cursor_count, -1);
  *cursors.rest_written = nullptr;
  *cursors.clip_id = layout.id;
}

// Writes only the rest-pose fields of local (a Transform array as floats) that no channel
// animates, for instances split across threads. (A whole instance's run copies the rest spans,
// animated fields between them included, which its blocks then overwrite.)
void copy_rest_exact(const ClipLayout& layout, float* local);

}  // namespace inbetween::batch::detail
