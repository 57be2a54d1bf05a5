#include "inbetween/batch/sampling_context.h"

#include <algorithm>
#include <new>

#include "layout.h"

namespace inbetween::batch {

void SamplingContext::AlignedFree::operator()(float* p) const {
  ::operator delete[](p, std::align_val_t(detail::kAlignment));
}

SamplingContext::SamplingContext(const CompiledClip& clip) { prepare(clip); }
SamplingContext::SamplingContext(SamplingContext&&) noexcept = default;
SamplingContext& SamplingContext::operator=(SamplingContext&&) noexcept = default;
SamplingContext::~SamplingContext() = default;

void SamplingContext::prepare(const CompiledClip& clip) {
  const detail::ClipLayout& layout = clip.layout();
  if (lanes_.size() < layout.lane_cursor_count) lanes_.resize(layout.lane_cursor_count);
  if (grid_capacity_ < layout.grids.size()) {
    grids_ = std::make_unique<std::atomic<std::int32_t>[]>(layout.grids.size());
    grid_capacity_ = layout.grids.size();
  }
  if (segment_capacity_ < layout.segment_floats) {
    segments_.reset(static_cast<float*>(::operator new[](layout.segment_floats * sizeof(float),
                                                         std::align_val_t(detail::kAlignment))));
    segment_capacity_ = layout.segment_floats;
    std::fill_n(segments_.get(), segment_capacity_, 0.0f);
  }
  for (std::size_t i = 0; i < grid_capacity_; ++i) grids_[i].store(0, std::memory_order_relaxed);
  clip_id_ = 0;  // forget every cursor, even of this clip
  detail::bind_context(*this, layout);
}

bool SamplingContext::fits(const CompiledClip& clip) const {
  const detail::ClipLayout& layout = clip.layout();
  return lanes_.size() >= layout.lane_cursor_count && grid_capacity_ >= layout.grids.size() &&
         segment_capacity_ >= layout.segment_floats;
}

}  // namespace inbetween::batch
