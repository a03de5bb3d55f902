// Robot models: first-order response to commands, floor following, step
// limit, and collision detection and recording.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "stage/sim/generator.hpp"
#include "stage/sim/robot.hpp"

namespace stage::sim {
namespace {

using core::Time;

World flat_floor() {
  World w(0.2);
  w.set_box(Box{Eigen::Vector3d(-10, -10, -0.4), Eigen::Vector3d(10, 10, 0.0)}, true);
  return w;
}

Time at_ms(double ms) { return Time{} + core::from_ms(ms); }

TEST(LeggedRobot, ReachesNinetyFivePercentOfTheCommandAfterThreeTau) {
  const World w = flat_floor();
  LeggedOptions o;
  o.tau_s = 0.2;
  o.max_accel_mps2 = 100.0;
  o.max_yaw_accel_rps2 = 100.0;
  LeggedRobot robot(o, RobotState{}, Time{}, w);
  const VelocityCommand cmd{0.5, 0.2, 0.0, 0.3};
  for (int i = 1; i <= 60; ++i) ASSERT_EQ(robot.update(at_ms(10.0 * i), cmd, w), MoveStatus::kOk);
  const RobotState& s = robot.state();
  EXPECT_NEAR(s.body_velocity_mps.x(), 0.5 * (1.0 - std::exp(-3.0)), 1e-6);
  EXPECT_GE(s.body_velocity_mps.x(), 0.95 * 0.5);
  EXPECT_GE(s.body_velocity_mps.y(), 0.95 * 0.2);
  EXPECT_GE(s.yaw_rate_rps, 0.95 * 0.3);
  EXPECT_LT(s.body_velocity_mps.x(), 0.5);
  EXPECT_NEAR(s.position_m.z(), 0.0, 1e-9);  // stays on the floor
  EXPECT_TRUE(robot.collisions().empty());
}

TEST(LeggedRobot, AccelerationLimitCapsTheResponse) {
  const World w = flat_floor();
  LeggedOptions o;
  o.tau_s = 0.01;
  o.max_accel_mps2 = 1.0;
  LeggedRobot robot(o, RobotState{}, Time{}, w);
  for (int i = 1; i <= 20; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{2.0, 0, 0, 0}, w);
  EXPECT_NEAR(robot.state().body_velocity_mps.x(), 0.2, 1e-9);
}

TEST(LeggedRobot, MovesInTheBodyFrame) {
  const World w = flat_floor();
  LeggedOptions o;
  o.tau_s = 0.001;
  o.max_accel_mps2 = 1000.0;
  RobotState start;
  start.yaw_rad = std::numbers::pi / 2.0;
  LeggedRobot robot(o, start, Time{}, w);
  for (int i = 1; i <= 100; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{1.0, 0, 0, 0}, w);
  EXPECT_NEAR(robot.state().position_m.x(), 0.0, 1e-6);
  EXPECT_NEAR(robot.state().position_m.y(), 1.0, 0.02);
}

TEST(LeggedRobot, ClimbsALowStepAndIsBlockedByAHighOne) {
  World w = flat_floor();
  w.set_box(Box{Eigen::Vector3d(1.0, -10, 0.0), Eigen::Vector3d(10, 10, 0.2)}, true);   // +0.2 m
  w.set_box(Box{Eigen::Vector3d(3.0, -10, 0.2), Eigen::Vector3d(10, 10, 0.6)}, true);   // +0.4 m
  LeggedOptions o;
  o.radius_m = 0.05;
  o.step_height_m = 0.25;
  o.tau_s = 0.05;
  LeggedRobot robot(o, RobotState{}, Time{}, w);
  MoveStatus last = MoveStatus::kOk;
  for (int i = 1; i <= 500; ++i) last = robot.update(at_ms(10.0 * i), VelocityCommand{1.0, 0, 0, 0}, w);
  EXPECT_EQ(last, MoveStatus::kBlocked);
  EXPECT_NEAR(robot.state().position_m.z(), 0.2, 1e-6);
  EXPECT_LT(robot.state().position_m.x(), 3.0);
  EXPECT_GT(robot.state().position_m.x(), 2.8);
  ASSERT_EQ(robot.collisions().size(), 1U);  // one record per contact
  EXPECT_EQ(robot.collisions()[0].kind, CollisionKind::kStep);
  EXPECT_GT(robot.collisions()[0].time, at_ms(2000.0));
  EXPECT_NEAR(robot.collisions()[0].position_m.x(), robot.state().position_m.x(), 0.05);
}

TEST(LeggedRobot, BodyCollisionWithAWallIsRecorded) {
  World w = flat_floor();
  w.set_box(Box{Eigen::Vector3d(-10, 2.0, 0.0), Eigen::Vector3d(10, 2.4, 2.0)}, true);
  LeggedOptions o;
  o.radius_m = 0.3;
  LeggedRobot robot(o, RobotState{}, Time{}, w);
  for (int i = 1; i <= 400; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{0, 1.0, 0, 0}, w);
  ASSERT_EQ(robot.collisions().size(), 1U);
  EXPECT_EQ(robot.collisions()[0].kind, CollisionKind::kBody);
  EXPECT_LT(robot.state().position_m.y(), 2.0 - 0.3 + 1e-6);
  EXPECT_GT(robot.state().position_m.y(), 1.4);
  // Backing off clears the contact; driving in again records a second one.
  for (int i = 401; i <= 500; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{0, -1.0, 0, 0}, w);
  for (int i = 501; i <= 800; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{0, 1.0, 0, 0}, w);
  EXPECT_EQ(robot.collisions().size(), 2U);
}

TEST(LeggedRobot, RefusesToWalkOffADrop) {
  World w(0.2);
  w.set_box(Box{Eigen::Vector3d(-5, -5, -0.4), Eigen::Vector3d(1.0, 5, 0.0)}, true);
  LeggedRobot robot(LeggedOptions{}, RobotState{}, Time{}, w);
  for (int i = 1; i <= 300; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{1.0, 0, 0, 0}, w);
  ASSERT_FALSE(robot.collisions().empty());
  EXPECT_EQ(robot.collisions()[0].kind, CollisionKind::kDrop);
  EXPECT_LT(robot.state().position_m.x(), 1.0);
}

TEST(LeggedRobot, NanCommandIsReplacedByZeroAndCounted) {
  const World w = flat_floor();
  LeggedRobot robot(LeggedOptions{}, RobotState{}, Time{}, w);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(robot.update(at_ms(10.0), VelocityCommand{nan, 0, 0, 0}, w), MoveStatus::kBadCommand);
  EXPECT_EQ(robot.bad_commands(), 1U);
  EXPECT_TRUE(robot.state().position_m.allFinite());
  EXPECT_EQ(robot.state().body_velocity_mps.x(), 0.0);
}

// A ramp rising along +x at `deg` from x = 0 (flat floor at z = 0 before
// it), 0.05 m voxels, a 0.3 m thick slab under the surface.
World ramp_world(double deg) {
  constexpr double kRes = 0.05;
  World w(kRes);
  const double slope = std::tan(deg * std::numbers::pi / 180.0);
  for (int ix = -40; ix < 120; ++ix) {
    const double cx = (ix + 0.5) * kRes;
    const double top = std::max(0.0, cx * slope);
    w.set_box(Box{Eigen::Vector3d(cx - 0.01, -2.0, top - 0.3), Eigen::Vector3d(cx + 0.01, 2.0, top)},
              true);
  }
  return w;
}

constexpr double kDeg = std::numbers::pi / 180.0;

TEST(LeggedRobot, IsLevelOnAFlatFloor) {
  const World w = flat_floor();
  LeggedRobot robot(LeggedOptions{}, RobotState{}, Time{}, w);
  for (int i = 1; i <= 50; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{0.5, 0.2, 0, 0.3}, w);
  EXPECT_NEAR(robot.state().roll_rad, 0.0, 1e-9);
  EXPECT_NEAR(robot.state().pitch_rad, 0.0, 1e-9);
}

TEST(LeggedRobot, PitchesTenDegreesNoseUpWalkingUpATenDegreeRamp) {
  const World w = ramp_world(10.0);
  LeggedOptions o;
  o.radius_m = 0.05;  // the body cylinder must not touch the ramp ahead
  RobotState start;
  start.position_m = Eigen::Vector3d(-1.0, 0.0, 0.0);
  LeggedRobot robot(o, start, Time{}, w);
  EXPECT_NEAR(robot.state().pitch_rad, 0.0, 1e-9);
  double sum = 0.0;
  int n = 0;
  for (int i = 1; i <= 800; ++i) {
    ASSERT_EQ(robot.update(at_ms(10.0 * i), VelocityCommand{0.5, 0, 0, 0}, w), MoveStatus::kOk) << i;
    const RobotState& s = robot.state();
    if (s.position_m.x() > 0.5 && s.position_m.x() < 4.5) {
      // Positive pitch is nose down (REP 103): up the ramp is negative.
      // Within 1.5 degrees: the 5 cm voxel steps of the ramp, averaged by
      // the attitude lag.
      EXPECT_NEAR(s.pitch_rad, -10.0 * kDeg, 1.5 * kDeg) << s.position_m.x();
      EXPECT_NEAR(s.roll_rad, 0.0, 0.5 * kDeg);
      sum += s.pitch_rad;
      ++n;
    }
  }
  ASSERT_GT(n, 100);
  EXPECT_NEAR(sum / n, -10.0 * kDeg, 0.5 * kDeg);
  // The base pose for the sensors carries the pitch: its x axis points up the ramp.
  const Eigen::Vector3d fwd = robot.pose().orientation * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(std::asin(fwd.z()), -robot.state().pitch_rad, 1e-9);
  EXPECT_GT(fwd.z(), 0.1);
}

TEST(LeggedRobot, RollsOnASideSlopeAndPitchesNoseDownFacingDownhill) {
  const World w = ramp_world(10.0);
  LeggedOptions o;
  o.radius_m = 0.05;
  RobotState start;
  start.position_m = Eigen::Vector3d(2.5, 0.0, 1.0);
  start.yaw_rad = 0.5 * std::numbers::pi;  // facing +y: the ramp rises to the right
  const LeggedRobot across(o, start, Time{}, w);
  // Standing still: one fit, no averaging; the voxel steps allow 2.5 degrees.
  EXPECT_NEAR(across.state().roll_rad, -10.0 * kDeg, 2.5 * kDeg);  // left side down
  EXPECT_NEAR(across.state().pitch_rad, 0.0, 0.5 * kDeg);
  start.yaw_rad = std::numbers::pi;  // facing down the ramp
  const LeggedRobot down(o, start, Time{}, w);
  EXPECT_NEAR(down.state().pitch_rad, 10.0 * kDeg, 2.5 * kDeg);
  EXPECT_NEAR(down.state().roll_rad, 0.0, 0.5 * kDeg);
}

TEST(LeggedRobot, TiltsOnAStepEdgeAndLevelsOnTop) {
  World w = flat_floor();
  w.set_box(Box{Eigen::Vector3d(1.0, -10, 0.0), Eigen::Vector3d(10, 10, 0.2)}, true);  // +0.2 m
  LeggedOptions o;
  o.radius_m = 0.05;
  o.step_height_m = 0.25;
  LeggedRobot robot(o, RobotState{}, Time{}, w);
  double min_pitch = 0.0;
  for (int i = 1; i <= 400; ++i) {
    robot.update(at_ms(10.0 * i), VelocityCommand{0.5, 0, 0, 0}, w);
    min_pitch = std::min(min_pitch, robot.state().pitch_rad);
  }
  EXPECT_GT(robot.state().position_m.x(), 1.5);
  EXPECT_LT(min_pitch, -5.0 * kDeg);  // nose up while the front feet are on the step
  EXPECT_NEAR(robot.state().pitch_rad, 0.0, 0.1 * kDeg);  // level again on top
}

TEST(AerialRobot, PitchesNoseDownAcceleratingForwardAndLevelsAtCruise) {
  const World w(0.2);  // empty: all free
  AerialRobot robot(AerialOptions{}, RobotState{}, Time{});
  double max_pitch = 0.0;
  for (int i = 1; i <= 50; ++i) {  // 0.5 s of acceleration towards 2 m/s
    robot.update(at_ms(10.0 * i), VelocityCommand{2.0, 0, 0, 0}, w);
    max_pitch = std::max(max_pitch, robot.state().pitch_rad);
  }
  // tau 0.3 s, limit 4 m/s^2: a ~ 4 m/s^2 at first, pitch up to atan(4 / g) ~ 22 deg.
  EXPECT_GT(max_pitch, 8.0 * kDeg);
  EXPECT_LT(max_pitch, std::atan(4.0 / 9.80665) + 1e-6);
  EXPECT_GT(robot.state().pitch_rad, 0.0);  // positive pitch: nose down (REP 103)
  EXPECT_NEAR(robot.state().roll_rad, 0.0, 1e-9);
  const Eigen::Vector3d fwd = robot.pose().orientation * Eigen::Vector3d::UnitX();
  EXPECT_LT(fwd.z(), 0.0);
  for (int i = 51; i <= 600; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{2.0, 0, 0, 0}, w);
  EXPECT_NEAR(robot.state().pitch_rad, 0.0, 0.2 * kDeg);  // cruising: level
  // Braking pitches the nose up.
  for (int i = 601; i <= 630; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{0.0, 0, 0, 0}, w);
  EXPECT_LT(robot.state().pitch_rad, -5.0 * kDeg);
}

TEST(AerialRobot, RollsIntoALeftwardAccelerationAndATurn) {
  const World w(0.2);
  AerialRobot robot(AerialOptions{}, RobotState{}, Time{});
  for (int i = 1; i <= 30; ++i) robot.update(at_ms(10.0 * i), VelocityCommand{0, 1.5, 0, 0}, w);
  EXPECT_LT(robot.state().roll_rad, -5.0 * kDeg);  // left side down
  EXPECT_NEAR(robot.state().pitch_rad, 0.0, 1e-9);
  // A steady left turn at speed: the centripetal acceleration points left.
  AerialRobot turning(AerialOptions{}, RobotState{}, Time{});
  for (int i = 1; i <= 800; ++i) turning.update(at_ms(10.0 * i), VelocityCommand{2.0, 0, 0, 0.5}, w);
  EXPECT_NEAR(turning.state().roll_rad, -std::atan(2.0 * 0.5 / 9.80665), 0.5 * kDeg);
}

TEST(LeggedRobot, WalksAlongTheFloorOfAGeneratedTunnel) {
  GeneratorOptions g;
  g.type = WorldType::kTunnelNetwork;
  g.seed = 13;
  g.length_m = 40.0;
  const World w = generate_world(g).world;
  RobotState start;
  start.position_m = w.meta().start.position_m;
  start.yaw_rad = w.meta().start.yaw_rad;
  LeggedRobot robot(LeggedOptions{}, start, Time{}, w);
  for (int i = 1; i <= 500; ++i) {
    ASSERT_EQ(robot.update(at_ms(10.0 * i), VelocityCommand{0.8, 0, 0, 0}, w), MoveStatus::kOk) << i;
  }
  EXPECT_GT((robot.state().position_m - start.position_m).head<2>().norm(), 3.0);
  EXPECT_TRUE(robot.collisions().empty());
  const auto floor = w.ground_height(robot.state().position_m.x(), robot.state().position_m.y(),
                                     robot.state().position_m.z() + 0.1, 0.5);
  ASSERT_TRUE(floor.has_value());
  EXPECT_NEAR(*floor, robot.state().position_m.z(), 1e-9);
}

TEST(RobotOptions, ReadFromYamlWithRanges) {
  LeggedOptions l;
  core::config::load_string("tau_s: 0.5\nstep_height_m: 0.3\nradius_m: 0.4\n", "legged.yaml",
                            [&](core::config::Node& n) { read_config(n, l); });
  EXPECT_DOUBLE_EQ(l.tau_s, 0.5);
  EXPECT_DOUBLE_EQ(l.step_height_m, 0.3);
  EXPECT_DOUBLE_EQ(l.radius_m, 0.4);
  AerialOptions a;
  EXPECT_THROW(core::config::load_string("tau_s: -1\n", "aerial.yaml",
                                         [&](core::config::Node& n) { read_config(n, a); }),
               core::config::ConfigError);
}

TEST(AerialRobot, FollowsA3dCommandAndCollidesWithTheCeiling) {
  World w(0.2);
  w.set_box(Box{Eigen::Vector3d(-5, -5, 3.0), Eigen::Vector3d(5, 5, 3.4)}, true);
  AerialOptions o;
  o.tau_s = 0.3;
  o.max_accel_mps2 = 100.0;
  AerialRobot robot(o, RobotState{}, Time{});
  const VelocityCommand cmd{0.4, -0.2, 0.5, 0.0};
  for (int i = 1; i <= 90; ++i) ASSERT_EQ(robot.update(at_ms(10.0 * i), cmd, w), MoveStatus::kOk);
  EXPECT_GE(robot.state().body_velocity_mps.z(), 0.95 * 0.5);
  EXPECT_GE(robot.state().body_velocity_mps.x(), 0.95 * 0.4);
  EXPECT_LE(robot.state().body_velocity_mps.y(), 0.95 * -0.2);
  for (int i = 91; i <= 2000; ++i) robot.update(at_ms(10.0 * i), cmd, w);
  ASSERT_EQ(robot.collisions().size(), 1U);
  const CollisionRecord& c = robot.collisions()[0];
  EXPECT_EQ(c.kind, CollisionKind::kBody);
  EXPECT_LE(c.position_m.z(), 3.0 - 0.3 + 1e-6);
  EXPECT_GT(c.position_m.z(), 2.4);
  EXPECT_GT(c.time, at_ms(4000.0));
}

}  // namespace
}  // namespace stage::sim
