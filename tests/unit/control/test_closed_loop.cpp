// Closed loop: the controller loop (NMPC + supervisor) drives a first-order
// velocity-response plant (tau = 0.2 s) of each robot type along a curved
// path, within a stated cross-track error, at a stated speed, within limits.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>

#include "closed_loop_sim.hpp"

namespace stage::control {
namespace {

using testing::FakePlant;

struct LoopResult {
  double max_cross_track_m = 0.0;
  double mean_speed_mps = 0.0;   ///< plant speed averaged over the middle 60 % of the run
  double final_distance_m = 0.0;
  bool completed = false;
  double time_s = 0.0;
  int tracking_ticks = 0;
};

// One tick's inputs: the plant's state and the segment, both stamped now
// (the planner keeps confirming the segment), a live base link.
LoopInputs tick_inputs(Time now, FakePlant& plant, PathSegment& seg) {
  seg.stamp = now;
  plant.state.stamp = now;
  LoopInputs in;
  in.has_state = true;
  in.state = plant.state;
  in.segment = &seg;
  in.base.link_ok = true;
  in.base.heartbeat_stamp = now;
  return in;
}

LoopResult run_closed_loop(const ControlConfig& cfg, const PathSegment& seg, double max_time_s) {
  auto loop = std::make_unique<ControllerLoop>(cfg);
  FakePlant plant;
  plant.tau_s = 0.2;
  const bool planar = cfg.robot_type == RobotType::kLegged;
  Time now = stage::core::time_from_ns(5'000'000'000);
  const double dt = stage::core::to_seconds(cfg.period());
  LoopResult r;
  VelocityCommand prev{};
  const auto& l = cfg.limits;
  const int max_ticks = static_cast<int>(max_time_s / dt);
  std::vector<double> speeds;
  speeds.reserve(static_cast<std::size_t>(max_ticks));
  for (int i = 0; i < max_ticks; ++i) {
    PathSegment s = seg;
    const TickOutput out = loop->tick(now, tick_inputs(now, plant, s));
    const VelocityCommand& c = out.command;
    EXPECT_LE(std::abs(c.vx_mps), l.v_max_mps + 1e-12);
    EXPECT_LE(std::abs(c.vy_mps), l.v_max_mps + 1e-12);
    EXPECT_LE(std::abs(c.vz_mps), l.vz_max_mps + 1e-12);
    EXPECT_LE(std::abs(c.yaw_rate_radps), l.yaw_rate_max_radps + 1e-12);
    EXPECT_LE(std::abs(c.vx_mps - prev.vx_mps), l.a_max_mps2 * dt + 1e-9);
    EXPECT_LE(std::abs(c.yaw_rate_radps - prev.yaw_rate_radps), l.yaw_acc_max_radps2 * dt + 1e-9);
    EXPECT_NE(out.mode, SupervisorMode::kStopping) << to_string(out.reason);
    if (planar) {
      EXPECT_EQ(c.vz_mps, 0.0);
    }
    prev = c;
    if (out.mode == SupervisorMode::kTracking) ++r.tracking_ticks;
    r.max_cross_track_m = std::max(
        r.max_cross_track_m, testing::distance_to_polyline(seg, plant.state.x_m, plant.state.y_m, plant.state.z_m, planar));
    speeds.push_back(plant.speed());
    plant.advance(c, dt, 20);
    now += cfg.period();
    if (out.segment_complete && plant.speed() < 1e-3) {
      r.completed = true;
      r.time_s = (i + 1) * dt;
      break;
    }
  }
  const Waypoint& end = seg.waypoints[seg.count - 1];
  r.final_distance_m = std::sqrt(std::pow(plant.state.x_m - end.x_m, 2) + std::pow(plant.state.y_m - end.y_m, 2) +
                                 (planar ? 0.0 : std::pow(plant.state.z_m - end.z_m, 2)));
  const std::size_t a = speeds.size() / 5, b = speeds.size() * 4 / 5;
  double sum = 0.0;
  for (std::size_t i = a; i < b; ++i) sum += speeds[i];
  r.mean_speed_mps = b > a ? sum / static_cast<double>(b - a) : 0.0;
  EXPECT_EQ(loop->counters().solver_failures, 0U);
  return r;
}

// Legged: S-curve of two 2 m radius arcs at 0.8 m/s: cross-track < 0.15 m.
TEST(ClosedLoop, LeggedFollowsSCurveWithinCrossTrackBound) {
  ControlConfig cfg;
  cfg.robot_type = RobotType::kLegged;
  cfg.path.cruise_speed_mps = 0.8;
  cfg.limits.v_max_mps = 1.0;
  const PathSegment seg = testing::s_curve(2.0, 0.2, 1);
  const LoopResult r = run_closed_loop(cfg, seg, 40.0);
  EXPECT_TRUE(r.completed);
  EXPECT_LT(r.max_cross_track_m, 0.15);
  EXPECT_GT(r.mean_speed_mps, 0.7);
  EXPECT_LT(r.final_distance_m, cfg.path.goal_tolerance_m + 0.05);
  RecordProperty("max_cross_track_m", std::to_string(r.max_cross_track_m));
  RecordProperty("mean_speed_mps", std::to_string(r.mean_speed_mps));
  std::printf("legged: max cross-track %.3f m, mean speed %.2f m/s, done in %.1f s, end error %.3f m\n",
              r.max_cross_track_m, r.mean_speed_mps, r.time_s, r.final_distance_m);
}

// Aerial: one turn of a 3 m radius helix rising 2 m at 1.5 m/s: cross-track < 0.15 m.
TEST(ClosedLoop, AerialFollowsHelixWithinCrossTrackBound) {
  ControlConfig cfg;
  cfg.robot_type = RobotType::kAerial;
  cfg.path.cruise_speed_mps = 1.5;
  cfg.path.a_lat_max_mps2 = 1.0;
  cfg.path.a_dec_mps2 = 0.8;
  cfg.limits.v_max_mps = 2.0;
  cfg.limits.vz_max_mps = 1.0;
  cfg.limits.a_max_mps2 = 2.0;
  cfg.supervisor.decel_mps2 = 2.0;
  const PathSegment seg = testing::helix(3.0, 2.0, 48, 1);
  const LoopResult r = run_closed_loop(cfg, seg, 40.0);
  EXPECT_TRUE(r.completed);
  EXPECT_LT(r.max_cross_track_m, 0.15);
  EXPECT_GT(r.mean_speed_mps, 1.35);
  EXPECT_LT(r.final_distance_m, cfg.path.goal_tolerance_m + 0.05);
  std::printf("aerial: max cross-track %.3f m, mean speed %.2f m/s, done in %.1f s, end error %.3f m\n",
              r.max_cross_track_m, r.mean_speed_mps, r.time_s, r.final_distance_m);
}


// A new segment that starts behind the robot (the planner turned back while
// the robot walked at speed, as local exploration does in a room): the robot
// walking north at cruise speed gets a path back south along the same line.
// The base brakes along its way (the reversal brake) and comes back along
// that line while it turns round, within the S-curve's cross-track bound; it
// does not sweep its body sideways through the turn (the heading reference
// turns no faster than the base can while it keeps its track). Both paths
// lie on x = 0: the plant's |x| is its distance from where it was cleared to
// go. Without the two, the body swept 0.36 m sideways here; with the brake
// alone 0.18 m.
TEST(ClosedLoop, LeggedReversalBrakesAlongThePathInsteadOfSweepingSideways) {
  ControlConfig cfg;
  cfg.robot_type = RobotType::kLegged;
  cfg.path.cruise_speed_mps = 0.8;
  auto loop = std::make_unique<ControllerLoop>(cfg);
  FakePlant plant;
  plant.state.yaw_rad = std::numbers::pi / 2;  // facing north, along the first path
  const auto line = [](double y0, double y1, std::uint32_t id) {
    PathSegment seg;
    seg.id = id;
    const int n = 21;
    for (int i = 0; i < n; ++i) seg.waypoints[seg.count++] = Waypoint{0.0, y0 + (y1 - y0) * i / (n - 1), 0.0, 0.0, false};
    return seg;
  };
  PathSegment seg = line(0.0, 8.0, 1);
  Time now = stage::core::time_from_ns(5'000'000'000);
  const double dt = stage::core::to_seconds(cfg.period());
  bool reversed = false;
  double reversed_at_s = 0.0;
  double max_sideways_m = 0.0;
  double min_y_after = 1e9;
  double t = 0.0;
  for (int i = 0; i < static_cast<int>(20.0 / dt); ++i, t += dt) {
    if (!reversed && plant.state.y_m > 2.5) {
      ASSERT_GT(plant.speed(), 0.7);  // at cruise speed when the planner turns back
      seg = line(plant.state.y_m, plant.state.y_m - 4.0, 2);
      reversed = true;
      reversed_at_s = t;
    }
    const TickOutput out = loop->tick(now, tick_inputs(now, plant, seg));
    EXPECT_NE(out.mode, SupervisorMode::kStopping) << to_string(out.reason);
    plant.advance(out.command, dt, 20);
    now += cfg.period();
    if (reversed) {
      max_sideways_m = std::max(max_sideways_m, std::abs(plant.state.x_m));
      min_y_after = std::min(min_y_after, plant.state.y_m);
      if (out.segment_complete && plant.speed() < 1e-3) break;
    }
  }
  ASSERT_TRUE(reversed);
  EXPECT_LT(max_sideways_m, 0.15);
  EXPECT_EQ(loop->counters().reversal_brakes, 1U);
  // It went back south, to the new path's end.
  EXPECT_LT(min_y_after, seg.waypoints[seg.count - 1].y_m + cfg.path.goal_tolerance_m + 0.05);
  EXPECT_EQ(loop->counters().solver_failures, 0U);
  std::printf("legged reversal: at most %.3f m sideways, back in %.1f s\n", max_sideways_m, t - reversed_at_s);
}

}  // namespace
}  // namespace stage::control
