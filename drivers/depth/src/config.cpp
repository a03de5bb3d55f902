// Depth link options (config.hpp) from the strict YAML loader. Start-up only.
#include "stage/depth/config.hpp"

#include "stage/depth/wire_format.hpp"

namespace stage::depth {

using core::config::Node;
using core::config::Range;

void read_config(Node& node, DepthLinkOptions& out) {
  node.get("address", out.address);
  node.get("port", out.port, Range<std::uint16_t>{0U, 65535U});
  node.get("rcvbuf_bytes", out.rcvbuf_bytes, Range<std::size_t>{0U, 1U << 30U});
  node.get("sndbuf_bytes", out.sndbuf_bytes, Range<std::size_t>{0U, 1U << 30U});
  node.get("batch_size", out.batch_size, Range<std::uint32_t>{1U, 1024U});
  node.get("max_datagram_bytes", out.max_datagram_bytes,
           Range<std::uint32_t>{static_cast<std::uint32_t>(wire::kHeaderBytes + 2),
                                static_cast<std::uint32_t>(wire::kMaxDatagramBytes)});
  node.get("max_width", out.frames.max_width, Range<std::uint32_t>{1U, wire::kMaxSide});
  node.get("max_height", out.frames.max_height, Range<std::uint32_t>{1U, wire::kMaxSide});
  node.get("frame_buffers", out.frames.frame_buffers, Range<std::uint32_t>{2U, 64U});
  node.get("poll_timeout_ms", out.poll_timeout_ms, Range<std::uint32_t>{1U, 10'000U});
  if (out.address.empty()) node.error("address", "must not be empty");
  if (wire::rows_per_chunk(out.frames.max_width, out.max_datagram_bytes) == 0) {
    node.error("max_datagram_bytes", "must hold at least one row of max_width pixels");
  }
}

void read_config(Node& node, DepthIntrinsics& out) {
  std::uint32_t width = out.width;
  std::uint32_t height = out.height;
  node.get("width", width, Range<std::uint32_t>{16U, wire::kMaxSide});
  node.get("height", height, Range<std::uint32_t>{16U, wire::kMaxSide});
  if (width != out.width || height != out.height) out = out.scaled(width, height);
  node.get("fx", out.fx, Range<double>{1.0, 1e5});
  node.get("fy", out.fy, Range<double>{1.0, 1e5});
  node.get("cx", out.cx, Range<double>{-1e4, 1e4});
  node.get("cy", out.cy, Range<double>{-1e4, 1e4});
  node.get("min_range_m", out.min_range_m, Range<double>{0.0, 10.0});
  node.get("max_range_m", out.max_range_m, Range<double>{0.5, 65.0});
  node.get("depth_unit_m", out.depth_unit_m, Range<double>{1e-5, 0.01});
  if (out.max_range_m <= out.min_range_m) node.error("max_range_m", "must be larger than min_range_m");
  if (out.max_range_m / out.depth_unit_m > 65535.0) {
    node.error("max_range_m", "does not fit 16 bits of depth_unit_m");
  }
}

}  // namespace stage::depth
