// The scalar reference evaluator: plain and obviously correct, in double precision, with a binary
// search per track. It is the oracle the batch evaluator is tested against, so it stays simple:
// speed lives in the batch evaluator, never here.
#pragma once

#include <span>

#include "inbetween/clip.h"
#include "inbetween/pose.h"
#include "inbetween/skeleton.h"
#include "inbetween/track.h"

namespace inbetween::reference {

// Samples a track at time_s (seconds on the track's own time line, finite). Before the first key
// it holds the first value, after the last key the last value. out.size() must be
// track.components(). Rotation keys are read as the double-precision normalisation of the stored
// floats, so rotations come out unit length to double precision, as x, y, z, w.
void sample_track(const Track& track, double time_s, std::span<double> out);
void sample_track(const Track& track, double time_s, std::span<float> out);

// Samples a clip at clip_time_s after map_time: every joint starts at its rest transform, then
// each channel overwrites its target. pose is resized to the skeleton and the clip's floats.
void sample_clip(const Clip& clip, const Skeleton& skeleton, double time_s, LoopMode mode,
                 Pose& pose);

}  // namespace inbetween::reference
