#include "inbetween/root_motion.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "inbetween/reference_evaluator.h"

namespace inbetween {

namespace {

constexpr double kPi = std::numbers::pi;

double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * kPi);
  return a <= -kPi ? a + 2.0 * kPi : a;
}

glm::dvec3 rotate_y(double yaw, const glm::dvec3& p) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * p.x + s * p.z, 0.0, -s * p.x + c * p.z};
}

// frame ∘ frame ∘ … (n ≥ 0 times), by squaring.
GroundFrame power(GroundFrame frame, std::int64_t n) {
  GroundFrame result;
  while (n > 0) {
    if (n & 1) result = compose(result, frame);
    frame = compose(frame, frame);
    n >>= 1;
  }
  return result;
}

}  // namespace

GroundFrame compose(const GroundFrame& a, const GroundFrame& b) {
  return {a.position + rotate_y(a.yaw_rad, b.position), wrap_angle(a.yaw_rad + b.yaw_rad)};
}

GroundFrame inverse(const GroundFrame& a) {
  return {-rotate_y(-a.yaw_rad, a.position), wrap_angle(-a.yaw_rad)};
}

double yaw_of(const glm::dquat& q) {
  if (q.y == 0.0 && q.w == 0.0) return 0.0;
  return wrap_angle(2.0 * std::atan2(q.y, q.w));
}

GroundFrame ground_frame_of(const Transform& root_local) {
  return {{double(root_local.translation.x), 0.0, double(root_local.translation.z)},
          yaw_of(glm::dquat(root_local.rotation))};
}

Transform with_ground_frame(const Transform& root_local, const GroundFrame& ground) {
  Transform out = root_local;
  out.translation.x = float(ground.position.x);
  out.translation.z = float(ground.position.z);
  const double turn = ground.yaw_rad - yaw_of(glm::dquat(root_local.rotation));
  const glm::dquat about_y(std::cos(turn / 2.0), 0.0, std::sin(turn / 2.0), 0.0);
  out.rotation = glm::quat(glm::normalize(about_y * glm::dquat(root_local.rotation)));
  return out;
}

Result<std::int32_t> motion_root(const Clip& clip, const Skeleton& skeleton,
                                 std::string_view name) {
  if (!name.empty()) {
    const std::int32_t joint = skeleton.find_joint(name);
    if (joint < 0) return make_error("the skeleton has no joint '", name, "'");
    return joint;
  }
  auto depth = [&](std::int32_t joint) {
    int d = 0;
    for (std::int32_t p = skeleton.parents()[std::size_t(joint)]; p != kNoParent;
         p = skeleton.parents()[std::size_t(p)]) {
      ++d;
    }
    return d;
  };
  std::int32_t best = -1;
  for (const Channel& channel : clip.channels()) {
    if (channel.target.path != TargetPath::kTranslation) continue;
    if (best < 0 || depth(channel.target.joint) < depth(best)) best = channel.target.joint;
  }
  if (best < 0) return make_error("clip '", clip.name(), "' translates no joint: no root motion");
  return best;
}

RootMotion::RootMotion(const Clip& clip, const Skeleton& skeleton, std::int32_t root)
    : clip_(clip), skeleton_(skeleton), root_(root) {
  for (const Channel& channel : clip.channels()) {
    if (channel.target.joint != root) continue;
    if (channel.target.path == TargetPath::kTranslation) translation_ = &channel.track;
    if (channel.target.path == TargetPath::kRotation) rotation_ = &channel.track;
  }
  start_ = ground_at_clip_time(clip.start_time());
  start_inverse_ = inverse(start_);
  cycle_ = compose(start_inverse_, ground_at_clip_time(clip.end_time()));
}

GroundFrame RootMotion::ground_at_clip_time(double clip_time_s) const {
  const Transform& rest = skeleton_.rest_pose()[std::size_t(root_)];
  glm::dvec3 t(rest.translation);
  glm::dquat q(rest.rotation);
  double values[4];
  if (translation_) {
    reference::sample_track(*translation_, clip_time_s, std::span(values, 3));
    t = {values[0], values[1], values[2]};
  }
  if (rotation_) {
    reference::sample_track(*rotation_, clip_time_s, std::span(values, 4));
    q = glm::dquat(values[3], values[0], values[1], values[2]);
  }
  return {{t.x, 0.0, t.z}, yaw_of(q)};
}

GroundFrame RootMotion::at(double playback_time_s, LoopMode mode) const {
  const double start = clip_.start_time(), duration = clip_.duration();
  if (mode != LoopMode::kLoop || !(duration > 0.0)) {
    const double mapped = map_time(playback_time_s, start, duration, mode);
    return compose(start_inverse_, ground_at_clip_time(mapped));
  }
  const double cycles = std::floor((playback_time_s - start) / duration);
  const double phase = std::clamp(playback_time_s - start - cycles * duration, 0.0, duration);
  const GroundFrame within = compose(start_inverse_, ground_at_clip_time(start + phase));
  const GroundFrame whole =
      cycles >= 0 ? power(cycle_, std::int64_t(cycles)) : inverse(power(cycle_, std::int64_t(-cycles)));
  return compose(whole, within);
}

GroundFrame RootMotion::delta(double from_s, double to_s, LoopMode mode) const {
  return compose(inverse(at(from_s, mode)), at(to_s, mode));
}

Transform RootMotion::in_place(const Transform& root_local) const {
  return with_ground_frame(root_local, start_);
}

SampledRootMotion::SampledRootMotion(const Transform& root_at_start, const Transform& root_at_end)
    : start_(ground_frame_of(root_at_start)),
      start_inverse_(inverse(start_)),
      cycle_(compose(start_inverse_, ground_frame_of(root_at_end))) {}

GroundFrame SampledRootMotion::within_loop(const Transform& root_local) const {
  return compose(start_inverse_, ground_frame_of(root_local));
}

GroundFrame SampledRootMotion::delta(const GroundFrame& from_within, std::int64_t loops,
                                     const GroundFrame& to_within) const {
  // Between two frames only the loops between them count, so the figures stay as exact after
  // hours of playback as in the first loop.
  const GroundFrame wraps = loops >= 0 ? power(cycle_, loops) : inverse(power(cycle_, -loops));
  return compose(inverse(from_within), compose(wraps, to_within));
}

std::int64_t loops_between(double from_playback_s, double from_clip_s, double to_playback_s,
                           double to_clip_s, double duration_s) {
  if (!(duration_s > 0.0)) return 0;
  const double from = std::round((from_playback_s - from_clip_s) / duration_s);
  const double to = std::round((to_playback_s - to_clip_s) / duration_s);
  return std::int64_t(to - from);
}

}  // namespace inbetween
