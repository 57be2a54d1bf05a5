// Client-side interpolation (jitter) buffer for networked characters.
//
// Poses arrive over the network at the server's tick, with jitter, bursts and losses. A game
// client does not show them as they arrive: it plays the stream a fixed delay behind its estimate
// of the server clock and interpolates between the two received frames around that playout time
// (lerp for translation and scale, shortest-arc SLERP for rotation). A delay of two or three ticks
// hides jitter and single lost frames; when the stream stalls longer than the delay the buffer
// runs dry, holds the newest pose and says so.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <span>
#include <vector>

#include "inbetween/math.h"

namespace inbetween::characters {

// Estimates the server clock from frame time stamps. Each frame gives one sample of
// offset = server_time − local_receive_time = clock offset − network delay. The network only adds
// delay, so the largest offset seen over a recent window (the least-delayed frame) is the best
// estimate; the window lets the estimate follow clock drift.
class ServerClock {
 public:
  explicit ServerClock(double window_s = 2.0) : window_s_(window_s) {}

  // A frame stamped server_time_s arrived at local_time_s (any local monotonic clock, seconds).
  void observe(double server_time_s, double local_time_s);
  bool valid() const { return !samples_.empty(); }
  // The estimated server time now; only meaningful when valid().
  double server_now(double local_time_s) const;

 private:
  struct Sample {
    double local_time_s;
    double offset_s;
  };
  double window_s_;
  std::deque<Sample> samples_;  // offsets in decreasing order: a monotonic queue
};

// One received pose.
struct Snapshot {
  std::uint64_t sequence = 0;
  double server_time_s = 0.0;  // when the server sampled it
  double clip_time_s = 0.0;    // the clip time it shows
  std::vector<Transform> joints;
};

enum class PlayoutState {
  kEmpty,          // nothing received yet: the output is untouched
  kWaiting,        // playout time is before the oldest frame: the oldest pose is shown
  kInterpolating,  // between two frames: the normal case
  kDry,            // playout time is past the newest frame: the newest pose is held
};
const char* to_string(PlayoutState state);

struct PlayoutStats {
  std::uint64_t frames_received = 0;
  std::uint64_t frames_late = 0;      // arrived after their time was played
  std::uint64_t frames_lost = 0;      // sequence gaps
  std::uint64_t samples = 0;          // sample() calls with a frame to show
  std::uint64_t dry_samples = 0;      // of which the buffer was dry
  std::uint64_t dry_events = 0;       // times the buffer ran dry (transitions into kDry)
};

class InterpolationBuffer {
 public:
  // joint_count: transforms per snapshot; capacity: frames kept (older ones are discarded).
  InterpolationBuffer(std::size_t joint_count, std::size_t capacity = 64);

  // Adds a frame. Frames may arrive out of order; duplicates are ignored. A frame older than the
  // last playout time is counted as late, and kept only when it is newer than every frame still
  // buffered before that time (after a stall it then brackets the next playout time better).
  // snapshot.joints.size() must equal joint_count.
  void push(const Snapshot& snapshot);

  // Writes the pose at playout_time_s (server time line) into out (joint_count transforms) and
  // returns how it was made. clip_time_s, when given, receives the interpolated clip time.
  PlayoutState sample(double playout_time_s, std::span<Transform> out,
                      double* clip_time_s = nullptr);

  std::size_t joint_count() const { return joint_count_; }
  std::size_t size() const { return frames_.size(); }
  const PlayoutStats& stats() const { return stats_; }

 private:
  std::size_t joint_count_;
  std::size_t capacity_;
  std::deque<Snapshot> frames_;  // sorted by server time
  double last_playout_s_ = -1e300;
  std::uint64_t newest_sequence_ = 0;
  bool any_sequence_ = false;
  bool was_dry_ = false;
  PlayoutStats stats_;
};

// Shortest-arc SLERP of unit quaternions, float precision, used for playout.
glm::quat slerp_shortest(const glm::quat& a, const glm::quat& b, float s);

}  // namespace inbetween::characters
