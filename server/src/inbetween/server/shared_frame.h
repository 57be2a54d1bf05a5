// One encoded pose frame sent to many subscribers. Subscribers that share a (clip, clip time,
// space, joint selection) get the same pose, so the server samples and encodes it once; what
// differs per subscriber (its subscription id and sequence number, and a Compact delta's
// compact_base: compact_deltas.h) sits in the first bytes of the buffer, the envelope and
// PoseFrame tables that FlatBuffers writes last and so places first.
// Each subscriber gets its own copy of those head bytes, patched, followed by a borrowed view of
// the rest: two gathered buffers on the socket, 2.5 KB copied once instead of once per subscriber.
//
// The view is a Message (DetachedBuffer) whose allocator is the SharedFrame itself: freeing the
// view (once written, or replaced in an outbox) drops one reference, and the last one returns the
// frame's buffer to its pool. So an outbox and a write batch handle a shared tail exactly like any
// other message. Single-threaded (the I/O thread): the reference count is a plain integer.
#pragma once

#include <flatbuffers/allocator.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "inbetween/server/buffer_pool.h"
#include "inbetween/server/outbox.h"

namespace inbetween::server {

class SharedFramePool;

// Where the per-subscriber fields are in an encoded frame, as byte offsets from its start (the
// size prefix), and how many leading bytes hold them.
struct FramePatch {
  std::uint32_t subscription_id_offset = 0;
  std::uint32_t sequence_offset = 0;
  // (1.3) A Compact delta's compact_base, patched like the sequence; 0 for any other frame.
  std::uint32_t compact_base_offset = 0;
  std::uint32_t head_bytes = 0;
};

class SharedFrame final : public flatbuffers::Allocator {
 public:
  // The whole encoded frame, and where its per-subscriber fields are (set by the encoder).
  Message bytes;
  FramePatch patch;

  // The head for one subscriber (a copy of the first patch.head_bytes bytes with id and sequence
  // written in, in a buffer of heads) and the shared rest as a borrowed view. Concatenated, they
  // are exactly the frame the encoder would have built for that subscriber.
  Message head_for(std::uint32_t subscription_id, std::uint64_t sequence, BufferPool& heads) const;
  // The same for a Compact delta (patch.compact_base_offset != 0), based on frame compact_base.
  Message head_for(std::uint32_t subscription_id, std::uint64_t sequence,
                   std::uint64_t compact_base, BufferPool& heads) const;
  Message tail_view();

  // The encoder's own reference: taken when the frame is built, dropped by release() once every
  // subscriber has its view.
  void release() { unref(); }

  std::uint8_t* allocate(std::size_t) override { return nullptr; }  // never asked
  void deallocate(std::uint8_t*, std::size_t) override { unref(); }

 private:
  friend class SharedFramePool;
  void unref();
  SharedFramePool* pool_ = nullptr;
  std::uint32_t refs_ = 0;
};

// Recycles SharedFrames: a tick's frames allocate nothing once the pool has warmed up. It must
// outlive every view it handed out (declare it before the connections).
class SharedFramePool {
 public:
  SharedFramePool() = default;
  SharedFramePool(const SharedFramePool&) = delete;
  SharedFramePool& operator=(const SharedFramePool&) = delete;

  // A frame holding one reference (the encoder's), with empty bytes.
  SharedFrame& acquire();
  // Frames currently referenced (by the encoder or by views).
  std::size_t in_use() const { return in_use_; }

 private:
  friend class SharedFrame;
  void give_back(SharedFrame& frame);
  std::vector<std::unique_ptr<SharedFrame>> all_;
  std::vector<SharedFrame*> free_;
  std::size_t in_use_ = 0;
};

}  // namespace inbetween::server
