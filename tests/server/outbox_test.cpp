#include "inbetween/server/outbox.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace inbetween::server
