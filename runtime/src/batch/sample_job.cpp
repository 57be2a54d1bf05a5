#include "inbetween/batch/sample_job.h"

#include <cassert>
#include <cmath>

#include "layout.h"
#include "sampling_steps.h"

namespace inbetween::batch {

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
    kernels.sample_instance(instance, rotation_blend, outputs);
  }
}

double sampled_time(const CompiledClip& clip, double time_s, LoopMode loop) {
  const detail::ClipLayout& layout = clip.layout();
  return detail::fast_map_time(time_s, layout.time_line, loop);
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
