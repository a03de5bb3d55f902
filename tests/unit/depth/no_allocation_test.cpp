// The per-frame paths allocate nothing after construction: encoding,
// assembling (good and malformed datagrams, acquire/release), and the
// loopback sender/receiver, and the recording folder source (PNG decode in
// its arena, a bad file, the paced wait); counted by stage::alloc_guard.
#include <gtest/gtest.h>

#include <chrono>
#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/depth/assembler.hpp"
#include "stage/depth/encoder.hpp"
#include "stage/depth/folder_source.hpp"
#include "stage/depth/udp_link.hpp"
#include "test_folders.hpp"
#include "test_frames.hpp"

namespace stage::depth {
namespace {

using namespace std::chrono_literals;

TEST(DepthNoAllocation, GuardSeesARealAllocation) {
  core::AllocationGuard guard;
  auto* v = new std::vector<int>(10);
  asm volatile("" : : "g"(v) : "memory");
  delete v;
  EXPECT_GE(guard.allocations(), 1U);
}

TEST(DepthNoAllocation, EncodeAndAssembleAllocateNothing) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_({848, 480, 3});
  std::vector<testing::TestFrame> frames;
  for (std::uint32_t s = 0; s < 4; ++s) frames.push_back(testing::make_frame(848, 480, s));
  const std::size_t n = enc.chunk_count(frames[0].intrinsics);
  std::vector<std::uint8_t> buffer(n * enc.max_datagram_bytes());
  std::vector<std::size_t> sizes(n);
  std::vector<std::uint8_t> junk(200, 0xAB);

  core::AllocationGuard guard;
  std::size_t completed = 0;
  for (int round = 0; round < 3; ++round) {
    for (const auto& f : frames) {
      std::size_t chunks = 0;
      ASSERT_EQ(enc.encode(f.view(), buffer, sizes, chunks), EncodeStatus::kOk);
      (void)asm_.add(junk);
      for (std::size_t i = chunks; i-- > 0;) {  // reversed order
        (void)asm_.add({buffer.data() + i * enc.max_datagram_bytes(), sizes[i]});
      }
      (void)asm_.add({buffer.data(), sizes[0]});  // duplicate
      if (const DepthFrame* got = asm_.acquire()) {
        ++completed;
        asm_.release(got);
      }
    }
    asm_.flush();
  }
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_EQ(guard.deallocations(), 0U);
  EXPECT_EQ(completed, 4U);  // seqs repeat per round: later rounds are out of order
}

TEST(DepthNoAllocation, SendAndReceiveAllocateNothing) {
  DepthLinkOptions ro;
  ro.port = 0;
  DepthReceiver rx(ro);
  DepthLinkOptions so;
  so.port = rx.local_port();
  DepthSender tx(so);
  std::vector<testing::TestFrame> frames;
  for (std::uint32_t s = 1; s <= 5; ++s) frames.push_back(testing::make_frame(212, 120, s));

  core::AllocationGuard guard;
  std::size_t received = 0;
  for (const auto& f : frames) {
    ASSERT_TRUE(tx.send(f.view()).ok());
    for (int i = 0; i < 5 && received < f.seq; ++i) {
      ASSERT_GE(rx.poll(1s), 0);
      while (const DepthFrame* got = rx.acquire()) {
        ++received;
        rx.release(got);
      }
    }
  }
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_EQ(received, 5U);
}

TEST(DepthNoAllocation, FolderSourceAllocatesNothingAfterConstruction) {
  testing::ScratchDir dir;
  testing::write_test_folder(dir.str(), 4, 424, 240);
  testing::write_text(dir / "depth_000002.png", "not a PNG");  // the lost path too
  FolderSourceOptions o;
  o.path = dir.str();
  o.loop = true;
  o.realtime = false;
  FolderDepthSource source(o);

  core::AllocationGuard guard;
  std::size_t taken = 0;
  for (int i = 0; i < 40; ++i) {
    ASSERT_GE(source.poll(0ms), 0);
    if (const DepthFrame* f = source.acquire_latest()) {
      ++taken;
      source.release(f);
    }
    (void)source.counters();
  }
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_EQ(guard.deallocations(), 0U);
  EXPECT_EQ(taken, 30U);  // every fourth file is not a PNG
  EXPECT_EQ(source.counters().lost, 10U);
}

TEST(DepthNoAllocation, FolderSourcePacedWaitAllocatesNothing) {
  testing::ScratchDir dir;
  testing::write_hour_apart_folder(dir.str());  // poll() waits out its timeout
  FolderSourceOptions o;
  o.path = dir.str();
  FolderDepthSource source(o);

  core::AllocationGuard guard;
  EXPECT_EQ(source.poll(0ms), 1);
  const DepthFrame* f = source.acquire_latest();
  ASSERT_NE(f, nullptr);
  source.release(f);
  EXPECT_EQ(source.poll(1ms), 0);
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_EQ(guard.deallocations(), 0U);
}

}  // namespace
}  // namespace stage::depth
