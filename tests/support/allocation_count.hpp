// Test and benchmark helper: the calling thread's allocation count from
// stage::alloc_guard (operator new and the C allocator) when the binary links
// it (STAGE_HAVE_ALLOC_GUARD), else 0, so a benchmark builds either way.
#pragma once

#include <cstdint>

#ifdef STAGE_HAVE_ALLOC_GUARD
#include "stage/core/alloc_guard.hpp"
#endif

namespace stage::test_support {

inline std::uint64_t allocations_now() noexcept {
#ifdef STAGE_HAVE_ALLOC_GUARD
  return core::thread_allocation_counts().allocations;
#else
  return 0;
#endif
}

}  // namespace stage::test_support
