#include "inbetween/characters/interpolation_buffer.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace inbetween::characters {

void ServerClock::observe(double server_time_s, double local_time_s) {
  const double offset = server_time_s - local_time_s;
  // Keep a monotonic queue: a newer sample with a larger offset makes older, smaller ones useless.
  while (!samples_.empty() && samples_.back().offset_s <= offset) samples_.pop_back();
  samples_.push_back({local_time_s, offset});
  while (samples_.size() > 1 && samples_.front().local_time_s < local_time_s - window_s_) {
    samples_.pop_front();
  }
}

double ServerClock::server_now(double local_time_s) const {
  assert(valid());
  return local_time_s + samples_.front().offset_s;
}

const char* to_string(PlayoutState state) {
  switch (state) {
    case PlayoutState::kEmpty: return "empty";
    case PlayoutState::kWaiting: return "waiting";
    case PlayoutState::kInterpolating: return "interpolating";
    case PlayoutState::kDry: return "dry";
  }
  return "?";
}

glm::quat slerp_shortest(const glm::quat& a, const glm::quat& b_in, float s) {
  float dot = glm::dot(a, b_in);
  const glm::quat b = dot < 0.0f ? -b_in : b_in;
  dot = std::min(std::abs(dot), 1.0f);
  if (dot > 0.9995f) return glm::normalize(a * (1.0f - s) + b * s);  // sin θ ≈ 0: lerp is exact
  const float theta = std::acos(dot);
  const float sin_theta = std::sin(theta);
  return a * (std::sin((1.0f - s) * theta) / sin_theta) + b * (std::sin(s * theta) / sin_theta);
}

InterpolationBuffer::InterpolationBuffer(std::size_t joint_count, std::size_t capacity)
    : joint_count_(joint_count), capacity_(std::max<std::size_t>(capacity, 2)) {}

void InterpolationBuffer::push(const Snapshot& snapshot) {
  assert(snapshot.joints.size() == joint_count_);
  ++stats_.frames_received;
  if (any_sequence_ && snapshot.sequence > newest_sequence_ + 1) {
    stats_.frames_lost += snapshot.sequence - newest_sequence_ - 1;
  }
  if (!any_sequence_ || snapshot.sequence > newest_sequence_) {
    newest_sequence_ = snapshot.sequence;
    any_sequence_ = true;
  }
  if (snapshot.server_time_s <= last_playout_s_) {
    // Its time has been played already, but after a stall it may still be the best left bracket
    // for the next playout time; only a frame older than the current left bracket is useless.
    ++stats_.frames_late;
    if (!frames_.empty() && snapshot.server_time_s <= frames_.front().server_time_s) return;
  }
  auto at = std::lower_bound(
      frames_.begin(), frames_.end(), snapshot.server_time_s,
      [](const Snapshot& frame, double time_s) { return frame.server_time_s < time_s; });
  if (at != frames_.end() && at->server_time_s == snapshot.server_time_s) return;  // duplicate
  frames_.insert(at, snapshot);
  while (frames_.size() > capacity_) frames_.pop_front();
}

PlayoutState InterpolationBuffer::sample(double playout_time_s, std::span<Transform> out,
                                         double* clip_time_s) {
  assert(out.size() == joint_count_);
  if (frames_.empty()) return PlayoutState::kEmpty;
  ++stats_.samples;
  last_playout_s_ = std::max(last_playout_s_, playout_time_s);

  // Frames entirely before the playout time are no longer needed, except the one just before it.
  while (frames_.size() > 1 && frames_[1].server_time_s <= playout_time_s) frames_.pop_front();

  auto show = [&](const Snapshot& frame) {
    std::copy(frame.joints.begin(), frame.joints.end(), out.begin());
    if (clip_time_s) *clip_time_s = frame.clip_time_s;
  };
  const Snapshot& oldest = frames_.front();
  if (playout_time_s < oldest.server_time_s) {
    show(oldest);
    return PlayoutState::kWaiting;
  }
  if (frames_.size() == 1) {
    show(oldest);
    ++stats_.dry_samples;
    if (!was_dry_) ++stats_.dry_events;
    was_dry_ = true;
    return PlayoutState::kDry;
  }
  was_dry_ = false;
  const Snapshot& a = frames_[0];
  const Snapshot& b = frames_[1];
  const double span_s = b.server_time_s - a.server_time_s;
  const float s = static_cast<float>((playout_time_s - a.server_time_s) / span_s);
  for (std::size_t j = 0; j < joint_count_; ++j) {
    const Transform& ta = a.joints[j];
    const Transform& tb = b.joints[j];
    out[j].translation = glm::mix(ta.translation, tb.translation, s);
    out[j].rotation = slerp_shortest(ta.rotation, tb.rotation, s);
    out[j].scale = glm::mix(ta.scale, tb.scale, s);
  }
  if (clip_time_s) {
    // Across a loop wrap the clip time jumps back; report the nearer frame's time there.
    *clip_time_s = b.clip_time_s >= a.clip_time_s
                       ? a.clip_time_s + (b.clip_time_s - a.clip_time_s) * s
                       : (s < 0.5f ? a.clip_time_s : b.clip_time_s);
  }
  return PlayoutState::kInterpolating;
}

}  // namespace inbetween::characters
