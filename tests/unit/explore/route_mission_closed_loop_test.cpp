// The route mission with the real controller in the loop (lockstep, simulated
// time, no threads or sockets): RouteMission -> PathSegment ->
// control::ControllerLoop (NMPC + supervisor) -> a kinematic plant that
// applies each body-frame command for one 20 ms tick. A winding route of more
// waypoints than one 64-waypoint segment must be followed to the goal with
// small cross-track error, the controller reloading every new window
// without a single stop by its supervisor (stale segment or otherwise).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "stage/control/controller_loop.hpp"
#include "stage/explore/route_mission.hpp"

namespace stage::explore {
namespace {

double distance_to_polyline(const Eigen::Vector3d& p, const std::vector<Eigen::Vector3d>& pts) {
  double best = 1e300;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const Eigen::Vector3d a = pts[i], ab = pts[i + 1] - pts[i];
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (a + t * ab - p).norm());
  }
  return best;
}

TEST(RouteMissionClosedLoop, LeggedRobotFollowsAWindingRouteOfTwoHundredWaypointsThroughTheController) {
  // 200 waypoints 0.3 m apart on a seeded, gently winding line (60 m).
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> turn(-0.12, 0.12);
  std::vector<Eigen::Vector3d> pts{Eigen::Vector3d::Zero()};  // the robot's start, then the route
  Route route;
  double heading = 0.0;
  Eigen::Vector3d p(0.5, 0.0, 0.0);
  for (int i = 0; i < 200; ++i) {
    pts.push_back(p);
    route.waypoints.push_back(RouteWaypoint{p, false, 0.0});
    heading += turn(rng);
    p += 0.3 * Eigen::Vector3d(std::cos(heading), std::sin(heading), 0.0);
  }
  RouteMissionOptions options;  // defaults: window 32, tolerance 0.3 m, re-stamp 200 ms
  options.planar = true;
  RouteMission mission(route, options);

  control::ControlConfig cc;  // legged, 50 Hz, cruise 0.8 m/s, 2 s stale-segment timeout
  control::ControllerLoop loop(cc);
  control::PathSegment segment{};
  bool have_segment = false;
  control::RobotState state{};
  core::Time now{std::chrono::seconds(100)};
  const core::Duration tick = cc.period();
  double max_cross_track_m = 0.0;
  int stops = 0;
  std::uint32_t last_id = 0;
  int new_ids = 0;
  double t_s = 0.0;
  for (; t_s < 150.0 && mission.state() != MissionState::kComplete; t_s += core::to_seconds(tick)) {
    if (mission.update(now, Eigen::Vector3d(state.x_m, state.y_m, state.z_m), segment)) {
      have_segment = true;
      if (segment.id != last_id) ++new_ids;
      last_id = segment.id;
      ASSERT_LE(segment.count, control::PathSegment::kMaxWaypoints);
    }
    control::LoopInputs in;
    in.has_state = true;
    state.stamp = now;
    in.state = state;
    in.segment = have_segment ? &segment : nullptr;
    in.base.link_ok = true;
    in.base.heartbeat_stamp = now;
    const control::TickOutput out = loop.tick(now, in);
    if (out.mode == control::SupervisorMode::kStopping || out.mode == control::SupervisorMode::kStopped) ++stops;
    const double dt = core::to_seconds(tick);
    const double c = std::cos(state.yaw_rad), s = std::sin(state.yaw_rad);
    state.x_m += (c * out.command.vx_mps - s * out.command.vy_mps) * dt;
    state.y_m += (s * out.command.vx_mps + c * out.command.vy_mps) * dt;
    state.yaw_rad += out.command.yaw_rate_radps * dt;
    {
      const double d = distance_to_polyline(Eigen::Vector3d(state.x_m, state.y_m, 0.0), pts);
      max_cross_track_m = std::max(max_cross_track_m, d);
    }
    now += tick;
  }
  RecordProperty("max_cross_track_mm", static_cast<int>(std::lround(max_cross_track_m * 1000)));
  RecordProperty("duration_ms", static_cast<int>(std::lround(t_s * 1000)));
  ASSERT_EQ(mission.state(), MissionState::kComplete) << "reached " << mission.waypoints_reached() << " of 200";
  EXPECT_EQ(mission.waypoints_reached(), 200u);
  EXPECT_EQ(stops, 0);
  EXPECT_LT(max_cross_track_m, 0.25);
  EXPECT_GE(new_ids, 100);  // the window moved on waypoint by waypoint
  EXPECT_EQ(loop.counters().solver_failures, 0u);
  EXPECT_EQ(loop.counters().segments_rejected, 0u);
  // At the controller's cruise speed, not faster: every new window starts on
  // the leg the robot is on, so the reference never starts ahead of it.
  const double mean_speed_mps = (mission.length_m() + 0.5) / t_s;
  EXPECT_LT(mean_speed_mps, cc.path.cruise_speed_mps * 1.03);
  EXPECT_GT(mean_speed_mps, cc.path.cruise_speed_mps * 0.85);
}

}  // namespace
}  // namespace stage::explore
