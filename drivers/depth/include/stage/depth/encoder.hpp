// Depth frame -> datagrams of the wire format (wire_format.hpp, docs/depth.md).
// Frames are cut into chunks of whole rows: chunk i holds rows
// [i * rows_per_chunk, min(height, (i + 1) * rows_per_chunk)).
//
// Construction may throw (bad datagram size). Every other method is
// real-time safe: noexcept, no allocation, writes only into caller buffers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "stage/depth/frame.hpp"
#include "stage/depth/wire_format.hpp"

namespace stage::depth {

enum class EncodeStatus : std::uint8_t {
  kOk,
  kBadIntrinsics,    ///< DepthIntrinsics::problem() is not null, or a side > wire::kMaxSide
  kSizeMismatch,     ///< depth.size() != width * height
  kBadPose,          ///< pose marked valid with a non-finite value or a non-unit quaternion
  kBufferTooSmall,   ///< the caller's buffer cannot hold the chunk(s)
  kBadChunkIndex,    ///< chunk index >= chunk count
};

const char* to_string(EncodeStatus s) noexcept;

class DepthFrameEncoder {
 public:
  /// `max_datagram_bytes` in [header + 2, wire::kMaxDatagramBytes]; throws
  /// std::invalid_argument otherwise.
  explicit DepthFrameEncoder(std::size_t max_datagram_bytes = wire::kMaxDatagramBytes);

  std::size_t max_datagram_bytes() const noexcept { return max_datagram_bytes_; }
  /// Rows per chunk for this width (0 when not one row fits).
  std::size_t rows_per_chunk(std::uint32_t width) const noexcept {
    return wire::rows_per_chunk(width, max_datagram_bytes_);
  }
  /// Chunks for a frame of these intrinsics (0 when it cannot be encoded).
  std::size_t chunk_count(const DepthIntrinsics& intrinsics) const noexcept;
  /// Bytes of chunk `chunk_index` (header included), 0 when out of range.
  std::size_t chunk_bytes(const DepthIntrinsics& intrinsics, std::size_t chunk_index) const noexcept;

  /// Whether the frame can be encoded.
  EncodeStatus check(const DepthFrameView& frame) const noexcept;

  /// Writes chunk `chunk_index` of the frame into `out`; `written` = its
  /// length in bytes (0 unless kOk).
  EncodeStatus encode_chunk(const DepthFrameView& frame, std::size_t chunk_index,
                            std::span<std::uint8_t> out, std::size_t& written) const noexcept;

  /// Writes every chunk: chunk i at buffer[i * max_datagram_bytes()], its
  /// length in sizes[i]. `chunks` = the number written (0 unless kOk).
  EncodeStatus encode(const DepthFrameView& frame, std::span<std::uint8_t> buffer,
                      std::span<std::size_t> sizes, std::size_t& chunks) const noexcept;

 private:
  std::size_t max_datagram_bytes_;
};

}  // namespace stage::depth
