#include "inbetween/server/outbox.h"

#include <algorithm>
#include <cassert>

namespace inbetween::server {

namespace {
// Spare buffers kept for reuse. Buffers only become spares after holding a pending or in-flight
// message, so their number is bounded by the connection's subscriptions anyway; this cap only
// stops a burst of control messages from being kept forever.
constexpr std::size_t kMaxSpares = 4096;
}  // namespace

void Outbox::push_control(Message message) {
  pending_bytes_ += message.size();
  control_.push_back(std::move(message));
}

Message Outbox::spare_buffer() {
  if (spares_.empty()) return {};
  Message buffer = std::move(spares_.back());
  spares_.pop_back();
  return buffer;
}

bool Outbox::put_frame(std::uint32_t subscription_id, std::span<const std::uint8_t> message) {
  FrameSlot& slot = frames_[subscription_id];
  const bool replaced = slot.pending;
  if (replaced) {
    pending_bytes_ -= slot.bytes.size();
  } else {
    // The slot's last buffer went out with a batch; a recycled one has the capacity already.
    if (slot.bytes.capacity() == 0) slot.bytes = spare_buffer();
    slot.pending = true;
    frame_order_.push_back(subscription_id);
  }
  slot.bytes.assign(message.begin(), message.end());
  pending_bytes_ += message.size();
  return replaced;
}

bool Outbox::discard_frame(std::uint32_t subscription_id) {
  auto it = frames_.find(subscription_id);
  if (it == frames_.end()) return false;
  const bool was_pending = it->second.pending;
  if (was_pending) {
    pending_bytes_ -= it->second.bytes.size();
    frame_order_.erase(std::find(frame_order_.begin(), frame_order_.end(), subscription_id));
  }
  if (spares_.size() < kMaxSpares && it->second.bytes.capacity() > 0) {
    it->second.bytes.clear();
    spares_.push_back(std::move(it->second.bytes));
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
    assert(slot.pending);
    if (!fits(slot.bytes.size())) break;
    batch.bytes += slot.bytes.size();
    batch.messages.push_back(std::move(slot.bytes));
    slot.bytes = Message();  // moved-from: make "no buffer" explicit
    slot.pending = false;
    ++batch.frames;
    frame_order_.pop_front();
  }
  pending_bytes_ -= batch.bytes;
}

void Outbox::recycle(OutboxBatch& batch) {
  for (Message& message : batch.messages) {
    if (spares_.size() >= kMaxSpares) break;
    message.clear();
    spares_.push_back(std::move(message));
  }
  batch.messages.clear();
  batch.frames = 0;
  batch.bytes = 0;
}

}  // namespace inbetween::server
