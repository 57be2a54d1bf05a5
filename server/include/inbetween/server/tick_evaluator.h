// The server's evaluation seam: every subscription due on a tick is sampled in one batch pass.
// Subscriptions of the same clip share its prepared (compiled, immutable) key data; each keeps
// its own small instance state (key cursors). Built on the SIMD batch evaluator
// (inbetween/batch) and its worker pool.
#pragma once

#include <cstddef>
#include <glm/glm.hpp>
#include <memory>
#include <span>
#include <vector>

#include "inbetween/clip.h"
#include "inbetween/math.h"
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/result.h"
#include "inbetween/skeleton.h"

namespace inbetween::server {

// A clip compiled for sampling: immutable, thread-safe, shared by every subscription of the clip.
struct PreparedClip;

// Compiles clip for skeleton (off the tick: this allocates and may take milliseconds for big
// clips). The error says what does not fit.
Result<std::shared_ptr<const PreparedClip>> prepare_clip(const Clip& clip,
                                                         const Skeleton& skeleton);

// The clip time the evaluator samples at for time_s (playback seconds before loop mapping) and
// loop: the batch sampler's own mapping (batch::sampled_time), equal to map_time bit for bit.
double sampled_time(const PreparedClip& clip, double time_s, LoopMode loop);

// The range of every joint's translation and scale over a clip (skeleton order), for the Compact
// encoding's quantisation (computed once, when the clip is loaded). Sampled, not read off the
// keys: cubic splines overshoot their keys, and what matters is what the sampler produces. The
// clip is sampled at kRangeSamplesPerSecond (at least kMinRangeSamples times over its duration,
// both ends included), and every range that is not a single value is then widened by
// kRangePadding of its extent (plus 1e-5) on each side, which covers what a cubic segment can
// still overshoot between two samples. An axis that is constant over every sample keeps extent 0
// (the encoding then sends nothing for it). Values outside a range are clamped by the encoder.
inline constexpr double kRangeSamplesPerSecond = 480.0;
inline constexpr std::size_t kMinRangeSamples = 256;
inline constexpr std::size_t kMaxRangeSamples = 100000;
inline constexpr float kRangePadding = 0.01f;
// The whole scheme: ranges widened as above, and the joints whose rotation never changes kept as
// fixed rotations (sent once in Subscribed, no bits in frames).
protocol::CompactScheme compact_scheme_of(const PreparedClip& clip, const Skeleton& skeleton);

// The clip's local pose (one transform per skeleton joint) at time_s mapped by loop, sampled by
// the batch sampler off the tick (it allocates a sampling context): an additive layer's
// reference pose.
void sample_pose(const PreparedClip& clip, const Skeleton& skeleton, double time_s, LoopMode loop,
                 std::span<Transform> local);

// Per-subscription sampling state (key cursors that make forward playback cheap).
class InstanceState {
 public:
  InstanceState();
  ~InstanceState();
  InstanceState(InstanceState&&) noexcept;
  InstanceState& operator=(InstanceState&&) noexcept;

  // Makes the state ready for clip (allocates; call it when a subscription starts playing a clip
  // or a reload swaps its clip, never during evaluate()).
  void prepare(const PreparedClip& clip);

  struct Impl;

 private:
  friend class TickEvaluator;
  std::unique_ptr<Impl> impl_;
};

class TickEvaluator {
 public:
  // threads ≥ 1: the threads a pass runs on, the calling thread included.
  explicit TickEvaluator(std::size_t threads);
  ~TickEvaluator();
  TickEvaluator(const TickEvaluator&) = delete;
  TickEvaluator& operator=(const TickEvaluator&) = delete;

  struct Instance {
    // Not owned; they must outlive evaluate(). state must have been prepared for clip.
    const PreparedClip* clip = nullptr;
    const Skeleton* skeleton = nullptr;
    InstanceState* state = nullptr;
    // Playback seconds before loop mapping, and the loop mode: the sampler maps them
    // (sampled_time() says to what).
    double time_s = 0.0;
    LoopMode loop = LoopMode::kClamp;
    // Also compute model-space matrices (local_to_model) for this instance.
    bool model_space = false;
    // Where to write the local pose (one transform per joint), when not the evaluator's own
    // buffer: a frame's wire transforms (protocol::begin_pose_frame). Not owned.
    std::span<Transform> local_out = {};
  };

  // Samples every instance in one pass. The outputs below stay valid until the next evaluate().
  void evaluate(std::span<const Instance> instances);

  // Outputs of instance i of the last pass: a local transform per skeleton joint (in its
  // local_out when it had one), the clip's
  // floats (morph weights, properties), and model matrices (model_space instances only, else
  // empty).
  std::span<const Transform> local(std::size_t i) const;
  std::span<const float> floats(std::size_t i) const;
  std::span<const glm::mat4> model(std::size_t i) const;

  std::size_t threads() const;

  // Runs fn(begin, end, thread) over [0, units) in chunks on the same threads as a pass, and
  // returns when every unit is done: the tick's other parallel work (encoding, socket writes).
  // thread < threads() names the thread running the chunk (0: the caller), for per-thread
  // scratch. fn must not throw.
  template <class Fn>
  void for_each_chunk(std::size_t units, Fn& fn) {
    run_chunks(units, [](void* f, std::size_t begin, std::size_t end, std::size_t thread) {
      (*static_cast<Fn*>(f))(begin, end, thread);
    }, &fn);
  }
  void run_chunks(std::size_t units,
                  void (*fn)(void*, std::size_t, std::size_t, std::size_t), void* context);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace inbetween::server
