// Counting allocation guard, after Drake's LimitMalloc (CONVENTIONS: tests
// prove "no allocation" in the RT loops with a counting operator new).
//
// The library stage::alloc_guard (src/alloc_guard.cpp) replaces the global
// operator new / new[] / delete / delete[] (every overload: sized, aligned,
// nothrow) with versions that call malloc/free and count, per thread
// (thread_local) and for the whole process (atomic). It is linked only into
// tests and benchmarks; a binary without it is unchanged, and these functions
// then do not exist (link error, never silently zero).
//
// Counted: every operator new / new[] call (also the ones that fail), every
// operator delete of a non-null pointer, and the C allocator: malloc, calloc,
// realloc, memalign, aligned_alloc, posix_memalign (one allocation each; a
// realloc of a live block also one deallocation) and free of a non-null
// pointer, so that C libraries and the C++ runtime's own mallocs are seen.
// The C allocator is replaced as glibc allows and forwards to glibc's
// implementation; under ASan/TSan (which replace it themselves) only the C++
// operators are counted (c_allocator_counted() says which).
//
// Real-time safety: every function here is real-time safe (thread_local reads,
// relaxed atomics).
#pragma once

#include <atomic>
#include <cstdint>

namespace stage::core {

struct AllocationCounts {
  std::uint64_t allocations = 0;    ///< operator new and C allocator calls
  std::uint64_t deallocations = 0;  ///< operator delete and free calls on non-null pointers
};

/// True when the C allocator (malloc and friends) is counted too.
bool c_allocator_counted() noexcept;

/// The calling thread's counts since it started.
AllocationCounts thread_allocation_counts() noexcept;
/// The whole process's counts since it started.
AllocationCounts global_allocation_counts() noexcept;

/// Counts what the constructing thread allocates from construction on:
///   AllocationGuard guard; queue.push(x); EXPECT_EQ(guard.allocations(), 0U);
/// Read it on the thread that constructed it.
class AllocationGuard {
 public:
  AllocationGuard() noexcept;
  std::uint64_t allocations() const noexcept;
  std::uint64_t deallocations() const noexcept;

 private:
  AllocationCounts start_;
};

/// "This thread allocated nothing after start", readable from another thread:
/// the watched thread calls start_from_thread() once its set-up is done and
/// publish_from_thread() in its loop (or at its end); any thread reads the
/// last published counts.
class ThreadAllocationProbe {
 public:
  void start_from_thread() noexcept;
  void publish_from_thread() noexcept;
  std::uint64_t allocations() const noexcept { return allocations_.load(std::memory_order_acquire); }
  std::uint64_t deallocations() const noexcept { return deallocations_.load(std::memory_order_acquire); }
  /// True once publish_from_thread() has been called.
  bool published() const noexcept { return published_.load(std::memory_order_acquire); }

 private:
  AllocationCounts start_{};  // touched by the watched thread only
  std::atomic<std::uint64_t> allocations_{0};
  std::atomic<std::uint64_t> deallocations_{0};
  std::atomic<bool> published_{false};
};

}  // namespace stage::core
