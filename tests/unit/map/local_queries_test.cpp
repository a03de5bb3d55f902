// Unit tests of the two world-model queries of local exploration
// (docs/local_exploration.md): ComputeVolumetricGain along rays
// (WorldModel::ray_gain, a wall hides what is behind it) and the windowed
// frontier query (WorldModel::frontiers_in_box, both of its paths against
// the whole frontier set filtered by hand).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "stage/map/gain_rays.hpp"
#include "stage/map/world_model.hpp"
#include "synthetic_scans.hpp"

namespace stage::map {
namespace {

MapConfig small_config() {
  MapConfig c;
  c.resolution_m = 0.2;
  c.max_hit_range_m = 10.0;
  c.max_free_range_m = 10.0;
  c.min_range_m = 0.0;
  c.window_x_m = 8.0;
  c.window_y_m = 8.0;
  c.window_z_m = 4.0;
  c.flush_every_scans = 1;
  c.max_frontiers = 1u << 14;
  c.max_outside_keys = 1u << 16;
  return c;
}

WorldRay ray(double x0, double y0, double z0, double x1, double y1, double z1) {
  return {Eigen::Vector3f(static_cast<float>(x0), static_cast<float>(y0), static_cast<float>(z0)),
          Eigen::Vector3f(static_cast<float>(x1), static_cast<float>(y1), static_cast<float>(z1))};
}

// A horizontal fan of `azimuths` rays across `fov_deg`.
GainRays fan(double range_m, double fov_deg, std::uint32_t azimuths) {
  GainRayOptions o;
  o.range_m = range_m;
  o.horizontal_fov_deg = fov_deg;
  o.min_elevation_deg = 0.0;
  o.max_elevation_deg = 0.0;
  o.azimuth_rays = azimuths;
  o.elevation_rays = 1;
  return GainRays(o);
}

// One ray along the heading.
GainRays single_ray(double range_m) { return fan(range_m, 1.0, 1); }

void expect_counts(const VolumetricGain& g, std::uint32_t unknown, std::uint32_t free, std::uint32_t occupied) {
  EXPECT_EQ(g.unknown, unknown);
  EXPECT_EQ(g.free, free);
  EXPECT_EQ(g.occupied, occupied);
}

// Along the line y = 0.1, z = 1.1 (voxel centres): x 0.1..0.9 free, a wall
// voxel at 1.1, x 1.3..2.9 free (seen from the other side), 3.1 occupied.
void build_line_with_wall(WorldModel& map) {
  const std::array<WorldRay, 2> rays{ray(0.1, 0.1, 1.1, 1.1, 0.1, 1.1), ray(1.3, 0.1, 1.1, 3.1, 0.1, 1.1)};
  IntegrateStatus st = map.insert_rays(rays);
  ASSERT_TRUE(st.ok);
  map.update_frontiers(st);
}

TEST(GainRays, DirectionsCoverTheFieldOfViewAsUnitVectors) {
  const GainRays lidar{GainRayOptions{}};
  ASSERT_EQ(lidar.directions().size(), 36u * 5u);
  double min_el = 1.0;
  double max_el = -1.0;
  for (const Eigen::Vector3d& d : lidar.directions()) {
    EXPECT_NEAR(d.norm(), 1.0, 1e-12);
    min_el = std::min(min_el, std::asin(d.z()));
    max_el = std::max(max_el, std::asin(d.z()));
  }
  EXPECT_NEAR(min_el, -15.0 * std::numbers::pi / 180.0, 1e-9);
  EXPECT_NEAR(max_el, 15.0 * std::numbers::pi / 180.0, 1e-9);
  GainRayOptions front;
  front.horizontal_fov_deg = 90.0;
  front.azimuth_rays = 3;
  front.elevation_rays = 1;
  const GainRays f(front);
  EXPECT_NEAR(std::atan2(f.directions()[0].y(), f.directions()[0].x()), -std::numbers::pi / 4, 1e-12);
  EXPECT_NEAR(std::atan2(f.directions()[2].y(), f.directions()[2].x()), std::numbers::pi / 4, 1e-12);
  GainRayOptions bad;
  bad.min_elevation_deg = 20.0;
  EXPECT_THROW(GainRays{bad}, std::invalid_argument);
}

TEST(WorldModelRayGain, WallHidesTheFreeSpaceBehindIt) {
  WorldModel map(small_config());
  build_line_with_wall(map);
  ASSERT_EQ(map.occupancy({1.1, 0.1, 1.1}), Occupancy::kOccupied);
  ASSERT_EQ(map.occupancy({1.9, 0.1, 1.1}), Occupancy::kFree);  // known, but behind the wall
  // Free 0.3, 0.5, 0.7, 0.9 (the origin's own voxel is not counted), the
  // wall's face occupied, nothing behind the wall.
  expect_counts(map.ray_gain({0.1, 0.1, 1.1}, 0.0, single_ray(4.0)), 0, 4, 1);
  // From behind the wall, facing away from it: 1.5..2.9 free, 3.1 occupied.
  expect_counts(map.ray_gain({1.3, 0.1, 1.1}, 0.0, single_ray(4.0)), 0, 8, 1);
}

TEST(WorldModelRayGain, UnknownSpaceIsCountedOncePerVoxelToTheRange) {
  WorldModel map(small_config());
  build_line_with_wall(map);
  // Facing -x (yaw pi): 20 unknown voxels in 4 m at 0.2 m, the ray does not stop at unknown.
  expect_counts(map.ray_gain({0.1, 0.1, 1.1}, std::numbers::pi, single_ray(4.0)), 20, 0, 0);
  // Facing +y (yaw pi/2): unknown too; the yaw turns the rays.
  expect_counts(map.ray_gain({0.1, 0.1, 1.1}, std::numbers::pi / 2, single_ray(2.0)), 10, 0, 0);
  // Two rays at +-90 deg from the heading pi/2 (along -x and +x): the sum of
  // the single rays along -x and +x.
  expect_counts(map.ray_gain({0.1, 0.1, 1.1}, std::numbers::pi / 2, fan(4.0, 180.0, 2)), 20, 4, 1);
}

TEST(WorldModelRayGain, BadInputGivesZeroCounts) {
  WorldModel map(small_config());
  build_line_with_wall(map);
  expect_counts(map.ray_gain({std::nan(""), 0.1, 1.1}, 0.0, single_ray(4.0)), 0, 0, 0);
  expect_counts(map.ray_gain({1e9, 0.1, 1.1}, 0.0, single_ray(4.0)), 0, 0, 0);
  expect_counts(map.ray_gain({0.1, 0.1, 1.1}, std::nan(""), single_ray(4.0)), 0, 0, 0);
}

std::vector<std::array<float, 3>> sorted(std::vector<Eigen::Vector3f> v) {
  std::vector<std::array<float, 3>> out;
  for (const auto& p : v) out.push_back({p.x(), p.y(), p.z()});
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<Eigen::Vector3f> brute_force(const WorldModel& map, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  std::vector<Eigen::Vector3f> out;
  map.for_each_frontier([&](const Eigen::Vector3d& p) {
    if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) out.push_back(p.cast<float>());
  });
  return out;
}

TEST(WorldModelFrontiersInBox, BothPathsMatchTheFilteredFrontierSet) {
  MapConfig c = small_config();
  c.recenter_distance_m = 1.0;
  WorldModel map(c);
  // Half a sweep in a box room: frontiers on the boundary of the seen half.
  const auto world = testing::box_room({-2.1, -2.1, 0.1}, {2.1, 2.1, 2.3});
  testing::SensorModel m;
  m.rings = 32;
  m.min_elevation_deg = -60.0;
  m.max_elevation_deg = 60.0;
  m.azimuths = 240;
  const Eigen::Isometry3d T = testing::pose_at(0.03, 0.07, 1.05);
  const auto points = testing::make_scan(world, [&](double) { return T; }, m, -std::numbers::pi / 2, std::numbers::pi / 2);
  ScanView scan{points, core::time_from_ns(0), core::time_from_ns(100'000'000)};
  ASSERT_TRUE(map.integrate(scan, T).ok);
  ASSERT_GT(map.frontier_count(), 20u);

  std::vector<Eigen::Vector3f> out(map.frontier_count() + 8);
  // Small box: the voxel path; a part of the frontier set.
  const Eigen::Vector3d lo(-1.0, -2.0, 0.0);
  const Eigen::Vector3d hi(1.0, 0.5, 2.0);
  const std::size_t n = map.frontiers_in_box(lo, hi, out);
  const auto expected = brute_force(map, lo, hi);
  ASSERT_GT(expected.size(), 0u);
  ASSERT_LT(expected.size(), map.frontier_count());
  ASSERT_EQ(n, expected.size());
  EXPECT_EQ(sorted({out.begin(), out.begin() + static_cast<std::ptrdiff_t>(n)}), sorted(expected));
  // Corners in any order give the same answer.
  EXPECT_EQ(map.frontiers_in_box(hi, lo, out), n);
  // Huge box (more voxels than the set has slots): the set path; everything.
  const Eigen::Vector3d big_lo(-100.0, -100.0, -100.0);
  const Eigen::Vector3d big_hi(100.0, 100.0, 100.0);
  const std::size_t all = map.frontiers_in_box(big_lo, big_hi, out);
  EXPECT_EQ(all, map.frontier_count());
  EXPECT_EQ(sorted({out.begin(), out.begin() + static_cast<std::ptrdiff_t>(all)}), sorted(brute_force(map, big_lo, big_hi)));
  // A short span: the total is returned, only out.size() written.
  std::vector<Eigen::Vector3f> three(3);
  EXPECT_EQ(map.frontiers_in_box(lo, hi, three), n);
  // Empty or invalid boxes.
  EXPECT_EQ(map.frontiers_in_box({10.0, 10.0, 10.0}, {11.0, 11.0, 11.0}, out), 0u);
  EXPECT_EQ(map.frontiers_in_box({std::nan(""), 0.0, 0.0}, hi, out), 0u);
}

TEST(WorldModelFrontiersInBox, FindsFrontiersLeftBehindOutsideTheWindow) {
  MapConfig c = small_config();
  c.recenter_distance_m = 0.5;
  WorldModel map(c);
  // A short free ray in the void near the origin: a line of frontier voxels.
  std::vector<WorldRay> rays{ray(0.1, 0.1, 1.1, 0.9, 0.1, 1.1)};
  IntegrateStatus st = map.insert_rays(rays);
  map.update_frontiers(st);
  const std::size_t near = map.frontier_count();
  ASSERT_GT(near, 0u);
  // Far away rays: the window scrolls away from the first line.
  rays = {ray(30.1, 0.1, 1.1, 30.9, 0.1, 1.1)};
  st = map.insert_rays(rays);
  map.update_frontiers(st);
  ASSERT_TRUE(st.scrolled);
  std::vector<Eigen::Vector3f> out(64);
  EXPECT_EQ(map.frontiers_in_box({-1.0, -1.0, 0.0}, {2.0, 1.0, 2.0}, out), near);
  EXPECT_EQ(map.frontiers_in_box({29.0, -1.0, 0.0}, {32.0, 1.0, 2.0}, out), map.frontier_count() - near);
}

}  // namespace
}  // namespace stage::map
