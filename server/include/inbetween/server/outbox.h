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
#include <span>
#include <unordered_map>
#include <vector>

namespace inbetween::server {

using Message = std::vector<std::uint8_t>;

// Messages taken for one write, in order.
struct OutboxBatch {
  std::vector<Message> messages;
  std::size_t frames = 0;  // how many of them are pose frames
  std::size_t bytes = 0;
};

class Outbox {
 public:
  // Appends a control message (a size-prefixed buffer).
  void push_control(Message message);
  std::size_t control_count() const { return control_.size(); }

  // Stores the latest frame of a subscription (a copy of message). Returns true when an unsent
  // frame of that subscription was replaced, which the caller counts as dropped. Allocates only
  // for a subscription's first frame, or a frame larger than any its buffers held before.
  bool put_frame(std::uint32_t subscription_id, std::span<const std::uint8_t> message);

  // Discards the unsent frame of a subscription, if any (unsubscribe, reload). Returns true when
  // there was one.
  bool discard_frame(std::uint32_t subscription_id);

  // Moves the next messages into batch (which must be empty): control messages first, then
  // frames in the order their subscriptions first got one pending, until adding another would
  // pass max_bytes (at least one message is taken when any is pending).
  void take(OutboxBatch& batch, std::size_t max_bytes);

  // Gives the buffers of a written batch back for reuse, and clears it.
  void recycle(OutboxBatch& batch);

  bool empty() const { return control_.empty() && frame_order_.empty(); }
  std::size_t pending_frames() const { return frame_order_.size(); }
  // Bytes held unsent (control messages and frames, not the batch being written).
  std::size_t pending_bytes() const { return pending_bytes_; }

 private:
  Message spare_buffer();

  // A subscription's place, kept from its first frame until discard_frame(): the steady state
  // of a tick neither inserts nor erases.
  struct FrameSlot {
    Message bytes;
    bool pending = false;
  };

  std::deque<Message> control_;
  std::unordered_map<std::uint32_t, FrameSlot> frames_;
  std::deque<std::uint32_t> frame_order_;
  std::vector<Message> spares_;
  std::size_t pending_bytes_ = 0;
};

}  // namespace inbetween::server
