// app::base_pose (stage/app/link_io.hpp): the full rotation of a firmware
// state, Z-Y-X yaw-pitch-roll, body x forward, y left, z up (ROS REP 103;
// docs/firmware_protocol.md section 3, "Frames and angles").
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "stage/app/link_io.hpp"

namespace stage::app {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

TEST(AppBasePose, YawOnlyTurnsAboutZ) {
  fw::RobotState s{};
  s.x_m = 1.0;
  s.y_m = 2.0;
  s.z_m = 0.5;
  s.yaw_rad = 0.5 * std::numbers::pi;
  const Eigen::Isometry3d p = base_pose(s);
  EXPECT_TRUE(p.translation().isApprox(Eigen::Vector3d(1.0, 2.0, 0.5)));
  EXPECT_TRUE((p.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
}

TEST(AppBasePose, PositivePitchPutsTheNoseDown) {
  fw::RobotState s{};
  s.pitch_rad = 10.0 * kDeg;
  const Eigen::Vector3d fwd = base_pose(s).linear() * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(fwd.z(), -std::sin(10.0 * kDeg), 1e-12);
  EXPECT_NEAR(fwd.x(), std::cos(10.0 * kDeg), 1e-12);
  // A point 30 m ahead of a robot pitched 5 degrees is 2.6 m lower than
  // a yaw-only pose puts it.
  s.pitch_rad = 5.0 * kDeg;
  EXPECT_NEAR((base_pose(s) * Eigen::Vector3d(30.0, 0.0, 0.0)).z(), -2.61, 0.01);
}

TEST(AppBasePose, PositiveRollLiftsTheLeftSide) {
  fw::RobotState s{};
  s.roll_rad = 10.0 * kDeg;
  const Eigen::Vector3d left = base_pose(s).linear() * Eigen::Vector3d::UnitY();
  EXPECT_NEAR(left.z(), std::sin(10.0 * kDeg), 1e-12);
}

TEST(AppBasePose, ComposesYawPitchRollInThatOrder) {
  fw::RobotState s{};
  s.yaw_rad = 0.7;
  s.pitch_rad = -0.3;
  s.roll_rad = 0.2;
  const Eigen::Matrix3d r = base_pose(s).linear();
  // Euler angles back, Z-Y-X: (yaw, pitch, roll).
  const Eigen::Vector3d ypr = r.eulerAngles(2, 1, 0);
  EXPECT_NEAR(ypr[0], 0.7, 1e-12);
  EXPECT_NEAR(ypr[1], -0.3, 1e-12);
  EXPECT_NEAR(ypr[2], 0.2, 1e-12);
  // Forward after yaw then pitch: heading 0.7, tilted nose-up by 0.3.
  const Eigen::Vector3d fwd = r * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(std::atan2(fwd.y(), fwd.x()), 0.7, 1e-12);
  EXPECT_NEAR(fwd.z(), std::sin(0.3), 1e-12);
}

}  // namespace
}  // namespace stage::app
