// Unit tests of stage::map::WorldModel: integration against known geometry,
// equivalence to stock insertPointCloud, deskew, rolling window, frontiers,
// gain, collision, ground height, memory cap, bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "stage/map/key_set.hpp"
#include "stage/map/world_model.hpp"
#include "stock_compare.hpp"
#include "synthetic_scans.hpp"

namespace stage::map {
namespace {

using testing::box_room;
using testing::make_scan;
using testing::pose_at;
using testing::SensorModel;

// Box room with walls on voxel centres at 0.2 m: x, y in [-2.1, 2.1], z in [0.1, 2.3].
const Eigen::Vector3d kRoomLo(-2.1, -2.1, 0.1);
const Eigen::Vector3d kRoomHi(2.1, 2.1, 2.3);

MapConfig room_config() {
  MapConfig c;
  c.resolution_m = 0.2;
  c.max_hit_range_m = 10.0;
  c.max_free_range_m = 10.0;
  c.min_range_m = 0.1;
  c.window_x_m = 8.0;
  c.window_y_m = 8.0;
  c.window_z_m = 4.0;
  c.recenter_distance_m = 1.0;
  c.flush_every_scans = 2;
  c.max_frontiers = 1u << 14;
  c.max_outside_keys = 1u << 16;
  c.gain_radius_m = 0.5;
  c.robot_radius_m = 0.3;
  return c;
}

SensorModel dense_sensor() {
  SensorModel m;
  m.rings = 48;
  m.min_elevation_deg = -70.0;
  m.max_elevation_deg = 70.0;
  m.azimuths = 360;
  return m;
}

IntegrateStatus integrate_static(WorldModel& map, const testing::RayCaster& world, const Eigen::Isometry3d& T,
                                 const SensorModel& m, double az_begin = -std::numbers::pi,
                                 double az_end = std::numbers::pi) {
  const auto points = make_scan(world, [&](double) { return T; }, m, az_begin, az_end);
  ScanView scan{points, stage::core::time_from_ns(0), stage::core::time_from_ns(100'000'000)};
  return map.integrate(scan, T);
}

void scan_room(WorldModel& map) {
  const auto world = box_room(kRoomLo, kRoomHi);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.03, 0.07, 1.05), Eigen::Vector3d(-1.0, -1.0, 1.2),
                                   Eigen::Vector3d(1.0, 1.0, 0.9), Eigen::Vector3d(1.1, -1.1, 1.3),
                                   Eigen::Vector3d(-1.1, 1.1, 1.0)}) {
    const IntegrateStatus st = integrate_static(map, world, pose_at(p.x(), p.y(), p.z()), dense_sensor());
    ASSERT_TRUE(st.ok);
  }
}

TEST(WorldModel, BoxRoomWallsOccupiedInteriorFreeOutsideUnknown) {
  WorldModel map(room_config());
  scan_room(map);
  EXPECT_EQ(map.occupancy({2.1, 0.0, 1.1}), Occupancy::kOccupied);
  EXPECT_EQ(map.occupancy({-2.1, 0.5, 1.3}), Occupancy::kOccupied);
  EXPECT_EQ(map.occupancy({0.5, -0.7, 0.1}), Occupancy::kOccupied);  // floor
  EXPECT_EQ(map.occupancy({0.5, -0.7, 2.3}), Occupancy::kOccupied);  // ceiling
  EXPECT_EQ(map.occupancy({1.0, 0.5, 1.1}), Occupancy::kFree);
  EXPECT_EQ(map.occupancy({-0.5, 1.5, 0.7}), Occupancy::kFree);
  EXPECT_EQ(map.occupancy({3.0, 0.0, 1.1}), Occupancy::kUnknown);
  EXPECT_EQ(map.occupancy({0.0, 0.0, 5.0}), Occupancy::kUnknown);
  // Every interior voxel centre is free, every wall voxel of the x=+2.1 wall occupied.
  int interior = 0;
  int interior_free = 0;
  for (double x = -1.9; x < 1.95; x += 0.2)
    for (double y = -1.9; y < 1.95; y += 0.2)
      for (double z = 0.3; z < 2.15; z += 0.2) {
        ++interior;
        interior_free += map.occupancy({x, y, z}) == Occupancy::kFree ? 1 : 0;
      }
  EXPECT_GE(interior_free, interior * 99 / 100);
  int wall = 0;
  int wall_occupied = 0;
  for (double y = -1.9; y < 1.95; y += 0.2)
    for (double z = 0.3; z < 2.15; z += 0.2) {
      ++wall;
      wall_occupied += map.occupancy({2.1, y, z}) == Occupancy::kOccupied ? 1 : 0;
    }
  EXPECT_GE(wall_occupied, wall * 95 / 100);
  // The same answers from M_G alone after a flush.
  map.flush();
  EXPECT_EQ(classify(map.tree(), map.tree().coordToKey(2.1, 0.0, 1.1)), Occupancy::kOccupied);
  EXPECT_EQ(classify(map.tree(), map.tree().coordToKey(1.0, 0.5, 1.1)), Occupancy::kFree);
}

TEST(WorldModel, MatchesStockInsertPointCloudOnTouchedVoxels) {
  MapConfig c = room_config();
  c.max_hit_range_m = 12.0;
  c.max_free_range_m = 12.0;
  c.min_range_m = 0.0;
  c.window_x_m = 10.0;  // tunnel rays leave the window: the outside path is exercised too
  c.flush_every_scans = 3;
  WorldModel map(c);
  auto stock = testing::make_stock_tree(c);
  const auto world = testing::tunnel(2.5, 1.5);
  SensorModel m;
  m.azimuths = 400;
  octomap::KeySet touched;
  std::vector<WorldRay> rays(m.rings * m.azimuths);
  for (int i = 0; i < 6; ++i) {
    const Eigen::Isometry3d T = pose_at(0.37 * i + 0.013, 0.11, 0.9 + 0.01 * i, 0.05 * i);
    const auto points = make_scan(world, [&](double) { return T; }, m);
    ScanView scan{points, stage::core::time_from_ns(0), stage::core::time_from_ns(100'000'000)};
    const ScanConversion conv = scan_to_world(scan, T, T, false, c.min_range_m, rays);
    octomap::point3d origin;
    const octomap::Pointcloud cloud = testing::to_cloud(std::span(rays.data(), conv.rays), origin);
    testing::add_touched(*stock, cloud, origin, c.max_hit_range_m, touched);
    stock->insertPointCloud(cloud, origin, c.max_hit_range_m, false, false);
    IntegrateStatus st = map.insert_rays(std::span<const WorldRay>(rays.data(), conv.rays));
    ASSERT_TRUE(st.ok);
    map.update_frontiers(st);
    if (i == 3) {
      EXPECT_GT(st.outside_voxels, 0u);
    }
  }
  map.flush();
  const testing::Mismatch mm = testing::compare(*stock, map, touched);
  EXPECT_GT(mm.touched, 10000u);
  EXPECT_LE(mm.percent(), 1.0) << mm.differing << " of " << mm.touched;
  EXPECT_GT(map.stats().scrolls, 0u);
}

TEST(WorldModel, DeskewStraightensWallSeenFromMovingSensor) {
  MapConfig c = room_config();
  c.resolution_m = 0.1;
  c.window_x_m = 8.0;
  c.window_z_m = 3.0;
  const Eigen::Vector3d lo(-3.05, -3.05, -1.05);
  const Eigen::Vector3d hi(3.05, 3.05, 3.05);
  const auto world = box_room(lo, hi);
  // 2 m per sweep along x (a fast robot makes the skew obvious).
  const auto moving = [](double f) { return pose_at(-1.0 + 2.0 * f, 0.02, 1.02); };
  SensorModel m;
  m.azimuths = 720;
  const auto points = make_scan(world, moving, m);
  ScanView scan{points, stage::core::time_from_ns(0), stage::core::time_from_ns(m.sweep_ns)};
  const auto count_wall = [&](WorldModel& map) {
    int occupied_beyond = 0;
    for (double y = -2.0; y <= 2.0; y += 0.1)
      for (double z = 0.55; z <= 1.5; z += 0.1)
        for (double x = 1.0; x < 2.95; x += 0.1)
          occupied_beyond += map.occupancy({x, y, z}) == Occupancy::kOccupied ? 1 : 0;
    return occupied_beyond;
  };
  WorldModel deskewed(c);
  ASSERT_TRUE(deskewed.integrate(scan, moving(0.0), moving(1.0)).ok);
  WorldModel skewed(c);
  ASSERT_TRUE(skewed.integrate(scan, moving(0.0)).ok);
  // With deskew no endpoint lands in front of the x=+3.05 wall; without, the
  // wall is smeared up to 2 m inwards.
  EXPECT_EQ(count_wall(deskewed), 0);
  EXPECT_GT(count_wall(skewed), 20);
  EXPECT_EQ(deskewed.occupancy({3.05, 0.0, 1.05}), Occupancy::kOccupied);
}

TEST(WorldModel, RollingWindowKeepsMapWhenRobotMovesAway) {
  MapConfig c = room_config();
  c.window_x_m = 4.0;
  c.window_y_m = 4.0;
  c.window_z_m = 3.0;
  c.recenter_distance_m = 0.6;
  WorldModel map(c);
  const auto world = testing::tunnel(2.0, 1.2);
  SensorModel m;
  m.azimuths = 360;
  // Reference: a window so large that it never scrolls.
  MapConfig big = c;
  big.window_x_m = 16.0;
  big.window_y_m = 16.0;
  big.window_z_m = 6.0;
  big.recenter_distance_m = 8.0;
  WorldModel reference(big);
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE(integrate_static(map, world, pose_at(0.5 * i, 0.0, 1.0), m).ok);
    ASSERT_TRUE(integrate_static(reference, world, pose_at(0.5 * i, 0.0, 1.0), m).ok);
  }
  EXPECT_GT(map.stats().scrolls, 3u);
  EXPECT_EQ(reference.stats().scrolls, 0u);
  const auto bounds = map.window_bounds();
  ASSERT_TRUE(bounds.has_value());
  EXPECT_GT(bounds->first.x(), -0.5);  // the probes below have left the window ...
  int known = 0;
  int same = 0;
  int probes = 0;
  for (double x = -1.9; x < -0.5; x += 0.2)
    for (double y = -1.9; y < 1.95; y += 0.2)
      for (double z = -0.1; z < 3.0; z += 0.2) {
        ++probes;
        const Occupancy expected = reference.occupancy({x, y, z});
        known += expected != Occupancy::kUnknown ? 1 : 0;
        same += map.occupancy({x, y, z}) == expected ? 1 : 0;
      }
  EXPECT_GT(known, 200);
  EXPECT_EQ(same, probes);  // ... and M_G holds exactly what the unscrolled map holds
  EXPECT_EQ(map.occupancy({-1.0, 0.0, 1.0}), Occupancy::kFree);
}

TEST(WorldModel, FrontierAppearsAtEdgeOfSeenSpaceAndClosesWhenObserved) {
  MapConfig c = room_config();
  c.flush_every_scans = 1;
  WorldModel map(c);
  const auto world = box_room(kRoomLo, kRoomHi);
  const Eigen::Isometry3d T = pose_at(0.03, 0.07, 1.05);
  // Only the +x half of the sweep: the -x half of the room stays unknown.
  const IntegrateStatus first = integrate_static(map, world, T, dense_sensor(), -std::numbers::pi / 2, std::numbers::pi / 2);
  ASSERT_TRUE(first.ok);
  EXPECT_GT(first.frontiers_added, 0u);
  const auto frontiers_behind = [&] {
    int n = 0;
    map.for_each_frontier([&](const Eigen::Vector3d& p) { n += p.x() < -0.3 ? 1 : 0; });
    return n;
  };
  std::vector<Eigen::Vector3d> edge;
  map.for_each_frontier([&](const Eigen::Vector3d& p) {
    EXPECT_EQ(map.occupancy(p), Occupancy::kFree);
    if (p.x() > -0.6 && p.x() < 0.6 && std::abs(p.y()) > 1.0) edge.push_back(p);
  });
  EXPECT_GT(edge.size(), 10u);  // the boundary plane x ~ 0 of the seen half
  const std::size_t before = map.frontier_count();
  // Observing the other half closes those frontiers.
  const IntegrateStatus second = integrate_static(map, world, T, dense_sensor());
  EXPECT_GT(second.frontiers_removed, 0u);
  // The incremental set equals the rule evaluated from scratch.
  map.for_each_frontier([&](const Eigen::Vector3d& p) {
    int unknown = 0;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz)
          unknown += map.occupancy(p + 0.2 * Eigen::Vector3d(dx, dy, dz)) == Occupancy::kUnknown ? 1 : 0;
    EXPECT_EQ(map.occupancy(p), Occupancy::kFree);
    EXPECT_GE(unknown, 1) << p.transpose();
  });
  EXPECT_LT(map.frontier_count(), before / 2);
  std::size_t still_open = 0;
  for (const auto& p : edge) still_open += map.is_frontier(p) ? 1 : 0;
  EXPECT_LE(still_open, edge.size() / 10);
  // What stays open behind is the unobserved cone below/above the sensor.
  EXPECT_LT(frontiers_behind(), 60);
  // Clusters summarise the set.
  std::vector<FrontierCluster> clusters(16);
  const std::size_t n = map.frontier_clusters(clusters);
  std::size_t total = 0;
  for (std::size_t i = 0; i < n; ++i) total += clusters[i].size;
  EXPECT_LE(total, map.frontier_count());
  if (map.frontier_count() <= clusters.size()) {
    EXPECT_EQ(total, map.frontier_count());
  }
}

TEST(WorldModel, FrontierClustersHaveCentroidAndSize) {
  MapConfig c = room_config();
  WorldModel map(c);
  // Two separate short free rays in the void: two clusters of frontier voxels.
  std::vector<WorldRay> rays;
  for (int i = 0; i < 3; ++i) {
    rays.push_back({Eigen::Vector3f(0.01f, 0.01f + 0.2f * static_cast<float>(i), 1.01f), Eigen::Vector3f(0.81f, 0.01f + 0.2f * static_cast<float>(i), 1.01f)});
  }
  IntegrateStatus st = map.insert_rays(rays);
  map.update_frontiers(st);
  std::vector<FrontierCluster> clusters(4);
  const std::size_t n = map.frontier_clusters(clusters);
  ASSERT_EQ(n, 1u);
  EXPECT_EQ(clusters[0].size, map.frontier_count());
  EXPECT_NEAR(clusters[0].centroid.y(), 0.3, 0.01);
  EXPECT_NEAR(clusters[0].centroid.z(), 1.1, 0.01);
  rays.clear();
  for (int i = 0; i < 3; ++i) {
    rays.push_back({Eigen::Vector3f(0.01f, 2.01f + 0.2f * static_cast<float>(i), 1.01f), Eigen::Vector3f(0.81f, 2.01f + 0.2f * static_cast<float>(i), 1.01f)});
  }
  st = map.insert_rays(rays);
  map.update_frontiers(st);
  EXPECT_EQ(map.frontier_clusters(clusters), 2u);
}

TEST(WorldModel, GainCountsUnknownFreeOccupiedInSphere) {
  MapConfig c = room_config();
  WorldModel map(c);
  const int r = static_cast<int>(std::ceil(c.gain_radius_m / c.resolution_m));
  std::uint32_t sphere = 0;
  for (int dx = -r; dx <= r; ++dx)
    for (int dy = -r; dy <= r; ++dy)
      for (int dz = -r; dz <= r; ++dz)
        if ((dx * dx + dy * dy + dz * dz) * c.resolution_m * c.resolution_m <= c.gain_radius_m * c.gain_radius_m + 1e-9) ++sphere;
  const VolumetricGain empty = map.gain({0.1, 0.1, 1.1});
  EXPECT_EQ(empty.unknown, sphere);
  EXPECT_EQ(empty.free + empty.occupied, 0u);
  scan_room(map);
  const VolumetricGain inside = map.gain({0.1, 0.1, 1.1});
  EXPECT_EQ(inside.free, sphere);
  // Centred on the x=+2.1 wall: the wall plane is occupied, beyond it unknown.
  const VolumetricGain wall = map.gain({2.1, 0.1, 1.1});
  std::uint32_t plane = 0;
  std::uint32_t beyond = 0;
  for (int dx = -r; dx <= r; ++dx)
    for (int dy = -r; dy <= r; ++dy)
      for (int dz = -r; dz <= r; ++dz)
        if ((dx * dx + dy * dy + dz * dz) * c.resolution_m * c.resolution_m <= c.gain_radius_m * c.gain_radius_m + 1e-9) {
          plane += dx == 0 ? 1 : 0;
          beyond += dx > 0 ? 1 : 0;
        }
  EXPECT_EQ(wall.occupied, plane);
  EXPECT_EQ(wall.unknown, beyond);
  EXPECT_EQ(wall.free, sphere - plane - beyond);
}

TEST(WorldModel, SegmentCollisionUsesRobotRadiusAndUnknownRule) {
  MapConfig c = room_config();
  WorldModel legged(c);
  scan_room(legged);
  // 1.0 m from the x=+2.1 wall (surface at 2.0): clear for a 0.3 m robot.
  EXPECT_TRUE(legged.segment_free({0.9, -1.0, 1.1}, {0.9, 1.0, 1.1}));
  // 0.2 m from the wall surface: blocked by the radius, although the centre line is free.
  EXPECT_EQ(legged.occupancy({1.8, 0.0, 1.1}), Occupancy::kFree);
  EXPECT_FALSE(legged.segment_free({1.8, -1.0, 1.1}, {1.8, 1.0, 1.1}));
  // Through the wall.
  EXPECT_FALSE(legged.segment_free({0.0, 0.0, 1.1}, {3.0, 0.0, 1.1}));
  // Unknown space: not traversable for a legged robot, traversable for an aerial one.
  EXPECT_FALSE(legged.segment_free({5.0, 5.0, 1.0}, {6.0, 5.0, 1.0}));
  MapConfig aerial_cfg = c;
  aerial_cfg.unknown_traversable = true;
  WorldModel aerial(aerial_cfg);
  EXPECT_TRUE(aerial.segment_free({5.0, 5.0, 1.0}, {6.0, 5.0, 1.0}));
  // segment_clear: only occupied voxels block, for either robot.
  EXPECT_TRUE(legged.segment_clear({5.0, 5.0, 1.0}, {6.0, 5.0, 1.0}));
  EXPECT_TRUE(legged.segment_clear({0.9, -1.0, 1.1}, {0.9, 1.0, 1.1}));
  EXPECT_FALSE(legged.segment_clear({1.8, -1.0, 1.1}, {1.8, 1.0, 1.1}));
  EXPECT_FALSE(legged.segment_clear({0.0, 0.0, 1.1}, {3.0, 0.0, 1.1}));
  // A robot standing 0.2 m from the wall may move away from it: the first
  // skip_m of the way are not checked.
  EXPECT_FALSE(legged.segment_clear({1.8, 0.0, 1.1}, {0.5, 0.0, 1.1}));
  EXPECT_TRUE(legged.segment_clear({1.8, 0.0, 1.1}, {0.5, 0.0, 1.1}, 0.3));
  EXPECT_FALSE(legged.segment_clear({1.8, -1.0, 1.1}, {1.8, 1.0, 1.1}, 0.3));  // along it: no
  // Ray cast to the wall.
  const RayHit hit = legged.cast_ray({0.1, 0.1, 1.1}, {1.0, 0.0, 0.0}, 5.0);
  EXPECT_EQ(hit.kind, RayHit::Kind::kOccupied);
  EXPECT_NEAR(hit.voxel_center.x(), 2.1, 1e-6);
  EXPECT_NEAR(hit.distance_m, 2.0, 1e-6);
  const RayHit up = legged.cast_ray({0.1, 0.1, 1.1}, {0.0, 0.0, 1.0}, 0.6);
  EXPECT_EQ(up.kind, RayHit::Kind::kNone);
}

// segment_free memoises the robot sphere per centre voxel for one map
// revision (docs/world_model.md, "Collision checks"): a scan that changes the
// map must change the answer, and repeated queries agree with the first.
TEST(WorldModel, SegmentFreeMemoFollowsMapChanges) {
  WorldModel map(room_config());
  scan_room(map);
  const Eigen::Vector3d a(0.9, -1.0, 1.1);
  const Eigen::Vector3d b(0.9, 1.0, 1.1);
  ASSERT_TRUE(map.segment_free(a, b));
  ASSERT_TRUE(map.segment_free(a, b));  // the memoised answer
  // Random segments inside the room: a second pass (all from the memo) gives
  // the same answers as the first.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.9, 1.9);
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> segs;
  for (int i = 0; i < 200; ++i) segs.emplace_back(Eigen::Vector3d(u(rng), u(rng), 1.1), Eigen::Vector3d(u(rng), u(rng), 1.1));
  std::vector<bool> first;
  for (const auto& [p, q] : segs) first.push_back(map.segment_free(p, q));
  for (std::size_t i = 0; i < segs.size(); ++i) EXPECT_EQ(map.segment_free(segs[i].first, segs[i].second), first[i]) << i;
  EXPECT_GT(std::count(first.begin(), first.end(), true), 0);
  EXPECT_GT(std::count(first.begin(), first.end(), false), 0);
  // A wall appears at x = 1.1 (its surface at 1.0): 0.1 m from the segment,
  // inside the 0.3 m robot radius. The revision moves and the answer follows.
  const std::uint64_t rev = map.revision();
  const auto closer = box_room(kRoomLo, Eigen::Vector3d(1.1, 2.1, 2.3));
  // The voxels there were seen free five times: it takes several hits.
  ASSERT_TRUE(integrate_static(map, closer, pose_at(0.0, 0.0, 1.1), dense_sensor()).ok);
  EXPECT_GT(map.revision(), rev);
  for (int i = 0; i < 10 && map.occupancy({1.1, 0.0, 1.1}) != Occupancy::kOccupied; ++i) {
    ASSERT_TRUE(integrate_static(map, closer, pose_at(0.0, 0.0, 1.1), dense_sensor()).ok);
  }
  ASSERT_EQ(map.occupancy({1.1, 0.0, 1.1}), Occupancy::kOccupied);
  EXPECT_FALSE(map.segment_free(a, b));
}

TEST(WorldModel, GroundHeightFindsFloorWithinMaxDrop) {
  MapConfig c = room_config();
  c.ground_max_drop_m = 1.5;
  WorldModel map(c);
  scan_room(map);
  const auto g = map.ground_height({0.5, 0.5, 1.1});
  ASSERT_TRUE(g.has_value());
  EXPECT_NEAR(*g, 0.2, 1e-6);  // top face of the floor voxel [0.0, 0.2)
  EXPECT_FALSE(map.ground_height({0.5, 0.5, 2.1}).has_value());  // floor 1.9 m below > max drop
  EXPECT_FALSE(map.ground_height({5.0, 5.0, 1.0}).has_value());  // unknown
}

TEST(WorldModel, MemoryCapStopsGrowthWithCounterAndFlag) {
  MapConfig c = room_config();
  c.max_tree_nodes = 5000;
  c.flush_every_scans = 1;
  const auto world = testing::tunnel(2.0, 1.2);
  SensorModel m;
  m.azimuths = 360;
  const auto run = [&](WorldModel& map, int scans) {
    for (int i = 0; i < scans; ++i) ASSERT_TRUE(integrate_static(map, world, pose_at(0.5 * i, 0.0, 1.0), m).ok);
    map.flush();
  };
  WorldModel map(c);
  run(map, 6);
  EXPECT_TRUE(map.stats().memory_cap_reached);
  EXPECT_GT(map.stats().refused_new_voxels, 0u);
  const std::size_t size_capped = map.tree().size();
  EXPECT_LT(size_capped, 3 * c.max_tree_nodes);  // new voxels are refused at the cap (inner nodes overshoot)
  // Without the cap the same scans make a much bigger tree.
  WorldModel uncapped(room_config());
  run(uncapped, 6);
  EXPECT_GT(uncapped.tree().size(), 3 * size_capped);
  EXPECT_FALSE(uncapped.stats().memory_cap_reached);
}

TEST(WorldModel, InvalidPointsAreDroppedAndCounted) {
  WorldModel map(room_config());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<PointXYZT> points = {{nan, 0.0f, 0.0f, 0}, {1.0f, inf, 0.0f, 0}, {0.01f, 0.0f, 0.0f, 0},
                                   {1.5f, 0.1f, 0.1f, 0}, {4.0e6f, 0.0f, 0.0f, 0}};
  ScanView scan{points, stage::core::time_from_ns(0), stage::core::time_from_ns(0)};
  const IntegrateStatus st = map.integrate(scan, pose_at(0, 0, 1));
  EXPECT_TRUE(st.ok);
  // NaN, inf, too close; the 4e6 m point is beyond max range: it only clears
  // free space up to max_free_range_m, like stock insertPointCloud.
  EXPECT_EQ(st.dropped_points, 3u);
  EXPECT_EQ(map.occupancy({1.5, 0.1, 1.1}), Occupancy::kOccupied);
  EXPECT_EQ(map.stats().dropped_points, 3u);
  // A NaN pose refuses the whole scan; absurd query points answer "unknown".
  Eigen::Isometry3d bad = pose_at(0, 0, 1);
  bad.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(map.integrate(scan, bad).ok);
  const double huge = 1e30;
  EXPECT_EQ(map.occupancy({huge, 0.0, 0.0}), Occupancy::kUnknown);
  EXPECT_EQ(map.occupancy({std::nan(""), 0.0, 0.0}), Occupancy::kUnknown);
  EXPECT_FALSE(map.segment_free({0.0, 0.0, 1.0}, {huge, 0.0, 1.0}));
  EXPECT_FALSE(map.ground_height({huge, huge, huge}).has_value());
  EXPECT_EQ(map.gain({huge, 0.0, 0.0}).unknown, 0u);
  EXPECT_NE(map.cast_ray({0.0, 0.0, 1.0}, {1.0, 0.0, 0.0}, huge).kind, RayHit::Kind::kOccupied);
  std::vector<WorldRay> wild = {{Eigen::Vector3f(0.0f, 0.0f, 1.0f), Eigen::Vector3f(1e30f, 0.0f, 1.0f)}};
  EXPECT_TRUE(map.insert_rays(wild).ok);
  // An empty scan is a no-op.
  ScanView none{{}, stage::core::time_from_ns(0), stage::core::time_from_ns(0)};
  EXPECT_TRUE(map.integrate(none, pose_at(0, 0, 1)).ok);
}

TEST(FlatKeySet, InsertEraseContainsAgainstReference) {
  FlatKeySet set(500);
  std::vector<std::uint64_t> reference;
  std::mt19937_64 rng(42);
  for (int i = 0; i < 20000; ++i) {
    const std::uint64_t k = rng() % 800;
    if (rng() % 2 == 0) {
      const auto r = set.insert(k);
      const bool present = std::find(reference.begin(), reference.end(), k) != reference.end();
      if (present) {
        EXPECT_EQ(r, FlatKeySet::Insert::kPresent);
      } else if (reference.size() < 500) {
        EXPECT_EQ(r, FlatKeySet::Insert::kInserted);
        reference.push_back(k);
      } else {
        EXPECT_EQ(r, FlatKeySet::Insert::kFull);
      }
    } else {
      const auto it = std::find(reference.begin(), reference.end(), k);
      EXPECT_EQ(set.erase(k), it != reference.end());
      if (it != reference.end()) reference.erase(it);
    }
    ASSERT_EQ(set.size(), reference.size());
  }
  for (std::uint64_t k = 0; k < 800; ++k) {
    EXPECT_EQ(set.contains(k), std::find(reference.begin(), reference.end(), k) != reference.end());
  }
}

}  // namespace
}  // namespace stage::map
