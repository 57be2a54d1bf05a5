#include "inbetween/server/buffer_pool.h"

#include <bit>

namespace inbetween::server {

static_assert(BufferPool::kMinClassBytes == std::size_t(1) << 8);
static_assert(BufferPool::kMaxClassBytes == std::size_t(1) << 20);

BufferPool::BufferPool(std::size_t max_cached_bytes) : max_cached_bytes_(max_cached_bytes) {}

BufferPool::~BufferPool() {
  for (auto& buffers : free_) {
    for (std::uint8_t* p : buffers) delete[] p;
  }
}

unsigned BufferPool::size_class(std::size_t size) {
  const unsigned log2 = unsigned(std::bit_width(size <= 1 ? 0 : size - 1));  // ceil(log2(size))
  return (log2 < kMinLog2 ? kMinLog2 : log2) - kMinLog2;
}

std::uint8_t* BufferPool::allocate(std::size_t size) {
  if (size > kMaxClassBytes) {
    ++heap_allocations_;
    return new std::uint8_t[size];
  }
  const unsigned c = size_class(size);
  std::vector<std::uint8_t*>& buffers = free_[c];
  if (buffers.empty()) {
    ++heap_allocations_;
    return new std::uint8_t[std::size_t(1) << (c + kMinLog2)];
  }
  std::uint8_t* p = buffers.back();
  buffers.pop_back();
  cached_bytes_ -= std::size_t(1) << (c + kMinLog2);
  return p;
}

void BufferPool::deallocate(std::uint8_t* p, std::size_t size) {
  if (p == nullptr) return;
  if (size > kMaxClassBytes) {
    delete[] p;
    return;
  }
  const unsigned c = size_class(size);
  const std::size_t bytes = std::size_t(1) << (c + kMinLog2);
  if (cached_bytes_ + bytes > max_cached_bytes_) {
    delete[] p;
    return;
  }
  free_[c].push_back(p);  // grows only while the pool warms up: bounded by max_cached_bytes
  cached_bytes_ += bytes;
}

}  // namespace inbetween::server
