// Depth frame wire format v1 (wire_format.hpp; byte table in docs/depth.md).
// Fields are written and read byte by byte in little-endian order, so the
// layout is the same on every host.
#include "stage/depth/wire_format.hpp"

#include <bit>
#include <cmath>
#include <cstring>

namespace stage::depth::wire {
namespace {

template <class U>
void put_le(std::uint8_t* p, U v) noexcept {
  for (std::size_t i = 0; i < sizeof(U); ++i) {
    p[i] = static_cast<std::uint8_t>((v >> (8U * i)) & 0xFFU);
  }
}
template <class U>
U get_le(const std::uint8_t* p) noexcept {
  U v = 0;
  for (std::size_t i = 0; i < sizeof(U); ++i) v = static_cast<U>(v | (static_cast<U>(p[i]) << (8U * i)));
  return v;
}
void put_f64(std::uint8_t* p, double v) noexcept { put_le(p, std::bit_cast<std::uint64_t>(v)); }
double get_f64(const std::uint8_t* p) noexcept { return std::bit_cast<double>(get_le<std::uint64_t>(p)); }

}  // namespace

const char* to_string(ParseStatus s) noexcept {
  switch (s) {
    case ParseStatus::kOk: return "ok";
    case ParseStatus::kTooShort: return "too short";
    case ParseStatus::kBadMagic: return "bad magic";
    case ParseStatus::kBadVersion: return "bad version";
    case ParseStatus::kBadGeometry: return "bad geometry";
  }
  return "unknown";
}

void write_header(const ChunkHeader& h, std::span<std::uint8_t> out) noexcept {
  if (out.size() < kHeaderBytes) return;
  std::uint8_t* p = out.data();
  std::memset(p, 0, kHeaderBytes);
  put_le<std::uint32_t>(p + offset::kMagic, kMagic);
  put_le<std::uint16_t>(p + offset::kVersion, kVersion);
  put_le<std::uint16_t>(p + offset::kHeaderBytes, static_cast<std::uint16_t>(kHeaderBytes));
  put_le<std::uint32_t>(p + offset::kSeq, h.seq);
  put_le<std::uint16_t>(p + offset::kChunkIndex, h.chunk_index);
  put_le<std::uint16_t>(p + offset::kChunkCount, h.chunk_count);
  put_le<std::uint16_t>(p + offset::kWidth, static_cast<std::uint16_t>(h.intrinsics.width));
  put_le<std::uint16_t>(p + offset::kHeight, static_cast<std::uint16_t>(h.intrinsics.height));
  put_le<std::uint16_t>(p + offset::kFirstRow, h.first_row);
  put_le<std::uint16_t>(p + offset::kRowCount, h.row_count);
  put_le<std::uint64_t>(p + offset::kStampNs, static_cast<std::uint64_t>(h.stamp_ns));
  put_f64(p + offset::kFx, h.intrinsics.fx);
  put_f64(p + offset::kFy, h.intrinsics.fy);
  put_f64(p + offset::kCx, h.intrinsics.cx);
  put_f64(p + offset::kCy, h.intrinsics.cy);
  put_f64(p + offset::kDepthUnit, h.intrinsics.depth_unit_m);
  put_f64(p + offset::kMinRange, h.intrinsics.min_range_m);
  put_f64(p + offset::kMaxRange, h.intrinsics.max_range_m);
  p[offset::kFlags] = h.pose.valid ? kFlagPoseValid : std::uint8_t{0};
  for (std::size_t i = 0; i < 3; ++i) put_f64(p + offset::kPosition + 8 * i, h.pose.position_m[i]);
  for (std::size_t i = 0; i < 4; ++i) {
    put_f64(p + offset::kOrientation + 8 * i, h.pose.orientation_wxyz[i]);
  }
}

ParseStatus parse_header(std::span<const std::uint8_t> datagram, ChunkHeader& out,
                         std::span<const std::uint8_t>& payload) noexcept {
  payload = {};
  // Magic and version first so that a foreign datagram says so even when short.
  if (datagram.size() < 8) return ParseStatus::kTooShort;
  const std::uint8_t* p = datagram.data();
  if (get_le<std::uint32_t>(p + offset::kMagic) != kMagic) return ParseStatus::kBadMagic;
  if (get_le<std::uint16_t>(p + offset::kVersion) != kVersion ||
      get_le<std::uint16_t>(p + offset::kHeaderBytes) != kHeaderBytes) {
    return ParseStatus::kBadVersion;
  }
  if (datagram.size() < kHeaderBytes) return ParseStatus::kTooShort;

  ChunkHeader h;
  h.seq = get_le<std::uint32_t>(p + offset::kSeq);
  h.chunk_index = get_le<std::uint16_t>(p + offset::kChunkIndex);
  h.chunk_count = get_le<std::uint16_t>(p + offset::kChunkCount);
  h.intrinsics.width = get_le<std::uint16_t>(p + offset::kWidth);
  h.intrinsics.height = get_le<std::uint16_t>(p + offset::kHeight);
  h.first_row = get_le<std::uint16_t>(p + offset::kFirstRow);
  h.row_count = get_le<std::uint16_t>(p + offset::kRowCount);
  h.stamp_ns = static_cast<std::int64_t>(get_le<std::uint64_t>(p + offset::kStampNs));
  h.intrinsics.fx = get_f64(p + offset::kFx);
  h.intrinsics.fy = get_f64(p + offset::kFy);
  h.intrinsics.cx = get_f64(p + offset::kCx);
  h.intrinsics.cy = get_f64(p + offset::kCy);
  h.intrinsics.depth_unit_m = get_f64(p + offset::kDepthUnit);
  h.intrinsics.min_range_m = get_f64(p + offset::kMinRange);
  h.intrinsics.max_range_m = get_f64(p + offset::kMaxRange);
  const std::uint8_t flags = p[offset::kFlags];
  h.pose.valid = (flags & kFlagPoseValid) != 0;
  for (std::size_t i = 0; i < 3; ++i) h.pose.position_m[i] = get_f64(p + offset::kPosition + 8 * i);
  for (std::size_t i = 0; i < 4; ++i) {
    h.pose.orientation_wxyz[i] = get_f64(p + offset::kOrientation + 8 * i);
  }

  if ((flags & ~kFlagPoseValid) != 0) return ParseStatus::kBadGeometry;
  if (h.intrinsics.problem() != nullptr) return ParseStatus::kBadGeometry;
  const std::uint32_t height = h.intrinsics.height;
  if (h.chunk_count == 0 || h.chunk_count > height || h.chunk_index >= h.chunk_count) {
    return ParseStatus::kBadGeometry;
  }
  if (h.row_count == 0 || std::uint32_t{h.first_row} + h.row_count > height) {
    return ParseStatus::kBadGeometry;
  }
  if (!is_well_formed(h.pose)) return ParseStatus::kBadGeometry;
  const std::size_t rows_bytes =
      std::size_t{h.row_count} * std::size_t{h.intrinsics.width} * sizeof(std::uint16_t);
  const std::size_t body = datagram.size() - kHeaderBytes;
  if (body < rows_bytes) return ParseStatus::kTooShort;
  if (body > rows_bytes) return ParseStatus::kBadGeometry;
  payload = datagram.subspan(kHeaderBytes, rows_bytes);
  out = h;
  return ParseStatus::kOk;
}

}  // namespace stage::depth::wire
