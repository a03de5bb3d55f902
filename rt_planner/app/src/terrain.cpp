// The depth thread's processing step: see stage/app/terrain.hpp.
#include "stage/app/terrain.hpp"

namespace stage::app {

const char* to_string(FrameOutcome o) noexcept {
  switch (o) {
    case FrameOutcome::kProcessed: return "processed";
    case FrameOutcome::kWait: return "wait";
    case FrameOutcome::kNoPose: return "no_pose";
    case FrameOutcome::kRejected: return "rejected";
  }
  return "?";
}

TerrainPipeline::TerrainPipeline(const traversability::TraversabilityOptions& options,
                                 const depth::DepthIntrinsics& camera)
    : processor_(options, camera), base_from_camera_(options.base_from_camera()) {}

FrameOutcome TerrainPipeline::offer(const depth::DepthFrameView& frame, const map::PoseHistory& history,
                                    core::Time now, core::Duration max_wait, bool may_wait) noexcept {
  const bool again = waiting_ && frame.seq == waiting_seq_;
  waiting_ = false;
  if (!(frame.intrinsics == processor_.intrinsics()) ||
      frame.depth.size() != processor_.intrinsics().pixel_count()) {
    ++counters_.rejected;
    return FrameOutcome::kRejected;
  }
  const map::PoseLookup p = history.lookup(frame.stamp);
  if (!p.ok()) {
    const bool newer_may_come =
        p.status == map::PoseLookupStatus::kAfterNewest || p.status == map::PoseLookupStatus::kEmpty;
    if (newer_may_come && may_wait && now - frame.stamp <= max_wait) {
      if (!again) ++counters_.waits;
      waiting_ = true;
      waiting_seq_ = frame.seq;
      return FrameOutcome::kWait;
    }
    ++counters_.no_pose;
    return FrameOutcome::kNoPose;
  }
  const Eigen::Isometry3d world_from_camera = p.pose() * base_from_camera_;
  if (processor_.process(frame.depth, world_from_camera) != traversability::FrameResult::kOk) {
    ++counters_.rejected;
    return FrameOutcome::kRejected;
  }
  last_pose_ = world_from_camera;
  last_stamp_ = frame.stamp;
  ++counters_.processed;
  return FrameOutcome::kProcessed;
}

}  // namespace stage::app
