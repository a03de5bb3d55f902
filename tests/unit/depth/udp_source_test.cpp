// UdpDepthSource (stage/depth/udp_source.hpp): on loopback, every frame a
// numbered sender sends is taken or counted as dropped: superseded
// (keep-latest, or overwritten in a full pool), lost (incomplete on the
// link) or missing (no datagram of it arrived: a gap in the seqs).
#include <gtest/gtest.h>

#include <chrono>
#include <vector>

#include "stage/depth/encoder.hpp"
#include "stage/depth/udp_source.hpp"
#include "test_frames.hpp"

namespace stage::depth {
namespace {

using namespace std::chrono_literals;
using testing::encode_all;
using testing::make_frame;

DepthLinkOptions receiver_options() {
  DepthLinkOptions o;
  o.port = 0;
  o.rcvbuf_bytes = 4U * 1024U * 1024U;
  o.max_datagram_bytes = 8000;
  return o;
}

// Polls until the source has completed `n` frames (or 5 s of 1 s polls).
void poll_until(UdpDepthSource& src, std::uint64_t n) {
  for (int i = 0; i < 50 && src.counters().frames + src.counters().lost < n; ++i) (void)src.poll(100ms);
}

TEST(UdpDepthSource, KeepLatestTakesTheNewestAndCountsTheOthersSuperseded) {
  UdpDepthSource src(receiver_options());
  EXPECT_EQ(src.kind(), "udp");
  EXPECT_NE(src.describe().find("127.0.0.1:"), std::string::npos);
  DepthLinkOptions to = receiver_options();
  to.port = src.receiver().local_port();
  DepthSender tx(to);
  for (std::uint32_t seq = 1; seq <= 3; ++seq) ASSERT_TRUE(tx.send(make_frame(64, 48, seq).view()).ok());
  poll_until(src, 3);
  const DepthFrame* f = src.acquire_latest();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->seq, 3U);
  src.release(f);
  EXPECT_EQ(src.acquire_latest(), nullptr);
  const DepthSourceCounters c = src.counters();
  EXPECT_EQ(c.frames, 3U);
  EXPECT_EQ(c.taken, 1U);
  EXPECT_EQ(c.superseded, 2U);
  EXPECT_EQ(c.lost, 0U);
  EXPECT_EQ(tx.stats().frames_sent, c.taken + c.dropped());
}

TEST(UdpDepthSource, IncompleteAndWhollyLostFramesAreCountedLost) {
  UdpDepthSource src(receiver_options());
  DepthLinkOptions to = receiver_options();
  to.port = src.receiver().local_port();
  DepthSender tx(to);
  const DepthFrameEncoder enc(8000);
  ASSERT_TRUE(tx.send(make_frame(212, 120, 1).view()).ok());  // whole
  // seq 2: only its first chunk; seq 3 and 4: nothing; seq 5: whole.
  const auto f2 = make_frame(212, 120, 2);
  ASSERT_GT(enc.chunk_count(f2.intrinsics), 1U);
  ASSERT_TRUE(tx.send_chunk(f2.view(), 0).ok());
  ASSERT_TRUE(tx.send(make_frame(212, 120, 5).view()).ok());
  poll_until(src, 3);
  std::uint32_t taken_seq = 0;
  for (int i = 0; i < 3; ++i) {
    if (const DepthFrame* f = src.acquire_latest()) {
      taken_seq = f->seq;
      src.release(f);
    }
    (void)src.poll(0ms);
  }
  EXPECT_EQ(taken_seq, 5U);
  const DepthSourceCounters c = src.counters();
  EXPECT_EQ(c.frames, 2U);       // seq 1 and 5
  EXPECT_EQ(c.lost, 3U);         // seq 2 incomplete, 3 and 4 missing
  EXPECT_EQ(c.taken + c.superseded, 2U);
  EXPECT_EQ(5U, c.taken + c.dropped());  // five frames numbered, all accounted for
  EXPECT_EQ(src.receiver().stats().assembler.frames_missing, 2U);
}

}  // namespace
}  // namespace stage::depth
