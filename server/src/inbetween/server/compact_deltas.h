// Compact delta frames (protocol 1.3; schema/README.md, "Deltas and acknowledgements"): what the
// server remembers to send a subscriber deltas against a frame it acknowledged, and the per-tick
// pass that picks each subscriber's base and encodes the delta bodies.
//
// - QuantizedFrameCache: the quantised integers of recently encoded Compact frames, the possible
//   bases, under a byte cap; the oldest go first. A base no longer in it means a key frame.
// - CompactAcks: per acknowledging subscription, which cache entry was sent under each of its
//   last kCompactBaseWindow sequences, and which of them the client acknowledged. A subscription
//   gets one on its first Ack: one that never acks (old clients, the load generator) has none and
//   gets the group's shared key frame, exactly as before deltas existed.
// - CompactDeltas: the tick's pass. Deltas share like key frames do: members of one plan group
//   whose bases are the same cache entry get one encoded delta, each with its own id, sequence and
//   compact_base patched into its head (FramePatch::compact_base_offset).
//
// Single-threaded (the I/O thread). Nothing here allocates once its buffers (the cache's among
// them) have grown to the largest tick and the most frames of the last 128 ticks seen
// (TickAllocationTest counts).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "inbetween/protocol/compact_codec.h"

namespace inbetween::server {

class BufferPool;
class SharedFrame;
class SharedFramePool;
class SubscriptionTable;
struct FrameFields;
struct TickPlan;

// What determines a Compact frame's integers: the clip version, the clip time (its bits), the
// quantisation and the joint selection. Pointers are only compared: an entry found by its key is
// still checked integer by integer before it stands for a new frame (a freed scheme's address may
// be reused).
struct QuantizedKey {
  const void* clip = nullptr;
  std::uint64_t clip_time_bits = 0;
  const protocol::CompactScheme* scheme = nullptr;
  std::uint64_t joints_hash = 0;
  bool operator==(const QuantizedKey&) const = default;
};

class QuantizedFrameCache {
 public:
  // 64 MiB: 37,000 frames of 64 joints (28 bytes a joint). Subscribers sharing frames share
  // entries; 20,000 subscriptions of 64 joints that each sample a frame of their own fill it in
  // under two ticks, and then get key frames whenever their Acks take longer than that: the cap
  // bounds the memory, not the deltas' reach (ServerConfig::compact_base_cache_bytes sets it).
  static constexpr std::size_t kDefaultBytes = std::size_t(64) << 20;

  // An entry is dropped this many ticks after it was stored: a base is normally the frame
  // before (or the one before that), so only a subscription sending fewer than one frame in 128
  // ticks (0.47 Hz at 60 Hz) loses its deltas to this, and a server with a few subscribers keeps
  // a few hundred kilobytes rather than growing to the cap.
  static constexpr std::uint64_t kMaxAgeTicks = 128;

  // max_bytes bounds the integers kept; the entries' bookkeeping adds at most an eighth of it.
  explicit QuantizedFrameCache(std::size_t max_bytes = kDefaultBytes);

  // The id of an entry holding joints, stored on tick: the one last stored under key when it
  // holds the same integers and is less than half kMaxAgeTicks old, else a new one (evicting the
  // oldest entries to make room). 0, storing nothing, when joints alone exceed the cap.
  std::uint64_t insert(const QuantizedKey& key, std::span<const protocol::QuantizedJoint> joints,
                       std::uint64_t tick);
  // Drops the entries stored kMaxAgeTicks or more before tick.
  void expire(std::uint64_t tick);
  // The integers of entry id; empty once it has been evicted (and for 0). Valid until the next
  // insert().
  std::span<const protocol::QuantizedJoint> find(std::uint64_t id) const;

  std::size_t entries() const { return std::size_t(next_ - first_); }
  // The integers' memory, grown up to the cap as needed.
  std::size_t arena_bytes() const { return arena_.size() * sizeof(protocol::QuantizedJoint); }

 private:
  struct Entry {
    QuantizedKey key;
    std::size_t offset = 0;  // into arena_
    std::size_t count = 0;
    std::uint64_t tick = 0;  // when it was stored
  };
  Entry& entry(std::uint64_t id) { return entries_[std::size_t(id) & (entries_.size() - 1)]; }
  const Entry& entry(std::uint64_t id) const {
    return entries_[std::size_t(id) & (entries_.size() - 1)];
  }
  std::size_t place(std::size_t count);
  void pop_front();
  void grow_entries();

  std::size_t max_joints_;
  std::size_t max_entries_;
  // The live entries' integers lie in FIFO order around this ring, from first_'s to write_:
  // [front, write_) or, wrapped, from front to the previous lap's end then [0, write_).
  std::vector<protocol::QuantizedJoint> arena_;
  std::size_t write_ = 0;
  bool wrapped_ = false;
  // Live ids are [first_, next_); entry id sits at entries_[id mod size] (a power of two).
  std::vector<Entry> entries_;
  std::uint64_t first_ = 1;
  std::uint64_t next_ = 1;
  // A direct-mapped index from a key's hash to the id last stored under it: a collision costs a
  // duplicate entry, never a wrong one.
  std::vector<std::uint64_t> by_key_;
};

// One acknowledging subscription's record of what it was sent.
class CompactAcks {
 public:
  struct Base {
    std::uint64_t sequence = 0;
    std::uint64_t entry = 0;
  };

  // Frame sequence carries the integers of cache entry (0: none kept); key_frame: sent as a key.
  void sent(std::uint64_t sequence, std::uint64_t entry, bool key_frame);
  // The client has decoded frame sequence: true when it is one of the last kCompactBaseWindow
  // frames recorded, else false and nothing changes (an Ack for a frame never sent, or too old).
  bool acknowledge(std::uint64_t sequence);
  // What frame next may be a delta against: the newest acknowledged frame less than
  // kCompactBaseWindow sequences back whose integers cache still has, provided fewer than
  // key_interval frames have gone since the last key frame; nullopt: next must be a key frame.
  std::optional<Base> base_for(std::uint64_t next, std::uint32_t key_interval,
                               const QuantizedFrameCache& cache) const;

 private:
  struct Sent {
    std::uint64_t sequence = 0;
    std::uint64_t entry = 0;  // 0: nothing recorded in this slot (or no integers kept)
    bool acknowledged = false;
  };
  std::array<Sent, protocol::kCompactBaseWindow> sent_{};
  bool keyed_ = false;  // a key frame has been sent since this record began
  std::uint64_t last_key_ = 0;
};

class CompactDeltas {
 public:
  explicit CompactDeltas(std::size_t cache_bytes = QuantizedFrameCache::kDefaultBytes)
      : cache_(cache_bytes) {}

  // A due subscriber's frame, in TickPlan::Due::delta: its group's key frame.
  static constexpr std::uint32_t kKeyFrame = ~std::uint32_t(0);

  // After planning, before the groups are built: picks each acknowledging due subscriber's base
  // (Due::delta, Due::compact_base) and which groups' integers to keep. Only the dues listed in
  // plan.acking are looked at (every other one keeps its key frame). plan must stay unchanged
  // until release_frames().
  void choose_bases(TickPlan& plan, SubscriptionTable& table, std::uint64_t tick);
  // Whether encode_group() wants group's integers (an acknowledging member may base a delta on
  // them): such a group is encoded on the I/O thread, the others may go to the worker pool.
  bool keeps(std::uint32_t group) const {
    return plan_ != nullptr && group < groups_.size() && groups_[group].keep;
  }
  // Right after group's key frame was encoded from quantized (its frame joints' integers, fields
  // its fields): keeps them (when an acknowledging member may base a later delta on them) and
  // encodes the group's deltas, out of pool and frames.
  void encode_group(std::uint32_t group, const FrameFields& fields,
                    std::span<const protocol::QuantizedJoint> quantized,
                    std::span<const float> floats, BufferPool& pool, SharedFramePool& frames);
  // After every group: records what each acknowledging subscriber is sent under its next sequence
  // (a member whose base was evicted meanwhile goes back to the key frame).
  void record_sent(TickPlan& plan, SubscriptionTable& table);
  // The delta body due gets, or null for its group's key frame.
  SharedFrame* frame_of(std::uint32_t delta) const {
    return delta == kKeyFrame ? nullptr : variants_[delta].frame;
  }
  // After delivery: drops the pass's references to its delta bodies.
  void release_frames();

  // Since the server started: delta frames given out, and delta bodies encoded for them.
  std::uint64_t delta_frames() const { return delta_frames_; }
  std::uint64_t delta_bodies() const { return delta_bodies_; }
  const QuantizedFrameCache& cache() const { return cache_; }

 private:
  // A group's acknowledging members with one base: one delta body.
  struct Variant {
    std::uint64_t base_entry = 0;
    std::uint32_t next = kKeyFrame;  // the group's next variant
    SharedFrame* frame = nullptr;
  };
  struct GroupState {
    bool keep = false;        // some member acknowledges: its integers may be a base
    std::uint64_t entry = 0;  // where they were kept (0: not)
    std::uint32_t first_variant = kKeyFrame;
    std::uint32_t variants = 0;
  };

  QuantizedFrameCache cache_;
  const TickPlan* plan_ = nullptr;
  std::uint64_t tick_ = 0;
  std::vector<GroupState> groups_;
  std::vector<Variant> variants_;
  std::uint64_t delta_frames_ = 0;
  std::uint64_t delta_bodies_ = 0;
};

}  // namespace inbetween::server
