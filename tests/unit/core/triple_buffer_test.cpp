// core::TripleBuffer: keep-latest hand-over of large values between one
// writer and one reader; the reader sees only published buffers, always the
// newest, never one the writer is filling; a stress run across two threads
// (checked under TSan in the sanitizer build).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "stage/core/triple_buffer.hpp"

namespace stage::core {
namespace {

struct Big {
  explicit Big(std::size_t n) : v(n, 0) {}
  std::vector<std::uint64_t> v;
};

TEST(TripleBuffer, ReaderSeesNothingUntilTheFirstPublish) {
  TripleBuffer<Big> b(std::size_t{4});
  EXPECT_FALSE(b.take());
  EXPECT_FALSE(b.has_value());
  b.write_buffer().v[0] = 7;
  EXPECT_FALSE(b.take());  // filled, not published
  b.publish();
  EXPECT_TRUE(b.take());
  EXPECT_TRUE(b.has_value());
  EXPECT_EQ(b.read_buffer().v[0], 7U);
  EXPECT_FALSE(b.take());  // nothing newer
  EXPECT_EQ(b.read_buffer().v[0], 7U);
  EXPECT_EQ(b.published(), 1U);
}

TEST(TripleBuffer, TakeReturnsTheNewestOfSeveralPublishes) {
  TripleBuffer<Big> b(std::size_t{4});
  for (std::uint64_t i = 1; i <= 5; ++i) {
    b.write_buffer().v.assign(4, i);
    b.publish();
  }
  ASSERT_TRUE(b.take());
  EXPECT_EQ(b.read_buffer().v[3], 5U);
  // The reader's buffer stays put while the writer goes on.
  b.write_buffer().v.assign(4, 6);
  EXPECT_EQ(b.read_buffer().v[3], 5U);
  b.publish();
  ASSERT_TRUE(b.take());
  EXPECT_EQ(b.read_buffer().v[3], 6U);
}

TEST(TripleBuffer, TwoThreadsNeverSeeATornOrOlderBuffer) {
  TripleBuffer<Big> b(std::size_t{256});
  constexpr std::uint64_t kWrites = 20000;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t i = 1; i <= kWrites; ++i) {
      for (auto& w : b.write_buffer().v) w = i;
      b.publish();
    }
    done.store(true);
  });
  std::uint64_t last = 0, takes = 0;
  bool torn = false, older = false;
  for (;;) {
    const bool finished = done.load();
    if (!b.take()) {
      if (finished) break;
      continue;
    }
    const auto& v = b.read_buffer().v;
    for (auto w : v) torn |= w != v[0];
    older |= v[0] < last;
    last = v[0];
    ++takes;
  }
  writer.join();
  EXPECT_FALSE(torn);
  EXPECT_FALSE(older);
  EXPECT_GT(takes, 0U);
  EXPECT_EQ(b.read_buffer().v[0], kWrites);
}

}  // namespace
}  // namespace stage::core
