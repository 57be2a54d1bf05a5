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

namespace {

// The index's home position of an id (Fibonacci hashing onto a power-of-two table).
std::size_t home_of(std::uint32_t id, std::size_t mask) {
  return std::size_t((std::uint64_t(id) * 0x9e3779b97f4a7c15ull) >> 32) & mask;
}

}  // namespace

std::uint32_t Outbox::find_slot(std::uint32_t subscription_id) const {
  if (index_.empty()) return kNoSlot;
  const std::size_t mask = index_.size() - 1;
  for (std::size_t i = home_of(subscription_id, mask);; i = (i + 1) & mask) {
    const IndexEntry& e = index_[i];
    if (e.slot == kNoSlot) return kNoSlot;
    if (e.subscription_id == subscription_id) return e.slot;
  }
}

std::uint32_t Outbox::insert_slot(std::uint32_t subscription_id) {
  if (const std::uint32_t slot = find_slot(subscription_id); slot != kNoSlot) return slot;
  if (2 * (indexed_ + 1) > index_.size()) {
    // Grow (and rehash) so the index stays at most half full.
    std::vector<IndexEntry> old = std::move(index_);
    index_.assign(std::max<std::size_t>(16, 2 * old.size()), IndexEntry{});
    const std::size_t mask = index_.size() - 1;
    for (const IndexEntry& e : old) {
      if (e.slot == kNoSlot) continue;
      std::size_t i = home_of(e.subscription_id, mask);
      while (index_[i].slot != kNoSlot) i = (i + 1) & mask;
      index_[i] = e;
    }
  }
  std::uint32_t slot;
  if (free_slots_.empty()) {
    slot = std::uint32_t(slots_.size());
    slots_.emplace_back();
  } else {
    slot = free_slots_.back();
    free_slots_.pop_back();
  }
  const std::size_t mask = index_.size() - 1;
  std::size_t i = home_of(subscription_id, mask);
  while (index_[i].slot != kNoSlot) i = (i + 1) & mask;
  index_[i] = {subscription_id, slot};
  ++indexed_;
  return slot;
}

void Outbox::erase_slot(std::uint32_t subscription_id) {
  const std::size_t mask = index_.size() - 1;
  std::size_t i = home_of(subscription_id, mask);
  while (index_[i].subscription_id != subscription_id || index_[i].slot == kNoSlot) {
    i = (i + 1) & mask;
  }
  free_slots_.push_back(index_[i].slot);
  --indexed_;
  // Backward-shift deletion: move later entries of the probe run into the hole, so that no
  // lookup stops early at it (no tombstones).
  for (std::size_t j = (i + 1) & mask;; j = (j + 1) & mask) {
    if (index_[j].slot == kNoSlot) break;
    const std::size_t home = home_of(index_[j].subscription_id, mask);
    // Entry j may fill the hole at i when its home is not in the cyclic range (i, j].
    const bool home_in_between = i <= j ? (home > i && home <= j) : (home > i || home <= j);
    if (home_in_between) continue;
    index_[i] = index_[j];
    i = j;
  }
  index_[i] = IndexEntry{};
}

bool Outbox::put_frame(std::uint32_t subscription_id, Message message, Message tail) {
  const std::uint32_t index = insert_slot(subscription_id);
  FrameSlot& slot = slots_[index];
  const bool replaced = slot.head.data() != nullptr;
  if (replaced) {
    pending_bytes_ -= slot.size();
  } else {
    frame_order_.push_back(index);
  }
  pending_bytes_ += message.size() + tail.size();
  slot.head = std::move(message);
  slot.tail = std::move(tail);
  return replaced;
}

bool Outbox::discard_frame(std::uint32_t subscription_id) {
  const std::uint32_t index = find_slot(subscription_id);
  if (index == kNoSlot) return false;
  FrameSlot& slot = slots_[index];
  const bool was_pending = slot.head.data() != nullptr;
  if (was_pending) {
    pending_bytes_ -= slot.size();
    frame_order_.erase(std::find(frame_order_.begin(), frame_order_.end(), index));
  }
  slot = FrameSlot{};
  erase_slot(subscription_id);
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
    FrameSlot& slot = slots_[frame_order_.front()];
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
