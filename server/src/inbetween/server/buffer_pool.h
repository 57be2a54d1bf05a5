// A FlatBuffers allocator that keeps freed buffers for reuse, in power-of-two size classes. The
// server builds every pose frame with it and hands the builder's buffer itself (Release()) to the
// connection's outbox, so a frame is written once, where it is encoded, and its memory comes back
// to the pool when the frame has been sent or replaced: a tick's frames allocate nothing once the
// pool has warmed up. Single-threaded, like the I/O thread that owns it; it must outlive every
// buffer it handed out.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <flatbuffers/allocator.h>
#include <vector>

namespace inbetween::server {

class BufferPool final : public flatbuffers::Allocator {
 public:
  // Keeps at most max_cached_bytes of freed buffers; beyond that they go back to the heap.
  explicit BufferPool(std::size_t max_cached_bytes = std::size_t(64) << 20);
  ~BufferPool() override;
  BufferPool(const BufferPool&) = delete;
  BufferPool& operator=(const BufferPool&) = delete;

  std::uint8_t* allocate(std::size_t size) override;
  void deallocate(std::uint8_t* p, std::size_t size) override;

  // Bytes held for reuse, and how many allocations the heap had to serve.
  std::size_t cached_bytes() const { return cached_bytes_; }
  std::size_t heap_allocations() const { return heap_allocations_; }

  // The smallest and largest pooled sizes; larger requests go straight to the heap.
  static constexpr std::size_t kMinClassBytes = 256;
  static constexpr std::size_t kMaxClassBytes = std::size_t(1) << 20;

 private:
  static constexpr unsigned kMinLog2 = 8;
  static constexpr unsigned kMaxLog2 = 20;
  static unsigned size_class(std::size_t size);

  std::array<std::vector<std::uint8_t*>, kMaxLog2 - kMinLog2 + 1> free_;
  std::size_t max_cached_bytes_;
  std::size_t cached_bytes_ = 0;
  std::size_t heap_allocations_ = 0;
};

}  // namespace inbetween::server
