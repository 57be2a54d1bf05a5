#include "inbetween/server/compact_deltas.h"

#include <algorithm>
#include <bit>
#include <cassert>

#include "inbetween/server/frame_encoder.h"
#include "inbetween/server/shared_frame.h"
#include "inbetween/server/tick_scheduler.h"

namespace inbetween::server {
namespace {

constexpr std::size_t kMinEntries = 16;
// An entry's bookkeeping: the Entry and two slots of the key index.
constexpr std::size_t kEntryOverheadBytes = 64;

std::uint64_t hash_of(const QuantizedKey& key) {
  std::uint64_t h = hash_mix(std::uint64_t(std::uintptr_t(key.clip)), key.clip_time_bits);
  h = hash_mix(h, std::uint64_t(std::uintptr_t(key.scheme)));
  return hash_mix(h, key.joints_hash);
}

}  // namespace

QuantizedFrameCache::QuantizedFrameCache(std::size_t max_bytes)
    : max_joints_(max_bytes / sizeof(protocol::QuantizedJoint)),
      max_entries_(std::max(kMinEntries, std::bit_floor(std::max<std::size_t>(
                                             1, max_bytes / 8 / kEntryOverheadBytes)))) {}

void QuantizedFrameCache::grow_entries() {
  const std::size_t size = std::max(kMinEntries, 2 * entries_.size());
  std::vector<Entry> grown(size);
  for (std::uint64_t id = first_; id < next_; ++id) grown[std::size_t(id) & (size - 1)] = entry(id);
  entries_ = std::move(grown);
  // The index is only a hint: start it again at the new size.
  by_key_.assign(2 * size, 0);
}

void QuantizedFrameCache::pop_front() {
  ++first_;
  if (first_ == next_) {
    // Empty: start again at the beginning.
    write_ = 0;
    wrapped_ = false;
  } else if (wrapped_ && entry(first_).offset < write_) {
    wrapped_ = false;  // the previous lap is gone
  }
}

std::size_t QuantizedFrameCache::place(std::size_t count) {
  if (entries() == entries_.size()) {
    if (entries_.size() < max_entries_) {
      grow_entries();
    } else {
      pop_front();  // the bookkeeping is full: the oldest entry goes
    }
  }
  for (;;) {
    const bool empty = first_ == next_;
    const std::size_t front = empty ? 0 : entry(first_).offset;
    if (wrapped_) {
      // Free: [write_, front).
      if (write_ + count <= front) break;
      pop_front();
      continue;
    }
    // Free: [write_, end) and [0, front).
    if (write_ + count <= arena_.size()) break;
    if (!empty && count <= front) {
      write_ = 0;
      wrapped_ = true;
      break;
    }
    if (arena_.size() < max_joints_) {
      // Grown in place of wrapping: offsets stay valid.
      arena_.resize(
          std::min(max_joints_, std::max({2 * arena_.size(), write_ + count, std::size_t(4096)})));
      continue;
    }
    pop_front();  // at the cap: the oldest entry makes room
  }
  const std::size_t offset = write_;
  write_ += count;
  return offset;
}

void QuantizedFrameCache::expire(std::uint64_t tick) {
  while (first_ < next_ && entry(first_).tick + kMaxAgeTicks <= tick) pop_front();
}

std::uint64_t QuantizedFrameCache::insert(const QuantizedKey& key,
                                          std::span<const protocol::QuantizedJoint> joints,
                                          std::uint64_t tick) {
  if (joints.empty() || joints.size() > max_joints_) return 0;
  if (by_key_.empty()) grow_entries();
  const std::uint64_t indexed = by_key_[std::size_t(hash_of(key)) & (by_key_.size() - 1)];
  // An old entry is stored again rather than found: entries then leave in the order they came,
  // and expire() can drop them from the front.
  if (indexed >= first_ && indexed < next_ && entry(indexed).key == key &&
      entry(indexed).tick + kMaxAgeTicks / 2 > tick && std::ranges::equal(find(indexed), joints)) {
    return indexed;
  }
  const std::size_t offset = place(joints.size());
  std::copy(joints.begin(), joints.end(), arena_.begin() + std::ptrdiff_t(offset));
  const std::uint64_t id = next_++;
  entry(id) = {key, offset, joints.size(), tick};
  // place() may have grown the index: the slot is looked up again.
  by_key_[std::size_t(hash_of(key)) & (by_key_.size() - 1)] = id;
  return id;
}

std::span<const protocol::QuantizedJoint> QuantizedFrameCache::find(std::uint64_t id) const {
  if (id < first_ || id >= next_) return {};
  const Entry& e = entry(id);
  return {arena_.data() + e.offset, e.count};
}

void CompactAcks::sent(std::uint64_t sequence, std::uint64_t entry, bool key_frame) {
  sent_[sequence % sent_.size()] = {sequence, entry, false};
  if (key_frame) {
    keyed_ = true;
    last_key_ = sequence;
  }
}

bool CompactAcks::acknowledge(std::uint64_t sequence) {
  Sent& s = sent_[sequence % sent_.size()];
  if (s.entry == 0 || s.sequence != sequence) return false;
  s.acknowledged = true;
  return true;
}

std::optional<CompactAcks::Base> CompactAcks::base_for(std::uint64_t next,
                                                       std::uint32_t key_interval,
                                                       const QuantizedFrameCache& cache) const {
  if (!keyed_ || next - last_key_ >= key_interval) return std::nullopt;
  std::optional<Base> best;
  for (const Sent& s : sent_) {
    if (s.entry == 0 || !s.acknowledged || s.sequence >= next ||
        next - s.sequence >= protocol::kCompactBaseWindow) {
      continue;
    }
    if ((!best || s.sequence > best->sequence) && !cache.find(s.entry).empty()) {
      best = Base{s.sequence, s.entry};
    }
  }
  return best;
}

void CompactDeltas::choose_bases(TickPlan& plan, SubscriptionTable& table, std::uint64_t tick) {
  plan_ = &plan;
  tick_ = tick;
  cache_.expire(tick);
  groups_.assign(plan.groups.size(), GroupState{});
  variants_.clear();
  // A group with more distinct bases than this gets a delta body per further member: a bound on
  // the search, which lockstep members (one base) never reach.
  constexpr std::uint32_t kMaxSearched = 16;
  for (const std::uint32_t index : plan.acking) {
    TickPlan::Due& due = plan.due[index];
    due.delta = kKeyFrame;
    const Subscription* sub = table.find(due.ref);
    if (sub == nullptr || sub->acks == nullptr || sub->compact == nullptr) continue;
    GroupState& group = groups_[due.group];
    group.keep = true;
    const std::optional<CompactAcks::Base> base =
        sub->acks->base_for(sub->sequence, sub->compact->key_interval, cache_);
    if (!base) continue;
    std::uint32_t v = group.first_variant;
    for (std::uint32_t searched = 0; v != kKeyFrame && searched < kMaxSearched;
         v = variants_[v].next, ++searched) {
      if (variants_[v].base_entry == base->entry) break;
    }
    if (v == kKeyFrame || variants_[v].base_entry != base->entry) {
      v = std::uint32_t(variants_.size());
      variants_.push_back({base->entry, group.first_variant, nullptr});
      group.first_variant = v;
    }
    due.delta = v;
    due.compact_base = base->sequence;
  }
}

void CompactDeltas::encode_group(std::uint32_t group, const FrameFields& fields,
                                 std::span<const protocol::QuantizedJoint> quantized,
                                 std::span<const float> floats, BufferPool& pool,
                                 SharedFramePool& frames) {
  if (plan_ == nullptr || group >= groups_.size() || !groups_[group].keep) return;
  GroupState& state = groups_[group];
  const TickPlan::Group& g = plan_->groups[group];
  assert(fields.compact != nullptr && quantized.size() == fields.compact->joint_count());
  std::uint64_t joints_hash = g.all_joints ? 1 : 2;
  if (!g.all_joints) {
    for (const std::uint32_t j : *g.joints) joints_hash = hash_mix(joints_hash, j);
  }
  const auto time_bits = std::bit_cast<std::uint64_t>(g.clip_time_s);
  state.entry = cache_.insert({g.clip, time_bits, fields.compact, joints_hash}, quantized, tick_);
  for (std::uint32_t v = state.first_variant; v != kKeyFrame; v = variants_[v].next) {
    // Keeping this tick's integers may have evicted the base: those members get the key frame.
    const std::span<const protocol::QuantizedJoint> base = cache_.find(variants_[v].base_entry);
    if (base.size() != quantized.size()) continue;
    SharedFrame& frame = frames.acquire();
    encode_shared_delta(fields, quantized, base, floats, pool, frame);
    variants_[v].frame = &frame;
    ++delta_bodies_;
  }
}

void CompactDeltas::record_sent(TickPlan& plan, SubscriptionTable& table) {
  for (const std::uint32_t index : plan.acking) {
    TickPlan::Due& due = plan.due[index];
    Subscription* sub = table.find(due.ref);
    if (sub == nullptr || sub->acks == nullptr || sub->compact == nullptr) continue;
    if (due.delta != kKeyFrame && variants_[due.delta].frame == nullptr) due.delta = kKeyFrame;
    const bool key_frame = due.delta == kKeyFrame;
    sub->acks->sent(sub->sequence, groups_[due.group].entry, key_frame);
    delta_frames_ += key_frame ? 0 : 1;
  }
}

void CompactDeltas::release_frames() {
  for (Variant& v : variants_) {
    if (v.frame != nullptr) v.frame->release();
    v.frame = nullptr;
  }
  variants_.clear();
  plan_ = nullptr;
}

}  // namespace inbetween::server
