// Options of the depth frame link over a local UDP socket (docs/depth.md
// "Link options": in hil mode stage_sim sends depth frames to stage_planner
// over loopback). One struct serves both ends: the sender sends to
// address:port, the receiver binds address:port. read_config loads it from
// the strict YAML loader. Not real-time safe: start-up only.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "stage/core/config.hpp"
#include "stage/depth/assembler.hpp"
#include "stage/depth/frame.hpp"

namespace stage::depth {

/// Default UDP port of the depth link (outside the VLP-16 (2368, 8308), DDS
/// (7400+) and ephemeral ranges).
inline constexpr std::uint16_t kDefaultDepthPort = 9750;

struct DepthLinkOptions {
  /// Receiver: local address to bind (dotted quad); sender: destination
  /// (dotted quad or host name). Loopback by default.
  std::string address = "127.0.0.1";
  /// UDP port; 0 (receiver only) = an ephemeral port chosen by the kernel (tests).
  std::uint16_t port = kDefaultDepthPort;
  /// Receive buffer asked for [bytes]; one 848x480 frame is ~0.8 MB on the
  /// wire. SO_RCVBUFFORCE is tried first, then SO_RCVBUF (capped by
  /// net.core.rmem_max). 0 = system default.
  std::size_t rcvbuf_bytes = 8U * 1024U * 1024U;
  /// Send buffer asked for [bytes]; 0 = system default.
  std::size_t sndbuf_bytes = 4U * 1024U * 1024U;
  /// Datagrams per recvmmsg call.
  std::uint32_t batch_size = 16;
  /// Largest datagram the sender makes [bytes], in [wire header + 2, 65000].
  std::uint32_t max_datagram_bytes = 65000;
  /// Frame sizes and buffers of the receiver's assembler.
  AssemblerOptions frames{};
  /// Longest wait of the receiving loop before it reports liveness [ms].
  std::uint32_t poll_timeout_ms = 100;
};

/// Keys: address, port, rcvbuf_bytes, sndbuf_bytes, batch_size,
/// max_datagram_bytes, max_width, max_height, frame_buffers, poll_timeout_ms.
void read_config(core::config::Node& node, DepthLinkOptions& out);

/// A camera stream's intrinsics. Keys: width, height (a new size scales the
/// current field of view, DepthIntrinsics::scaled, before the other keys
/// apply), fx, fy, cx, cy, min_range_m, max_range_m, depth_unit_m.
void read_config(core::config::Node& node, DepthIntrinsics& out);

}  // namespace stage::depth
