#include "inbetween/batch/sampling_context.h"

#include <algorithm>

#include "layout.h"

namespace inbetween::batch {

SamplingContext::SamplingContext(const CompiledClip& clip) { prepare(clip); }
SamplingContext::SamplingContext(SamplingContext&&) noexcept = default;
SamplingContext& SamplingContext::operator=(SamplingContext&&) noexcept = default;
SamplingContext::~SamplingContext() = default;

void SamplingContext::prepare(const CompiledClip& clip) {
  const detail::ClipLayout& layout = clip.layout();
  if (lanes_.size() < layout.lane_cursor_count) lanes_.resize(layout.lane_cursor_count);
  std::fill(lanes_.begin(), lanes_.end(), 0);
  if (grid_capacity_ < layout.grids.size()) {
    grids_ = std::make_unique<std::atomic<std::int32_t>[]>(layout.grids.size());
    grid_capacity_ = layout.grids.size();
  }
  for (std::size_t i = 0; i < grid_capacity_; ++i) grids_[i].store(0, std::memory_order_relaxed);
  clip_id_ = clip.id();
}

bool SamplingContext::fits(const CompiledClip& clip) const {
  const detail::ClipLayout& layout = clip.layout();
  return lanes_.size() >= layout.lane_cursor_count && grid_capacity_ >= layout.grids.size();
}

}  // namespace inbetween::batch
