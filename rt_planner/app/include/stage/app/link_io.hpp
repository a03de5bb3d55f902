// The conversions between the firmware link and the planner's cores that
// stage_planner's threads run, shared with stage_sim's lockstep mode (which
// runs the same cores in one thread): the base pose of a firmware state, a
// VLP-16 scan as the map's point type, the base pose history's writer, the
// placement of a sweep with that history (per-point deskew), the
// controller's inputs from the link, and one controller tick's frames. All functions are real-time safe
// (noexcept, no allocation).
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <cstddef>
#include <span>

#include "stage/control/controller_loop.hpp"
#include "stage/control/types.hpp"
#include "stage/core/time.hpp"
#include "stage/fw/base_link.hpp"
#include "stage/fw/planner_tx.hpp"
#include "stage/map/pose_history.hpp"
#include "stage/map/scan_view.hpp"
#include "stage/map/world_model.hpp"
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

/// The pose history's writer (docs/world_model.md, "Pose history and
/// deskew"): fw_rx's thread (FwRx frame hook) or lockstep's loop calls
/// observe() after each frame the link accepted; every newly completed state
/// with a valid pose goes into the history as base_pose(state) at its stamp
/// (bad poses and stamps going backwards are counted by the history).
class PoseFeed {
 public:
  explicit PoseFeed(map::PoseHistory& history) noexcept : history_(history) {}
  /// The link's owner thread. Real-time safe.
  void observe(const fw::BaseLink& link) noexcept;
  /// FwRx::FrameHook form of observe (context: the PoseFeed).
  static void hook(void* context, const fw::BaseLink& link) noexcept {
    static_cast<PoseFeed*>(context)->observe(link);
  }
  /// States not recorded because the base's localisation was invalid.
  std::uint64_t pose_invalid() const noexcept { return pose_invalid_.load(std::memory_order_relaxed); }

 private:
  map::PoseHistory& history_;
  std::uint64_t seen_ = 0;  // states_published already looked at
  std::atomic<std::uint64_t> pose_invalid_{0};
};

/// What became of a sweep offered to integrate_sweep.
enum class SweepOutcome : std::uint8_t {
  kIntegrated,
  kRefused,  ///< the world model refused it (e.g. out of the map bounds)
  kWait,     ///< its end is after the newest pose: offer it again later
  kNoPose,   ///< the history does not cover it (and will not)
};

/// The one placement of a sweep in stage_planner's planner thread and in
/// stage_sim lockstep (docs/world_model.md, "Pose history and deskew"):
/// every point deskewed with history(t) * T_base_sensor. A sweep whose end
/// is after the newest pose (or with no pose yet) is kWait while `may_wait`
/// and now - scan end <= max_wait, else kNoPose; so are sweeps before the
/// oldest pose or across a gap. Real-time safe.
SweepOutcome integrate_sweep(map::WorldModel& world, const map::ScanView& scan,
                             const map::PoseHistory& history, const Eigen::Isometry3d& T_base_sensor,
                             core::Time now, core::Duration max_wait, bool may_wait) noexcept;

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
