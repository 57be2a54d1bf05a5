// The bounded outgoing queue of one connection. Replies and notices (control messages) are kept
// in order; pose frames are kept as at most one unsent frame per subscription: a newer frame
// replaces the unsent one, which counts as dropped. So a slow reader costs at most one frame per
// subscription plus the batch being written, however long it stalls, and a fast one gets every
// frame. Control messages go out before frames, so a reply (Subscribed, Unsubscribed) always
// precedes the frames that depend on it. Single-threaded: the connection's strand owns it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <flatbuffers/detached_buffer.h>
#include <span>
#include <vector>

namespace inbetween::server {

// A finished size-prefixed message in the buffer it was built in (FlatBufferBuilder::Release()):
// the outbox moves it, never copies it. Freeing it returns the memory to its allocator.
using Message = flatbuffers::DetachedBuffer;

// A message holding a copy of bytes (heap memory).
Message message_copy(std::span<const std::uint8_t> bytes);

inline std::span<const std::uint8_t> bytes_of(const Message& message) {
  return {message.data(), message.size()};
}

// Messages taken for one write, in order (a shared frame is two: its head, then its tail).
struct OutboxBatch {
  std::vector<Message> messages;
  std::size_t frames = 0;  // how many of them are pose frames
  std::size_t bytes = 0;
};

class Outbox {
 public:
  // Appends a control message.
  void push_control(Message message);
  std::size_t control_count() const { return control_.size(); }

  // Stores the latest frame of a subscription: message, followed on the wire by tail when it is
  // not empty (a shared frame's borrowed body, shared_frame.h). Returns true when an unsent frame
  // of that subscription was replaced (and freed), which the caller counts as dropped.
  bool put_frame(std::uint32_t subscription_id, Message message, Message tail = Message());

  // Discards the unsent frame of a subscription, if any, and forgets the subscription
  // (unsubscribe, reload). Returns true when there was one.
  bool discard_frame(std::uint32_t subscription_id);

  // Moves the next messages into batch (which must be empty): control messages first, then
  // frames in the order their subscriptions first got one pending, until adding another would
  // pass max_bytes (at least one message is taken when any is pending).
  void take(OutboxBatch& batch, std::size_t max_bytes);

  // Frees the messages of a written batch, and clears it.
  void recycle(OutboxBatch& batch);

  bool empty() const { return control_.empty() && frame_order_.empty(); }
  std::size_t pending_frames() const { return frame_order_.size(); }
  // Bytes held unsent (control messages and frames, not the batch being written).
  std::size_t pending_bytes() const { return pending_bytes_; }

 private:
  struct FrameSlot {
    Message head;
    Message tail;  // empty unless the frame is shared
    std::size_t size() const { return head.size() + tail.size(); }
  };
  // The slot of a subscription, or kNoSlot; insert_slot() makes one if there is none.
  static constexpr std::uint32_t kNoSlot = 0xffffffffu;
  std::uint32_t find_slot(std::uint32_t subscription_id) const;
  std::uint32_t insert_slot(std::uint32_t subscription_id);
  void erase_slot(std::uint32_t subscription_id);

  std::deque<Message> control_;
  // A subscription's unsent frame (empty when none), kept from its first frame until
  // discard_frame(): the steady state of a tick neither inserts nor erases. The slots are one
  // array, found through an open-addressing index of (id, slot) pairs (linear probing, at most
  // half full): a tick's lookups stay in a few cache lines per connection, where a node-based
  // map cost a cache miss per frame.
  std::vector<FrameSlot> slots_;
  std::vector<std::uint32_t> free_slots_;
  struct IndexEntry {
    std::uint32_t subscription_id = 0;
    std::uint32_t slot = kNoSlot;  // kNoSlot: an empty entry
  };
  std::vector<IndexEntry> index_;
  std::size_t indexed_ = 0;
  // Slots with a frame pending, in the order they got it.
  std::deque<std::uint32_t> frame_order_;
  std::size_t pending_bytes_ = 0;
};

}  // namespace inbetween::server
