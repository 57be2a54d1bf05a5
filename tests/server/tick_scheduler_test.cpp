// The tick scheduler on its own: which subscriptions are due on a tick (send_hz), at what clip
// time, which share a frame, and that refs never dangle when subscriptions come and go, mid-tick
// included.
#include "inbetween/server/tick_scheduler.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "inbetween/clip.h"

namespace inbetween::server {
namespace {

constexpr double kTickHz = 60.0;

class TickSchedulerTest : public ::testing::Test {
 protected:
  TickSchedulerTest() : library_(ClipLibrary::demo()) {
    walk_ = library_.find("DemoRig/walk");
    wave_ = library_.find("DemoRig/wave");
  }

  // A subscription of connection to clip that starts at tick `start` at time_s, like
  // Connection::on_subscribe makes one.
  SubscriptionRef add(std::uint64_t connection, std::uint32_t id,
                      const std::shared_ptr<const LibraryClip>& clip, std::uint64_t start,
                      double time_s = 0.0, double send_hz = 0.0, LoopMode loop = LoopMode::kLoop) {
    Subscription sub;
    sub.connection = connection;
    sub.id = id;
    sub.clip = clip;
    sub.playback = Playback(start, time_s, 1.0, false);
    sub.schedule = SendSchedule(start, send_hz, kTickHz);
    sub.loop = loop;
    for (std::size_t j = 0; j < clip->skeleton().joint_count(); ++j) {
      sub.joints.push_back(std::uint32_t(j));
    }
    sub.state.prepare(*clip->prepared);
    return scheduler_.table().add(std::move(sub));
  }

  ClipLibrary library_;
  std::shared_ptr<const LibraryClip> walk_, wave_;
  TickScheduler scheduler_;
  TickPlan plan_;
};

TEST_F(TickSchedulerTest, AStaleRefFindsNothingEvenWhenItsSlotIsReused) {
  SubscriptionTable& table = scheduler_.table();
  const SubscriptionRef a = add(1, 1, walk_, 0);
  ASSERT_NE(table.find(a), nullptr);
  EXPECT_EQ(table.find(a)->id, 1u);
  EXPECT_TRUE(table.remove(a));
  EXPECT_EQ(table.find(a), nullptr);
  EXPECT_FALSE(table.remove(a));  // twice is harmless
  const SubscriptionRef b = add(2, 7, wave_, 0);
  EXPECT_EQ(b.slot, a.slot);          // the slot is reused…
  EXPECT_EQ(table.find(a), nullptr);  // …but the old ref still names nothing
  ASSERT_NE(table.find(b), nullptr);
  EXPECT_EQ(table.find(b)->id, 7u);
  EXPECT_EQ(table.find(SubscriptionRef{}), nullptr);  // a default ref, and one past the end
  EXPECT_EQ(table.find(SubscriptionRef{99, 1}), nullptr);
  EXPECT_EQ(table.size(), 1u);
}

TEST_F(TickSchedulerTest, DueAtTheSendRateAndNeverBeforeTheFirstTick) {
  // 20 of 60 Hz: every third tick from tick 10 (slot ⌊(N − 10) / 3⌋ changes at 10, 13, 16, …).
  add(1, 1, walk_, 10, 0.0, 20.0);
  add(1, 2, walk_, 10, 0.0, 0.0);  // every tick
  std::vector<std::uint64_t> sent_slow, sent_every;
  for (std::uint64_t tick = 0; tick < 22; ++tick) {
    scheduler_.plan(tick, kTickHz, plan_);
    for (const TickPlan::Due& d : plan_.due) {
      const std::uint32_t id = scheduler_.table().find(d.ref)->id;
      (id == 1 ? sent_slow : sent_every).push_back(tick);
    }
  }
  EXPECT_EQ(sent_slow, (std::vector<std::uint64_t>{10, 13, 16, 19}));
  EXPECT_EQ(sent_every.size(), 12u);
  EXPECT_EQ(sent_every.front(), 10u);
}

TEST_F(TickSchedulerTest, ClipTimeIsMapTimeOfThePlaybackTime) {
  // Started at 1.9 s at tick 0, looping over the walk's time line: the reference is map_time
  // (with fmod) of the playback time, which the batch sampler's mapping equals bit for bit.
  add(1, 1, walk_, 0, 1.9, 0.0, LoopMode::kLoop);
  add(1, 2, walk_, 0, 1.9, 0.0, LoopMode::kPingPong);
  add(1, 3, walk_, 0, 1.9, 0.0, LoopMode::kClamp);
  const ClipTimeline& clip_line = walk_->clip();
  for (std::uint64_t tick : {0u, 7u, 59u, 600u, 100000u}) {
    scheduler_.plan(tick, kTickHz, plan_);
    ASSERT_EQ(plan_.due.size(), 3u);
    for (const TickPlan::Due& d : plan_.due) {
      const Subscription& sub = *scheduler_.table().find(d.ref);
      const double time_s = 1.9 + double(tick) / kTickHz;
      EXPECT_EQ(plan_.groups[d.group].clip_time_s,
                map_time(time_s, clip_line.start_time(), clip_line.duration(), sub.loop))
          << "tick " << tick << " loop " << int(sub.loop);
      EXPECT_EQ(plan_.groups[d.group].time_s, time_s);
    }
  }
}

TEST_F(TickSchedulerTest, SubscribersOfOneFrameShareAGroup) {
  // Connections 1 and 2 both have walk subscriptions started on tick 0 (one frame), connection 2
  // one started on tick 1 (another clip time), connection 3 wave from tick 0, and a model-space
  // walk and a walk of two joints only: five frames for seven subscriptions.
  add(1, 1, walk_, 0);
  add(2, 1, walk_, 0);
  add(2, 2, walk_, 1);
  add(3, 1, wave_, 0);
  const SubscriptionRef model = add(3, 2, walk_, 0);
  scheduler_.table().find(model)->space = protocol::Space::Model;
  const SubscriptionRef two = add(4, 1, walk_, 0);
  scheduler_.table().find(two)->requested_joints = {"a", "b"};
  scheduler_.table().find(two)->joints = {3, 4};
  const SubscriptionRef two_again = add(4, 2, walk_, 0);
  scheduler_.table().find(two_again)->requested_joints = {"a", "b"};
  scheduler_.table().find(two_again)->joints = {3, 4};

  scheduler_.plan(5, kTickHz, plan_);
  ASSERT_EQ(plan_.due.size(), 7u);
  ASSERT_EQ(plan_.groups.size(), 5u);
  std::map<std::pair<std::uint64_t, std::uint32_t>, std::uint32_t> group_of;
  for (const TickPlan::Due& d : plan_.due) {
    group_of[{d.connection, scheduler_.table().find(d.ref)->id}] = d.group;
  }
  auto group = [&](std::uint64_t connection, std::uint32_t id) {
    return group_of.at({connection, id});
  };
  EXPECT_EQ(group(1, 1), group(2, 1));
  EXPECT_EQ(group(4, 1), group(4, 2));
  const std::set<std::uint32_t> distinct{group(1, 1), group(2, 2), group(3, 1), group(3, 2),
                                         group(4, 1)};
  EXPECT_EQ(distinct.size(), 5u);
  std::uint32_t members = 0;
  for (const TickPlan::Group& g : plan_.groups) members += g.members;
  EXPECT_EQ(members, 7u);
  EXPECT_EQ(plan_.groups[group(2, 2)].time_s, 4.0 / kTickHz);
}

TEST_F(TickSchedulerTest, DueListIsInConnectionOrder) {
  // Slots in an order that is not connection order (the table reuses freed slots).
  const SubscriptionRef first = add(5, 1, walk_, 0);
  add(2, 1, walk_, 0);
  add(9, 1, walk_, 0);
  scheduler_.table().remove(first);
  add(1, 1, walk_, 0);  // takes slot 0
  add(5, 2, walk_, 0);
  scheduler_.plan(0, kTickHz, plan_);
  std::vector<std::uint64_t> connections;
  for (const TickPlan::Due& d : plan_.due) connections.push_back(d.connection);
  EXPECT_EQ(connections, (std::vector<std::uint64_t>{1, 2, 5, 9}));
}

TEST_F(TickSchedulerTest, RemovedMidTickTheirDueEntriesFindNothing) {
  std::vector<SubscriptionRef> refs;
  for (std::uint32_t i = 0; i < 6; ++i) refs.push_back(add(1 + i / 3, i, walk_, 0));
  scheduler_.plan(0, kTickHz, plan_);
  ASSERT_EQ(plan_.due.size(), 6u);
  // Connection 1 closes while the tick delivers (a failed write): its subscriptions go, and a new
  // subscription takes one of their slots before the delivery is over.
  for (int i = 0; i < 3; ++i) scheduler_.table().remove(refs[i]);
  const SubscriptionRef late = add(3, 1, wave_, 0);
  std::size_t delivered = 0;
  for (const TickPlan::Due& d : plan_.due) {
    const Subscription* sub = scheduler_.table().find(d.ref);
    if (sub == nullptr) continue;
    EXPECT_EQ(sub->connection, 2u);
    ++delivered;
  }
  EXPECT_EQ(delivered, 3u);
  // The next tick has the newcomer and connection 2's three.
  scheduler_.plan(1, kTickHz, plan_);
  EXPECT_EQ(plan_.due.size(), 4u);
  EXPECT_NE(scheduler_.table().find(late), nullptr);
}

}  // namespace
}  // namespace inbetween::server
