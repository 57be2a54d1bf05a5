// The batch sampler: one job samples many instances (clip, time, loop mode) into caller-owned
// pose buffers. Its results equal inbetween::reference::sample_clip (same time mapping, clamping,
// shortest-arc SLERP, nlerp, normalised cubic rotations, step keys taken at their exact time)
// to 1e-5 for translations, scales and floats of magnitude up to about 10 (relative beyond) and
// 5e-5 per rotation component; tests/batch checks that on every SIMD target.
//
// A run never allocates, locks, logs or throws; validate() once per job first (it is cheap), since
// run() trusts its input (asserts in debug builds only).
#pragma once

#include <cstdint>
#include <span>

#include "inbetween/batch/compiled_clip.h"
#include "inbetween/batch/sampling_context.h"
#include "inbetween/clip.h"
#include "inbetween/math.h"
#include "inbetween/result.h"

namespace inbetween::batch {

// How kLinear rotation tracks are blended. kNlerp and kCubic tracks are unaffected.
// - kSlerp: exact shortest-arc SLERP (to 5e-5 per component, keys up to 180° apart).
// - kNlerp: normalised lerp on the shortest arc instead, a little cheaper. The rotation it gives
//   is off SLERP's (as an angle, at the worst point of the segment) by at most 0.0012° for keys
//   10° apart, 0.11° at 45°, 0.92° at 90°, 2.23° at 120° and 8.15° at 180°; key times are exact.
//   tests/batch checks these bounds; bench/RESULTS.md has the speed difference.
enum class RotationBlend : std::uint8_t { kSlerp, kNlerp };

// What a run may assume of the outputs it writes.
enum class Outputs : std::uint8_t {
  // Nothing: every run writes every field of `local`, those no channel animates from the
  // skeleton's rest pose (with constant tracks' values).
  kRewritten,
  // Between runs nothing but this instance's own runs writes its outputs (an engine's persistent
  // pose buffer; not the caller, not another instance): the fields no channel animates are
  // written by the first run of a clip into an output (the context remembers which output), and
  // left as they are by the runs after it.
  // Nothing checks the promise: a field no channel animates that the caller changed between runs
  // keeps the change. SamplingContext::prepare() forgets which output was written.
  kKept,
};

// One instance to sample.
struct SampleInstance {
  // The clip, not owned; it must outlive the run.
  const CompiledClip* clip = nullptr;
  // This instance's cursors, not owned; fits(*clip) must hold. Two instances of one run never
  // share a context.
  SamplingContext* context = nullptr;
  // Seconds on the clip's own time line (any finite value), mapped as map_time() does.
  double time_s = 0.0;
  LoopMode loop = LoopMode::kClamp;
  // Outputs, caller-owned: local transforms, at least clip->joint_count() of them (the first
  // joint_count() are written: animated channels sampled, every other field the skeleton's rest
  // transform), and at least clip->float_count() floats (morph weights and properties at each
  // channel's Channel::float_offset). Outputs of two instances must not overlap.
  std::span<Transform> local;
  std::span<float> floats;
};

struct SampleJob {
  // The instances, not owned; they may play different clips.
  std::span<const SampleInstance> instances;
  RotationBlend rotation_blend = RotationBlend::kSlerp;
  Outputs outputs = Outputs::kRewritten;

  // Checks every instance (clip and context set, context fits, outputs large enough, time
  // finite); the error names the instance and what is wrong. Allocates only to build an error.
  Status validate() const;
  // Samples every instance on the calling thread. WorkerPool::run spreads a job over a pool.
  void run() const;
};

// The clip time a job samples at for time_s and loop on clip's time line: map_time (clip.h) bit
// for bit, as run() and WorkerPool::run map every instance, but without its fmod in the usual
// cases. A caller that needs the time a frame shows (the pose server, which also groups
// subscribers by it) asks here instead of mapping the time a second, slower way.
double sampled_time(const CompiledClip& clip, double time_s, LoopMode loop);

// Samples one instance on the calling thread: a SampleJob of one. Asserts what validate() checks.
void sample(const CompiledClip& clip, SamplingContext& context, double time_s, LoopMode loop,
            std::span<Transform> local, std::span<float> floats,
            RotationBlend rotation_blend = RotationBlend::kSlerp);

}  // namespace inbetween::batch
