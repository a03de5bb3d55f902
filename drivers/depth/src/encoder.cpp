// DepthFrameEncoder (encoder.hpp): frame -> wire format v1 chunks of whole rows.
#include "stage/depth/encoder.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <stdexcept>
#include <string>

namespace stage::depth {

const char* to_string(EncodeStatus s) noexcept {
  switch (s) {
    case EncodeStatus::kOk: return "ok";
    case EncodeStatus::kBadIntrinsics: return "bad intrinsics";
    case EncodeStatus::kSizeMismatch: return "depth size != width * height";
    case EncodeStatus::kBadPose: return "bad pose";
    case EncodeStatus::kBufferTooSmall: return "buffer too small";
    case EncodeStatus::kBadChunkIndex: return "bad chunk index";
  }
  return "unknown";
}

DepthFrameEncoder::DepthFrameEncoder(std::size_t max_datagram_bytes)
    : max_datagram_bytes_(max_datagram_bytes) {
  if (max_datagram_bytes < wire::kHeaderBytes + 2 || max_datagram_bytes > wire::kMaxDatagramBytes) {
    throw std::invalid_argument("depth encoder: max_datagram_bytes must be in [" +
                                std::to_string(wire::kHeaderBytes + 2) + ", " +
                                std::to_string(wire::kMaxDatagramBytes) + "]");
  }
}

std::size_t DepthFrameEncoder::chunk_count(const DepthIntrinsics& intrinsics) const noexcept {
  if (intrinsics.problem() != nullptr) return 0;
  const std::size_t rows = rows_per_chunk(intrinsics.width);
  if (rows == 0) return 0;
  return (intrinsics.height + rows - 1) / rows;
}

std::size_t DepthFrameEncoder::chunk_bytes(const DepthIntrinsics& intrinsics,
                                           std::size_t chunk_index) const noexcept {
  const std::size_t count = chunk_count(intrinsics);
  if (chunk_index >= count) return 0;
  const std::size_t rows = rows_per_chunk(intrinsics.width);
  const std::size_t first = chunk_index * rows;
  const std::size_t n = std::min<std::size_t>(rows, intrinsics.height - first);
  return wire::kHeaderBytes + n * intrinsics.width * sizeof(std::uint16_t);
}

EncodeStatus DepthFrameEncoder::check(const DepthFrameView& frame) const noexcept {
  if (chunk_count(frame.intrinsics) == 0) return EncodeStatus::kBadIntrinsics;
  if (frame.depth.size() != frame.intrinsics.pixel_count()) return EncodeStatus::kSizeMismatch;
  if (!is_well_formed(frame.pose)) return EncodeStatus::kBadPose;
  return EncodeStatus::kOk;
}

EncodeStatus DepthFrameEncoder::encode_chunk(const DepthFrameView& frame, std::size_t chunk_index,
                                             std::span<std::uint8_t> out,
                                             std::size_t& written) const noexcept {
  written = 0;
  const EncodeStatus st = check(frame);
  if (st != EncodeStatus::kOk) return st;
  const std::size_t count = chunk_count(frame.intrinsics);
  if (chunk_index >= count) return EncodeStatus::kBadChunkIndex;
  const std::size_t bytes = chunk_bytes(frame.intrinsics, chunk_index);
  if (out.size() < bytes) return EncodeStatus::kBufferTooSmall;

  const std::size_t rows = rows_per_chunk(frame.intrinsics.width);
  const std::size_t first = chunk_index * rows;
  const std::size_t n = std::min<std::size_t>(rows, frame.intrinsics.height - first);
  wire::ChunkHeader h;
  h.seq = frame.seq;
  h.chunk_index = static_cast<std::uint16_t>(chunk_index);
  h.chunk_count = static_cast<std::uint16_t>(count);
  h.first_row = static_cast<std::uint16_t>(first);
  h.row_count = static_cast<std::uint16_t>(n);
  h.stamp_ns = frame.stamp.time_since_epoch().count();
  h.intrinsics = frame.intrinsics;
  h.pose = frame.pose;
  wire::write_header(h, out);

  const std::size_t px = n * frame.intrinsics.width;
  const std::uint16_t* src = frame.depth.data() + first * frame.intrinsics.width;
  std::uint8_t* dst = out.data() + wire::kHeaderBytes;
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(dst, src, px * sizeof(std::uint16_t));
  } else {
    for (std::size_t i = 0; i < px; ++i) {
      dst[2 * i] = static_cast<std::uint8_t>(src[i] & 0xFFU);
      dst[2 * i + 1] = static_cast<std::uint8_t>(src[i] >> 8U);
    }
  }
  written = bytes;
  return EncodeStatus::kOk;
}

EncodeStatus DepthFrameEncoder::encode(const DepthFrameView& frame, std::span<std::uint8_t> buffer,
                                       std::span<std::size_t> sizes,
                                       std::size_t& chunks) const noexcept {
  chunks = 0;
  const EncodeStatus st = check(frame);
  if (st != EncodeStatus::kOk) return st;
  const std::size_t count = chunk_count(frame.intrinsics);
  if (sizes.size() < count || buffer.size() < (count - 1) * max_datagram_bytes_ +
                                                  chunk_bytes(frame.intrinsics, count - 1)) {
    return EncodeStatus::kBufferTooSmall;
  }
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t at = i * max_datagram_bytes_;
    const std::size_t room = std::min(max_datagram_bytes_, buffer.size() - at);
    const EncodeStatus s = encode_chunk(frame, i, buffer.subspan(at, room), sizes[i]);
    if (s != EncodeStatus::kOk) return s;
  }
  chunks = count;
  return EncodeStatus::kOk;
}

}  // namespace stage::depth
