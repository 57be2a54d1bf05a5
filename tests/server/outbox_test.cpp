#include "inbetween/server/outbox.h"

#include <gtest/gtest.h>

#include <list>
#include <map>
#include <random>
#include <vector>

namespace inbetween::server {
namespace {

Message bytes(std::uint8_t tag, std::size_t size) {
  return message_copy(std::vector<std::uint8_t>(size, tag));
}

std::vector<std::uint8_t> tags_of(const OutboxBatch& batch) {
  std::vector<std::uint8_t> tags;
  for (const Message& m : batch.messages) tags.push_back(m.data()[0]);
  return tags;
}

std::vector<std::uint8_t> contents(const Message& m) {
  return std::vector<std::uint8_t>(m.data(), m.data() + m.size());
}

TEST(Outbox, SendsControlMessagesBeforeFramesInOrder) {
  Outbox box;
  ASSERT_FALSE(box.put_frame(7, bytes(70, 10)));
  box.push_control(bytes(1, 5));
  ASSERT_FALSE(box.put_frame(3, bytes(30, 10)));
  box.push_control(bytes(2, 5));
  EXPECT_EQ(box.pending_bytes(), 30u);
  OutboxBatch batch;
  box.take(batch, 1000);
  EXPECT_EQ(tags_of(batch), (std::vector<std::uint8_t>{1, 2, 70, 30}));
  EXPECT_EQ(batch.frames, 2u);
  EXPECT_EQ(batch.bytes, 30u);
  EXPECT_TRUE(box.empty());
  EXPECT_EQ(box.pending_bytes(), 0u);
}

TEST(Outbox, KeepsOnlyTheLatestFramePerSubscription) {
  Outbox box;
  EXPECT_FALSE(box.put_frame(1, bytes(10, 100)));
  EXPECT_FALSE(box.put_frame(2, bytes(20, 100)));
  // A stuck reader: a thousand more ticks replace the frames in place.
  int dropped = 0;
  for (int tick = 0; tick < 1000; ++tick) {
    dropped += box.put_frame(1, bytes(std::uint8_t(11 + tick % 100), 100));
    dropped += box.put_frame(2, bytes(std::uint8_t(21 + tick % 100), 100));
  }
  EXPECT_EQ(dropped, 2000);
  EXPECT_EQ(box.pending_frames(), 2u);
  EXPECT_EQ(box.pending_bytes(), 200u);
  OutboxBatch batch;
  box.take(batch, 1000);
  // The latest of each, in the order the subscriptions first had a frame pending.
  EXPECT_EQ(tags_of(batch), (std::vector<std::uint8_t>{11 + 999 % 100, 21 + 999 % 100}));
}

TEST(Outbox, TakeStopsAtTheByteBudgetButAlwaysTakesOne) {
  Outbox box;
  box.push_control(bytes(1, 600));
  box.push_control(bytes(2, 600));
  (void)box.put_frame(9, bytes(90, 300));
  OutboxBatch batch;
  box.take(batch, 500);  // the first is larger than the budget: taken alone
  EXPECT_EQ(tags_of(batch), (std::vector<std::uint8_t>{1}));
  box.recycle(batch);
  box.take(batch, 1000);
  EXPECT_EQ(tags_of(batch), (std::vector<std::uint8_t>{2, 90}));
}

TEST(Outbox, DiscardedFramesAreNeitherSentNorCountedAsReplaced) {
  Outbox box;
  (void)box.put_frame(1, bytes(10, 10));
  (void)box.put_frame(2, bytes(20, 10));
  EXPECT_TRUE(box.discard_frame(1));
  EXPECT_FALSE(box.discard_frame(1));
  EXPECT_EQ(box.pending_bytes(), 10u);
  // A new frame of the discarded subscription queues behind the others.
  EXPECT_FALSE(box.put_frame(1, bytes(11, 10)));
  OutboxBatch batch;
  box.take(batch, 1000);
  EXPECT_EQ(tags_of(batch), (std::vector<std::uint8_t>{20, 11}));
}

TEST(Outbox, ASubscriptionSendsAgainAfterItsFrameWentOut) {
  Outbox box;
  (void)box.put_frame(1, bytes(10, 64));
  OutboxBatch batch;
  box.take(batch, 1000);
  box.recycle(batch);
  EXPECT_TRUE(batch.messages.empty());
  // Not a replacement: the previous frame was taken.
  EXPECT_FALSE(box.put_frame(1, bytes(12, 8)));
  EXPECT_EQ(box.pending_bytes(), 8u);
  box.take(batch, 1000);
  ASSERT_EQ(batch.messages.size(), 1u);
  EXPECT_EQ(contents(batch.messages[0]), std::vector<std::uint8_t>(8, 12));
}

TEST(Outbox, MovesMessagesWithoutCopyingThem) {
  Outbox box;
  Message control = bytes(1, 16);
  Message frame = bytes(2, 32);
  const std::uint8_t* control_bytes = control.data();
  const std::uint8_t* frame_bytes = frame.data();
  box.push_control(std::move(control));
  (void)box.put_frame(5, std::move(frame));
  OutboxBatch batch;
  box.take(batch, 1000);
  ASSERT_EQ(batch.messages.size(), 2u);
  EXPECT_EQ(batch.messages[0].data(), control_bytes);
  EXPECT_EQ(batch.messages[1].data(), frame_bytes);
}

// The outbox against a model of what it promises (std::map and a list): thousands of random
// puts, discards and takes over ids that collide in its index (multiples of a power of two, and
// ids reused after a discard), so every probe run, growth and backward-shift deletion is met.
TEST(Outbox, AgreesWithAModelUnderRandomPutsDiscardsAndTakes) {
  std::mt19937 rng(5);
  Outbox box;
  std::map<std::uint32_t, std::size_t> pending;  // id -> size of its unsent frame
  std::list<std::uint32_t> order;                // ids in the order their frame became pending
  std::uint64_t sends = 0;
  auto id_of = [&](std::uint32_t r) { return r % 3 == 0 ? (r % 40) * 1024 : r % 300 + 1; };
  for (int step = 0; step < 20000; ++step) {
    const std::uint32_t r = std::uint32_t(rng());
    const std::uint32_t id = id_of(r >> 4);
    switch (r % 8) {
      case 0: {  // discard
        const bool had = pending.count(id) != 0;
        ASSERT_EQ(box.discard_frame(id), had) << "step " << step << ", id " << id;
        if (had) {
          pending.erase(id);
          order.remove(id);
        }
        break;
      }
      case 1: {  // take everything, check the order and sizes
        OutboxBatch batch;
        box.take(batch, std::size_t(1) << 30);
        ASSERT_EQ(batch.frames, order.size()) << "step " << step;
        auto it = order.begin();
        for (const Message& m : batch.messages) {
          const std::uint32_t tagged = std::uint32_t(m.data()[0]) | std::uint32_t(m.data()[1]) << 8 |
                                       std::uint32_t(m.data()[2]) << 16;
          ASSERT_EQ(tagged, *it) << "step " << step;
          ASSERT_EQ(m.size(), pending[*it]);
          ++it;
        }
        box.recycle(batch);
        pending.clear();
        order.clear();
        ++sends;
        break;
      }
      default: {  // put a frame, three bytes of id then padding
        const std::size_t size = 3 + (r >> 24) % 50;
        std::vector<std::uint8_t> frame(size, 0xee);
        frame[0] = std::uint8_t(id);
        frame[1] = std::uint8_t(id >> 8);
        frame[2] = std::uint8_t(id >> 16);
        const bool had = pending.count(id) != 0;
        ASSERT_EQ(box.put_frame(id, message_copy(frame)), had) << "step " << step << ", id " << id;
        if (!had) order.push_back(id);
        pending[id] = size;
        break;
      }
    }
    std::size_t bytes_pending = 0;
    for (const auto& [pid, size] : pending) bytes_pending += size;
    ASSERT_EQ(box.pending_bytes(), bytes_pending) << "step " << step;
    ASSERT_EQ(box.pending_frames(), pending.size());
  }
  EXPECT_GT(sends, 1000u);
}

}  // namespace
}  // namespace inbetween::server
