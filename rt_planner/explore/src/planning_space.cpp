// TunePlanningSpace (docs/local_exploration.md, "TunePlanningSpace").
#include "stage/explore/planning_space.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace stage::explore {

Eigen::Vector3d PlanningSpace::to_local(const Eigen::Vector3d& world) const noexcept {
  const Eigen::Vector3d d = world - origin;
  const double c = std::cos(yaw_rad);
  const double s = std::sin(yaw_rad);
  return {c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z()};
}

Eigen::Vector3d PlanningSpace::to_world(const Eigen::Vector3d& local) const noexcept {
  const double c = std::cos(yaw_rad);
  const double s = std::sin(yaw_rad);
  return origin + Eigen::Vector3d(c * local.x() - s * local.y(), s * local.x() + c * local.y(), local.z());
}

bool PlanningSpace::contains(const Eigen::Vector3d& world) const noexcept {
  const Eigen::Vector3d l = to_local(world);
  return (l.array() >= min_local.array()).all() && (l.array() <= max_local.array()).all();
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> PlanningSpace::world_bounds() const noexcept {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d corner((i & 1) != 0 ? max_local.x() : min_local.x(), (i & 2) != 0 ? max_local.y() : min_local.y(), 0.0);
    const Eigen::Vector3d w = to_world(corner);
    lo = lo.cwiseMin(w);
    hi = hi.cwiseMax(w);
  }
  lo.z() = origin.z() + min_local.z();
  hi.z() = origin.z() + max_local.z();
  return {lo, hi};
}

double PlanningSpace::visibility_m() const noexcept {
  return 0.25 * (max_local.x() - min_local.x() + max_local.y() - min_local.y());
}

PlanningSpaceTuner::PlanningSpaceTuner(const PlanningSpaceOptions& options) : options_(options) {
  LocalExploreOptions all;
  all.planning_space = options_;
  validate(all);
  for (auto& v : sector_ranges_) v.resize(options_.max_points);
  for (auto& v : heights_) v.resize(options_.max_points);
}

namespace {

// The q-th percentile (0..1) of values[0, n), reordering them; nearest rank.
double percentile(std::vector<float>& values, std::size_t n, double q) noexcept {
  const auto rank = static_cast<std::size_t>(std::lround(q * static_cast<double>(n - 1)));
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(rank);
  std::nth_element(values.begin(), mid, values.begin() + static_cast<std::ptrdiff_t>(n));
  return static_cast<double>(*mid);
}

}  // namespace

PlanningSpace PlanningSpaceTuner::tune(const RobotPose& robot, std::span<const Eigen::Vector3f> points_world) noexcept {
  PlanningSpace space;
  space.origin = robot.position.allFinite() ? robot.position : Eigen::Vector3d::Zero();
  space.yaw_rad = std::isfinite(robot.yaw_rad) ? robot.yaw_rad : 0.0;
  sector_count_.fill(0);
  height_count_.fill(0);
  const std::size_t stride = points_world.size() > options_.max_points
                                 ? (points_world.size() + options_.max_points - 1) / options_.max_points
                                 : 1;
  const double min_range2 = options_.min_return_range_m * options_.min_return_range_m;
  // PlanningSpace::to_local, with the yaw's cosine and sine taken once.
  const double c = std::cos(space.yaw_rad);
  const double sn = std::sin(space.yaw_rad);
  for (std::size_t i = 0; i < points_world.size(); i += stride) {
    const Eigen::Vector3d p = points_world[i].cast<double>();
    if (!p.allFinite()) continue;
    const Eigen::Vector3d d = p - space.origin;
    const Eigen::Vector3d l(c * d.x() + sn * d.y(), -sn * d.x() + c * d.y(), d.z());
    const double horizontal2 = l.x() * l.x() + l.y() * l.y();
    if (horizontal2 + l.z() * l.z() < min_range2) continue;
    const double horizontal = std::sqrt(horizontal2);
    // Sector by azimuth: 0 forward (|az| < 45 deg), 1 left, 2 back, 3 right,
    // by comparing |x| and |y| (no atan2 per point; on a diagonal the
    // point goes to forward or back).
    std::size_t u = 0;
    if (std::abs(l.x()) >= std::abs(l.y())) {
      u = l.x() >= 0.0 ? 0 : 2;
    } else {
      u = l.y() > 0.0 ? 1 : 3;
    }
    sector_ranges_[u][sector_count_[u]++] = static_cast<float>(horizontal);
    const std::size_t h = l.z() >= 0.0 ? 1 : 0;
    heights_[h][height_count_[h]++] = static_cast<float>(std::abs(l.z()));
  }
  const double q = options_.visibility_percentile;
  std::array<double, 4> extent{};
  for (std::size_t s = 0; s < 4; ++s) {
    const double e = sector_count_[s] == 0 ? options_.max_extent_m : percentile(sector_ranges_[s], sector_count_[s], q);
    extent[s] = std::clamp(e, options_.min_extent_m, options_.max_extent_m);
  }
  std::array<double, 2> height{};
  for (std::size_t h = 0; h < 2; ++h) {
    const double e = height_count_[h] == 0 ? options_.max_height_m : percentile(heights_[h], height_count_[h], q);
    height[h] = std::clamp(e, options_.min_height_m, options_.max_height_m);
  }
  space.max_local = {extent[0], extent[1], height[1]};
  space.min_local = {-extent[2], -extent[3], -height[0]};
  return space;
}

}  // namespace stage::explore
