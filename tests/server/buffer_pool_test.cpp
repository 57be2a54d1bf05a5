#include "inbetween/server/buffer_pool.h"

#include <flatbuffers/flatbuffers.h>
#include <gtest/gtest.h>

#include <cstring>

namespace inbetween::server {
namespace {

TEST(BufferPool, ReusesAFreedBufferOfTheSameSizeClass) {
  BufferPool pool;
  std::uint8_t* a = pool.allocate(3000);
  std::memset(a, 0xab, 4096);  // the whole class (4 KiB) is usable: ASan would catch less
  pool.deallocate(a, 3000);
  EXPECT_EQ(pool.cached_bytes(), 4096u);
  // 2049..4096 bytes share the 4 KiB class; the freed buffer comes back.
  std::uint8_t* b = pool.allocate(4096);
  EXPECT_EQ(b, a);
  EXPECT_EQ(pool.cached_bytes(), 0u);
  EXPECT_EQ(pool.heap_allocations(), 1u);
  // Another class does not take it.
  pool.deallocate(b, 4096);
  std::uint8_t* c = pool.allocate(4097);
  EXPECT_NE(c, a);
  EXPECT_EQ(pool.heap_allocations(), 2u);
  pool.deallocate(c, 4097);
}

TEST(BufferPool, SmallRequestsShareTheSmallestClassAndHugeOnesBypassThePool) {
  BufferPool pool;
  std::uint8_t* tiny = pool.allocate(1);
  pool.deallocate(tiny, 1);
  EXPECT_EQ(pool.cached_bytes(), BufferPool::kMinClassBytes);
  EXPECT_EQ(pool.allocate(BufferPool::kMinClassBytes), tiny);
  pool.deallocate(tiny, BufferPool::kMinClassBytes);

  std::uint8_t* huge = pool.allocate(BufferPool::kMaxClassBytes + 1);
  pool.deallocate(huge, BufferPool::kMaxClassBytes + 1);
  EXPECT_EQ(pool.cached_bytes(), BufferPool::kMinClassBytes);  // not kept
}

TEST(BufferPool, KeepsNoMoreThanItsCap) {
  BufferPool pool(8192);
  std::uint8_t* a = pool.allocate(4096);
  std::uint8_t* b = pool.allocate(4096);
  std::uint8_t* c = pool.allocate(4096);
  pool.deallocate(a, 4096);
  pool.deallocate(b, 4096);
  pool.deallocate(c, 4096);  // over the cap: back to the heap
  EXPECT_EQ(pool.cached_bytes(), 8192u);
}

TEST(BufferPool, BacksAFlatBufferBuilderWhoseReleasedBufferReturnsWhenFreed) {
  BufferPool pool;
  std::size_t after_first_round = 0;
  for (int round = 0; round < 3; ++round) {
    // A small initial size, so the builder also grows (reallocate_downward) on the way.
    flatbuffers::FlatBufferBuilder b(256, &pool);
    b.Finish(b.CreateVector(std::vector<float>(600, float(round))));
    const flatbuffers::DetachedBuffer buffer = b.Release();
    const auto* root = flatbuffers::GetRoot<flatbuffers::Vector<float>>(buffer.data());
    ASSERT_EQ(root->size(), 600u);
    EXPECT_EQ(root->Get(599), float(round));
    if (round == 0) after_first_round = pool.heap_allocations();
  }
  // The same sizes every round: once the first round's buffers came back, the pool served all.
  EXPECT_GE(after_first_round, 1u);
  EXPECT_EQ(pool.heap_allocations(), after_first_round);
  EXPECT_GT(pool.cached_bytes(), 0u);
}

}  // namespace
}  // namespace inbetween::server
