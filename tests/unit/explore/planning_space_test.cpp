// Unit tests of TunePlanningSpace (docs/local_exploration.md,
// "TunePlanningSpace"): a narrow passage gives a narrow box, a cavern grows
// it to the maximum, the box turns with the robot's yaw.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "stage/explore/planning_space.hpp"

namespace stage::explore {
namespace {

// Returns of horizontal rays (every 0.5 deg) from `origin` against walls at
// lateral distance `half_width` on both sides of a passage along `axis_yaw`.
std::vector<Eigen::Vector3f> passage_returns(const Eigen::Vector3d& origin, double axis_yaw, double half_width,
                                             double max_range) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 720; ++i) {
    const double az = i * std::numbers::pi / 360.0;  // relative to the passage axis
    const double lateral = std::sin(az);
    if (std::abs(lateral) < 1e-9) continue;
    const double t = half_width / std::abs(lateral);
    if (t > max_range) continue;  // no return within the sensor's range
    const double a = axis_yaw + az;
    pts.emplace_back((origin + t * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0)).cast<float>());
  }
  return pts;
}

TEST(TunePlanningSpace, NarrowPassageGivesANarrowBox) {
  PlanningSpaceTuner tuner{PlanningSpaceOptions{}};
  const RobotPose robot{{3.0, -2.0, 1.0}, 0.0};
  const PlanningSpace s = tuner.tune(robot, passage_returns(robot.position, 0.0, 1.0, 100.0));
  // Sides: the 90th percentile of 1/sin over 45..135 deg, about 1.31 m.
  EXPECT_GT(s.max_local.y(), 1.0);
  EXPECT_LT(s.max_local.y(), 1.45);
  EXPECT_NEAR(s.min_local.y(), -s.max_local.y(), 1e-6);
  // Along the passage the sweep sees far: the maximum.
  EXPECT_DOUBLE_EQ(s.max_local.x(), 6.0);
  EXPECT_DOUBLE_EQ(s.min_local.x(), -6.0);
  EXPECT_TRUE(s.contains({8.5, -2.0, 1.0}));
  EXPECT_FALSE(s.contains({3.0, 0.0, 1.0}));  // beyond the left wall
}

TEST(TunePlanningSpace, CavernGrowsTheBoxToTheMaximum) {
  PlanningSpaceTuner tuner{PlanningSpaceOptions{}};
  const RobotPose robot{{0.0, 0.0, 0.0}, 0.7};
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 720; ++i) {
    const double a = i * std::numbers::pi / 360.0;
    for (const double z : {-1.0, 0.0, 4.0}) pts.emplace_back(Eigen::Vector3d(15.0 * std::cos(a), 15.0 * std::sin(a), z).cast<float>());
  }
  const PlanningSpace s = tuner.tune(robot, pts);
  EXPECT_TRUE(s.max_local.isApprox(Eigen::Vector3d(6.0, 6.0, 3.0)));
  EXPECT_TRUE(s.min_local.isApprox(Eigen::Vector3d(-6.0, -6.0, -1.0)));
  // No return at all (open space beyond the range): the maximum too.
  const PlanningSpace empty = tuner.tune(robot, {});
  EXPECT_TRUE(empty.max_local.isApprox(Eigen::Vector3d(6.0, 6.0, 3.0)));
}

TEST(TunePlanningSpace, BoxTurnsWithTheRobotYaw) {
  PlanningSpaceTuner tuner{PlanningSpaceOptions{}};
  // A passage along world +y, the robot facing along it.
  const RobotPose robot{{0.0, 0.0, 0.0}, std::numbers::pi / 2};
  const PlanningSpace s = tuner.tune(robot, passage_returns(robot.position, std::numbers::pi / 2, 1.0, 100.0));
  EXPECT_DOUBLE_EQ(s.max_local.x(), 6.0);
  EXPECT_LT(s.max_local.y(), 1.45);
  EXPECT_TRUE(s.contains({0.0, 5.5, 0.0}));
  EXPECT_FALSE(s.contains({5.5, 0.0, 0.0}));
  const auto [lo, hi] = s.world_bounds();
  EXPECT_NEAR(hi.y(), 6.0, 1e-9);
  EXPECT_LT(hi.x(), 1.45);
  EXPECT_GT(lo.x(), -1.45);
  // Near returns (the robot's body) and NaN are ignored; with a blind front
  // (returns at 0.3 m only) the front extent is the maximum.
  std::vector<Eigen::Vector3f> body{Eigen::Vector3f(0.0f, 0.3f, 0.0f), Eigen::Vector3f(NAN, 0.0f, 0.0f)};
  EXPECT_DOUBLE_EQ(tuner.tune(robot, body).max_local.x(), 6.0);
}

TEST(TunePlanningSpace, ClampsToTheMinimumAgainstAWallInFront) {
  PlanningSpaceTuner tuner{PlanningSpaceOptions{}};
  std::vector<Eigen::Vector3f> pts;
  for (int i = -40; i <= 40; ++i) pts.emplace_back(0.6f, 0.01f * static_cast<float>(i), 0.0f);
  const PlanningSpace s = tuner.tune(RobotPose{}, pts);
  EXPECT_DOUBLE_EQ(s.max_local.x(), 1.0);  // returns at 0.6 m: clamped up to min_extent_m
  EXPECT_DOUBLE_EQ(s.max_local.y(), 6.0);  // no return to the left
}

}  // namespace
}  // namespace stage::explore
