// The `depth:` section of stage_planner's configuration (docs/configuration.md
// "depth"): where the depth thread takes its frames from, the camera stream
// they must have, how long a frame waits for the base pose at its exposure,
// and where the terrain snapshots go at stop. The traversability core's own
// options are the `traversability:` section (stage/traversability/options.hpp).
// Start-up only: nothing here is real-time safe.
#pragma once

#include <cstdint>
#include <string>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/depth/config.hpp"
#include "stage/depth/folder_source.hpp"
#include "stage/depth/frame.hpp"
#include "stage/depth/realsense_source.hpp"

namespace stage::app {

enum class DepthSourceKind : std::uint8_t {
  kUdp,        ///< the UDP depth link (docs/depth.md, stage_sim hil)
  kFolder,     ///< a recording folder (docs/depth.md "Sources")
  kRealsense,  ///< librealsense2 (only in a build that found it)
};
std::string_view to_string(DepthSourceKind kind) noexcept;

struct DepthOptions {
  DepthSourceKind source = DepthSourceKind::kUdp;
  /// `link:` for source udp.
  depth::DepthLinkOptions link{};
  /// `folder:` for source folder (path, loop, realtime, rate_scale); the
  /// recording's intrinsics.yaml is the camera then (`camera:` unused).
  depth::FolderSourceOptions folder{};
  /// `realsense:` for source realsense (serial, fps); the stream's size is
  /// `camera.width` x `camera.height`.
  depth::RealsenseSourceOptions realsense{};
  /// `camera:` the stream's size and pinhole model: frames of another size
  /// or model are rejected and counted (the D455 at 848x480 by default;
  /// `width`/`height` alone scale its field of view).
  depth::DepthIntrinsics camera = depth::DepthIntrinsics::d455();
  /// A frame newer than the newest base pose waits at most this long [ms].
  core::Duration max_pose_wait = core::from_ms(100);
  /// At stop: class_image.pgm and terrain_grid.pgm are written here ("" = no).
  std::string snapshot_dir;
};

void read_config(core::config::Node& node, DepthOptions& out);

}  // namespace stage::app
