// The depth thread's processing step, shared by stage_planner's depth thread
// (DepthComponent) and stage_sim lockstep, so that both see the same terrain
// (docs/traversability.md "In stage_planner"): a depth frame, the camera
// pose at its exposure from the base pose history (base pose at the frame's
// stamp * the camera mount of the traversability options), then the
// traversability core (class and cost images, fused grid).
//
// Construction allocates (the FrameProcessor); offer() is real-time safe
// (noexcept, no allocation). Single-threaded.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>

#include "stage/core/time.hpp"
#include "stage/depth/frame.hpp"
#include "stage/map/pose_history.hpp"
#include "stage/traversability/frame_processor.hpp"
#include "stage/traversability/options.hpp"

namespace stage::app {

/// What became of a frame offered to TerrainPipeline::offer.
enum class FrameOutcome : std::uint8_t {
  kProcessed,  ///< classified and fused into the grid
  kWait,       ///< its stamp is after the newest base pose: offer it again later
  kNoPose,     ///< the pose history does not cover its stamp (and will not)
  kRejected,   ///< wrong size or intrinsics (not the configured camera stream)
};
const char* to_string(FrameOutcome o) noexcept;

struct TerrainCounters {
  std::uint64_t processed = 0;
  std::uint64_t no_pose = 0;
  std::uint64_t rejected = 0;
  std::uint64_t waits = 0;  ///< frames that had to wait at least once for a newer pose
};

class TerrainPipeline {
 public:
  /// camera: the stream the frames must have (size and pinhole model).
  /// Throws std::invalid_argument on bad options. Allocates.
  TerrainPipeline(const traversability::TraversabilityOptions& options,
                  const depth::DepthIntrinsics& camera);

  /// One frame: kProcessed, kWait (while `may_wait` and now - stamp <=
  /// max_wait), kNoPose or kRejected. A frame that waits is offered again
  /// (the same frame) until it gets another answer. Real-time safe.
  FrameOutcome offer(const depth::DepthFrameView& frame, const map::PoseHistory& history,
                     core::Time now, core::Duration max_wait, bool may_wait) noexcept;

  const traversability::FrameProcessor& processor() const noexcept { return processor_; }
  const traversability::TraversabilityGrid& grid() const noexcept { return processor_.grid(); }
  const TerrainCounters& counters() const noexcept { return counters_; }
  /// The camera pose used for the last processed frame.
  const Eigen::Isometry3d& last_camera_pose() const noexcept { return last_pose_; }
  /// Stamp of the last processed frame.
  core::Time last_stamp() const noexcept { return last_stamp_; }

 private:
  traversability::FrameProcessor processor_;
  Eigen::Isometry3d base_from_camera_;
  Eigen::Isometry3d last_pose_ = Eigen::Isometry3d::Identity();
  core::Time last_stamp_{};
  bool waiting_ = false;
  std::uint32_t waiting_seq_ = 0;
  TerrainCounters counters_;
};

}  // namespace stage::app
