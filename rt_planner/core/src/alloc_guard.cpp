// Counting replacement of the global allocation functions (see
// alloc_guard.hpp). Built as its own library, stage::alloc_guard, linked only
// into tests and benchmarks.
#include "stage/core/alloc_guard.hpp"

#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <new>

// The C allocator is replaced too, as glibc allows ("Replacing malloc" in its
// manual: malloc, free, calloc, realloc and the aligned forms), forwarding to
// glibc's own implementation. Not under a sanitizer: ASan and TSan replace
// the C allocator themselves.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define STAGE_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define STAGE_COUNT_MALLOC 0
#endif
#endif
#ifndef STAGE_COUNT_MALLOC
#define STAGE_COUNT_MALLOC 1
#endif

#if STAGE_COUNT_MALLOC
// glibc's exported implementation (GLIBC_2.2.5 on x86_64, GLIBC_2.17 on aarch64).
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void __libc_free(void* p);
void* __libc_memalign(std::size_t align, std::size_t size);
}
#endif

namespace {

// initial-exec: reaching the counters never calls into the dynamic loader
// (which could allocate) whatever the library is linked into.
[[gnu::tls_model("initial-exec")]] thread_local std::uint64_t t_allocations = 0;
[[gnu::tls_model("initial-exec")]] thread_local std::uint64_t t_deallocations = 0;
std::atomic<std::uint64_t> g_allocations{0};
std::atomic<std::uint64_t> g_deallocations{0};

void count_allocation() noexcept {
  ++t_allocations;
  g_allocations.fetch_add(1, std::memory_order_relaxed);
}

void count_deallocation() noexcept {
  ++t_deallocations;
  g_deallocations.fetch_add(1, std::memory_order_relaxed);
}

#if STAGE_COUNT_MALLOC
void* raw_malloc(std::size_t size) noexcept { return __libc_malloc(size); }
void* raw_memalign(std::size_t align, std::size_t size) noexcept { return __libc_memalign(align, size); }
void raw_free(void* p) noexcept { __libc_free(p); }
#else
void* raw_malloc(std::size_t size) noexcept { return std::malloc(size); }
void* raw_memalign(std::size_t align, std::size_t size) noexcept {
  void* p = nullptr;
  return posix_memalign(&p, align, size) == 0 ? p : nullptr;
}
void raw_free(void* p) noexcept { std::free(p); }
#endif

void* try_allocate(std::size_t size, std::size_t align) noexcept {
  if (size == 0) size = 1;
  if (align <= alignof(std::max_align_t)) return raw_malloc(size);
  if (align < sizeof(void*)) align = sizeof(void*);
  return raw_memalign(align, size);
}

/// operator new semantics: call the new-handler until it gives up, then throw.
void* allocate(std::size_t size, std::size_t align) {
  count_allocation();
  for (;;) {
    if (void* p = try_allocate(size, align)) return p;
    std::new_handler handler = std::get_new_handler();
    if (handler == nullptr) throw std::bad_alloc();
    handler();
  }
}

void* allocate_nothrow(std::size_t size, std::size_t align) noexcept {
  try {
    return allocate(size, align);
  } catch (...) {
    return nullptr;
  }
}

void deallocate(void* p) noexcept {
  if (p == nullptr) return;
  count_deallocation();
  raw_free(p);
}

constexpr std::size_t kDefaultAlign = alignof(std::max_align_t);

}  // namespace

// The replaceable global allocation functions ([new.delete]).
void* operator new(std::size_t size) { return allocate(size, kDefaultAlign); }
void* operator new[](std::size_t size) { return allocate(size, kDefaultAlign); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return allocate_nothrow(size, kDefaultAlign); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  return allocate_nothrow(size, kDefaultAlign);
}
void* operator new(std::size_t size, std::align_val_t align) {
  return allocate(size, static_cast<std::size_t>(align));
}
void* operator new[](std::size_t size, std::align_val_t align) {
  return allocate(size, static_cast<std::size_t>(align));
}
void* operator new(std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  return allocate_nothrow(size, static_cast<std::size_t>(align));
}
void* operator new[](std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  return allocate_nothrow(size, static_cast<std::size_t>(align));
}

void operator delete(void* p) noexcept { deallocate(p); }
void operator delete[](void* p) noexcept { deallocate(p); }
void operator delete(void* p, std::size_t) noexcept { deallocate(p); }
void operator delete[](void* p, std::size_t) noexcept { deallocate(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { deallocate(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { deallocate(p); }
void operator delete(void* p, std::align_val_t) noexcept { deallocate(p); }
void operator delete[](void* p, std::align_val_t) noexcept { deallocate(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { deallocate(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { deallocate(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { deallocate(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { deallocate(p); }

#if STAGE_COUNT_MALLOC
// The C allocator: every call that may allocate counts one allocation (also
// the ones that fail), every free of a non-null pointer one deallocation.
extern "C" {
void* malloc(std::size_t size) noexcept {
  count_allocation();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  count_allocation();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) noexcept {
  count_allocation();
  if (p != nullptr) count_deallocation();
  return __libc_realloc(p, size);
}
void free(void* p) noexcept {
  if (p != nullptr) count_deallocation();
  __libc_free(p);
}
void* memalign(std::size_t align, std::size_t size) noexcept {
  count_allocation();
  return __libc_memalign(align, size);
}
void* aligned_alloc(std::size_t align, std::size_t size) noexcept {
  count_allocation();
  return __libc_memalign(align, size);
}
int posix_memalign(void** out, std::size_t align, std::size_t size) noexcept {
  count_allocation();
  if (align < sizeof(void*) || (align & (align - 1)) != 0) return EINVAL;
  void* p = __libc_memalign(align, size);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
}
#endif

namespace stage::core {

bool c_allocator_counted() noexcept { return STAGE_COUNT_MALLOC != 0; }

AllocationCounts thread_allocation_counts() noexcept { return {t_allocations, t_deallocations}; }

AllocationCounts global_allocation_counts() noexcept {
  return {g_allocations.load(std::memory_order_relaxed), g_deallocations.load(std::memory_order_relaxed)};
}

AllocationGuard::AllocationGuard() noexcept : start_(thread_allocation_counts()) {}

std::uint64_t AllocationGuard::allocations() const noexcept {
  return thread_allocation_counts().allocations - start_.allocations;
}

std::uint64_t AllocationGuard::deallocations() const noexcept {
  return thread_allocation_counts().deallocations - start_.deallocations;
}

void ThreadAllocationProbe::start_from_thread() noexcept { start_ = thread_allocation_counts(); }

void ThreadAllocationProbe::publish_from_thread() noexcept {
  const AllocationCounts now = thread_allocation_counts();
  allocations_.store(now.allocations - start_.allocations, std::memory_order_release);
  deallocations_.store(now.deallocations - start_.deallocations, std::memory_order_release);
  published_.store(true, std::memory_order_release);
}

}  // namespace stage::core
