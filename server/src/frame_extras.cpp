#include "inbetween/server/frame_extras.h"

#include <algorithm>
#include <cmath>

#include "inbetween/pose.h"
#include "inbetween/server/tick_evaluator.h"

namespace inbetween::server {

GroundFrame RootTracker::advance(const Transform& root_local, double time_s, double clip_time_s,
                                 LoopMode loop, double duration_s, bool chained) {
  const GroundFrame within = motion.within_loop(root_local);
  GroundFrame delta;
  if (chained && live) {
    const std::int64_t loops =
        loop == LoopMode::kLoop
            ? loops_between(last_time_s, last_clip_s, time_s, clip_time_s, duration_s)
            : 0;
    delta = motion.delta(last_within, loops, within);
  }
  last_within = within;
  last_time_s = time_s;
  last_clip_s = clip_time_s;
  live = true;
  return delta;
}

void RootMotionStream::record(const GroundFrame& delta) {
  total = compose(total, delta);
  wire = protocol::RootMotion(
      protocol::Vec3(float(delta.position.x), 0.0f, float(delta.position.z)), float(delta.yaw_rad),
      total.position.x, total.position.z, total.yaw_rad);
}

std::optional<Refusal> resolve_root_motion(std::span<const LibraryClip* const> clips,
                                           RootMotionStream& out) {
  const LibraryClip& first = *clips.front();
  const Skeleton& skeleton = first.skeleton();
  if (out.joint >= 0 && out.requested_joint.empty()) {
    // Chosen before (a layer change): the character keeps its root.
  } else if (!out.requested_joint.empty()) {
    out.joint = skeleton.find_joint(out.requested_joint);
    if (out.joint < 0) {
      return Refusal{protocol::ErrorCode::UnknownJoint,
                     "root motion: the skeleton has no joint '" + out.requested_joint + "'"};
    }
  } else {
    // The first clip that translates a joint chooses (an idle layer may translate none).
    for (const LibraryClip* clip : clips) {
      if (clip->motion_root >= 0) {
        out.joint = clip->motion_root;
        break;
      }
    }
    if (out.joint < 0) {
      return Refusal{protocol::ErrorCode::UnknownJoint,
                     "root motion: clip '" + first.name +
                         "' translates no joint; name the motion root (RootMotionRequest.joint)"};
    }
  }
  out.trackers.clear();
  std::vector<Transform> pose(skeleton.joint_count());
  for (const LibraryClip* clip : clips) {
    const ClipTimeline& timeline = clip->clip();
    sample_pose(*clip->prepared, skeleton, timeline.start_time(), LoopMode::kClamp, pose);
    const Transform at_start = pose[std::size_t(out.joint)];
    sample_pose(*clip->prepared, skeleton, timeline.end_time(), LoopMode::kClamp, pose);
    out.trackers.push_back(
        {SampledRootMotion(at_start, pose[std::size_t(out.joint)]), {}, 0.0, 0.0, false});
  }
  out.pose.resize(skeleton.joint_count());
  out.model.resize(skeleton.joint_count());
  // A composition's layers each put their root in place before the blend (unused for a clip).
  out.layer_poses.assign(clips.size(), std::vector<Transform>(skeleton.joint_count()));
  out.record({});
  return std::nullopt;
}

void put_root_in_place(RootMotionStream& stream, const LibraryClip& clip,
                       std::span<const Transform> sampled, double time_s, double clip_time_s,
                       LoopMode loop, bool chained, bool model_space) {
  std::copy(sampled.begin(), sampled.end(), stream.pose.begin());
  Transform& root = stream.pose[std::size_t(stream.joint)];
  RootTracker& tracker = stream.trackers.front();
  stream.record(
      tracker.advance(root, time_s, clip_time_s, loop, clip.clip().duration(), chained));
  root = tracker.motion.in_place(root);
  if (model_space) local_to_model(clip.skeleton(), stream.pose, stream.model);
}

void append_crossed_events(const LibraryClip& clip, LoopMode loop, double from_s, double to_s,
                           std::uint16_t layer, std::vector<EventCrossing>& crossings,
                           std::vector<protocol::FrameEventView>& out) {
  if (clip.events.empty()) return;
  const ClipTimeline& timeline = clip.clip();
  events_crossed(clip.events, timeline.start_time(), timeline.duration(), loop, from_s, to_s,
                 crossings);
  for (const EventCrossing& crossing : crossings) {
    const ClipEvent& event = clip.events[crossing.event];
    out.push_back({event.name, event.time_s, layer});
  }
}

}  // namespace inbetween::server
