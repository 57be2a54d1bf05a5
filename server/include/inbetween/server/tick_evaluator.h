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
#include "inbetween/result.h"
#include "inbetween/skeleton.h"

namespace inbetween::server {

// A clip compiled for sampling: immutable, thread-safe, shared by every subscription of the clip.
struct PreparedClip;

// Compiles clip for skeleton (off the tick: this allocates and may take milliseconds for big
// clips). The error says what does not fit.
Result<std::shared_ptr<const PreparedClip>> prepare_clip(const Clip& clip,
                                                         const Skeleton& skeleton);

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
    // Seconds on the clip's time line, already mapped into [start, end] (map_time).
    double clip_time_s = 0.0;
    // Also compute model-space matrices (local_to_model) for this instance.
    bool model_space = false;
  };

  // Samples every instance in one pass. The outputs below stay valid until the next evaluate().
  void evaluate(std::span<const Instance> instances);

  // Outputs of instance i of the last pass: a local transform per skeleton joint, the clip's
  // floats (morph weights, properties), and model matrices (model_space instances only, else
  // empty).
  std::span<const Transform> local(std::size_t i) const;
  std::span<const float> floats(std::size_t i) const;
  std::span<const glm::mat4> model(std::size_t i) const;

  std::size_t threads() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace inbetween::server
