// The simulated site of one stage_sim run (docs/simulator.md "stage_sim"):
// the ground-truth world with its scene timeline, the robot model, the
// VLP-16 and depth simulators, and the base firmware simulator's core. Both
// modes step it the same way on their clock (lockstep: simulated; hil: the
// monotonic clock):
//   1. the base applies the planner's last velocity command (or stops),
//   2. the robot moves (collisions recorded),
//   3. due scene changes fire,
//   4. the lidar emits the packets due, each firing placed on the robot's
//      path over the step,
//   5. the base reports the state (truth + drift), heartbeat, e-stop.
// What carries packets and frames to the planner differs per mode and is not
// here. Not real-time (the simulator side of the harness).
#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <span>
#include <vector>

#include "route_builder.hpp"
#include "scenario.hpp"
#include "stage/fw/can_transport.hpp"
#include "stage/sim/base_firmware_sim.hpp"
#include "stage/sim/depth_sim.hpp"
#include "stage/sim/generator.hpp"
#include "stage/sim/lidar_sim.hpp"
#include "stage/sim/robot.hpp"
#include "stage/sim/scene.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim_tool {

/// The ground truth of a run, built once: the world (generated or loaded),
/// its layout (generated worlds), the start pose and the route.
struct Site {
  sim::World world;
  sim::Layout layout;
  bool has_layout = false;
  sim::StartPose start{};
  Route route{};
};

/// Generates or loads the scenario's world and builds its route. Throws.
Site load_site(const Scenario& scenario);

class Plant {
 public:
  /// Takes the site, puts the robot at its start and builds the simulators;
  /// the base firmware simulator speaks over `base_transport` (the in-process
  /// bus in lockstep, the UDP tunnel in hil), which must outlive the plant.
  /// `seed` seeds sensor noise and drift. Throws.
  Plant(const Scenario& scenario, Site site, std::uint64_t seed, core::Time start,
        fw::CanTransport& base_transport);
  ~Plant();

  /// Steps 1-3 and 5 up to `now`: the robot moves with the command the base
  /// applies, scene changes fire, the base firmware node reads the planner's
  /// frames and sends the frames due now.
  void step(core::Time now);

  /// Step 4: the lidar packets due up to `now` (the robot's pose over the last
  /// step, interpolated per firing). Returns how many were written to `out`.
  std::size_t lidar_packets(core::Time now, std::span<sim::SimPacket> out) noexcept;

  /// A depth frame is due at `now`: renders it into `out` (size width*height).
  bool depth_frame_due(core::Time now) const noexcept;
  bool render_depth(core::Time now, std::span<std::uint16_t> out);

  sim::World& world() noexcept { return site_.world; }
  const sim::World& world() const noexcept { return site_.world; }
  const sim::Layout* layout() const noexcept { return site_.has_layout ? &site_.layout : nullptr; }
  const sim::RobotBase& robot() const noexcept;
  sim::RobotState truth() const noexcept;
  sim::BaseFirmwareSim& base() noexcept { return base_->sim(); }
  const sim::SceneTimeline& scene() const noexcept { return *scene_; }
  const sim::Vlp16Simulator& lidar() const noexcept { return *lidar_; }
  const sim::DepthCameraSimulator* depth() const noexcept { return depth_.get(); }
  const Route& route() const noexcept { return site_.route; }
  /// Path length the robot travelled (ground truth) [m].
  double distance_m() const noexcept { return distance_m_; }
  const std::vector<Eigen::Vector3d>& trajectory() const noexcept { return trajectory_; }
  /// Lidar pose in the world at the last step.
  sim::Pose sensor_pose() const noexcept;
  const sim::Pose& mount() const noexcept { return mount_; }
  sim::StartPose start_pose() const noexcept { return site_.start; }
  std::size_t blocked_moves() const noexcept { return blocked_moves_; }

 private:
  Site site_;
  sim::Pose mount_{};        ///< lidar on the base (the planner profile's sensor_mount)
  sim::Pose depth_mount_{};  ///< depth camera on the base (scenario depth.mount)
  std::unique_ptr<sim::LeggedRobot> legged_;
  std::unique_ptr<sim::AerialRobot> aerial_;
  std::unique_ptr<sim::SceneTimeline> scene_;
  std::unique_ptr<sim::Vlp16Simulator> lidar_;
  std::unique_ptr<sim::DepthCameraSimulator> depth_;
  std::unique_ptr<sim::BaseFirmwareNode> base_;
  core::Time last_{};
  sim::Pose prev_sensor_{};
  core::Time prev_time_{};
  double distance_m_ = 0.0;
  std::vector<Eigen::Vector3d> trajectory_;
  Eigen::Vector3d last_traj_point_ = Eigen::Vector3d::Zero();
  std::size_t blocked_moves_ = 0;
};

}  // namespace stage::sim_tool
