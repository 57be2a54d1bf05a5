// The caller-owned, per-instance state of the batch sampler: key cursors that make forward
// playback walk only the keys it crosses. One context per playing instance; never shared by two
// instances of one run.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "inbetween/batch/compiled_clip.h"

namespace inbetween::batch {

class SamplingContext {
 public:
  SamplingContext() = default;
  // Same as prepare(clip).
  explicit SamplingContext(const CompiledClip& clip);
  SamplingContext(SamplingContext&&) noexcept;
  SamplingContext& operator=(SamplingContext&&) noexcept;
  ~SamplingContext();

  // Makes room for clip's cursors (allocating only when the context is too small) and forgets
  // every cursor. Call it outside runs, whenever an instance starts playing a clip; a context
  // that has room for several clips may move between them without prepare() (a run notices the
  // change of clip and resets the cursors in place), but it never grows inside a run.
  void prepare(const CompiledClip& clip);

  // True when the context has room for clip's cursors (a run requires it).
  bool fits(const CompiledClip& clip) const;

  // Internal, for the kernels: the clip these cursors belong to (0: none) and the cursors.
  struct Cursors {
    std::uint64_t* clip_id;
    std::int32_t* lanes;               // one per lane of the clip's per-track-cursor blocks
    std::atomic<std::int32_t>* grids;  // one per time grid: shared by threads of one instance
    float* segments;                   // per-track-cursor lanes: their current keys (64-aligned)
    // The output (Transform array) whose unanimated fields the last run of this clip wrote
    // (Outputs::kKept); null when none.
    const void** rest_written;
    // How many times the clip had looped at the last whole-instance run's time: a guess that the
    // time mapping checks before it uses it.
    double* loops;
  };
  Cursors cursors() {
    return {&clip_id_, lanes_.data(), grids_.get(), segments_.get(), &rest_written_, &loops_};
  }

 private:
  struct AlignedFree {
    void operator()(float* p) const;
  };

  std::uint64_t clip_id_ = 0;
  const void* rest_written_ = nullptr;
  double loops_ = 0.0;
  std::vector<std::int32_t> lanes_;
  // Per-track-cursor lanes keep the two keys of their current segment here, so forward playback
  // reads only the keys it crosses from the clip.
  std::unique_ptr<float[], AlignedFree> segments_;
  std::size_t segment_capacity_ = 0;
  // Atomic (relaxed) because a large instance may be split across the threads of a pool, and a
  // grid cursor is only a hint for where the search starts: any value gives the same result.
  std::unique_ptr<std::atomic<std::int32_t>[]> grids_;
  std::size_t grid_capacity_ = 0;
};

}  // namespace inbetween::batch
