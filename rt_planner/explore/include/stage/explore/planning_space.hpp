// TunePlanningSpace (paper, Algorithm 1: P_vP_s, the point cloud visibility
// based planning space; DESIGN.md section 2, step 3; docs/local_exploration.md,
// "TunePlanningSpace"): a box oriented with the robot's yaw and sized from
// where the current sweep sees free space.
//
// Rule: the sweep's returns (world frame) are taken relative to the robot,
// turned into its yaw frame, and split by azimuth into four 90 deg sectors
// (forward |az| <= 45 deg, left, back, right). The box reaches, in each of
// the four directions, the visibility_percentile of the horizontal ranges of
// that sector's returns, clamped to [min_extent_m, max_extent_m]; a sector
// with no return (nothing within the sensor's range) gets max_extent_m.
// Below and above the robot: the same percentile of the height differences
// of the returns below / above it, clamped to [min_height_m, max_height_m].
// In a narrow passage the side extents shrink to the walls' distance, in a
// cavern every extent grows to the maximum.
//
// Real-time safety: the constructor allocates the scratch (max_points
// ranges); tune() is noexcept, allocation-free, O(points).
#pragma once

#include <Eigen/Core>

#include <array>
#include <span>
#include <utility>
#include <vector>

#include "stage/explore/local_options.hpp"

namespace stage::explore {

/// Robot state used by the steps: position [m] (world) and yaw [rad].
struct RobotPose {
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};
  double yaw_rad = 0.0;
};

/// The planning space P_vP_s: a box in the robot's yaw frame.
struct PlanningSpace {
  Eigen::Vector3d origin{Eigen::Vector3d::Zero()};  ///< robot position [m] (world)
  double yaw_rad = 0.0;                             ///< box orientation (the robot's yaw)
  /// Box corners relative to origin in the yaw frame (x forward, y left) [m]:
  /// min_local <= 0 <= max_local.
  Eigen::Vector3d min_local{Eigen::Vector3d::Zero()};
  Eigen::Vector3d max_local{Eigen::Vector3d::Zero()};

  /// World point -> yaw frame, relative to origin.
  Eigen::Vector3d to_local(const Eigen::Vector3d& world) const noexcept;
  /// Yaw frame (relative to origin) -> world point.
  Eigen::Vector3d to_world(const Eigen::Vector3d& local) const noexcept;
  bool contains(const Eigen::Vector3d& world) const noexcept;
  /// Axis-aligned bounds of the box in the world (min, max) [m].
  std::pair<Eigen::Vector3d, Eigen::Vector3d> world_bounds() const noexcept;
  /// Mean of the four horizontal extents [m]: the visibility SegmentPath scales with.
  double visibility_m() const noexcept;
};

class PlanningSpaceTuner {
 public:
  /// Validates the options' ranges (std::invalid_argument) and allocates.
  explicit PlanningSpaceTuner(const PlanningSpaceOptions& options);

  /// The planning space for the robot at `robot` from this sweep's returns
  /// (world frame). Non-finite points are skipped; more than max_points are
  /// thinned by a fixed stride (deterministic).
  PlanningSpace tune(const RobotPose& robot, std::span<const Eigen::Vector3f> points_world) noexcept;

  const PlanningSpaceOptions& options() const noexcept { return options_; }

 private:
  PlanningSpaceOptions options_;
  std::array<std::vector<float>, 4> sector_ranges_;  // forward, left, back, right
  std::array<std::vector<float>, 2> heights_;        // below, above
  std::array<std::size_t, 4> sector_count_{};
  std::array<std::size_t, 2> height_count_{};
};

}  // namespace stage::explore
