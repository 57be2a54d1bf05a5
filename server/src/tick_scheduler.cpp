#include "inbetween/server/tick_scheduler.h"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cstring>

namespace inbetween::server {

SubscriptionRef SubscriptionTable::add(Subscription sub) {
  std::uint32_t slot;
  if (free_.empty()) {
    slot = std::uint32_t(slots_.size());
    slots_.emplace_back();
  } else {
    slot = free_.back();
    free_.pop_back();
  }
  Slot& s = slots_[slot];
  ++s.generation;  // even (free) to odd (live)
  s.sub.emplace(std::move(sub));
  ++live_;
  ++version_;
  return {slot, s.generation};
}

Subscription* SubscriptionTable::find(SubscriptionRef ref) {
  if (ref.slot >= slots_.size()) return nullptr;
  Slot& s = slots_[ref.slot];
  return s.generation == ref.generation && s.sub ? &*s.sub : nullptr;
}

const Subscription* SubscriptionTable::find(SubscriptionRef ref) const {
  return const_cast<SubscriptionTable*>(this)->find(ref);
}

bool SubscriptionTable::remove(SubscriptionRef ref) {
  if (find(ref) == nullptr) return false;
  Slot& s = slots_[ref.slot];
  s.sub.reset();
  ++s.generation;  // odd to even: every ref to it is stale from now on
  free_.push_back(ref.slot);
  --live_;
  ++version_;
  return true;
}

namespace {

std::uint64_t bits_of(double d) {
  std::uint64_t u;
  std::memcpy(&u, &d, sizeof u);
  return u;
}

// What makes two subscribers' frames equal but for id and sequence.
bool same_frame(const TickPlan::Group& g, const Subscription& sub, double time_s,
                double clip_time_s) {
  if (g.composition || sub.solo()) return false;
  // A clip's events are those of the frame's interval: only members with the same interval (the
  // same previous playback time and mapping, so the same crossings) share a frame.
  if (!sub.clip->events.empty() &&
      (g.chained != sub.chain.live || g.loop != sub.loop ||
       (g.chained && (bits_of(g.from_s) != bits_of(sub.chain.time_s) ||
                      bits_of(g.time_s) != bits_of(time_s))))) {
    return false;
  }
  return g.clip == sub.clip.get() && bits_of(g.clip_time_s) == bits_of(clip_time_s) &&
         g.space == sub.space && g.compact == sub.compact.get() &&
         g.all_joints == sub.requested_joints.empty() && (g.all_joints || *g.joints == sub.joints);
}

constexpr std::size_t kPrefetchAhead = 6;

// Asks for the cache lines plan() reads of a subscription.
void prefetch(const Subscription& sub) {
  const char* p = reinterpret_cast<const char*>(&sub);
  __builtin_prefetch(p);
  __builtin_prefetch(p + 64);
  __builtin_prefetch(p + 128);
  __builtin_prefetch(&sub.chain);
  __builtin_prefetch(&sub.acks);
}

}  // namespace

void TickScheduler::plan(std::uint64_t tick, double tick_hz, TickPlan& plan) {
  plan.groups.clear();
  plan.due.clear();
  plan.acking.clear();
  // A table at most half full: its size is a power of two at least twice the subscriptions.
  const std::size_t want = std::bit_ceil(std::max<std::size_t>(16, 2 * table_.size()));
  if (group_index_.size() < want) {
    group_index_.resize(want);
    group_hash_.resize(want);
  }
  const std::size_t mask = group_index_.size() - 1;
  std::fill(group_index_.begin(), group_index_.end(), 0u);  // 0: empty; else group index + 1

  if (order_version_ != table_.version()) {
    // Subscriptions came or went since the last tick: sort the live slots again (std::sort, no
    // buffer; the order vector only grows).
    order_.clear();
    for (std::size_t slot = 0; slot < table_.slot_count(); ++slot) {
      if (table_.at_slot(slot) != nullptr) order_.push_back(std::uint32_t(slot));
    }
    std::sort(order_.begin(), order_.end(), [this](std::uint32_t a, std::uint32_t b) {
      const std::uint64_t ca = table_.at_slot(a)->connection;
      const std::uint64_t cb = table_.at_slot(b)->connection;
      return ca != cb ? ca < cb : a < b;
    });
    order_version_ = table_.version();
  }
  for (std::size_t k = 0; k < order_.size(); ++k) {
    // Connection order is not slot order, so each subscription is a cache miss of its own:
    // fetch a few ahead while this one is planned.
    if (k + kPrefetchAhead < order_.size()) prefetch(*table_.at_slot(order_[k + kPrefetchAhead]));
    const std::uint32_t slot = order_[k];
    Subscription* sub = table_.at_slot(slot);
    if (!sub->schedule.due(tick)) continue;
    const double time_s = sub->playback.time_at(tick, tick_hz);
    // A composition's frames report its own time line; each layer maps it onto its clip.
    const double clip_time_s =
        sub->composition ? time_s : sampled_time(*sub->clip->prepared, time_s, sub->loop);
    const auto address = [](const void* p) { return std::uint64_t(std::uintptr_t(p)); };
    std::uint64_t h = hash_mix(address(sub->clip.get()), bits_of(clip_time_s));
    h = hash_mix(h, std::uint64_t(sub->space));
    h = hash_mix(h, address(sub->compact.get()) ^ sub->requested_joints.size());
    // Every joint: the clip says which (and the joints, a heap array of their own per
    // subscription, stay out of the cache).
    if (!sub->requested_joints.empty()) {
      for (const std::uint32_t j : sub->joints) h = hash_mix(h, j);
    }
    if (sub->solo()) h = hash_mix(h, address(sub));
    if (!sub->clip->events.empty() && sub->chain.live) {
      h = hash_mix(hash_mix(h, bits_of(sub->chain.time_s)), bits_of(time_s));
    }
    std::size_t i = std::size_t(h) & mask;
    std::uint32_t group = 0;
    for (;; i = (i + 1) & mask) {
      const std::uint32_t entry = group_index_[i];
      if (entry == 0) {
        group = std::uint32_t(plan.groups.size());
        group_index_[i] = group + 1;
        group_hash_[i] = h;
        plan.groups.push_back({sub->clip.get(), time_s, sub->loop, clip_time_s, sub->space,
                               sub->compact.get(), table_.ref_at(slot), &sub->joints,
                               sub->requested_joints.empty(), 0, sub->composition != nullptr,
                               sub->chain.live, sub->chain.time_s});
        break;
      }
      if (group_hash_[i] == h && same_frame(plan.groups[entry - 1], *sub, time_s, clip_time_s)) {
        group = entry - 1;
        break;
      }
    }
    ++plan.groups[group].members;
    plan.due.push_back({table_.ref_at(slot), sub->connection, group, CompactDeltas::kKeyFrame, 0});
    if (sub->acks != nullptr && sub->compact != nullptr) {
      plan.acking.push_back(std::uint32_t(plan.due.size() - 1));
    }
    // The next frame's interval starts here (a frame a slow reader then drops is not sent again).
    sub->chain = {true, time_s};
  }
}

}  // namespace inbetween::server
