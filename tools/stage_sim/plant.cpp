// The simulated site of a stage_sim run (see plant.hpp).
#include "plant.hpp"

#include <cmath>
#include <stdexcept>

#include "stage/velodyne/calibration.hpp"

namespace stage::sim_tool {

namespace {

sim::Pose mount_from(const app::PoseOptions& m) {
  const Eigen::Isometry3d t = m.to_isometry();
  sim::Pose p;
  p.position_m = t.translation();
  p.orientation = Eigen::Quaterniond(t.rotation());
  return p;
}

}  // namespace

Site load_site(const Scenario& scenario) {
  Site site = [&] {
    if (!scenario.generate) return Site{sim::World::load(scenario.world_file), {}, false, {}, {}};
    sim::GeneratedWorld g = sim::generate_world(scenario.generator);
    return Site{std::move(g.world), std::move(g.layout), true, {}, {}};
  }();
  if (scenario.start) {
    site.start = *scenario.start;
  } else if (site.world.meta().has_start) {
    site.start = site.world.meta().start;
  } else {
    throw std::runtime_error(scenario.path +
                             ": the world has no start pose (sidecar); give a start: section");
  }
  if (!scenario.explore) {
    site.route = build_route(scenario.route, scenario.robot, site.start,
                             site.has_layout ? &site.layout : nullptr);
  }
  return site;
}

Plant::Plant(const Scenario& scenario, Site site, std::uint64_t seed, core::Time start,
             fw::CanTransport& base_transport)
    : site_(std::move(site)), last_(start) {
  mount_ = mount_from(scenario.planner.planner->sensor_mount);
  depth_mount_ = mount_from(scenario.depth_mount);
  sim::World& world = site_.world;

  sim::RobotState initial;
  initial.position_m = site_.start.position_m;
  initial.yaw_rad = site_.start.yaw_rad;
  if (scenario.robot == RobotKind::kLegged) {
    legged_ = std::make_unique<sim::LeggedRobot>(scenario.legged, initial, start, world);
  } else {
    initial.position_m.z() += scenario.route.auto_height_m;
    aerial_ = std::make_unique<sim::AerialRobot>(scenario.aerial, initial, start);
  }
  scene_ = std::make_unique<sim::SceneTimeline>(scenario.scene.events, world.meta(), start);

  sim::LidarSimOptions lo = scenario.lidar;
  lo.seed = seed * 1000003ULL + lo.seed;
  lidar_ = std::make_unique<sim::Vlp16Simulator>(
      world, velodyne::Calibration::from_options(scenario.planner.lidar->decoder), lo, start);
  if (scenario.depth_enabled) {
    sim::DepthSimOptions d = scenario.depth;
    d.seed = seed * 7919ULL + d.seed;
    depth_ = std::make_unique<sim::DepthCameraSimulator>(world, d, start);
  }
  sim::BaseFirmwareSimOptions bo = scenario.base;
  bo.kind = scenario.robot == RobotKind::kAerial ? fw::BaseKind::kAerial : fw::BaseKind::kLegged;
  bo.drift_seed = seed * 104729ULL + bo.drift_seed;
  base_ = std::make_unique<sim::BaseFirmwareNode>(bo, start, base_transport);

  prev_sensor_ = sensor_pose();
  prev_time_ = start;
  const sim::RobotState t = truth();
  trajectory_.push_back(t.position_m);
  last_traj_point_ = t.position_m;
}

Plant::~Plant() = default;

const sim::RobotBase& Plant::robot() const noexcept {
  if (legged_) return *legged_;
  return *aerial_;
}

sim::RobotState Plant::truth() const noexcept { return robot().state(); }

sim::Pose Plant::sensor_pose() const noexcept { return sim::compose(robot().pose(), mount_); }

void Plant::step(core::Time now) {
  prev_sensor_ = sensor_pose();
  prev_time_ = last_;
  const Eigen::Vector3d before = truth().position_m;
  const sim::VelocityCommand cmd = base_->applied_command(now);
  sim::MoveStatus st = sim::MoveStatus::kOk;
  if (legged_) {
    st = legged_->update(now, cmd, site_.world);
  } else {
    st = aerial_->update(now, cmd, site_.world);
  }
  if (st == sim::MoveStatus::kBlocked) ++blocked_moves_;
  const Eigen::Vector3d after = truth().position_m;
  distance_m_ += (after - before).norm();
  if ((after - last_traj_point_).norm() >= 0.1) {
    trajectory_.push_back(after);
    last_traj_point_ = after;
  }
  scene_->update(now, after, site_.world);
  (void)base_->step(now, truth());
  last_ = now;
}

std::size_t Plant::lidar_packets(core::Time now, std::span<sim::SimPacket> out) noexcept {
  const sim::LinearPoseSource poses(prev_time_, prev_sensor_, last_, sensor_pose());
  return lidar_->next_packets(now, poses, out);
}

bool Plant::depth_frame_due(core::Time now) const noexcept {
  return depth_ && depth_->next_frame_due() <= now;
}

bool Plant::render_depth(core::Time now, std::span<std::uint16_t> out) {
  if (!depth_) return false;
  return depth_->render(now, sim::compose(robot().pose(), depth_mount_), out);
}

}  // namespace stage::sim_tool
