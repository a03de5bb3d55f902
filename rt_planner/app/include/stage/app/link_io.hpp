// The conversions between the firmware link and the planner's cores that
// stage_planner's threads run, shared with stage_sim's lockstep mode (which
// runs the same cores in one thread): the base pose of a firmware state, a
// VLP-16 scan as the map's point type, the controller's inputs from the
// link, and one controller tick's frames. All functions are real-time safe
// (noexcept, no allocation).
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <span>

#include "stage/control/controller_loop.hpp"
#include "stage/control/types.hpp"
#include "stage/core/time.hpp"
#include "stage/fw/base_link.hpp"
#include "stage/fw/planner_tx.hpp"
#include "stage/map/scan_view.hpp"
#include "stage/velodyne/scan.hpp"

namespace stage::app {

/// The base's pose (position, yaw about z) of a firmware state.
Eigen::Isometry3d base_pose(const fw::RobotState& s) noexcept;

/// Copies the scan's points into `out`; returns how many (points beyond
/// out.size() are left out; the caller counts scan.size() - return).
std::size_t to_map_points(const velodyne::Scan& scan, std::span<map::PointXYZT> out) noexcept;

/// The controller's inputs from the link's latest values: keeps the last
/// valid state (a stale one is the supervisor's to judge) and the status.
class LinkInputs {
 public:
  /// `state_new`: `s` is a new sample (from the state box or the link).
  control::LoopInputs read(bool state_new, const fw::RobotState& s, const fw::LinkStatus& status,
                           const control::PathSegment* segment) noexcept;

 private:
  control::RobotState state_{};
  bool have_state_ = false;
};

/// One controller tick's frames (the velocity command and the planner
/// heartbeat, on PlannerTx's schedule); `start` is when the controller
/// started (heartbeat uptime). Returns the number written.
std::size_t tick_frames(fw::PlannerTx& tx, core::Time now, core::Time start,
                        const control::TickOutput& out,
                        std::span<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> frames) noexcept;

}  // namespace stage::app
