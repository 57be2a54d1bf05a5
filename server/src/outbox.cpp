#include "inbetween/server/outbox.h"

#include <algorithm>
#include <cassert>
#include <cstring>

namespace inbetween::server {

Message message_copy(std::span<const std::uint8_t> bytes) {
  auto* p = new std::uint8_t[bytes.size()];
  if (!bytes.empty()) std::memcpy(p, bytes.data(), bytes.size());
  // No allocator: DetachedBuffer frees it with delete[].
  return Message(nullptr, false, p, bytes.size(), p, bytes.size());
}

void Outbox::push_control(Message message) {
  pending_bytes_ += message.size();
  control_.push_back(std::move(message));
}

bool Outbox::put_frame(std::uint32_t subscription_id, Message message, Message tail) {
  FrameSlot& slot = frames_[subscription_id];
  const bool replaced = slot.head.data() != nullptr;
  if (replaced) {
    pending_bytes_ -= slot.size();
  } else {
    frame_order_.push_back(subscription_id);
  }
  pending_bytes_ += message.size() + tail.size();
  slot.head = std::move(message);
  slot.tail = std::move(tail);
  return replaced;
}

bool Outbox::discard_frame(std::uint32_t subscription_id) {
  auto it = frames_.find(subscription_id);
  if (it == frames_.end()) return false;
  const bool was_pending = it->second.head.data() != nullptr;
  if (was_pending) {
    pending_bytes_ -= it->second.size();
    frame_order_.erase(std::find(frame_order_.begin(), frame_order_.end(), subscription_id));
  }
  frames_.erase(it);
  return was_pending;
}

void Outbox::take(OutboxBatch& batch, std::size_t max_bytes) {
  assert(batch.messages.empty());
  batch.frames = 0;
  batch.bytes = 0;
  auto fits = [&](std::size_t size) {
    return batch.messages.empty() || batch.bytes + size <= max_bytes;
  };
  while (!control_.empty() && fits(control_.front().size())) {
    batch.bytes += control_.front().size();
    batch.messages.push_back(std::move(control_.front()));
    control_.pop_front();
  }
  while (!frame_order_.empty()) {
    FrameSlot& slot = frames_.find(frame_order_.front())->second;
    assert(slot.head.data() != nullptr);
    if (!fits(slot.size())) break;
    batch.bytes += slot.size();
    batch.messages.push_back(std::move(slot.head));  // leaves the slot empty
    if (slot.tail.data() != nullptr) batch.messages.push_back(std::move(slot.tail));
    ++batch.frames;
    frame_order_.pop_front();
  }
  pending_bytes_ -= batch.bytes;
}

void Outbox::recycle(OutboxBatch& batch) {
  batch.messages.clear();
  batch.frames = 0;
  batch.bytes = 0;
}

}  // namespace inbetween::server
