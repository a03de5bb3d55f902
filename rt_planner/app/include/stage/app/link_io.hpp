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

/// The base's full 6-DoF pose of a firmware state: position and the rotation
/// R = Rz(yaw) * Ry(pitch) * Rx(roll) (Z-Y-X Euler angles; body frame x
/// forward, y left, z up, as ROS REP 103; docs/firmware_protocol.md section 3,
/// "Frames and angles"). The controller's control::RobotState stays planar
/// (LinkInputs::read keeps the yaw only): the NMPC steers in the plane.
Eigen::Isometry3d base_pose(const fw::RobotState& s) noexcept;

/// Copies the scan's points into `out`; returns how many (points beyond
/// out.size() are left out; the caller counts scan.size() - return).
std::size_t to_map_points(const velodyne::Scan& scan, std::span<map::PointXYZT> out) noexcept;

/// What the process tells the controller besides the link (docs/control.md,
/// "Stops"): another thread failed (a controlled stop, reason planner_fault),
/// or the process is stopping (ramp to rest, then the final frames).
struct ProcessSignals {
  bool planner_fault = false;
  bool shutdown = false;
};

/// The controller's inputs from the link's latest values: keeps the last
/// valid state (a stale one is the supervisor's to judge) and the status.
/// E-stop: the link's latch (fw::BaseLink, its estop_reset policy) is the
/// authority; the supervisor leaves its e-stop once the link has cleared the
/// latch and the base reports no active e-stop (docs/firmware_protocol.md
/// section 5, "E-stop recovery").
class LinkInputs {
 public:
  /// `state_new`: `s` is a new sample (from the state box or the link).
  control::LoopInputs read(bool state_new, const fw::RobotState& s, const fw::LinkStatus& status,
                           const control::PathSegment* segment,
                           ProcessSignals process = {}) noexcept;

 private:
  control::RobotState state_{};
  bool have_state_ = false;
};

/// The planner heartbeat of a tick: running; degraded in e-stop or while a
/// planner fault stops the robot (the base keeps accepting the ramp's
/// commands); `start` is when the controller started (uptime).
fw::PlannerHeartbeat tick_heartbeat(core::Time now, core::Time start, const control::TickOutput& out,
                                    bool planner_fault) noexcept;

/// One controller tick's frames (the velocity command and the planner
/// heartbeat, on PlannerTx's schedule). Returns the number written.
std::size_t tick_frames(fw::PlannerTx& tx, core::Time now, core::Time start,
                        const control::TickOutput& out,
                        std::span<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> frames,
                        bool planner_fault = false) noexcept;

/// The controller's last frames at an orderly stop, sent once the robot is at
/// rest: a zero command and the "stopping" heartbeat (stop_request set;
/// state fault after a planner fault, else running). Returns the number written.
std::size_t final_frames(fw::PlannerTx& tx, core::Time now, core::Time start, bool planner_fault,
                         std::span<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> frames) noexcept;

}  // namespace stage::app
