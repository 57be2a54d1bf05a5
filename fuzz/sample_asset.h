// What the fuzz targets of the importers do with an asset they loaded: compile every clip for the
// batch evaluator and sample it, and the scalar reference evaluator, at times before, inside and
// after the clip in every loop mode, as the server and `inbetween sample` would.
#pragma once

#include <memory>
#include <vector>

#include "inbetween/asset.h"
#include "inbetween/batch/compiled_clip.h"
#include "inbetween/batch/sample_job.h"
#include "inbetween/batch/sampling_context.h"
#include "inbetween/pose.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween::fuzz {

inline void sample_asset(const Asset& asset) {
  // Times relative to the clip: before it, at its ends, inside and long after.
  constexpr double kTimeFractions[] = {-0.5, 0.0, 0.37, 1.0, 2.25};
  constexpr LoopMode kModes[] = {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong};
  for (const Clip& clip : asset.clips) {
    Result<std::shared_ptr<const batch::CompiledClip>> compiled =
        batch::CompiledClip::compile(clip, asset.skeleton);
    if (!compiled) continue;
    const batch::CompiledClip& c = **compiled;
    batch::SamplingContext context(c);
    std::vector<Transform> local(c.joint_count());
    std::vector<float> floats(c.float_count());
    Pose pose;
    for (LoopMode mode : kModes) {
      for (double fraction : kTimeFractions) {
        const double time_s = double(c.start_time()) + fraction * double(c.duration());
        batch::sample(c, context, time_s, mode, local, floats);
        batch::sample(c, context, time_s, mode, local, floats, batch::RotationBlend::kNlerp);
        reference::sample_clip(clip, asset.skeleton, time_s, mode, pose);
      }
    }
  }
}

}  // namespace inbetween::fuzz
