// The key property of the real-time core: after construction, the per-cycle
// operations allocate nothing. Proven with the counting operator new of
// stage::alloc_guard, which is itself shown to count real allocations.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <cstdint>
#include <memory>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/core/latency_histogram.hpp"
#include "stage/core/latest_value.hpp"
#include "stage/core/liveness.hpp"
#include "stage/core/pool.hpp"
#include "stage/core/rt_thread.hpp"
#include "stage/core/spsc_queue.hpp"

namespace stage::core {
namespace {

/// Keeps the compiler from eliding an allocation it can see through.
void escape(void* p) { asm volatile("" : : "g"(p) : "memory"); }

struct Payload {
  std::vector<float> points;
  std::uint64_t seq = 0;
};

TEST(AllocationGuard, CountsARealAllocationAndItsRelease) {
  AllocationGuard guard;
  auto* p = new int(42);
  escape(p);
  const std::uint64_t after_new = guard.allocations();
  delete p;
  auto v = std::make_unique<std::vector<int>>(100);
  escape(v.get());
  auto* aligned = new (std::align_val_t{64}) double[4];
  escape(aligned);
  operator delete[](aligned, std::align_val_t{64});
  auto* nothrow = new (std::nothrow) char[10];
  escape(nothrow);
  delete[] nothrow;
  const std::uint64_t allocations = guard.allocations();
  const std::uint64_t deallocations = guard.deallocations();
  EXPECT_EQ(after_new, 1U);
  EXPECT_EQ(allocations, 5U);  // int, vector object, its buffer, aligned array, nothrow array
  EXPECT_EQ(deallocations, 3U);
}

// The C allocator is counted as well (C libraries, the C++ runtime's own
// mallocs): each call that allocates once, each release once.
TEST(AllocationGuard, CountsTheCAllocator) {
  if (!c_allocator_counted()) GTEST_SKIP() << "a sanitizer replaces the C allocator: only operator new is counted";
  AllocationGuard guard;
  void* a = std::malloc(64);
  escape(a);
  void* b = std::calloc(4, 16);
  escape(b);
  a = std::realloc(a, 4096);
  escape(a);
  void* c = nullptr;
  ASSERT_EQ(posix_memalign(&c, 64, 128), 0);
  escape(c);
  void* d = std::aligned_alloc(64, 128);
  escape(d);
  EXPECT_EQ(guard.allocations(), 5U);
  EXPECT_EQ(guard.deallocations(), 1U);  // realloc released the first block
  std::free(a);
  std::free(b);
  std::free(c);
  std::free(d);
  std::free(nullptr);
  EXPECT_EQ(guard.deallocations(), 5U);
  // A C library call that mallocs internally is seen too.
  char* dup = strdup("lidar_rx");
  escape(dup);
  EXPECT_EQ(guard.allocations(), 6U);
  std::free(dup);
}

TEST(AllocationGuard, CountsOnlyTheCallingThread) {
  AllocationGuard guard;
  const std::uint64_t global_before = global_allocation_counts().allocations;
  std::uint64_t other = 0;
  std::thread t([&other] {
    AllocationGuard inner;
    std::string s(1000, 'x');
    escape(s.data());
    other = inner.allocations();
  });
  const std::uint64_t mine_before_join = guard.allocations();  // std::thread allocates its state
  t.join();
  const std::uint64_t mine = guard.allocations();
  EXPECT_EQ(other, 1U);
  EXPECT_EQ(mine, mine_before_join);
  EXPECT_GE(global_allocation_counts().allocations, global_before + 2);
}

TEST(NoAllocation, QueuePushAndPopAllocateNothing) {
  auto reject = std::make_unique<SpscQueue<PoolHandle<Payload>, 8>>();
  auto drop = std::make_unique<SpscQueue<std::uint64_t, 8, QueuePolicy::kDropOldest>>();
  auto box = std::make_unique<Mailbox<double>>();
  AllocationGuard guard;
  PoolHandle<Payload> h{};
  std::uint64_t v = 0;
  double d = 0.0;
  std::uint64_t delivered = 0;
  for (std::uint32_t i = 0; i < 100; ++i) {
    delivered += reject->push(PoolHandle<Payload>{i % 8, 1}) ? 1 : 0;
    drop->push_drop_oldest(i);
    box->push_drop_oldest(1.0 * i);
    if (i % 3 == 0) {
      delivered += reject->pop(h) ? 1 : 0;
      delivered += drop->pop(v) ? 1 : 0;
      delivered += box->pop(d) ? 1 : 0;
    }
  }
  const QueueStats s = reject->stats();
  const std::size_t n = drop->size_approx();
  const std::uint64_t allocations = guard.allocations();
  EXPECT_EQ(allocations, 0U);
  EXPECT_GT(delivered, 0U);
  EXPECT_GT(s.dropped, 0U);
  EXPECT_EQ(n, 7U);  // full (8) after the last push, minus the last pop
}

TEST(NoAllocation, LatestValueWriteAndReadAllocateNothing) {
  struct State {
    double x[12];
  };
  auto box = std::make_unique<LatestValue<State>>();
  AllocationGuard guard;
  State s{};
  std::uint64_t seen = 0;
  int fresh = 0;
  for (int i = 0; i < 100; ++i) {
    s.x[0] = i;
    box->write_from_rt(s);
    fresh += box->read_newer(s, seen) ? 1 : 0;
  }
  const std::uint64_t allocations = guard.allocations();
  EXPECT_EQ(allocations, 0U);
  EXPECT_EQ(fresh, 100);
}

TEST(NoAllocation, PoolAcquireGetReleaseAllocateNothing) {
  Pool<Payload> pool(4, [](Payload& p) { p.points.reserve(4096); });
  AllocationGuard guard;
  std::uint64_t exhausted = 0;
  std::uint64_t refused = 0;
  for (int round = 0; round < 50; ++round) {
    std::optional<PoolHandle<Payload>> hs[5];
    for (auto& h : hs) {
      h = pool.acquire();
      if (!h) {
        ++exhausted;
        continue;
      }
      Payload& p = pool.get(*h);
      p.points.assign(4096, 1.0F);  // within the reserved capacity
      p.seq = static_cast<std::uint64_t>(round);
    }
    for (auto& h : hs) {
      if (h) {
        (void)pool.release(*h);
        refused += pool.release(*h) ? 0 : 1;  // double release: refused, no allocation either
      }
    }
  }
  const std::uint64_t allocations = guard.allocations();
  EXPECT_EQ(allocations, 0U);
  EXPECT_EQ(exhausted, 50U);
  EXPECT_EQ(refused, 200U);
}

TEST(NoAllocation, HistogramRecordAndReadAllocateNothing) {
  auto h = std::make_unique<LatencyHistogram>();
  AllocationGuard guard;
  for (int i = 0; i < 10'000; ++i) h->record(from_us(1.0 + i % 997));
  const Duration p99 = h->percentile(99.0);
  const LatencyHistogram::Summary s = h->summary();
  h->reset();
  const std::uint64_t allocations = guard.allocations();
  EXPECT_EQ(allocations, 0U);
  EXPECT_GT(p99, from_us(900.0));
  EXPECT_EQ(s.count, 10'000U);
}

TEST(NoAllocation, LivenessHeartbeatAndCheckAllocateNothing) {
  auto reg = std::make_unique<LivenessRegistry>();
  const Time t0 = time_from_ns(0);
  const auto a = reg->register_thread("lidar_rx", from_ms(100), t0);
  const auto b = reg->register_thread("controller", from_ms(20), t0);
  AllocationGuard guard;
  std::size_t late = 0;
  for (int i = 1; i <= 100; ++i) {
    reg->heartbeat(a, t0 + from_ms(i));
    if (i < 50) reg->heartbeat(b, t0 + from_ms(i));
    late += reg->check(t0 + from_ms(i)).count;
  }
  const std::uint64_t allocations = guard.allocations();
  EXPECT_EQ(allocations, 0U);
  EXPECT_GT(late, 0U);
}

/// A thread that runs the real per-cycle pattern publishes "zero allocations
/// after start"; a thread that allocates publishes a non-zero count.
std::uint64_t run_worker(bool allocate_in_loop) {
  Pool<Payload> pool(4, [](Payload& p) { p.points.reserve(256); });
  auto queue = std::make_unique<SpscQueue<PoolHandle<Payload>, 4>>();
  auto hist = std::make_unique<LatencyHistogram>();
  ThreadAllocationProbe probe;
  std::vector<std::unique_ptr<int>> garbage;
  {
    ThreadSpec spec;
    spec.name = "core_noalloc";
    RtThread t(spec, [&](std::stop_token stop) {
      probe.start_from_thread();
      for (int i = 0; i < 1000 && !stop.stop_requested(); ++i) {
        if (auto h = pool.acquire()) {
          pool.get(*h).points.assign(256, 2.0F);
          if (!queue->push(*h)) (void)pool.release(*h);
        }
        PoolHandle<Payload> out{};
        if (queue->pop(out)) (void)pool.release(out);
        hist->record(Duration{i});
        if (allocate_in_loop && i == 500) garbage.push_back(std::make_unique<int>(i));
      }
      probe.publish_from_thread();
    });
    t.join();
  }
  EXPECT_TRUE(probe.published());
  EXPECT_EQ(hist->count(), 1000U);
  return probe.allocations();
}

TEST(NoAllocation, RtThreadLoopAllocatesNothingAfterStart) { EXPECT_EQ(run_worker(false), 0U); }

TEST(NoAllocation, ProbeSeesAnAllocationInAThreadLoop) { EXPECT_GE(run_worker(true), 1U); }

}  // namespace
}  // namespace stage::core
