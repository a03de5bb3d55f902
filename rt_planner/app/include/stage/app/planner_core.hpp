// The planner core of DESIGN.md section 2 that stage_planner's planner
// thread (PlannerComponent) and stage_sim lockstep both drive, so that a
// lockstep run tests the code that runs on the robot (as PX4's SITL runs the
// vehicle's modules; docs/local_exploration.md, "One planner core").
// Pure: time is passed in, no thread, socket or clock; the caller owns the
// scan queue, the boxes and the logging.
//
//   offer_sweep(scan, history, now, may_wait)   a finished VLP-16 sweep:
//       deskewed with the base pose history and integrated into the world
//       model (integrate_sweep, link_io.hpp), frontiers updated (STAGE steps
//       1-2); kWait while the history does not cover it yet;
//   plan(now, base state, controller feedback, terrain, segment)   one
//       pass of the mission (every planner pass, scan or not): returns true
//       when `segment` was written for the controller.
//
// Missions (planner.mission.type): `explore` (rt_planner/explore
// LocalExplorer, STAGE local exploration, docs/local_exploration.md) and
// `route` (RouteMission, docs/mission.md). While the controller holds the
// robot (e-stop, stopping, stopped) the route mission's progress clock is
// held and the explore mission does not count the segment as done.
//
// Real-time properties: offer_sweep as the world model (OctoMap allocates
// tree nodes when M_L is flushed into M_G, docs/world_model.md); plan() is
// noexcept; allocation-free for the route mission, the explore mission
// allocates inside nanoflann's kd-tree build only.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Geometry>

#include "stage/app/controller_component.hpp"
#include "stage/app/link_io.hpp"
#include "stage/app/planner_options.hpp"
#include "stage/control/types.hpp"
#include "stage/core/latency_histogram.hpp"
#include "stage/core/time.hpp"
#include "stage/explore/local_explorer.hpp"
#include "stage/explore/route.hpp"
#include "stage/explore/route_mission.hpp"
#include "stage/fw/base_link.hpp"
#include "stage/map/map_config.hpp"
#include "stage/map/pose_history.hpp"
#include "stage/map/world_model.hpp"
#include "stage/traversability/grid.hpp"
#include "stage/velodyne/scan.hpp"

namespace stage::app {

class PlannerCore {
 public:
  struct Counters {
    std::uint64_t scans_integrated = 0;
    std::uint64_t scans_refused = 0;   ///< the world model refused the scan
    std::uint64_t scans_no_pose = 0;   ///< the pose history did not cover the sweep
    std::uint64_t scans_held = 0;      ///< sweeps held for a newer base pose (then placed or not)
    std::uint64_t points_dropped = 0;  ///< beyond the conversion buffer
    std::uint64_t mission_no_state = 0;  ///< mission passes skipped: no fresh robot state
    std::uint64_t segments_written = 0;  ///< segments (new or re-stamped) written to the controller
  };

  /// Builds the world model and, with options.mission and a route, the
  /// mission. `max_points_per_scan`: the conversion buffer. Throws
  /// std::invalid_argument (options, route). Allocates.
  /// `body`: the robot type and height (the explore mission's sampling).
  PlannerCore(const PlannerOptions& options, const map::MapConfig& map_config,
              std::optional<explore::Route> route, std::size_t max_points_per_scan,
              const explore::RobotBody& body = {});

  /// A finished sweep. kWait: offer the same sweep again later (the history
  /// does not cover it yet and may_wait). `history` may be null with
  /// pose_source fixed.
  SweepOutcome offer_sweep(const velodyne::Scan& scan, const map::PoseHistory* history, core::Time now,
                           bool may_wait) noexcept;

  /// One mission pass at `now`: the base's latest state (a state older than
  /// planner.max_state_age is not used), the controller's latest feedback
  /// (null: none yet), the traversability grid (null: none). True when
  /// `segment` was written. No-op (false) without a mission.
  bool plan(core::Time now, const fw::RobotState& state, const ControllerFeedback* feedback,
            const traversability::TraversabilityGrid* terrain, control::PathSegment& segment) noexcept;

  /// The base's battery charge [%] for the explore mission's return-home
  /// reserve (NaN: unknown). No-op without an explore mission.
  void set_battery_pct(double pct) noexcept {
    if (explorer_) explorer_->set_battery_pct(pct);
  }

  map::WorldModel& world() noexcept { return *world_; }
  const map::WorldModel& world() const noexcept { return *world_; }
  /// The route mission; null without one.
  const explore::RouteMission* mission() const noexcept { return mission_.get(); }
  explore::RouteMission* mission() noexcept { return mission_.get(); }
  /// The explore mission; null without one.
  const explore::LocalExplorer* explorer() const noexcept { return explorer_.get(); }
  /// The mission's state (kIdle without a mission).
  explore::MissionState mission_state() const noexcept;
  const Counters& counters() const noexcept { return counters_; }
  const PlannerOptions& options() const noexcept { return options_; }
  /// Wall time of each integrated sweep (offer_sweep: conversion, deskew,
  /// map update, frontiers), reported beside the mission iterations'.
  const core::LatencyHistogram& integration_latency() const noexcept { return integration_latency_; }

 private:
  bool plan_explore(core::Time now, const fw::RobotState& state, const ControllerFeedback* feedback,
                    const traversability::TraversabilityGrid* terrain, control::PathSegment& segment) noexcept;

  PlannerOptions options_;
  std::unique_ptr<map::WorldModel> world_;
  std::vector<map::PointXYZT> points_;
  Eigen::Isometry3d fixed_pose_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d mount_ = Eigen::Isometry3d::Identity();
  std::unique_ptr<explore::RouteMission> mission_;
  std::unique_ptr<explore::LocalExplorer> explorer_;
  bool new_sweep_ = false;  ///< a sweep was integrated since the last plan()
  bool waiting_ = false;  ///< the offered sweep was already counted in scans_held
  Counters counters_{};
  core::LatencyHistogram integration_latency_;
};

}  // namespace stage::app
