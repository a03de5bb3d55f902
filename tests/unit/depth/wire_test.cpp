// Wire format v1 (docs/depth.md): the byte layout of the header, the encoder's
// chunking by whole rows, and parse_header's status for every malformed kind
// and for arbitrary bytes.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "stage/depth/encoder.hpp"
#include "stage/depth/wire_format.hpp"
#include "test_frames.hpp"

namespace stage::depth {
namespace {

using testing::encode_all;
using testing::make_frame;

std::uint16_t u16(const std::vector<std::uint8_t>& d, std::size_t at) {
  return static_cast<std::uint16_t>(d[at] | (d[at + 1] << 8U));
}
std::uint32_t u32(const std::vector<std::uint8_t>& d, std::size_t at) {
  return static_cast<std::uint32_t>(u16(d, at)) | (static_cast<std::uint32_t>(u16(d, at + 2)) << 16U);
}
double f64(const std::vector<std::uint8_t>& d, std::size_t at) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(d[at + i]) << (8U * i);
  double out = 0.0;
  std::memcpy(&out, &v, sizeof out);
  return out;
}

TEST(DepthWire, HeaderBytesFollowTheDocumentedLayout) {
  const auto f = make_frame(848, 480, 0xA1B2C3D4U);
  const DepthFrameEncoder enc;
  const auto chunks = encode_all(enc, f.view());
  ASSERT_EQ(chunks.size(), 13U);  // 38 rows of 1696 bytes per 65000-byte datagram
  const auto& d = chunks[1];
  EXPECT_EQ(d[0], 'S');
  EXPECT_EQ(d[1], 'D');
  EXPECT_EQ(d[2], 'F');
  EXPECT_EQ(d[3], '1');
  EXPECT_EQ(u16(d, 4), 1U);    // version
  EXPECT_EQ(u16(d, 6), 152U);  // header length
  EXPECT_EQ(u32(d, 8), 0xA1B2C3D4U);
  EXPECT_EQ(u16(d, 12), 1U);   // chunk index
  EXPECT_EQ(u16(d, 14), 13U);  // chunk count
  EXPECT_EQ(u16(d, 16), 848U);
  EXPECT_EQ(u16(d, 18), 480U);
  EXPECT_EQ(u16(d, 20), 38U);  // first row
  EXPECT_EQ(u16(d, 22), 38U);  // row count
  const auto ns = static_cast<std::int64_t>(static_cast<std::uint64_t>(u32(d, 24)) |
                                            (static_cast<std::uint64_t>(u32(d, 28)) << 32U));
  EXPECT_EQ(ns, f.stamp.time_since_epoch().count());
  EXPECT_DOUBLE_EQ(f64(d, 32), f.intrinsics.fx);
  EXPECT_DOUBLE_EQ(f64(d, 56), f.intrinsics.cy);
  EXPECT_DOUBLE_EQ(f64(d, 64), 0.001);
  EXPECT_DOUBLE_EQ(f64(d, 72), f.intrinsics.min_range_m);
  EXPECT_DOUBLE_EQ(f64(d, 80), f.intrinsics.max_range_m);
  EXPECT_EQ(d[88], 1U);  // pose valid
  for (std::size_t i = 89; i < 96; ++i) EXPECT_EQ(d[i], 0U) << i;
  EXPECT_DOUBLE_EQ(f64(d, 96), 1.5);
  EXPECT_DOUBLE_EQ(f64(d, 104), -2.25);
  EXPECT_DOUBLE_EQ(f64(d, 120), 0.5);   // w
  EXPECT_DOUBLE_EQ(f64(d, 128), 0.5);   // x
  EXPECT_DOUBLE_EQ(f64(d, 136), -0.5);  // y
  // First pixel of the chunk: row 38, column 0, little-endian.
  const std::uint16_t px = f.pixels[38U * 848U];
  EXPECT_EQ(u16(d, 152), px);
  EXPECT_EQ(d.size(), 152U + 38U * 848U * 2U);
  // Last chunk: rows 456..479.
  EXPECT_EQ(u16(chunks[12], 20), 456U);
  EXPECT_EQ(u16(chunks[12], 22), 24U);
  for (const auto& c : chunks) EXPECT_LE(c.size(), wire::kMaxDatagramBytes);
}

TEST(DepthWire, EncoderRefusesFramesItCannotEncode) {
  const DepthFrameEncoder enc;
  auto f = make_frame(64, 48, 1);
  std::vector<std::uint8_t> buf(enc.max_datagram_bytes());
  std::size_t written = 99;
  EXPECT_EQ(enc.encode_chunk(f.view(), 1, buf, written), EncodeStatus::kBadChunkIndex);
  EXPECT_EQ(written, 0U);
  std::vector<std::uint8_t> small(100);
  EXPECT_EQ(enc.encode_chunk(f.view(), 0, small, written), EncodeStatus::kBufferTooSmall);
  f.pixels.pop_back();
  EXPECT_EQ(enc.encode_chunk(f.view(), 0, buf, written), EncodeStatus::kSizeMismatch);
  f = make_frame(64, 48, 1);
  f.pose.orientation_wxyz = {3, 0, 0, 0};
  EXPECT_EQ(enc.check(f.view()), EncodeStatus::kBadPose);
  f = make_frame(64, 48, 1);
  f.intrinsics.fx = -1.0;
  EXPECT_EQ(enc.check(f.view()), EncodeStatus::kBadIntrinsics);
  EXPECT_EQ(enc.chunk_count(f.intrinsics), 0U);
  EXPECT_THROW(DepthFrameEncoder(100), std::invalid_argument);
  EXPECT_THROW(DepthFrameEncoder(70000), std::invalid_argument);
}

TEST(DepthWire, SmallDatagramsGiveOneRowPerChunk) {
  const DepthFrameEncoder enc(wire::kHeaderBytes + 2 * 10);  // exactly one 10-pixel row
  const auto f = make_frame(10, 7, 3);
  EXPECT_EQ(enc.chunk_count(f.intrinsics), 7U);
  const auto chunks = encode_all(enc, f.view());
  ASSERT_EQ(chunks.size(), 7U);
  for (std::size_t i = 0; i < 7; ++i) EXPECT_EQ(u16(chunks[i], 20), i);
  const DepthFrameEncoder too_small(wire::kHeaderBytes + 2 * 9);
  EXPECT_EQ(too_small.chunk_count(f.intrinsics), 0U);
}

class ParseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    frame_ = make_frame(32, 24, 5);
    chunk_ = encode_all(DepthFrameEncoder{}, frame_.view()).at(0);
  }
  wire::ParseStatus parse(const std::vector<std::uint8_t>& d) {
    wire::ChunkHeader h;
    std::span<const std::uint8_t> payload;
    return wire::parse_header(d, h, payload);
  }
  testing::TestFrame frame_;
  std::vector<std::uint8_t> chunk_;
};

TEST_F(ParseTest, ValidChunkParsesBackToTheFrameFields) {
  wire::ChunkHeader h;
  std::span<const std::uint8_t> payload;
  ASSERT_EQ(wire::parse_header(chunk_, h, payload), wire::ParseStatus::kOk);
  EXPECT_EQ(h.seq, 5U);
  EXPECT_EQ(h.chunk_count, 1U);
  EXPECT_EQ(h.row_count, 24U);
  EXPECT_EQ(h.stamp_ns, frame_.stamp.time_since_epoch().count());
  EXPECT_EQ(h.intrinsics.fx, frame_.intrinsics.fx);
  EXPECT_EQ(h.pose, frame_.pose);
  EXPECT_EQ(payload.size(), 32U * 24U * 2U);
}

TEST_F(ParseTest, EveryMalformedKindGetsItsStatus) {
  using S = wire::ParseStatus;
  EXPECT_EQ(parse({}), S::kTooShort);
  EXPECT_EQ(parse({chunk_.begin(), chunk_.begin() + 7}), S::kTooShort);
  EXPECT_EQ(parse({chunk_.begin(), chunk_.begin() + 100}), S::kTooShort);  // magic ok, header cut
  EXPECT_EQ(parse({chunk_.begin(), chunk_.end() - 2}), S::kTooShort);      // a pixel missing
  auto d = chunk_;
  d.push_back(0);
  d.push_back(0);
  EXPECT_EQ(parse(d), S::kBadGeometry);  // trailing bytes
  d = chunk_;
  d[0] = 'X';
  EXPECT_EQ(parse(d), S::kBadMagic);
  d = chunk_;
  d[4] = 2;
  EXPECT_EQ(parse(d), S::kBadVersion);
  d = chunk_;
  d[6] = 200;  // header length
  EXPECT_EQ(parse(d), S::kBadVersion);
  auto set16 = [](std::vector<std::uint8_t>& b, std::size_t at, std::uint16_t v) {
    b[at] = static_cast<std::uint8_t>(v & 0xFFU);
    b[at + 1] = static_cast<std::uint8_t>(v >> 8U);
  };
  const std::pair<std::size_t, std::uint16_t> bad_u16[] = {
      {wire::offset::kChunkIndex, 1},   // index >= count
      {wire::offset::kChunkCount, 0},
      {wire::offset::kChunkCount, 25},  // more chunks than rows
      {wire::offset::kWidth, 0},
      {wire::offset::kHeight, 0},
      {wire::offset::kWidth, 9000},
      {wire::offset::kFirstRow, 1},     // rows past the height
      {wire::offset::kRowCount, 0},
      {wire::offset::kWidth, 31},       // length no longer matches
  };
  for (const auto& [at, v] : bad_u16) {
    d = chunk_;
    set16(d, at, v);
    const S s = parse(d);
    EXPECT_TRUE(s == S::kBadGeometry || s == S::kTooShort) << "offset " << at << " value " << v;
  }
  d = chunk_;
  std::memset(d.data() + wire::offset::kFx, 0xFF, 8);  // NaN focal length
  EXPECT_EQ(parse(d), S::kBadGeometry);
  d = chunk_;
  std::memset(d.data() + wire::offset::kOrientation, 0, 32);  // zero quaternion with pose valid
  EXPECT_EQ(parse(d), S::kBadGeometry);
  d = chunk_;
  d[wire::offset::kFlags] = 0x80;  // unknown flag
  EXPECT_EQ(parse(d), S::kBadGeometry);
  d = chunk_;
  d[wire::offset::kReserved] = 1;  // reserved bytes are ignored by v1 readers
  EXPECT_EQ(parse(d), S::kOk);
}

TEST_F(ParseTest, ArbitraryBytesNeverParseOutOfBounds) {
  std::mt19937_64 rng(1234);
  std::size_t ok = 0;
  for (int i = 0; i < 20000; ++i) {
    std::vector<std::uint8_t> d;
    if (i % 2 == 0) {
      d.resize(rng() % 400);
      for (auto& b : d) b = static_cast<std::uint8_t>(rng());
    } else {
      d = chunk_;  // mutate a valid chunk: flips and cuts
      const int flips = 1 + static_cast<int>(rng() % 4);
      for (int k = 0; k < flips; ++k) d[rng() % d.size()] ^= static_cast<std::uint8_t>(1U << (rng() % 8));
      if (rng() % 4 == 0) d.resize(rng() % d.size());
    }
    wire::ChunkHeader h;
    std::span<const std::uint8_t> payload;
    if (wire::parse_header(d, h, payload) == wire::ParseStatus::kOk) {
      ++ok;
      ASSERT_EQ(payload.size(), std::size_t{h.row_count} * h.intrinsics.width * 2U);
      ASSERT_EQ(payload.data(), d.data() + wire::kHeaderBytes);
      ASSERT_LE(std::uint32_t{h.first_row} + h.row_count, h.intrinsics.height);
      ASSERT_LT(h.chunk_index, h.chunk_count);
    }
  }
  EXPECT_GT(ok, 0U);  // flips inside the pixels still parse
}

}  // namespace
}  // namespace stage::depth
