// DepthSender -> DepthReceiver over loopback UDP: frames arrive whole and
// equal, the receiver waits with poll (never a sleep), and foreign datagrams
// on the port are counted, not fatal.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "stage/depth/udp_link.hpp"
#include "test_frames.hpp"

namespace stage::depth {
namespace {

using namespace std::chrono_literals;
using testing::make_frame;

DepthLinkOptions receiver_options() {
  DepthLinkOptions o;
  o.port = 0;  // ephemeral
  o.rcvbuf_bytes = 4U * 1024U * 1024U;
  return o;
}

DepthLinkOptions sender_options(std::uint16_t port) {
  DepthLinkOptions o;
  o.port = port;
  return o;
}

/// Small datagrams: several chunks per frame, but little in flight at once.
DepthLinkOptions small_datagrams(DepthLinkOptions o) {
  o.max_datagram_bytes = 8000;
  return o;
}

/// Polls until a frame is complete or `tries` polls of 1 s found nothing.
const DepthFrame* wait_frame(DepthReceiver& rx, int tries = 5) {
  for (int i = 0; i < tries; ++i) {
    if (const DepthFrame* f = rx.acquire()) return f;
    if (rx.poll(1s) < 0) return nullptr;
  }
  return rx.acquire();
}

TEST(DepthLink, SmallFramesArriveWholeAndInOrder) {
  DepthReceiver rx(receiver_options());
  ASSERT_NE(rx.local_port(), 0U);
  DepthSender tx(small_datagrams(sender_options(rx.local_port())));
  for (std::uint32_t seq = 1; seq <= 5; ++seq) {
    const auto f = make_frame(212, 120, seq);  // 18 rows of 424 bytes per chunk
    const SendResult r = tx.send(f.view());
    ASSERT_TRUE(r.ok()) << to_string(r.status) << " errno " << r.error;
    EXPECT_EQ(r.chunks, 7U);
    const DepthFrame* got = wait_frame(rx);
    ASSERT_NE(got, nullptr) << "seq " << seq;
    EXPECT_EQ(got->seq, seq);
    EXPECT_EQ(got->stamp, f.stamp);
    EXPECT_EQ(got->pose, f.pose);
    EXPECT_TRUE(std::equal(f.pixels.begin(), f.pixels.end(), got->depth().begin()));
    rx.release(got);
  }
  EXPECT_EQ(tx.stats().frames_sent, 5U);
  EXPECT_EQ(tx.stats().chunks_sent, 35U);
  const ReceiverStats s = rx.stats();
  EXPECT_EQ(s.datagrams, 35U);
  EXPECT_EQ(s.assembler.frames_completed, 5U);
  EXPECT_EQ(s.assembler.dropped_chunks(), 0U);
}

TEST(DepthLink, FullD455FrameArrivesChunkByChunk) {
  DepthReceiver rx(receiver_options());
  DepthSender tx(sender_options(rx.local_port()));
  const auto f = make_frame(848, 480, 42);
  const std::size_t n = tx.chunk_count(f.view());
  ASSERT_EQ(n, 13U);
  // Paced by the receiver: each chunk is read before the next one goes out,
  // so a small net.core.rmem_max cannot drop any.
  int completed = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const SendResult r = tx.send_chunk(f.view(), i);
    ASSERT_EQ(r.sent, 1U) << "errno " << r.error;
    const auto before = rx.stats().datagrams;
    for (int tries = 0; tries < 5 && rx.stats().datagrams == before; ++tries) {
      const int c = rx.poll(1s);
      ASSERT_GE(c, 0);
      completed += c;
    }
  }
  EXPECT_EQ(completed, 1);
  const DepthFrame* got = rx.acquire();
  ASSERT_NE(got, nullptr);
  EXPECT_EQ(got->seq, 42U);
  EXPECT_EQ(got->intrinsics, f.intrinsics);
  EXPECT_TRUE(std::equal(f.pixels.begin(), f.pixels.end(), got->depth().begin()));
  rx.release(got);
}

TEST(DepthLink, WholeFullFrameInOneSendWhenTheBufferHoldsIt) {
  DepthReceiver rx(receiver_options());
  if (rx.rcvbuf_granted_bytes() < 2U * 1024U * 1024U) {
    GTEST_SKIP() << "receive buffer capped at " << rx.rcvbuf_granted_bytes()
                 << " bytes (net.core.rmem_max, no CAP_NET_ADMIN)";
  }
  DepthSender tx(sender_options(rx.local_port()));
  const auto f = make_frame(848, 480, 9);
  ASSERT_TRUE(tx.send(f.view()).ok());
  const DepthFrame* got = wait_frame(rx);
  ASSERT_NE(got, nullptr);
  EXPECT_TRUE(std::equal(f.pixels.begin(), f.pixels.end(), got->depth().begin()));
  rx.release(got);
}

// The hil shape: a sim thread sends frames (7 chunks each, small enough for
// a stock net.core.rmem_max), the depth thread polls
// and takes the latest. The sender waits (condition variable, with a
// timeout) until the receiver has the frame before sending the next one.
TEST(DepthLink, SenderAndReceiverThreadsExchangeFrames) {
  DepthReceiver rx(receiver_options());
  DepthSender tx(small_datagrams(sender_options(rx.local_port())));
  constexpr std::uint32_t kFrames = 20;
  std::mutex m;
  std::condition_variable cv;
  std::uint32_t last_seen = 0;
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> bad_pixels{0};
  std::thread depth_thread([&] {
    while (!stop.load()) {
      if (rx.poll(100ms) < 0) break;
      if (const DepthFrame* f = rx.acquire_latest()) {
        const auto want = make_frame(212, 120, f->seq);
        if (!std::equal(want.pixels.begin(), want.pixels.end(), f->depth().begin())) bad_pixels++;
        {
          const std::lock_guard<std::mutex> lock(m);
          last_seen = f->seq;
        }
        cv.notify_all();
        rx.release(f);
      }
    }
  });
  std::uint32_t delivered = 0;
  for (std::uint32_t seq = 1; seq <= kFrames; ++seq) {
    const auto f = make_frame(212, 120, seq);
    const bool sent = tx.send(f.view()).ok();
    EXPECT_TRUE(sent) << seq;
    if (!sent) break;  // still join the thread below
    std::unique_lock<std::mutex> lock(m);
    if (cv.wait_for(lock, 5s, [&] { return last_seen >= seq; })) ++delivered;
  }
  stop.store(true);
  depth_thread.join();
  // A datagram may be lost only if the kernel buffer overflowed; with the
  // sender waiting for each frame, none should be.
  EXPECT_EQ(delivered, kFrames);
  EXPECT_EQ(bad_pixels.load(), 0U);
  EXPECT_EQ(rx.stats().assembler.frames_completed, kFrames);
}

TEST(DepthLink, ForeignDatagramsAreCountedAndTheLinkKeepsWorking) {
  DepthReceiver rx(receiver_options());
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in dst{};
  dst.sin_family = AF_INET;
  dst.sin_port = htons(rx.local_port());
  dst.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const char junk[] = "not a depth frame at all";
  ASSERT_GT(::sendto(fd, junk, sizeof junk, 0, reinterpret_cast<const sockaddr*>(&dst), sizeof dst), 0);
  ::close(fd);
  for (int i = 0; i < 5 && rx.stats().datagrams == 0; ++i) ASSERT_GE(rx.poll(1s), 0);
  EXPECT_EQ(rx.stats().assembler.bad_magic, 1U);

  DepthSender tx(sender_options(rx.local_port()));
  const auto f = make_frame(64, 48, 1);
  ASSERT_TRUE(tx.send(f.view()).ok());
  const DepthFrame* got = wait_frame(rx);
  ASSERT_NE(got, nullptr);
  rx.release(got);
}

TEST(DepthLink, SendingWithNoReceiverIsCountedNotFatal) {
  std::uint16_t port = 0;
  {
    DepthReceiver gone(receiver_options());
    port = gone.local_port();
  }  // closed: nobody listens on the port now
  DepthSender tx(sender_options(port));
  const auto f = make_frame(64, 48, 1);
  std::size_t ok = 0;
  for (int i = 0; i < 3; ++i) ok += tx.send(f.view()).ok() ? 1U : 0U;
  // Each send either went out or failed with a counted error (ECONNREFUSED
  // from the ICMP port unreachable of an earlier one).
  EXPECT_EQ(tx.stats().frames_sent, ok);
  EXPECT_EQ(tx.stats().frames_sent + tx.stats().send_errors, 3U);
}

TEST(DepthLink, PollTimesOutWithNothingToRead) {
  DepthLinkOptions o = receiver_options();
  o.poll_timeout_ms = 1;
  DepthReceiver rx(o);
  EXPECT_EQ(rx.poll(), 0);
  EXPECT_EQ(rx.poll(1ms), 0);
  EXPECT_EQ(rx.receive(), 0);
  EXPECT_EQ(rx.acquire(), nullptr);
}

TEST(DepthLink, SenderRejectsFramesLargerThanItsBuffers) {
  DepthReceiver rx(receiver_options());
  DepthLinkOptions o = sender_options(rx.local_port());
  o.frames.max_width = 64;
  o.frames.max_height = 48;
  DepthSender tx(o);
  const auto f = make_frame(848, 480, 1);
  const SendResult r = tx.send(f.view());
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(tx.stats().frames_rejected, 1U);
}

TEST(DepthLink, BadOptionsThrowAtConstruction) {
  DepthLinkOptions o;
  o.port = 0;
  EXPECT_THROW(DepthSender{o}, std::invalid_argument);
  o = receiver_options();
  o.address = "not an address";
  EXPECT_THROW(DepthReceiver{o}, std::invalid_argument);
  DepthReceiver rx(receiver_options());
  DepthLinkOptions same = receiver_options();
  same.port = rx.local_port();
  EXPECT_THROW(DepthReceiver{same}, std::system_error);  // port in use
}

}  // namespace
}  // namespace stage::depth
