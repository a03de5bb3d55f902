// The route mission: the first mode of the STAGE mission state machine
// (DESIGN.md section 2; docs/mission.md: until the STAGE planner is built,
// the mission is a waypoint route followed through the real controller). It turns a
// known Route into the controller's PathSegments (STAGE step 11,
// ExecutePathSegment): a window of at most `window_waypoints` (<= 64)
// waypoints holding the leg the robot is on (from the waypoint before the
// last one reached, or the robot's start position, to the last one reached)
// and the waypoints after it, slid forward past every waypoint the robot
// reaches, so routes of any length go through the 64-waypoint segment.
//
// A waypoint counts as reached when the robot is within goal_tolerance_m of
// it, or has passed it along the path: beyond the bisector plane of the
// waypoint's incoming and outgoing legs and within pass_radius_m (a robot
// that cuts a corner). The last waypoint counts only within the tolerance:
// then the mission is complete. Legged robots (options.planar) check x, y
// only.
//
// Segments: update() writes a segment with a new id when the window moves on
// and re-stamps the same segment every restamp_period (the controller's
// supervisor stops the robot when a segment is not confirmed within its
// segment_timeout_ms). After completion the final segment keeps being
// re-stamped (the controller finishes the approach and holds); after an abort
// a one-waypoint segment at the robot's position (new id) is written and
// re-stamped, so the controller brings the robot to rest there.
//
// States: idle (no update yet) -> running (first update with a finite
// position) -> complete | aborted (abort(), or no progress for
// stall_timeout_s when that is set).
//
// Real-time safety: update(), abort() and the accessors are noexcept,
// allocation-free and O(window) (planner thread); the constructor validates
// (throws std::invalid_argument) and allocates. Pure: time is passed in.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "stage/control/types.hpp"
#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/explore/route.hpp"

namespace stage::explore {

/// The states of the mission state machine (docs/mission.md; the explore
/// mission's in docs/global_planning.md, "Mission states"). The route
/// mission: idle, running, complete, aborted. The explore mission: idle,
/// exploring (local exploration, Algorithm 1), repositioning (a global
/// pathway to a frontier candidate, Algorithm 2), replanning (a blocked
/// segment: an alternative from O_ss or a new pathway on the updated G_G),
/// returning_home, complete (home reached), stopped (with a StopReason);
/// local_exhausted only with re-positioning off (the robot holds where local
/// exploration found nothing more).
enum class MissionState : std::uint8_t {
  kIdle,
  kRunning,
  kComplete,
  kAborted,
  kLocalExhausted,
  kExploring,
  kRepositioning,
  kReplanning,
  kReturningHome,
  kStopped,
};

/// Why an explore mission stopped (MissionState::kStopped).
enum class StopReason : std::uint8_t { kNone, kHomeUnreachable };
/// "none", "home_unreachable".
std::string_view to_string(StopReason reason) noexcept;

/// A route that turns by more than this at a waypoint turns back there (a
/// dead end of a tour): segments end at such a cusp, and the next one starts
/// from it, so that no segment folds back on itself (the controller projects
/// the robot onto the segment, which is ambiguous where two legs overlap).
inline constexpr double kCuspTurnDeg = 100.0;

/// "idle", "running", "complete", "aborted", "local_exhausted", "exploring",
/// "repositioning", "replanning", "returning_home", "stopped".
std::string_view to_string(MissionState state) noexcept;

/// Options of the route mission (`planner.mission` in the app's config).
struct RouteMissionOptions {
  /// A waypoint is reached within this distance [m]; also the goal tolerance.
  double goal_tolerance_m = 0.3;
  /// A waypoint the robot passed along the path (beyond its bisector plane)
  /// counts as reached within this distance [m]; >= goal_tolerance_m.
  double pass_radius_m = 1.0;
  /// Waypoints per segment, the window's anchor included (2..64).
  std::size_t window_waypoints = 32;
  /// The unchanged segment is re-stamped this often [ms]; keep it well under
  /// the supervisor's segment_timeout_ms (2000 by default).
  core::Duration restamp_period = core::from_ms(200);
  /// Abort when the remaining distance has not shrunk by goal_tolerance_m
  /// for this long [s]; 0 = never.
  core::Duration stall_timeout = core::Duration::zero();
  /// Distances in x, y only (legged robots, 2.5D). Not read from the file:
  /// the app sets it from robot.type.
  bool planar = true;
};

/// Reads goal_tolerance_m, pass_radius_m, window_waypoints,
/// restamp_period_ms, stall_timeout_s (ranges in docs/mission.md).
void read_config(core::config::Node& node, RouteMissionOptions& out);

/// Throws std::invalid_argument when programmatically built options are not
/// valid (the ranges of read_config).
void validate(const RouteMissionOptions& options);

class RouteMission {
 public:
  /// Validates the options and the route (at least one waypoint, finite,
  /// no two consecutive waypoints at the same place in the checked
  /// dimensions); throws std::invalid_argument.
  RouteMission(Route route, RouteMissionOptions options);

  /// One planner iteration at `now` with the robot's position [m] (map
  /// frame). Returns true when `segment` was written (a new id when the
  /// window moved on or the mission ended in an abort, the same id
  /// re-stamped otherwise); false leaves `segment` untouched (nothing due,
  /// or a non-finite position, which is counted). Real-time safe.
  bool update(core::Time now, const Eigen::Vector3d& robot_position_m,
              control::PathSegment& segment) noexcept;

  /// Ends a running (or idle) mission as aborted; the next update() writes
  /// the hold segment. Real-time safe.
  void abort() noexcept;

  /// The controller holds the robot (e-stop, lost link, a controlled stop):
  /// no progress is expected, so the stall clock (stall_timeout) restarts at
  /// `now`. Call every iteration while it holds. Real-time safe.
  void hold_progress_clock(core::Time now) noexcept { best_time_ = now; }

  MissionState state() const noexcept { return state_; }
  /// Index of the next waypoint to reach; waypoint_count() once complete.
  std::size_t next_waypoint() const noexcept { return next_; }
  std::size_t waypoints_reached() const noexcept { return next_; }
  std::size_t waypoint_count() const noexcept { return route_.waypoints.size(); }
  /// Distance left along the route from the last position given [m]: to the
  /// next waypoint, then along the remaining legs. The whole route before the
  /// first update; 0 once complete.
  double remaining_m() const noexcept;
  /// Route length [m] in the checked dimensions.
  double length_m() const noexcept { return suffix_m_.empty() ? 0.0 : suffix_m_.front(); }

  /// Id of the last segment written (0 before the first).
  std::uint32_t segment_id() const noexcept { return segment_.id; }
  /// update() calls refused for a non-finite position.
  std::uint64_t bad_positions() const noexcept { return bad_positions_; }
  /// Segments written with a new id.
  std::uint64_t segments_issued() const noexcept { return segments_issued_; }

  const Route& route() const noexcept { return route_; }
  const RouteMissionOptions& options() const noexcept { return options_; }

 private:
  Eigen::Vector3d checked(const Eigen::Vector3d& p) const noexcept;
  bool passed(std::size_t i, const Eigen::Vector3d& p) const noexcept;
  /// True when the route turns back at waypoint i (a dead end: the legs
  /// before and after it meet at more than kCuspTurnDeg).
  bool cusp(std::size_t i) const noexcept;
  void advance(const Eigen::Vector3d& p) noexcept;
  /// Index of the first route waypoint after the window's anchor.
  std::size_t window_first() const noexcept;
  /// Writes the window into segment_ with a new id; false when it is the
  /// window already written.
  bool build_window(core::Time now) noexcept;
  void build_hold(core::Time now, const Eigen::Vector3d& p) noexcept;

  Route route_;
  RouteMissionOptions options_;
  std::vector<Eigen::Vector3d> points_;  ///< waypoints in the checked dimensions
  std::vector<double> suffix_m_;         ///< route length from waypoint i to the end
  MissionState state_ = MissionState::kIdle;
  std::size_t next_ = 0;
  Eigen::Vector3d start_ = Eigen::Vector3d::Zero();    ///< robot position at the first update
  Eigen::Vector3d last_p_ = Eigen::Vector3d::Zero();   ///< last position given (checked dims)
  bool have_position_ = false;
  bool hold_pending_ = false;
  bool hold_written_ = false;
  std::size_t window_first_ = 0;  ///< window_first() of the segment written last
  std::size_t window_end_ = 0;    ///< one past the last route waypoint in that segment
  double best_remaining_m_ = 0.0;
  core::Time best_time_{};
  control::PathSegment segment_{};
  std::uint64_t bad_positions_ = 0;
  std::uint64_t segments_issued_ = 0;
};

}  // namespace stage::explore
