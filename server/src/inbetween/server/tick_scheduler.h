// The tick's view of every subscription: a flat table of them, and a plan per tick that says
// which are due, at what clip time, and which of them share a frame.
//
// Connections keep SubscriptionRefs, never pointers. A ref names a slot and that slot's
// generation; removing a subscription bumps its slot's generation, so every ref to it (in a
// connection, or in a tick plan being delivered while a failed write closes its connection)
// looks up as null from then on, including after the slot is reused. Nothing can dangle.
//
// A composition subscription (1.4) is a group of its own, keyed by nothing: its layers are its own.
//
// Subscribers with the same (clip version, clip time, space, encoding and its quantisation, joint
// selection) get the same frame
// bytes apart from their subscription id and sequence number: the plan puts them in one group,
// which the tick samples and encodes once (shared_frame.h). The clip time is the batch sampler's
// own mapping (batch::sampled_time), so the time a group is keyed by is exactly the time sampled
// and the time the frame reports.
//
// Single-threaded (the I/O thread).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "inbetween/clip.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/server/clip_library.h"
#include "inbetween/server/compact_deltas.h"
#include "inbetween/server/frame_extras.h"
#include "inbetween/server/playback.h"
#include "inbetween/server/served_composition.h"
#include "inbetween/server/tick_evaluator.h"

namespace inbetween::server {

// One step of the hashes the plan groups frames by and the delta cache keys integers by: a 64-bit
// multiplicative mix (splitmix64's finaliser) over an FNV-style combination.
inline std::uint64_t hash_mix(std::uint64_t h, std::uint64_t v) {
  h ^= v + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
  h ^= h >> 30;
  h *= 0xbf58476d1ce4e5b9ull;
  h ^= h >> 27;
  return h;
}

// What one subscription costs the server's budgets (ServerConfig::max_joints_per_tick, …).
struct SubscriptionCost {
  double joints_per_tick = 0;
  double bytes_per_second = 0;
};

// A client's stream of one clip.
struct Subscription {
  // The connection that owns it (Server::Impl::connections' key), and its id there.
  std::uint64_t connection = 0;
  std::uint32_t id = 0;
  std::shared_ptr<const LibraryClip> clip;
  Playback playback;
  SendSchedule schedule;
  LoopMode loop = LoopMode::kLoop;
  protocol::Space space = protocol::Space::Local;
  // Encoding Compact: the quantisation of its frames (one range per frame joint), shared with the
  // clip for a subscription of every joint (so such subscribers share frames); null for Float32.
  std::shared_ptr<const protocol::CompactScheme> compact;
  // The joint names the client asked for (empty: every joint), kept to re-resolve on reload.
  std::vector<std::string> requested_joints;
  // The skeleton index of each joint a frame carries, in frame order.
  std::vector<std::uint32_t> joints;
  // The sequence number of the next frame.
  std::uint64_t sequence = 0;
  // The tick the current (re)subscription started at.
  std::uint64_t start_tick = 0;
  InstanceState state;
  // Charged to the connection's peer and the server while the subscription exists.
  SubscriptionCost cost;
  // (1.4) A composition subscription's layers, else null. clip is then its first layer's clip
  // (the skeleton every layer shares), playback drives the composition time, state is unused,
  // and its frames are never shared (each has its own layers).
  std::unique_ptr<ServedComposition> composition;
  // (1.5) The previous frame's playback time: what events and root motion are measured from.
  FrameChain chain;
  // (1.5) A root-motion subscription's motion root and state, else null. Its frames are never
  // shared (each has its own motion).
  std::unique_ptr<RootMotionStream> root_motion;
  // (1.3) Encoding Compact, once the client has acknowledged a frame: what it was sent and
  // acknowledged, so its frames may be deltas (compact_deltas.h). Null: key frames only. Reset
  // whenever a new Subscribed replaces the layout (the client then drops its bases).
  std::unique_ptr<CompactAcks> acks;

  // Its frames are its own: a composition's layers or a root motion are no one else's.
  bool solo() const { return composition != nullptr || root_motion != nullptr; }
};

struct SubscriptionRef {
  std::uint32_t slot = 0;
  std::uint32_t generation = 0;  // 0 is never a live generation: a default ref finds nothing
  bool operator==(const SubscriptionRef&) const = default;
};

class SubscriptionTable {
 public:
  SubscriptionRef add(Subscription sub);
  // The subscription, or null once it has been removed. A pointer is valid until the next add().
  Subscription* find(SubscriptionRef ref);
  const Subscription* find(SubscriptionRef ref) const;
  // Removes it (its InstanceState and clip reference go with it); false for a stale ref.
  bool remove(SubscriptionRef ref);
  std::size_t size() const { return live_; }
  // Changes with every add() and remove(): what the scheduler's cached order is checked against.
  std::uint64_t version() const { return version_; }

  // Slots in index order, for the scheduler: a free slot holds nothing.
  std::size_t slot_count() const { return slots_.size(); }
  Subscription* at_slot(std::size_t slot) {
    return slots_[slot].sub ? &*slots_[slot].sub : nullptr;
  }
  SubscriptionRef ref_at(std::size_t slot) const {
    return {std::uint32_t(slot), slots_[slot].generation};
  }

 private:
  struct Slot {
    std::optional<Subscription> sub;
    std::uint32_t generation = 0;  // odd while live
  };
  std::vector<Slot> slots_;
  std::vector<std::uint32_t> free_;
  std::size_t live_ = 0;
  std::uint64_t version_ = 0;
};

// The subscriptions due on one tick.
struct TickPlan {
  // One frame to build: a pose sampled once for every member.
  struct Group {
    const LibraryClip* clip = nullptr;
    // The playback time before mapping and the loop mode (what the sampler is given), and the
    // clip time it maps to (what the frame reports).
    double time_s = 0.0;
    LoopMode loop = LoopMode::kLoop;
    double clip_time_s = 0.0;
    protocol::Space space = protocol::Space::Local;
    // Null for Float32 frames.
    const protocol::CompactScheme* compact = nullptr;
    // The member whose sampling state (key cursors) samples the group, and its joint selection
    // (every member's is equal).
    SubscriptionRef leader;
    const std::vector<std::uint32_t>* joints = nullptr;
    bool all_joints = true;
    std::uint32_t members = 0;
    // (1.4) The leader is a composition subscription: time_s is its composition time (also the
    // frame's clip_time), and the group has that one member.
    bool composition = false;
    // (1.5) The interval the frame covers: from the members' previous frame at from_s (when
    // chained; equal for every member of a clip with events, see plan()) to time_s.
    bool chained = false;
    double from_s = 0.0;
  };
  struct Due {
    SubscriptionRef ref;
    std::uint64_t connection = 0;
    std::uint32_t group = 0;
    // (1.3) The delta body it gets (CompactDeltas::frame_of), based on its frame compact_base;
    // CompactDeltas::kKeyFrame: the group's frame.
    std::uint32_t delta = CompactDeltas::kKeyFrame;
    std::uint64_t compact_base = 0;
  };
  std::vector<Group> groups;
  // Sorted by connection, so each connection's frames are delivered together and flushed once.
  std::vector<Due> due;
  // (1.3) The indices into due of the Compact subscribers that acknowledge frames: all that the
  // delta pass (compact_deltas.h) looks at, so a crowd that never acks costs it nothing.
  std::vector<std::uint32_t> acking;
};

class TickScheduler {
 public:
  SubscriptionTable& table() { return table_; }
  const SubscriptionTable& table() const { return table_; }

  // Fills plan with every subscription due on tick (advancing their send schedules) and groups
  // them. Allocates only while its scratch grows to the largest tick seen.
  void plan(std::uint64_t tick, double tick_hz, TickPlan& plan);

 private:
  // The live slots in (connection, slot) order, rebuilt only when the table has changed: a tick
  // walks them in this order, so its due list comes out sorted by connection without a sort.
  std::vector<std::uint32_t> order_;
  std::uint64_t order_version_ = ~std::uint64_t(0);
  // Open addressing from a group key to its index in the plan (grow-only, cleared per tick).
  std::vector<std::uint32_t> group_index_;
  std::vector<std::uint64_t> group_hash_;
  SubscriptionTable table_;
};

}  // namespace inbetween::server
