#include "inbetween/server/shared_frame.h"

#include <flatbuffers/base.h>

#include <cassert>
#include <cstring>

namespace inbetween::server {

Message SharedFrame::head_for(std::uint32_t subscription_id, std::uint64_t sequence,
                              BufferPool& heads) const {
  const std::size_t n = patch.head_bytes;
  std::uint8_t* p = heads.allocate(n);
  std::memcpy(p, bytes.data(), n);
  flatbuffers::WriteScalar(p + patch.subscription_id_offset, subscription_id);
  flatbuffers::WriteScalar(p + patch.sequence_offset, sequence);
  return Message(&heads, false, p, n, p, n);
}

Message SharedFrame::head_for(std::uint32_t subscription_id, std::uint64_t sequence,
                              std::uint64_t compact_base, BufferPool& heads) const {
  assert(patch.compact_base_offset != 0);
  Message head = head_for(subscription_id, sequence, heads);
  flatbuffers::WriteScalar(head.data() + patch.compact_base_offset, compact_base);
  return head;
}

Message SharedFrame::tail_view() {
  ++refs_;
  // The buffer pointer is only handed back to deallocate(), which ignores it; the data pointer
  // and size are the view.
  std::uint8_t* start = const_cast<std::uint8_t*>(bytes.data());
  return Message(this, false, start, 0, start + patch.head_bytes, bytes.size() - patch.head_bytes);
}

void SharedFrame::unref() {
  assert(refs_ > 0);
  if (--refs_ == 0) pool_->give_back(*this);
}

SharedFrame& SharedFramePool::acquire() {
  if (free_.empty()) {
    all_.push_back(std::make_unique<SharedFrame>());  // only while the pool warms up
    all_.back()->pool_ = this;
    free_.push_back(all_.back().get());
  }
  SharedFrame& frame = *free_.back();
  free_.pop_back();
  frame.refs_ = 1;
  ++in_use_;
  return frame;
}

void SharedFramePool::give_back(SharedFrame& frame) {
  frame.bytes = Message();  // its buffer goes back to the frame pool it came from
  frame.patch = {};
  free_.push_back(&frame);
  --in_use_;
}

}  // namespace inbetween::server
