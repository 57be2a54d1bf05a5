// Counts the heap allocations made while a test asks (TickAllocationTest); otherwise the usual
// operator new. The replacement operators live in counting_allocator.cpp, a file of their own:
// defined beside the tests, GCC inlines them into gtest's `new TestClass` and then warns
// (-Wmismatched-new-delete) that free() meets a pointer from operator new.
#pragma once

#include <atomic>
#include <cstddef>

namespace inbetween::testing {

extern std::atomic<bool> g_count_allocations;
extern std::atomic<std::size_t> g_allocations;

}  // namespace inbetween::testing
