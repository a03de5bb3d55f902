// Depth frame wire format, version 1 (docs/depth.md "Wire format"): one frame
// travels as UDP datagrams over loopback, chunked by whole rows. Every chunk
// starts with the same fixed 152-byte little-endian header (magic, version,
// frame seq, chunk index/count, geometry, stamp, intrinsics, pose) followed by
// row_count * width uint16 little-endian depth values.
//
// write_header() and parse_header() are real-time safe (noexcept, no
// allocation) and accept any bytes: parse_header never reads past the span
// and returns a status for every malformed input.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "stage/depth/frame.hpp"

namespace stage::depth::wire {

/// "SDF1" read as a little-endian uint32 (bytes 'S', 'D', 'F', '1').
inline constexpr std::uint32_t kMagic = 0x31464453U;
inline constexpr std::uint16_t kVersion = 1;
inline constexpr std::size_t kHeaderBytes = 152;
/// Largest datagram the sender makes (IPv4 UDP payloads stop at 65507).
inline constexpr std::size_t kMaxDatagramBytes = 65000;
/// Largest image side the format allows [pixels].
inline constexpr std::uint32_t kMaxSide = 8192;
/// Header flag: the pose fields hold the camera pose.
inline constexpr std::uint8_t kFlagPoseValid = 0x01;

/// Byte offsets inside the header.
namespace offset {
inline constexpr std::size_t kMagic = 0;         // u32
inline constexpr std::size_t kVersion = 4;       // u16
inline constexpr std::size_t kHeaderBytes = 6;   // u16, = 152
inline constexpr std::size_t kSeq = 8;           // u32
inline constexpr std::size_t kChunkIndex = 12;   // u16
inline constexpr std::size_t kChunkCount = 14;   // u16
inline constexpr std::size_t kWidth = 16;        // u16
inline constexpr std::size_t kHeight = 18;       // u16
inline constexpr std::size_t kFirstRow = 20;     // u16
inline constexpr std::size_t kRowCount = 22;     // u16
inline constexpr std::size_t kStampNs = 24;      // i64
inline constexpr std::size_t kFx = 32;           // f64
inline constexpr std::size_t kFy = 40;           // f64
inline constexpr std::size_t kCx = 48;           // f64
inline constexpr std::size_t kCy = 56;           // f64
inline constexpr std::size_t kDepthUnit = 64;    // f64
inline constexpr std::size_t kMinRange = 72;     // f64
inline constexpr std::size_t kMaxRange = 80;     // f64
inline constexpr std::size_t kFlags = 88;        // u8
inline constexpr std::size_t kReserved = 89;     // 7 bytes, zero
inline constexpr std::size_t kPosition = 96;     // 3 x f64
inline constexpr std::size_t kOrientation = 120; // 4 x f64 (w, x, y, z)
}  // namespace offset

/// The decoded header of one chunk.
struct ChunkHeader {
  std::uint32_t seq = 0;
  std::uint16_t chunk_index = 0;
  std::uint16_t chunk_count = 0;
  std::uint16_t first_row = 0;
  std::uint16_t row_count = 0;
  std::int64_t stamp_ns = 0;
  DepthIntrinsics intrinsics{};
  CameraPose pose{};
};

enum class ParseStatus : std::uint8_t {
  kOk,
  kTooShort,     ///< fewer bytes than the header, or than header + rows
  kBadMagic,
  kBadVersion,   ///< other version, or other header length
  kBadGeometry,  ///< width/height/rows/chunks out of range, non-finite or
                 ///< non-positive intrinsics, bad pose, length mismatch
};

const char* to_string(ParseStatus s) noexcept;

/// Rows per chunk for an image `width` wide in datagrams of at most
/// `max_datagram_bytes` (0 when not even one row fits).
constexpr std::size_t rows_per_chunk(std::uint32_t width, std::size_t max_datagram_bytes) noexcept {
  if (width == 0 || max_datagram_bytes <= kHeaderBytes) return 0;
  return (max_datagram_bytes - kHeaderBytes) / (2U * static_cast<std::size_t>(width));
}

/// Writes the header into out[0..152). out.size() must be >= kHeaderBytes.
void write_header(const ChunkHeader& h, std::span<std::uint8_t> out) noexcept;

/// Parses and checks one datagram's header; `payload` receives the depth
/// bytes (exactly row_count * width * 2 of them) when kOk.
ParseStatus parse_header(std::span<const std::uint8_t> datagram, ChunkHeader& out,
                         std::span<const std::uint8_t>& payload) noexcept;

}  // namespace stage::depth::wire
