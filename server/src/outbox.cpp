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
  auto [it, inserted] = frames_.try_emplace(subscription_id);
  if (inserted) {
    it->second = spare_buffer();
    frame_order_.push_back(subscription_id);
  } else {
    pending_bytes_ -= it->second.size();
  }
  it->second.assign(message.begin(), message.end());
  pending_bytes_ += message.size();
  return !inserted;
}

bool Outbox::discard_frame(std::uint32_t subscription_id) {
  auto it = frames_.find(subscription_id);
  if (it == frames_.end()) return false;
  pending_bytes_ -= it->second.size();
  if (spares_.size() < kMaxSpares) spares_.push_back(std::move(it->second));
  frames_.erase(it);
  frame_order_.erase(std::find(frame_order_.begin(), frame_order_.end(), subscription_id));
  return true;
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
    auto it = frames_.find(frame_order_.front());
    assert(it != frames_.end());
    if (!fits(it->second.size())) break;
    batch.bytes += it->second.size();
    batch.messages.push_back(std::move(it->second));
    ++batch.frames;
    frames_.erase(it);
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
