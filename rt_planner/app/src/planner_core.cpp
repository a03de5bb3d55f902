// The planner core: see stage/app/planner_core.hpp.
#include "stage/app/planner_core.hpp"

#include <chrono>
#include <stdexcept>
#include <utility>

namespace stage::app {

PlannerCore::PlannerCore(const PlannerOptions& options, const map::MapConfig& map_config,
                         std::optional<explore::Route> route, std::size_t max_points_per_scan,
                         const explore::RobotBody& body)
    : options_(options),
      world_(std::make_unique<map::WorldModel>(map_config)),
      points_(max_points_per_scan),
      fixed_pose_(options.fixed_pose.to_isometry()),
      mount_(options.sensor_mount.to_isometry()) {
  if (!options_.mission) return;
  if (options_.mission->type == MissionType::kRoute) {
    if (!route) throw std::invalid_argument("planner: planner.mission is set but no route was loaded");
    mission_ = std::make_unique<explore::RouteMission>(std::move(*route), options_.mission->options);
  } else {
    explorer_ = std::make_unique<explore::LocalExplorer>(options_.explore, body);
  }
}

explore::MissionState PlannerCore::mission_state() const noexcept {
  if (mission_) return mission_->state();
  if (explorer_) return explorer_->state();
  return explore::MissionState::kIdle;
}

SweepOutcome PlannerCore::offer_sweep(const velodyne::Scan& scan, const map::PoseHistory* history,
                                      core::Time now, bool may_wait) noexcept {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t n = to_map_points(scan, points_);
  const map::ScanView view{std::span<const map::PointXYZT>(points_.data(), n), scan.stamp_start,
                           scan.stamp_end};
  SweepOutcome o = SweepOutcome::kNoPose;
  if (options_.pose_source == PoseSource::kFixed) {
    o = world_->integrate(view, fixed_pose_).ok ? SweepOutcome::kIntegrated : SweepOutcome::kRefused;
  } else if (history != nullptr) {
    o = integrate_sweep(*world_, view, *history, mount_, now, options_.max_state_age, may_wait);
  }
  if (o == SweepOutcome::kWait) {
    if (!waiting_) ++counters_.scans_held;
    waiting_ = true;
    return o;
  }
  waiting_ = false;
  counters_.points_dropped += scan.points().size() - n;
  if (o == SweepOutcome::kIntegrated) {
    new_sweep_ = true;  // its rays: world_->last_rays()
    integration_latency_.record(
        std::chrono::duration_cast<core::Duration>(std::chrono::steady_clock::now() - t0));
  }
  switch (o) {
    case SweepOutcome::kIntegrated: ++counters_.scans_integrated; break;
    case SweepOutcome::kRefused: ++counters_.scans_refused; break;
    case SweepOutcome::kNoPose: ++counters_.scans_no_pose; break;
    case SweepOutcome::kWait: break;
  }
  return o;
}

bool PlannerCore::plan_explore(core::Time now, const fw::RobotState& s, const ControllerFeedback* feedback,
                               const traversability::TraversabilityGrid* terrain,
                               control::PathSegment& segment) noexcept {
  if (!s.valid || !s.pose_valid || now - s.stamp > options_.max_state_age) {
    ++counters_.mission_no_state;
    return false;
  }
  explore::RobotPose robot;
  robot.position = Eigen::Vector3d(s.x_m, s.y_m, s.z_m);
  robot.yaw_rad = s.yaw_rad;
  explore::ControllerView c;
  if (feedback != nullptr) {
    c.valid = true;
    c.segment_id = feedback->segment_id;
    c.progress_m = feedback->progress_m;
    c.segment_length_m = feedback->segment_length_m;
    c.segment_complete = feedback->segment_complete;
    const control::SupervisorMode m = feedback->mode;
    c.holding = m == control::SupervisorMode::kEstop || m == control::SupervisorMode::kStopping ||
                m == control::SupervisorMode::kStopped;
  }
  const std::span<const map::WorldRay> sweep =
      new_sweep_ ? world_->last_rays() : std::span<const map::WorldRay>{};
  new_sweep_ = false;
  if (!explorer_->update(now, robot, c, sweep, *world_, terrain, segment)) return false;
  ++counters_.segments_written;
  return true;
}

bool PlannerCore::plan(core::Time now, const fw::RobotState& s, const ControllerFeedback* feedback,
                       const traversability::TraversabilityGrid* terrain,
                       control::PathSegment& segment) noexcept {
  if (explorer_) return plan_explore(now, s, feedback, terrain, segment);
  if (!mission_) return false;
  if (feedback != nullptr) {
    // The controller holds the robot: no progress is expected (docs/mission.md,
    // "Stops and e-stops").
    const control::SupervisorMode m = feedback->mode;
    if (m == control::SupervisorMode::kEstop || m == control::SupervisorMode::kStopping ||
        m == control::SupervisorMode::kStopped) {
      mission_->hold_progress_clock(now);
    }
  }
  if (!s.valid || !s.pose_valid || now - s.stamp > options_.max_state_age) {
    ++counters_.mission_no_state;
    return false;
  }
  (void)terrain;
  if (!mission_->update(now, Eigen::Vector3d(s.x_m, s.y_m, s.z_m), segment)) return false;
  ++counters_.segments_written;
  return true;
}

}  // namespace stage::app
