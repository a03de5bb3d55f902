// Options of the planner thread (`planner:` section): where the robot's pose
// comes from, the lidar's mounting, map checkpoints, the mission
// (`planner.mission`, docs/mission.md). See planner_component.hpp.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Geometry>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/explore/local_explorer.hpp"
#include "stage/explore/route_mission.hpp"
#include "stage/map/pose_history.hpp"

namespace stage::app {

/// A rigid transform given in a config file: translation [m], roll/pitch/yaw [deg].
struct PoseOptions {
  double x_m = 0.0;
  double y_m = 0.0;
  double z_m = 0.0;
  double roll_deg = 0.0;
  double pitch_deg = 0.0;
  double yaw_deg = 0.0;
  Eigen::Isometry3d to_isometry() const;
};

enum class PoseSource : std::uint8_t { kFirmware, kFixed };

/// The mission modes of rt_planner/explore: `explore` (STAGE local
/// exploration, docs/local_exploration.md) and `route` (a known route,
/// docs/mission.md; tests and --route).
enum class MissionType : std::uint8_t { kRoute, kExplore };

/// `planner.mission` section: {type: explore} or {type: route, route_file:
/// PATH, <route mission options>} (docs/mission.md).
struct MissionOptions {
  MissionType type = MissionType::kRoute;
  /// Route file (docs/mission.md); a relative path is relative to the
  /// config file's directory (load_app_config resolves it). May be empty in
  /// the file when the route comes from --route (stage_planner refuses to
  /// run a mission without one).
  std::string route_file{};
  /// goal_tolerance_m, pass_radius_m, window_waypoints, restamp_period_ms,
  /// stall_timeout_s; `planar` is set from robot.type.
  explore::RouteMissionOptions options{};
};

/// `planner:` section.
struct PlannerOptions {
  PoseSource pose_source = PoseSource::kFirmware;
  /// kFixed: the sensor's pose in the world frame.
  PoseOptions fixed_pose{};
  /// kFirmware: the lidar in the base frame (x forward, y left, z up).
  PoseOptions sensor_mount{.z_m = 0.5};
  /// kFirmware: a state older than this at the scan's end is not used [ms].
  /// A sweep whose end is after the newest base pose is held until the pose
  /// history covers it, at most this long past its end (docs/world_model.md,
  /// "Pose history and deskew").
  core::Duration max_state_age = core::from_ms(200);
  /// kFirmware: the base poses every sweep is deskewed with
  /// (`planner.pose_history`: capacity, max_gap_ms).
  map::PoseHistoryConfig pose_history{};
  /// Map checkpoint file; empty = no checkpoints.
  std::string checkpoint_path{};
  core::Duration checkpoint_period = core::from_seconds(60.0);
  /// Load checkpoint_path at start when it exists (a restarted service
  /// resumes the mission's map).
  bool resume_from_checkpoint = true;
  /// How often the thread looks for a finished scan (and runs the mission
  /// update when none came) [ms].
  core::Duration scan_poll = core::from_ms(5);
  /// Present: the planner thread runs this mission (`planner.mission`).
  std::optional<MissionOptions> mission{};
  /// `planner.explore`: the explore mission's cadence and steps
  /// (docs/local_exploration.md).
  explore::ExploreMissionOptions explore{};
};

void read_config(core::config::Node& node, PoseOptions& out);
void read_config(core::config::Node& node, map::PoseHistoryConfig& out);
void read_config(core::config::Node& node, MissionOptions& out);
void read_config(core::config::Node& node, PlannerOptions& out);

std::string_view to_string(MissionType type) noexcept;

}  // namespace stage::app
