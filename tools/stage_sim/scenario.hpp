// stage_sim scenario files (docs/simulator.md "Scenarios"): which world, which robot, which route, the
// sensor and base simulators' options, the scene timeline and the run limits.
// The planner side (map, planner, control, firmware) is NOT configured here:
// it comes from the stage_planner profile the scenario names
// (`scenario.planner_config`, e.g. config/sim/planner.yaml), so that lockstep
// and hil runs use exactly what stage_planner would run.
// Loading is strict (stage::core::config): unknown keys and bad values are
// reported all at once with the file and key path. Not real-time safe.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "stage/app/app_config.hpp"
#include "stage/core/time.hpp"
#include "stage/sim/base_firmware_sim.hpp"
#include "stage/sim/depth_sim.hpp"
#include "stage/sim/generator.hpp"
#include "stage/sim/lidar_sim.hpp"
#include "stage/sim/robot.hpp"
#include "stage/sim/scene.hpp"

namespace stage::sim_tool {

enum class RobotKind : std::uint8_t { kLegged, kAerial };

/// `route:` — explicit waypoints, or a tour of the generated world's
/// centreline graph (`auto`), planned on the ground truth like an operator
/// who knows the site.
struct RouteSpec {
  std::vector<Eigen::Vector3d> waypoints_m;  ///< explicit: [[x, y, z], ...]
  bool automatic = false;
  double auto_length_m = 100.0;     ///< auto: length of the tour [m]
  double auto_spacing_m = 2.0;      ///< auto: waypoint spacing along passages [m]
  double auto_height_m = 1.2;       ///< auto, aerial: flight height above the floor [m]
  double goal_tolerance_m = 0.8;    ///< the sim's "route done" check [m]
};

struct Scenario {
  std::string path;        ///< the file it came from
  std::string name;
  RobotKind robot = RobotKind::kLegged;
  std::string planner_config;  ///< resolved path of the stage_planner profile
  app::AppConfig planner;      ///< that profile, loaded and validated
  std::uint64_t seed = 1;
  core::Duration time_limit = core::from_seconds(120.0);

  // World: generated, or a .bt file (resolved path).
  bool generate = true;
  sim::GeneratorOptions generator{};
  std::string world_file;
  std::optional<sim::StartPose> start{};  ///< default: the world's start pose

  RouteSpec route{};
  /// No `route:` section: the robot explores (the explore mission).
  bool explore = false;
  sim::LidarSimOptions lidar{};
  bool depth_enabled = false;
  sim::DepthSimOptions depth{};
  std::string depth_host = "127.0.0.1";
  std::uint16_t depth_port = 9750;  ///< docs/depth.md: the depth link's default
  /// The camera on the robot base (x forward, y left, z up; pitch > 0 looks down).
  app::PoseOptions depth_mount{.x_m = 0.3, .z_m = 0.45, .pitch_deg = 20.0};
  /// lockstep: the class image of the first frame classified at or after
  /// each of these sim times [s] is written as class_image_<t>s.png.
  std::vector<double> class_images_at_s;
  sim::LeggedOptions legged{};
  sim::AerialOptions aerial{};
  sim::BaseFirmwareSimOptions base{};
  sim::SceneOptions scene{};

  core::Duration step = core::from_ms(5);             ///< plant step
  core::Duration series_period = core::from_seconds(1.0);
  core::Duration progress_period = core::from_seconds(2.0);
  /// hil: how often stage_planner checkpoints its map (the sim reads it for
  /// the explored-volume series).
  core::Duration hil_checkpoint_period = core::from_seconds(5.0);
};

std::string_view to_string(RobotKind kind) noexcept;

/// The simulated camera is the robot's camera: with depth.enabled, the
/// profile's depth.camera (intrinsics), depth.link.port and the
/// traversability mount are the scenario's (load_scenario applies them to
/// `planner`; docs/simulator.md "Depth and terrain"). The same as
/// stage_planner --set arguments, for hil.
std::vector<std::string> planner_depth_overrides(const Scenario& s);

/// Loads and validates the scenario and the planner profile it names.
/// Relative paths in the file are relative to the file's folder. Throws
/// core::config::ConfigError (every problem) or std::runtime_error.
Scenario load_scenario(const std::string& path);

}  // namespace stage::sim_tool
