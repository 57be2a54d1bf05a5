#include "inbetween/batch/sample_job.h"

#include <cassert>
#include <cmath>

#include "layout.h"

namespace inbetween::batch {

namespace detail {

// map_time (clip.h), bit for bit, without its fmod in the usual cases: glibc's fmod takes tens of
// nanoseconds for a time many loops into a clip, as much as sampling a few dozen joints.
//
// map_time returns start + phase with phase = fmod(local, period) (period: the duration, twice it
// for ping-pong, then mirrored), local = time − start. For local ≥ 0 take n = ⌊local / period⌋
// (truncating a quotient below 2^29); n · period is then exact, because period has a float's
// 24-bit mantissa and n at most 29 bits. If n is the true quotient, local − n · period is fmod's
// exact result, which is representable, so the subtraction is exact too; if the quotient was
// rounded across an integer, the difference falls outside [0, period) (a nonzero difference never
// rounds to zero, and rounding keeps it on its side of the representable period) and the call
// falls back to map_time itself.
double fast_map_time(double time_s, float start_s, float duration_s, LoopMode mode) {
  const double start = start_s;
  const double duration = duration_s;
  const double local = time_s - start;
  if (local >= 0.0 && local < duration) return start + local;  // every mode, fmod(x, y) = x
  if (mode != LoopMode::kClamp && local >= 0.0 && duration > 0.0) {
    const double period = mode == LoopMode::kLoop ? duration : 2.0 * duration;
    const double quotient = local / period;
    if (quotient < 536870912.0) {  // 2^29
      const double n = double(static_cast<std::int64_t>(quotient));
      const double phase = local - n * period;
      if (phase >= 0.0 && phase < period) {
        if (mode == LoopMode::kLoop) return start + phase;
        return start + (phase <= duration ? phase : 2.0 * duration - phase);
      }
    }
  }
  return map_time(time_s, start, duration, mode);
}

InstanceRun begin_instance(const ClipLayout& layout, const SampleInstance& instance,
                           RotationBlend blend) {
  InstanceRun run;
  run.time_s = fast_map_time(instance.time_s, layout.start_s, layout.duration_s, instance.loop);
  run.time_hi = static_cast<float>(run.time_s);
  run.time_lo = static_cast<float>(run.time_s - double(run.time_hi));
  run.local = reinterpret_cast<float*>(instance.local.data());
  run.floats = instance.floats.data();
  const SamplingContext::Cursors cursors = instance.context->cursors();
  run.lane_cursors = cursors.lanes;
  run.segments = cursors.segments;
  run.grid_cursors = cursors.grids;
  run.rotation_blend = blend;
  return run;
}

}  // namespace detail

static_assert(sizeof(Transform) == detail::kTransformFloats * sizeof(float) &&
                  offsetof(Transform, rotation) == detail::kRotationOffset * sizeof(float) &&
                  offsetof(Transform, scale) == detail::kScaleOffset * sizeof(float),
              "the kernels write Transforms as 10 packed floats");

Status SampleJob::validate() const {
  for (std::size_t i = 0; i < instances.size(); ++i) {
    const SampleInstance& instance = instances[i];
    if (instance.clip == nullptr) return make_error("sample instance ", i, ": no clip");
    const CompiledClip& clip = *instance.clip;
    if (instance.context == nullptr) {
      return make_error("sample instance ", i, " (clip '", clip.name(), "'): no context");
    }
    if (!instance.context->fits(clip)) {
      return make_error("sample instance ", i, " (clip '", clip.name(),
                        "'): the context was not prepared for this clip");
    }
    if (instance.local.size() < clip.joint_count()) {
      return make_error("sample instance ", i, " (clip '", clip.name(), "'): local has room for ",
                        instance.local.size(), " transforms, the clip needs ", clip.joint_count());
    }
    if (instance.floats.size() < clip.float_count()) {
      return make_error("sample instance ", i, " (clip '", clip.name(), "'): floats has room for ",
                        instance.floats.size(), " values, the clip needs ", clip.float_count());
    }
    if (!std::isfinite(instance.time_s)) {
      return make_error("sample instance ", i, " (clip '", clip.name(), "'): time ",
                        instance.time_s, " is not finite");
    }
  }
  return {};
}

void SampleJob::run() const {
  assert(validate().ok());
  const detail::KernelTable& kernels = detail::active_kernels();
  for (const SampleInstance& instance : instances) {
    const detail::ClipLayout& layout = instance.clip->layout();
    detail::bind_context(*instance.context, layout);
    const detail::InstanceRun run = detail::begin_instance(layout, instance, rotation_blend);
    detail::copy_rest(layout, run.local);
    kernels.sample_blocks(layout, 0, layout.blocks.size(), run);
  }
}

double sampled_time(const CompiledClip& clip, double time_s, LoopMode loop) {
  const detail::ClipLayout& layout = clip.layout();
  return detail::fast_map_time(time_s, layout.start_s, layout.duration_s, loop);
}

void sample(const CompiledClip& clip, SamplingContext& context, double time_s, LoopMode loop,
            std::span<Transform> local, std::span<float> floats, RotationBlend rotation_blend) {
  const SampleInstance instance{&clip, &context, time_s, loop, local, floats};
  SampleJob job;
  job.instances = std::span<const SampleInstance>(&instance, 1);
  job.rotation_blend = rotation_blend;
  job.run();
}

}  // namespace inbetween::batch
