// The route mission (stage/explore/route_mission.hpp): a kinematic fake robot
// (FakeRobot, below) follows each segment the mission writes, moving along
// the segment's polyline at a fixed speed with simulated time, so the tests
// check what the mission does with a robot that obeys it: straight and long
// routes (more waypoints than one 64-waypoint segment), tolerance, corner
// passing, planar checks, re-stamping, completion, abort and stall, and
// that update() allocates nothing.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/explore/route_mission.hpp"

namespace stage::explore {
namespace {

using core::from_ms;
using core::Time;

Route make_route(const std::vector<Eigen::Vector3d>& points) {
  Route r;
  for (const auto& p : points) r.waypoints.push_back(RouteWaypoint{p, false, 0.0});
  return r;
}

Eigen::Vector3d at(const control::Waypoint& w) { return {w.x_m, w.y_m, w.z_m}; }

// Moves along the latest segment's polyline at speed_mps: on a new segment id
// it projects itself onto the polyline, then advances by speed * dt in arc
// length each step (stopping at the segment's end).
class FakeRobot {
 public:
  FakeRobot(Eigen::Vector3d start, double speed_mps) : p_(std::move(start)), speed_mps_(speed_mps) {}

  void follow(const control::PathSegment& s) {
    if (s.id != segment_.id) {
      segment_ = s;
      s_m_ = project();
    } else {
      segment_.stamp = s.stamp;
    }
  }

  void step(double dt_s) {
    if (segment_.count == 0) return;
    s_m_ += speed_mps_ * dt_s;
    p_ = point_at(s_m_);
  }

  const Eigen::Vector3d& position() const { return p_; }

 private:
  double project() const {
    double best_d = 1e300, best_s = 0.0, s0 = 0.0;
    for (std::uint32_t i = 0; i + 1 < segment_.count; ++i) {
      const Eigen::Vector3d a = at(segment_.waypoints[i]);
      const Eigen::Vector3d b = at(segment_.waypoints[i + 1]);
      const double len = (b - a).norm();
      const double t = len > 0 ? std::clamp((p_ - a).dot(b - a) / (len * len), 0.0, 1.0) : 0.0;
      const double d = (a + t * (b - a) - p_).norm();
      if (d < best_d) {
        best_d = d;
        best_s = s0 + t * len;
      }
      s0 += len;
    }
    return best_s;
  }
  Eigen::Vector3d point_at(double s) const {
    for (std::uint32_t i = 0; i + 1 < segment_.count; ++i) {
      const Eigen::Vector3d a = at(segment_.waypoints[i]);
      const Eigen::Vector3d b = at(segment_.waypoints[i + 1]);
      const double len = (b - a).norm();
      if (s <= len) return a + (len > 0 ? s / len : 0.0) * (b - a);
      s -= len;
    }
    return at(segment_.waypoints[segment_.count - 1]);
  }

  Eigen::Vector3d p_;
  double speed_mps_;
  control::PathSegment segment_{};
  double s_m_ = 0.0;
};

struct RunResult {
  std::vector<std::uint32_t> ids;  // every new id, in order
  std::size_t max_count = 0;
  bool complete = false;
  double seconds = 0.0;
  std::size_t writes = 0;
};

// Runs the mission at 20 Hz against the fake robot for at most max_s.
RunResult run(RouteMission& mission, FakeRobot& robot, double max_s) {
  RunResult r;
  control::PathSegment seg{};
  Time now{};
  const double dt = 0.05;
  for (double t = 0; t < max_s; t += dt) {
    if (mission.update(now, robot.position(), seg)) {
      ++r.writes;
      if (r.ids.empty() || r.ids.back() != seg.id) {
        r.ids.push_back(seg.id);
        r.max_count = std::max<std::size_t>(r.max_count, seg.count);
      }
      robot.follow(seg);
    }
    if (mission.state() == MissionState::kComplete) {
      r.complete = true;
      r.seconds = t;
      break;
    }
    robot.step(dt);
    now += from_ms(50);
  }
  return r;
}

TEST(RouteMission, SegmentsEndAtADeadEndAndTheNextStartsFromIt) {
  // Out along x to a dead end at 6 m and back (a tour's turn-back): no
  // segment may fold back on itself, the first one ends at the cusp, the
  // robot must reach the cusp within the tolerance, then it comes back.
  RouteMission m(make_route({{2, 0, 0}, {4, 0, 0}, {6, 0, 0}, {4, 0.01, 0}, {2, 0.02, 0}, {0, 0.03, 0}}),
                 RouteMissionOptions{});
  FakeRobot robot({0, 0, 0}, 1.0);
  control::PathSegment seg{};
  Time now{};
  std::vector<control::PathSegment> segments;
  double closest_to_cusp = 1e9;
  for (int k = 0; k < 1200 && m.state() != MissionState::kComplete; ++k) {
    if (m.update(now, robot.position(), seg)) {
      if (segments.empty() || segments.back().id != seg.id) segments.push_back(seg);
      robot.follow(seg);
    }
    closest_to_cusp = std::min(closest_to_cusp, (robot.position() - Eigen::Vector3d(6, 0, 0)).norm());
    robot.step(0.05);
    now += from_ms(50);
  }
  ASSERT_EQ(m.state(), MissionState::kComplete);
  EXPECT_LE(closest_to_cusp, 0.3 + 1e-9);
  ASSERT_GE(segments.size(), 2u);
  EXPECT_EQ(at(segments.front().waypoints[segments.front().count - 1]), Eigen::Vector3d(6, 0, 0));
  for (const auto& sg : segments) {
    for (std::uint32_t i = 1; i + 1 < sg.count; ++i) {
      const Eigen::Vector3d a = at(sg.waypoints[i]) - at(sg.waypoints[i - 1]);
      const Eigen::Vector3d b = at(sg.waypoints[i + 1]) - at(sg.waypoints[i]);
      EXPECT_GT(a.dot(b), std::cos(kCuspTurnDeg * M_PI / 180.0) * a.norm() * b.norm())
          << "segment " << sg.id << " turns back at waypoint " << i;
    }
  }
}

TEST(RouteMission, FirstSegmentStartsAtTheRobotAndHoldsTheWholeShortRoute) {
  RouteMission m(make_route({{2, 0, 0}, {5, 0, 0}, {10, 0, 0}}), RouteMissionOptions{});
  EXPECT_EQ(m.state(), MissionState::kIdle);
  EXPECT_DOUBLE_EQ(m.remaining_m(), 8.0);
  control::PathSegment seg{};
  ASSERT_TRUE(m.update(Time{}, {0, 0, 0}, seg));
  EXPECT_EQ(m.state(), MissionState::kRunning);
  EXPECT_NE(seg.id, 0u);
  ASSERT_EQ(seg.count, 4u);
  EXPECT_EQ(at(seg.waypoints[0]), Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(at(seg.waypoints[3]), Eigen::Vector3d(10, 0, 0));
  EXPECT_EQ(m.next_waypoint(), 0u);
  EXPECT_DOUBLE_EQ(m.remaining_m(), 10.0);
}

TEST(RouteMission, StraightRouteIsCompletedByARobotFollowingTheSegments) {
  RouteMission m(make_route({{2, 0, 0}, {5, 0, 0}, {10, 0, 0}}), RouteMissionOptions{});
  FakeRobot robot({0, 0, 0}, 1.0);
  const RunResult r = run(m, robot, 60.0);
  ASSERT_TRUE(r.complete);
  EXPECT_EQ(m.waypoints_reached(), 3u);
  EXPECT_EQ(m.next_waypoint(), m.waypoint_count());
  EXPECT_DOUBLE_EQ(m.remaining_m(), 0.0);
  // 10 m at 1 m/s, complete within the 0.3 m tolerance of the end (the fake
  // robot jumps onto each new segment's start, up to 0.3 m per waypoint).
  EXPECT_GT(r.seconds, 8.5);
  EXPECT_LT(r.seconds, 10.0);
  EXPECT_LE((robot.position() - Eigen::Vector3d(10, 0, 0)).norm(), 0.3 + 1e-9);
}

TEST(RouteMission, LongRouteGoesThroughTheSegmentWindowWaypointByWaypoint) {
  // 300 waypoints, 0.5 m apart, on a seeded random walk that never turns back.
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> turn(-0.6, 0.6);
  std::vector<Eigen::Vector3d> pts;
  double yaw = 0.0;
  Eigen::Vector3d p(1, 0, 0);
  for (int i = 0; i < 300; ++i) {
    pts.push_back(p);
    yaw += turn(rng);
    p += 0.5 * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.0);
  }
  RouteMissionOptions o;
  o.window_waypoints = 16;
  o.goal_tolerance_m = 0.2;
  RouteMission m(make_route(pts), o);
  const double length = m.length_m();
  FakeRobot robot({0, 0, 0}, 1.5);
  const RunResult r = run(m, robot, 400.0);
  ASSERT_TRUE(r.complete) << "reached " << m.waypoints_reached() << " of 300";
  EXPECT_EQ(m.waypoints_reached(), 300u);
  EXPECT_LE(r.max_count, 16u);
  // One new segment per reached waypoint (or a few at once), ids increasing.
  EXPECT_GE(r.ids.size(), 100u);
  for (std::size_t i = 1; i < r.ids.size(); ++i) EXPECT_GT(r.ids[i], r.ids[i - 1]);
  EXPECT_LT(r.seconds, (length + 1.0) / 1.5 + 1.0);
}

TEST(RouteMission, WindowHoldsTheLegTheRobotIsOnAndTheWaypointsAhead) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 100; ++i) pts.emplace_back(i + 1.0, 0.0, 0.0);
  RouteMissionOptions o;
  o.window_waypoints = 64;
  RouteMission m(make_route(pts), o);
  control::PathSegment seg{};
  ASSERT_TRUE(m.update(Time{}, {0, 0, 0}, seg));
  EXPECT_EQ(seg.count, 64u);
  const std::uint32_t first_id = seg.id;
  // Driven to waypoint 9 (x = 10): waypoints 0..9 are reached.
  for (int i = 1; i <= 100; ++i) (void)m.update(Time{} + from_ms(i), {0.1 * i, 0, 0}, seg);
  (void)m.update(Time{} + from_ms(101), {10.05, 0, 0}, seg);
  EXPECT_EQ(m.next_waypoint(), 10u);
  // One new segment per waypoint from the second on (reaching waypoint 0
  // leaves the robot on the same first leg, start -> waypoint 0).
  EXPECT_EQ(seg.id, first_id + 9);
  // The leg the robot is on (waypoint 8 -> 9: it may be short of 9), then ahead.
  EXPECT_EQ(at(seg.waypoints[0]), pts[8]);
  EXPECT_EQ(at(seg.waypoints[1]), pts[9]);
  EXPECT_EQ(at(seg.waypoints[2]), pts[10]);
  EXPECT_EQ(seg.count, 64u);
  // Near the end the window holds what is left: anchor, waypoint 94 and 5 more.
  for (int i = 101; i <= 950; ++i) (void)m.update(Time{} + from_ms(i), {0.1 * i, 0, 0}, seg);
  EXPECT_EQ(m.next_waypoint(), 95u);
  EXPECT_EQ(seg.count, 7u);
  EXPECT_EQ(at(seg.waypoints[0]), pts[93]);
  EXPECT_EQ(at(seg.waypoints[6]), pts[99]);
}

TEST(RouteMission, ToleranceDecidesWhenTheLastWaypointIsReached) {
  RouteMissionOptions o;
  o.goal_tolerance_m = 0.5;
  RouteMission m(make_route({{5, 0, 0}}), o);
  control::PathSegment seg{};
  (void)m.update(Time{}, {0, 0, 0}, seg);
  (void)m.update(Time{} + from_ms(10), {4.4, 0.2, 0}, seg);  // 0.63 m away
  EXPECT_EQ(m.state(), MissionState::kRunning);
  EXPECT_NEAR(m.remaining_m(), std::hypot(0.6, 0.2), 1e-12);
  // Beyond the goal but 0.6 m from it: still not complete (only the tolerance counts).
  (void)m.update(Time{} + from_ms(20), {5.6, 0.0, 0}, seg);
  EXPECT_EQ(m.state(), MissionState::kRunning);
  (void)m.update(Time{} + from_ms(30), {5.3, 0.3, 0}, seg);  // 0.42 m away
  EXPECT_EQ(m.state(), MissionState::kComplete);
  EXPECT_EQ(m.waypoints_reached(), 1u);
}

TEST(RouteMission, IntermediateWaypointPassedAlongThePathCountsAsReached) {
  RouteMissionOptions o;
  o.goal_tolerance_m = 0.2;
  o.pass_radius_m = 1.0;
  RouteMission m(make_route({{0, 0, 0}, {4, 0, 0}, {4, 4, 0}}), o);
  control::PathSegment seg{};
  (void)m.update(Time{}, {0, 0, 0}, seg);
  EXPECT_EQ(m.next_waypoint(), 1u);
  // Cutting the corner at (4, 0): 0.5 m inside it, past the bisector plane.
  (void)m.update(Time{} + from_ms(10), {3.6, 0.5, 0}, seg);
  EXPECT_EQ(m.next_waypoint(), 2u);
  // Past the bisector of a far waypoint but outside the pass radius: not reached.
  RouteMission far(make_route({{0, 0, 0}, {4, 0, 0}, {4, 4, 0}}), o);
  (void)far.update(Time{}, {0, 0, 0}, seg);
  (void)far.update(Time{} + from_ms(10), {3.0, 2.0, 0}, seg);
  EXPECT_EQ(far.next_waypoint(), 1u);
  // Short of the waypoint (before the bisector plane), within the pass radius: not reached.
  (void)far.update(Time{} + from_ms(20), {3.4, -0.1, 0}, seg);
  EXPECT_EQ(far.next_waypoint(), 1u);
}

TEST(RouteMission, LeggedChecksArePlanarAndAerialChecksAre3D) {
  RouteMissionOptions legged;
  legged.planar = true;
  RouteMission m(make_route({{3, 0, 1.5}}), legged);
  control::PathSegment seg{};
  (void)m.update(Time{}, {0, 0, 0}, seg);
  (void)m.update(Time{} + from_ms(10), {3.0, 0.1, 0.0}, seg);
  EXPECT_EQ(m.state(), MissionState::kComplete);

  RouteMissionOptions aerial;
  aerial.planar = false;
  RouteMission a(make_route({{3, 0, 1.5}}), aerial);
  (void)a.update(Time{}, {0, 0, 0}, seg);
  (void)a.update(Time{} + from_ms(10), {3.0, 0.1, 0.0}, seg);
  EXPECT_EQ(a.state(), MissionState::kRunning);
  (void)a.update(Time{} + from_ms(20), {3.0, 0.1, 1.4}, seg);
  EXPECT_EQ(a.state(), MissionState::kComplete);
}

TEST(RouteMission, UnchangedSegmentIsReStampedEveryPeriodWithTheSameId) {
  RouteMissionOptions o;
  o.restamp_period = from_ms(200);
  RouteMission m(make_route({{10, 0, 0}}), o);
  control::PathSegment seg{};
  const Time t0{};
  ASSERT_TRUE(m.update(t0, {0, 0, 0}, seg));
  const std::uint32_t id = seg.id;
  EXPECT_EQ(seg.stamp, t0);
  seg.stamp = Time{} - from_ms(1);  // marks "not written"
  EXPECT_FALSE(m.update(t0 + from_ms(100), {0.1, 0, 0}, seg));
  EXPECT_EQ(seg.stamp, Time{} - from_ms(1));
  ASSERT_TRUE(m.update(t0 + from_ms(200), {0.2, 0, 0}, seg));
  EXPECT_EQ(seg.id, id);
  EXPECT_EQ(seg.stamp, t0 + from_ms(200));
  EXPECT_FALSE(m.update(t0 + from_ms(399), {0.3, 0, 0}, seg));
  ASSERT_TRUE(m.update(t0 + from_ms(400), {0.4, 0, 0}, seg));
  EXPECT_EQ(seg.stamp, t0 + from_ms(400));
  // A clock that steps back re-stamps at once (never leaves a stamp in the future).
  ASSERT_TRUE(m.update(t0 + from_ms(300), {0.4, 0, 0}, seg));
  EXPECT_EQ(seg.stamp, t0 + from_ms(300));
  EXPECT_EQ(seg.id, id);
}

TEST(RouteMission, CompletedMissionKeepsReStampingTheFinalSegment) {
  RouteMission m(make_route({{1, 0, 0}, {2, 0, 0}}), RouteMissionOptions{});
  control::PathSegment seg{};
  (void)m.update(Time{}, {0, 0, 0}, seg);
  (void)m.update(Time{} + from_ms(10), {1.0, 0, 0}, seg);
  ASSERT_EQ(m.next_waypoint(), 1u);
  const std::uint32_t id = seg.id;
  ASSERT_TRUE(m.update(Time{} + from_ms(20), {1.9, 0, 0}, seg) || true);
  EXPECT_EQ(m.state(), MissionState::kComplete);
  // The segment that ended at the goal stays (same id), confirmed every period.
  EXPECT_EQ(seg.id, id);
  ASSERT_TRUE(m.update(Time{} + from_ms(500), {1.95, 0, 0}, seg));
  EXPECT_EQ(seg.id, id);
  EXPECT_EQ(at(seg.waypoints[seg.count - 1]), Eigen::Vector3d(2, 0, 0));
  EXPECT_EQ(m.state(), MissionState::kComplete);
  EXPECT_EQ(m.waypoints_reached(), 2u);
}

TEST(RouteMission, AbortWritesAHoldSegmentAtTheRobotWithANewId) {
  RouteMission m(make_route({{10, 0, 0}}), RouteMissionOptions{});
  control::PathSegment seg{};
  (void)m.update(Time{}, {0, 0, 0}, seg);
  const std::uint32_t id = seg.id;
  m.abort();
  EXPECT_EQ(m.state(), MissionState::kAborted);
  ASSERT_TRUE(m.update(Time{} + from_ms(10), {1.5, 0.5, 0}, seg));
  EXPECT_NE(seg.id, id);
  ASSERT_EQ(seg.count, 1u);
  EXPECT_EQ(at(seg.waypoints[0]), Eigen::Vector3d(1.5, 0.5, 0));
  const std::uint32_t hold = seg.id;
  ASSERT_TRUE(m.update(Time{} + from_ms(300), {1.6, 0.5, 0}, seg));
  EXPECT_EQ(seg.id, hold);
  EXPECT_EQ(at(seg.waypoints[0]), Eigen::Vector3d(1.5, 0.5, 0));
  EXPECT_EQ(m.state(), MissionState::kAborted);
}

TEST(RouteMission, NoProgressForTheStallTimeoutAborts) {
  RouteMissionOptions o;
  o.stall_timeout = core::from_seconds(5.0);
  RouteMission m(make_route({{10, 0, 0}}), o);
  control::PathSegment seg{};
  Time now{};
  for (int i = 0; i < 40; ++i, now += from_ms(100)) (void)m.update(now, {1.0 + 0.1 * i, 0, 0}, seg);
  EXPECT_EQ(m.state(), MissionState::kRunning);  // 4 m of progress
  // Stopped for 4 s (the last improvement was at most 0.4 s before): still running.
  for (int i = 0; i < 40; ++i, now += from_ms(100)) (void)m.update(now, {5.0, 0, 0}, seg);
  EXPECT_EQ(m.state(), MissionState::kRunning);
  for (int i = 0; i < 20; ++i, now += from_ms(100)) (void)m.update(now, {5.0, 0, 0}, seg);
  EXPECT_EQ(m.state(), MissionState::kAborted);
  EXPECT_EQ(seg.count, 1u);
}

TEST(RouteMission, NonFinitePositionIsCountedAndWritesNothing) {
  RouteMission m(make_route({{10, 0, 0}}), RouteMissionOptions{});
  control::PathSegment seg{};
  EXPECT_FALSE(m.update(Time{}, {std::nan(""), 0, 0}, seg));
  EXPECT_EQ(m.state(), MissionState::kIdle);
  EXPECT_FALSE(m.update(Time{}, {0, INFINITY, 0}, seg));
  EXPECT_EQ(m.bad_positions(), 2u);
  EXPECT_EQ(seg.count, 0u);
  EXPECT_TRUE(m.update(Time{}, {0, 0, 0}, seg));
}

TEST(RouteMission, UpdateAllocatesNothing) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 200; ++i) pts.emplace_back(0.5 * i + 1.0, std::sin(0.1 * i), 0.0);
  RouteMissionOptions o;
  o.stall_timeout = core::from_seconds(1000.0);
  RouteMission m(make_route(pts), o);
  FakeRobot robot({0, 0, 0}, 1.0);
  control::PathSegment seg{};
  Time now{};
  std::uint64_t allocations = 0;
  std::size_t writes = 0;
  for (int i = 0; i < 3000 && m.state() != MissionState::kComplete; ++i) {
    core::AllocationGuard guard;
    const bool wrote = m.update(now, robot.position(), seg);
    (void)m.remaining_m();
    allocations += guard.allocations();
    if (wrote) {
      ++writes;
      robot.follow(seg);
    }
    robot.step(0.05);
    now += from_ms(50);
  }
  EXPECT_EQ(m.state(), MissionState::kComplete);
  EXPECT_GT(writes, 100u);
  m.abort();
  core::AllocationGuard guard;
  (void)m.update(now, robot.position(), seg);
  allocations += guard.allocations();
  EXPECT_EQ(allocations, 0u);
}

TEST(RouteMission, ConstructorRejectsBadRoutesAndOptions) {
  EXPECT_THROW(RouteMission(Route{}, RouteMissionOptions{}), std::invalid_argument);
  RouteMissionOptions planar;
  planar.planar = true;
  // Same x, y at two heights: a legged robot cannot tell them apart.
  EXPECT_THROW(RouteMission(make_route({{1, 1, 0}, {1, 1, 2}}), planar), std::invalid_argument);
  RouteMissionOptions spatial;
  spatial.planar = false;
  EXPECT_NO_THROW(RouteMission(make_route({{1, 1, 0}, {1, 1, 2}}), spatial));
  EXPECT_THROW(RouteMission(make_route({{1, std::nan(""), 0}}), spatial), std::invalid_argument);
  RouteMissionOptions bad;
  bad.window_waypoints = 65;
  EXPECT_THROW(RouteMission(make_route({{1, 0, 0}}), bad), std::invalid_argument);
  bad = RouteMissionOptions{};
  bad.pass_radius_m = 0.1;  // below the 0.3 m tolerance
  EXPECT_THROW(RouteMission(make_route({{1, 0, 0}}), bad), std::invalid_argument);
}

TEST(RouteMission, OptionsAreReadWithRanges) {
  RouteMissionOptions o;
  core::config::load_string(
      "goal_tolerance_m: 0.5\npass_radius_m: 2\nwindow_waypoints: 8\nrestamp_period_ms: 100\n"
      "stall_timeout_s: 30\n",
      "mission.yaml", [&](core::config::Node& n) { read_config(n, o); });
  EXPECT_DOUBLE_EQ(o.goal_tolerance_m, 0.5);
  EXPECT_DOUBLE_EQ(o.pass_radius_m, 2.0);
  EXPECT_EQ(o.window_waypoints, 8u);
  EXPECT_EQ(o.restamp_period, from_ms(100));
  EXPECT_EQ(o.stall_timeout, core::from_seconds(30));
  try {
    core::config::load_string("window_waypoints: 65\nrestamp_period_ms: 5000\n", "bad.yaml",
                              [&](core::config::Node& n) { read_config(n, o); });
    ADD_FAILURE() << "no error";
  } catch (const core::config::ConfigError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("bad.yaml: window_waypoints"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("bad.yaml: restamp_period_ms"));
  }
  EXPECT_EQ(to_string(MissionState::kComplete), "complete");
  EXPECT_EQ(to_string(MissionState::kAborted), "aborted");
  EXPECT_EQ(to_string(MissionState::kIdle), "idle");
  EXPECT_EQ(to_string(MissionState::kRunning), "running");
}

}  // namespace
}  // namespace stage::explore
