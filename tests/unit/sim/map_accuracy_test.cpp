// MapAccuracyCounter (report map accuracy, docs/sim_report.md "Map
// accuracy"): a closed 2 x 2 x 1 m room at 0.2 m with one-voxel walls, and
// maps whose answers are known: a perfect map, free voxels inside a wall,
// free voxels behind a wall, a wall closed after the start, and a map
// coarser than the ground truth (the majority rule on straddling voxels).
#include <gtest/gtest.h>

#include <vector>

#include "stage/sim/map_accuracy.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim {
namespace {

constexpr double kRes = 0.2;

// Free interior: voxel centres 0.1 .. 1.9 in x and y, 0.1 .. 0.9 in z
// (10 x 10 x 5 = 500 voxels); a solid shell one voxel thick around it
// (centres -0.1 and 2.1, z -0.1 and 1.1). Surface voxels (solid, sharing a
// face with the interior): floor and ceiling 2 x 100, four walls 4 x 50.
struct Room {
  World world{kRes};
  Box bounds{Eigen::Vector3d(-0.6, -0.6, -0.6), Eigen::Vector3d(2.6, 2.6, 1.6)};
  Eigen::Vector3d start{1.0, 1.0, 0.0};
  Room() {
    world.set_box(Box{Eigen::Vector3d(-0.15, -0.15, -0.15), Eigen::Vector3d(2.15, 2.15, 1.15)}, true);
    world.set_box(Box{Eigen::Vector3d(0.05, 0.05, 0.05), Eigen::Vector3d(1.95, 1.95, 0.95)}, false);
    world.finish_edits();
  }
};

// Sets every voxel whose centre lies in [lo, hi] (free or occupied).
void set(octomap::OcTree& map, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, bool occupied) {
  const double r = map.getResolution();
  for (double x = lo.x(); x <= hi.x() + 1e-9; x += r) {
    for (double y = lo.y(); y <= hi.y() + 1e-9; y += r) {
      for (double z = lo.z(); z <= hi.z() + 1e-9; z += r) {
        map.setNodeValue(x, y, z, occupied ? 2.0F : -2.0F);
      }
    }
  }
}

// The map a perfect sensor would build: the interior free, the surface
// voxels occupied.
octomap::OcTree perfect_map(double res = kRes) {
  octomap::OcTree map(res);
  set(map, {0.1, 0.1, 0.1}, {1.9, 1.9, 0.9}, false);
  set(map, {0.1, 0.1, -0.1}, {1.9, 1.9, -0.1}, true);  // floor
  set(map, {0.1, 0.1, 1.1}, {1.9, 1.9, 1.1}, true);    // ceiling
  set(map, {-0.1, 0.1, 0.1}, {-0.1, 1.9, 0.9}, true);  // west
  set(map, {2.1, 0.1, 0.1}, {2.1, 1.9, 0.9}, true);    // east
  set(map, {0.1, -0.1, 0.1}, {1.9, -0.1, 0.9}, true);  // south
  set(map, {0.1, 2.1, 0.1}, {1.9, 2.1, 0.9}, true);    // north
  return map;
}

TEST(MapAccuracy, PerfectMapHasNoFalseFreeAndNoWallMappedFree) {
  Room room;
  const MapAccuracyCounter counter(room.world, room.start, room.bounds);
  EXPECT_EQ(counter.reachable_voxels(), 500U);
  const octomap::OcTree map = perfect_map();
  const MapAccuracy a = counter.measure(map);
  EXPECT_DOUBLE_EQ(a.map_voxel_m, kRes);
  EXPECT_DOUBLE_EQ(a.truth_voxel_m, kRes);
  EXPECT_EQ(a.free_voxels, 500U);
  EXPECT_EQ(a.false_free_voxels, 0U);
  EXPECT_EQ(a.unreachable_free_voxels, 0U);
  EXPECT_EQ(a.occupied_voxels, 400U);
  EXPECT_EQ(a.false_occupied_voxels, 0U);
  EXPECT_EQ(a.surface_voxels, 400U);
  EXPECT_EQ(a.surface_occupied_voxels, 400U);
  EXPECT_EQ(a.surface_free_voxels, 0U);
  EXPECT_EQ(a.surface_unknown_voxels, 0U);
  EXPECT_DOUBLE_EQ(a.false_free_share(), 0.0);
  EXPECT_DOUBLE_EQ(a.surface_free_share(), 0.0);
  EXPECT_DOUBLE_EQ(a.surface_occupied_share(), 1.0);
}

TEST(MapAccuracy, FreeVoxelsInsideAWallGiveTheExactShare) {
  Room room;
  const MapAccuracyCounter counter(room.world, room.start, room.bounds);
  octomap::OcTree map = perfect_map();
  // The east wall's 50 surface voxels mapped free, and 3 of its edge voxels
  // (solid, not surface: they only touch the interior along an edge).
  set(map, {2.1, 0.1, 0.1}, {2.1, 1.9, 0.9}, false);
  set(map, {2.1, -0.1, 0.1}, {2.1, -0.1, 0.5}, false);
  MapAccuracyDetail detail;
  const MapAccuracy a = counter.measure(map, &detail);
  EXPECT_EQ(a.free_voxels, 553U);
  EXPECT_EQ(a.false_free_voxels, 53U);
  EXPECT_DOUBLE_EQ(a.false_free_share(), 53.0 / 553.0);
  EXPECT_EQ(a.surface_voxels, 400U);
  EXPECT_EQ(a.surface_free_voxels, 50U);
  EXPECT_EQ(a.surface_occupied_voxels, 350U);
  EXPECT_DOUBLE_EQ(a.surface_free_share(), 50.0 / 400.0);
  ASSERT_EQ(detail.false_free.size(), 53U);
  for (const Eigen::Vector3d& c : detail.false_free) EXPECT_NEAR(c.x(), 2.1, 1e-6);
}

TEST(MapAccuracy, FreeVoxelsBehindAWallAreUnreachableNotFalse) {
  Room room;
  const MapAccuracyCounter counter(room.world, room.start, room.bounds);
  octomap::OcTree map = perfect_map();
  // Behind the south wall (y centre -0.3: ground-truth free space that no
  // reachable voxel touches) and one voxel outside the bounds.
  set(map, {0.1, -0.3, 0.1}, {1.9, -0.3, 0.9}, false);
  set(map, {1.1, -0.7, 0.5}, {1.1, -0.7, 0.5}, false);
  MapAccuracyDetail detail;
  const MapAccuracy a = counter.measure(map, &detail);
  EXPECT_EQ(a.free_voxels, 551U);
  EXPECT_EQ(a.false_free_voxels, 0U);
  EXPECT_EQ(a.unreachable_free_voxels, 50U);
  EXPECT_EQ(a.outside_bounds_free_voxels, 1U);
  EXPECT_DOUBLE_EQ(a.unreachable_free_share(), 50.0 / 551.0);
  ASSERT_EQ(detail.unreachable_free.size(), 50U);
  for (const Eigen::Vector3d& c : detail.unreachable_free) EXPECT_NEAR(c.y(), -0.3, 1e-6);
  EXPECT_EQ(a.surface_free_voxels, 0U);
}

TEST(MapAccuracy, AWallClosedAfterTheStartIsComparedAsItIsNow) {
  Room room;
  const MapAccuracyCounter counter(room.world, room.start, room.bounds);
  // A scene change: the slab of voxels with x centre 1.9 becomes solid; the
  // map never saw it and still holds it free.
  room.world.set_box(Box{Eigen::Vector3d(1.85, 0.05, 0.05), Eigen::Vector3d(1.95, 1.95, 0.95)}, true);
  room.world.finish_edits();
  const MapAccuracy a = counter.measure(perfect_map());
  EXPECT_EQ(a.false_free_voxels, 50U);
  // The slab is the new surface (50, its west face); what it covers no
  // longer is: the east wall's face (50), the floor and ceiling under it
  // (2 x 10), the north and south walls' ends (2 x 5): 400 + 50 - 80.
  EXPECT_EQ(a.surface_voxels, 370U);
  EXPECT_EQ(a.surface_free_voxels, 50U);
}

TEST(MapAccuracy, StraddlingVoxelsOfACoarserMapFollowTheMajorityRule) {
  // Ground truth at 0.1 m: a 3-voxel solid slab x in [1.0, 1.3) across the
  // bounds (the fill cannot pass it; its west side is unreachable); the map at 0.2 m: voxel [1.0, 1.2) is all solid, [1.2, 1.4)
  // half solid (not more than half: free is right there).
  World world(0.1);
  world.set_box(Box{Eigen::Vector3d(1.02, -0.2, -0.2), Eigen::Vector3d(1.28, 1.2, 1.2)}, true);
  world.finish_edits();
  const Box bounds{Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(2.0, 1.0, 1.0)};
  const MapAccuracyCounter counter(world, Eigen::Vector3d(1.5, 0.5, 0.1), bounds);
  octomap::OcTree map(0.2);
  set(map, {1.3, 0.5, 0.5}, {1.3, 0.5, 0.5}, false);  // voxel [1.2, 1.4): half solid
  MapAccuracy a = counter.measure(map);
  EXPECT_EQ(a.free_voxels, 1U);
  EXPECT_EQ(a.false_free_voxels, 0U);
  EXPECT_EQ(a.unreachable_free_voxels, 0U);
  set(map, {1.1, 0.5, 0.5}, {1.1, 0.5, 0.5}, false);  // voxel [1.0, 1.2): all solid
  a = counter.measure(map);
  EXPECT_EQ(a.free_voxels, 2U);
  EXPECT_EQ(a.false_free_voxels, 1U);
  // The slab's east face (x centre 1.25, 8 x 8 voxels of 0.1 m face the
  // reachable side) lies in half-solid free or unknown map voxels: never
  // counted as a wall mapped free.
  EXPECT_EQ(a.surface_free_voxels, 0U);
  EXPECT_GT(a.surface_partial_voxels, 0U);
}

}  // namespace
}  // namespace stage::sim
