// DepthFrameAssembler: frames round-trip through the wire format at several
// sizes, and every way a datagram or a frame can go wrong is dropped and
// counted under its own kind.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "stage/depth/assembler.hpp"
#include "stage/depth/encoder.hpp"
#include "test_frames.hpp"

namespace stage::depth {
namespace {

using testing::encode_all;
using testing::make_frame;
using Chunks = std::vector<std::vector<std::uint8_t>>;

void expect_same(const DepthFrame& got, const testing::TestFrame& want) {
  EXPECT_EQ(got.seq, want.seq);
  EXPECT_EQ(got.stamp, want.stamp);
  EXPECT_EQ(got.intrinsics.width, want.intrinsics.width);
  EXPECT_EQ(got.intrinsics.height, want.intrinsics.height);
  EXPECT_DOUBLE_EQ(got.intrinsics.fx, want.intrinsics.fx);
  EXPECT_DOUBLE_EQ(got.intrinsics.fy, want.intrinsics.fy);
  EXPECT_DOUBLE_EQ(got.intrinsics.cx, want.intrinsics.cx);
  EXPECT_DOUBLE_EQ(got.intrinsics.cy, want.intrinsics.cy);
  EXPECT_EQ(got.intrinsics, want.intrinsics);
  EXPECT_EQ(got.pose, want.pose);
  ASSERT_EQ(got.depth().size(), want.pixels.size());
  EXPECT_TRUE(std::equal(want.pixels.begin(), want.pixels.end(), got.depth().begin()));
}

/// A copy of `d` with one byte replaced.
std::vector<std::uint8_t> with_byte(std::vector<std::uint8_t> d, std::size_t at, std::uint8_t v) {
  if (at < d.size()) d.data()[at] = v;
  return d;
}

AssemblerOptions big() {
  AssemblerOptions o;
  o.max_width = 1280;
  o.max_height = 720;
  o.frame_buffers = 3;
  return o;
}

class RoundTrip : public ::testing::TestWithParam<std::pair<std::uint32_t, std::uint32_t>> {};

TEST_P(RoundTrip, EveryPixelAndFieldSurvivesEncodeAndAssemble) {
  const auto [w, h] = GetParam();
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_(big());
  for (std::uint32_t seq = 10; seq < 13; ++seq) {
    const auto f = make_frame(w, h, seq);
    const Chunks chunks = encode_all(enc, f.view());
    ASSERT_EQ(chunks.size(), enc.chunk_count(f.intrinsics));
    for (std::size_t i = 0; i < chunks.size(); ++i) {
      const ChunkResult r = asm_.add(chunks[i]);
      EXPECT_EQ(r, i + 1 == chunks.size() ? ChunkResult::kFrameComplete : ChunkResult::kAccepted);
    }
    const DepthFrame* got = asm_.acquire();
    ASSERT_NE(got, nullptr);
    expect_same(*got, f);
    asm_.release(got);
  }
  const AssemblerStats s = asm_.stats();
  EXPECT_EQ(s.frames_completed, 3U);
  EXPECT_EQ(s.dropped_chunks(), 0U);
  EXPECT_EQ(s.frames_incomplete, 0U);
}

INSTANTIATE_TEST_SUITE_P(Sizes, RoundTrip,
                         ::testing::Values(std::pair{1U, 1U}, std::pair{7U, 3U}, std::pair{64U, 48U},
                                           std::pair{212U, 120U}, std::pair{424U, 240U},
                                           std::pair{640U, 480U}, std::pair{848U, 480U},
                                           std::pair{1280U, 720U}));

TEST(DepthAssembler, ChunksOfOneFrameMayArriveInAnyOrder) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_(big());
  const auto f = make_frame(848, 480, 1);
  Chunks chunks = encode_all(enc, f.view());
  std::mt19937 rng(3);
  std::shuffle(chunks.begin(), chunks.end(), rng);
  ChunkResult last = ChunkResult::kAccepted;
  for (const auto& c : chunks) last = asm_.add(c);
  EXPECT_EQ(last, ChunkResult::kFrameComplete);
  const DepthFrame* got = asm_.acquire();
  ASSERT_NE(got, nullptr);
  expect_same(*got, f);
}

TEST(DepthAssembler, MalformedDatagramsAreCountedByKind) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_(big());
  const auto f = make_frame(64, 48, 1);
  const auto good = encode_all(enc, f.view()).at(0);
  const auto bad_magic = with_byte(good, 1, 'X');
  const auto bad_version = with_byte(good, 4, 9);
  const auto bad_geometry = with_byte(good, wire::offset::kChunkCount, 0);
  EXPECT_EQ(asm_.add(std::span<const std::uint8_t>{}), ChunkResult::kTooShort);
  EXPECT_EQ(asm_.add({good.data(), wire::kHeaderBytes - 1}), ChunkResult::kTooShort);
  EXPECT_EQ(asm_.add(bad_magic), ChunkResult::kBadMagic);
  EXPECT_EQ(asm_.add(bad_version), ChunkResult::kBadVersion);
  EXPECT_EQ(asm_.add(bad_geometry), ChunkResult::kBadGeometry);
  DepthFrameAssembler small({32, 32, 2});
  EXPECT_EQ(small.add(good), ChunkResult::kTooLarge);
  EXPECT_EQ(small.stats().too_large, 1U);
  const AssemblerStats s = asm_.stats();
  EXPECT_EQ(s.datagrams, 5U);
  EXPECT_EQ(s.too_short, 2U);
  EXPECT_EQ(s.bad_magic, 1U);
  EXPECT_EQ(s.bad_version, 1U);
  EXPECT_EQ(s.bad_geometry, 1U);
  EXPECT_EQ(s.dropped_chunks(), 5U);
  EXPECT_EQ(asm_.acquire(), nullptr);
  // Nothing was corrupted: the good chunk still makes a frame.
  EXPECT_EQ(asm_.add(good), ChunkResult::kFrameComplete);
}

TEST(DepthAssembler, NewerSeqEndsAnIncompleteFrameAndOlderSeqsAreOutOfOrder) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_(big());
  const auto f1 = make_frame(848, 480, 100);
  const auto f2 = make_frame(848, 480, 101);
  const Chunks c1 = encode_all(enc, f1.view());
  const Chunks c2 = encode_all(enc, f2.view());
  for (std::size_t i = 0; i + 1 < c1.size(); ++i) ASSERT_EQ(asm_.add(c1[i]), ChunkResult::kAccepted);
  EXPECT_EQ(asm_.add(c2[0]), ChunkResult::kAccepted);  // frame 100 lost its last chunk
  EXPECT_EQ(asm_.stats().frames_incomplete, 1U);
  EXPECT_EQ(asm_.add(c1.back()), ChunkResult::kOutOfOrder);  // too late
  for (std::size_t i = 1; i < c2.size(); ++i) asm_.add(c2[i]);
  EXPECT_EQ(asm_.stats().frames_completed, 1U);
  EXPECT_EQ(asm_.add(c2[3]), ChunkResult::kDuplicate);       // chunk of the completed frame
  EXPECT_EQ(asm_.add(c1[0]), ChunkResult::kOutOfOrder);      // older frame
  const DepthFrame* got = asm_.acquire();
  ASSERT_NE(got, nullptr);
  expect_same(*got, f2);
  EXPECT_EQ(asm_.acquire(), nullptr);
  const AssemblerStats s = asm_.stats();
  EXPECT_EQ(s.out_of_order, 2U);
  EXPECT_EQ(s.duplicate, 1U);
}

TEST(DepthAssembler, DuplicateAndOverlappingAndInconsistentChunksAreDropped) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_(big());
  const auto f = make_frame(848, 480, 7);
  const Chunks c = encode_all(enc, f.view());
  ASSERT_EQ(asm_.add(c[0]), ChunkResult::kAccepted);
  EXPECT_EQ(asm_.add(c[0]), ChunkResult::kDuplicate);
  // Same seq, other stamp: not the same frame.
  auto other = f;
  other.stamp += core::Duration{1};
  const Chunks oc = encode_all(enc, other.view());
  EXPECT_EQ(asm_.add(oc[1]), ChunkResult::kInconsistent);
  // A chunk with another index claiming rows already received.
  const auto overlap = with_byte(c[1], wire::offset::kFirstRow, 0);  // rows 0..37 again
  EXPECT_EQ(asm_.add(overlap), ChunkResult::kInconsistent);
  for (std::size_t i = 1; i < c.size(); ++i) asm_.add(c[i]);
  const AssemblerStats s = asm_.stats();
  EXPECT_EQ(s.duplicate, 1U);
  EXPECT_EQ(s.inconsistent, 2U);
  EXPECT_EQ(s.frames_completed, 1U);
  const DepthFrame* got = asm_.acquire();
  ASSERT_NE(got, nullptr);
  expect_same(*got, f);
}

TEST(DepthAssembler, UntakenFramesAreOverwrittenOldestFirstAndHeldOnesAreKept) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_({64, 48, 3});
  std::vector<testing::TestFrame> frames;
  for (std::uint32_t s = 0; s < 6; ++s) frames.push_back(make_frame(64, 48, s));
  auto feed = [&](std::uint32_t s) {
    ChunkResult r = ChunkResult::kAccepted;
    for (const auto& c : encode_all(enc, frames[s].view())) r = asm_.add(c);
    return r;
  };
  EXPECT_EQ(feed(0), ChunkResult::kFrameComplete);
  const DepthFrame* held = asm_.acquire();  // the owner keeps frame 0
  ASSERT_NE(held, nullptr);
  EXPECT_EQ(feed(1), ChunkResult::kFrameComplete);
  EXPECT_EQ(feed(2), ChunkResult::kFrameComplete);
  EXPECT_EQ(feed(3), ChunkResult::kFrameComplete);  // overwrites 1 (oldest untaken)
  EXPECT_EQ(asm_.stats().frames_overwritten, 1U);
  EXPECT_EQ(asm_.ready_count(), 2U);
  expect_same(*held, frames[0]);  // untouched while held
  const DepthFrame* a = asm_.acquire();
  const DepthFrame* b = asm_.acquire();
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(a->seq, 2U);
  EXPECT_EQ(b->seq, 3U);
  // Every buffer held: the next frame has nowhere to go.
  EXPECT_EQ(feed(4), ChunkResult::kNoBuffer);
  EXPECT_EQ(asm_.stats().no_buffer, 1U);
  asm_.release(a);
  asm_.release(a);        // double release is ignored
  asm_.release(nullptr);  // so is null
  EXPECT_EQ(feed(5), ChunkResult::kFrameComplete);
  const DepthFrame* c = asm_.acquire();
  ASSERT_NE(c, nullptr);
  expect_same(*c, frames[5]);
  asm_.release(held);
  asm_.release(b);
  asm_.release(c);
}

TEST(DepthAssembler, AcquireLatestSkipsOlderWaitingFrames) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_({32, 24, 3});
  for (std::uint32_t s = 1; s <= 3; ++s) {
    const auto f = make_frame(32, 24, s);
    ASSERT_EQ(asm_.add(encode_all(enc, f.view()).at(0)), ChunkResult::kFrameComplete);
  }
  EXPECT_EQ(asm_.ready_count(), 3U);
  const DepthFrame* f = asm_.acquire_latest();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->seq, 3U);
  EXPECT_EQ(asm_.ready_count(), 0U);
  EXPECT_EQ(asm_.stats().frames_skipped, 2U);
  EXPECT_EQ(asm_.acquire_latest(), nullptr);
  asm_.release(f);
}

TEST(DepthAssembler, SeqWrapsAndASenderRestartStartsOver) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_({32, 24, 2});
  auto feed = [&](std::uint32_t seq) {
    const auto f = make_frame(32, 24, seq);
    return asm_.add(encode_all(enc, f.view()).at(0));
  };
  EXPECT_EQ(feed(0xFFFFFFFEU), ChunkResult::kFrameComplete);
  EXPECT_EQ(feed(0xFFFFFFFFU), ChunkResult::kFrameComplete);
  EXPECT_EQ(feed(0U), ChunkResult::kFrameComplete);  // wrap is newer
  EXPECT_EQ(feed(0xFFFFFFF0U), ChunkResult::kOutOfOrder);
  EXPECT_EQ(feed(5000U), ChunkResult::kFrameComplete);
  EXPECT_EQ(feed(1U), ChunkResult::kFrameComplete);  // 4999 back: the sender restarted
  EXPECT_EQ(asm_.stats().frames_completed, 5U);
  EXPECT_EQ(asm_.stats().frames_overwritten, 3U);  // two buffers, nobody acquired
}

TEST(DepthAssembler, FlushCountsTheFrameInProgress) {
  const DepthFrameEncoder enc;
  DepthFrameAssembler asm_(big());
  const auto f = make_frame(848, 480, 1);
  const Chunks c = encode_all(enc, f.view());
  asm_.add(c[0]);
  EXPECT_TRUE(asm_.assembling());
  EXPECT_EQ(asm_.assembling_seq(), 1U);
  asm_.flush();
  EXPECT_FALSE(asm_.assembling());
  EXPECT_EQ(asm_.stats().frames_incomplete, 1U);
  asm_.flush();  // nothing in progress: not counted again
  EXPECT_EQ(asm_.stats().frames_incomplete, 1U);
}

TEST(DepthAssembler, RejectsUnusableOptions) {
  EXPECT_THROW(DepthFrameAssembler({0, 10, 3}), std::invalid_argument);
  EXPECT_THROW(DepthFrameAssembler({10, 9000, 3}), std::invalid_argument);
  EXPECT_THROW(DepthFrameAssembler({10, 10, 1}), std::invalid_argument);
}

TEST(DepthAssembler, RandomDatagramStreamsNeverBreakTheInvariants) {
  const DepthFrameEncoder enc(4000);
  DepthFrameAssembler asm_({64, 48, 3});
  std::mt19937_64 rng(99);
  std::vector<Chunks> pool;
  for (std::uint32_t s = 0; s < 8; ++s) pool.push_back(encode_all(enc, make_frame(64, 48, s * 3).view()));
  std::size_t completed = 0;
  for (int i = 0; i < 30000; ++i) {
    const Chunks& fc = pool[rng() % pool.size()];
    std::vector<std::uint8_t> d = fc[rng() % fc.size()];
    const auto mode = rng() % 4;
    if (mode == 1) d[rng() % d.size()] ^= static_cast<std::uint8_t>(rng());
    if (mode == 2) d.resize(rng() % (d.size() + 1));
    const ChunkResult r = asm_.add(d);
    if (r == ChunkResult::kFrameComplete) ++completed;
    if (const DepthFrame* fr = asm_.acquire()) {
      ASSERT_LE(fr->intrinsics.pixel_count(), 64U * 48U);
      ASSERT_EQ(fr->intrinsics.problem(), nullptr);
      asm_.release(fr);
    }
  }
  const AssemblerStats s = asm_.stats();
  EXPECT_EQ(s.datagrams, 30000U);
  EXPECT_EQ(s.chunks_accepted + s.dropped_chunks(), s.datagrams);
  EXPECT_EQ(s.frames_completed, completed);
  EXPECT_GT(completed, 0U);
}

}  // namespace
}  // namespace stage::depth
