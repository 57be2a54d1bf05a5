#include "server/counting_allocator.h"

#include <cstdlib>
#include <new>

namespace inbetween::testing {

std::atomic<bool> g_count_allocations{false};
std::atomic<std::size_t> g_allocations{0};

}  // namespace inbetween::testing

namespace {

void* counted_allocation(std::size_t size) {
  if (inbetween::testing::g_count_allocations.load(std::memory_order_relaxed)) {
    ++inbetween::testing::g_allocations;
  }
  return std::malloc(size == 0 ? 1 : size);
}

}  // namespace

// The whole unaligned family, so that every block is freed by the allocator that made it (the
// sanitizers check); the aligned forms are left to the library, which pairs its own. The server's
// threads of other tests never run while a test counts.
void* operator new(std::size_t size) {
  if (void* p = counted_allocation(size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  if (void* p = counted_allocation(size)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  return counted_allocation(size);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  return counted_allocation(size);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
