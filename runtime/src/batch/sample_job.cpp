#include "inbetween/batch/sample_job.h"

#include <cassert>
#include <cmath>

#include "layout.h"

namespace inbetween::batch {

namespace detail {

InstanceRun begin_instance(const ClipLayout& layout, const SampleInstance& instance,
                           RotationBlend blend) {
  InstanceRun run;
  // The reference's own time mapping, in double precision. Inside the clip every mode maps a
  // time to start + (time − start), which is what map_time computes there too (fmod returns its
  // argument unchanged when it is below the divisor), so that case skips the call.
  const double start = layout.start_s;
  const double local = instance.time_s - start;
  run.time_s = local >= 0.0 && local < double(layout.duration_s)
                   ? start + local
                   : map_time(instance.time_s, start, layout.duration_s, instance.loop);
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

void sample(const CompiledClip& clip, SamplingContext& context, double time_s, LoopMode loop,
            std::span<Transform> local, std::span<float> floats, RotationBlend rotation_blend) {
  const SampleInstance instance{&clip, &context, time_s, loop, local, floats};
  SampleJob job;
  job.instances = std::span<const SampleInstance>(&instance, 1);
  job.rotation_blend = rotation_blend;
  job.run();
}

}  // namespace inbetween::batch
