// CoverageCounter (report coverage of the reachable free volume on 0.5 m
// cells): exact volumes on a small synthetic world, explored cells outside
// the reachable set, the incremental walk against a brute-force count, and
// the WorldModel overload.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "stage/map/world_model.hpp"
#include "stage/sim/coverage.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim {
namespace {

constexpr double kRes = 0.25;

// Box [0, 4) x [0, 2) x [0, 1) at 0.25 m, split by a solid wall at x in
// [2.0, 2.25): from x = 1 the fill reaches x < 2, i.e. 4 x 4 x 2 = 32 cells
// (4 m^3); the cells with x in [2, 4) are unreachable.
struct SplitBox {
  World world{kRes};
  Box bounds{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(3.99, 1.99, 0.99)};
  Eigen::Vector3d start{1.0, 1.0, 0.3};
  SplitBox() {
    world.set_box(Box{Eigen::Vector3d(2.05, -0.5, -0.5), Eigen::Vector3d(2.2, 2.5, 1.5)}, true);
  }
};

// Marks every voxel centre of the box [lo, hi) in `map` as free (or occupied).
void observe(octomap::OcTree& map, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
             bool occupied = false) {
  const double r = map.getResolution();
  for (double x = lo.x() + 0.5 * r; x < hi.x(); x += r) {
    for (double y = lo.y() + 0.5 * r; y < hi.y(); y += r) {
      for (double z = lo.z() + 0.5 * r; z < hi.z(); z += r) {
        map.updateNode(
            octomap::point3d(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)),
            occupied);
      }
    }
  }
}

// Brute force: every finest voxel of every leaf, its centre's 0.5 m cell.
std::set<std::tuple<long, long, long>> brute_force_cells(const octomap::OcTree& map,
                                                         const Eigen::Vector3d& origin) {
  std::set<std::tuple<long, long, long>> cells;
  const double r = map.getResolution();
  for (auto it = map.begin_leafs(), end = map.end_leafs(); it != end; ++it) {
    const int n = static_cast<int>(std::lround(it.getSize() / r));
    const double h = 0.5 * it.getSize();
    for (int a = 0; a < n; ++a) {
      for (int b = 0; b < n; ++b) {
        for (int c = 0; c < n; ++c) {
          const Eigen::Vector3d centre(it.getX() - h + (a + 0.5) * r, it.getY() - h + (b + 0.5) * r,
                                       it.getZ() - h + (c + 0.5) * r);
          const Eigen::Vector3d q = (centre - origin) / kVolumeCellM;
          cells.emplace(static_cast<long>(std::floor(q.x())), static_cast<long>(std::floor(q.y())),
                        static_cast<long>(std::floor(q.z())));
        }
      }
    }
  }
  return cells;
}

TEST(Coverage, ReachableSetIsTheWorldFloodFill) {
  SplitBox s;
  const CoverageCounter counter(s.world, s.start, s.bounds);
  EXPECT_EQ(counter.reachable_cells(), 32U);
  EXPECT_DOUBLE_EQ(counter.reachable_volume_m3(), 4.0);
  EXPECT_DOUBLE_EQ(counter.reachable_volume_m3(),
                   s.world.reachable_free_volume_m3(s.start, s.bounds));
  EXPECT_TRUE(counter.is_reachable(Eigen::Vector3d(0.2, 0.2, 0.2)));
  EXPECT_TRUE(counter.is_reachable(Eigen::Vector3d(1.9, 1.9, 0.9)));
  EXPECT_FALSE(counter.is_reachable(Eigen::Vector3d(2.6, 1.0, 0.5)));   // behind the wall
  EXPECT_FALSE(counter.is_reachable(Eigen::Vector3d(-0.2, 1.0, 0.5)));  // outside the bounds
}

TEST(Coverage, MapThatSawHalfTheReachableRegionGivesExactVolumeAndCoverage) {
  SplitBox s;
  CoverageCounter counter(s.world, s.start, s.bounds);
  octomap::OcTree map(kRes);
  observe(map, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.0, 2.0, 1.0));  // 2 x 4 x 2 cells
  const CoverageSample c = counter.measure(map);
  EXPECT_EQ(c.explored_cells, 16U);
  EXPECT_DOUBLE_EQ(c.explored_volume_m3, 2.0);
  EXPECT_EQ(c.covered_cells, 16U);
  EXPECT_DOUBLE_EQ(c.covered_volume_m3, 2.0);
  EXPECT_DOUBLE_EQ(c.coverage, 0.5);
}

TEST(Coverage, OccupiedVoxelsCountAsKnown) {
  SplitBox s;
  CoverageCounter counter(s.world, s.start, s.bounds);
  octomap::OcTree map(kRes);
  observe(map, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.5, 0.5, 0.5), true);
  const CoverageSample c = counter.measure(map);
  EXPECT_EQ(c.explored_cells, 1U);
  EXPECT_DOUBLE_EQ(c.coverage, 1.0 / 32.0);
}

TEST(Coverage, VoxelsOutsideTheReachableSetCountAsVolumeButNotAsCoverage) {
  SplitBox s;
  CoverageCounter counter(s.world, s.start, s.bounds);
  octomap::OcTree map(kRes);
  observe(map, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.0, 2.0, 1.0));  // 16 reachable cells
  observe(map, Eigen::Vector3d(3, 0, 0), Eigen::Vector3d(4.0, 2.0, 1.0));  // 16 behind the wall
  observe(map, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1.0, 1.0, 1.5));  // 4 above the bounds
  observe(map, Eigen::Vector3d(40, 0, 0),
          Eigen::Vector3d(41.0, 0.5, 0.5));  // 2 far away (hash set)
  const CoverageSample c = counter.measure(map);
  EXPECT_EQ(c.explored_cells, 16U + 16U + 4U + 2U);
  EXPECT_DOUBLE_EQ(c.explored_volume_m3, 38 * 0.125);
  EXPECT_EQ(c.covered_cells, 16U);
  EXPECT_DOUBLE_EQ(c.coverage, 0.5);
}

TEST(Coverage, CoverageNeverExceedsOne) {
  SplitBox s;
  CoverageCounter counter(s.world, s.start, s.bounds);
  octomap::OcTree map(kRes);
  observe(map, Eigen::Vector3d(-3, -3, -3), Eigen::Vector3d(7, 5, 4));  // everything and more
  const CoverageSample c = counter.measure(map);
  EXPECT_DOUBLE_EQ(c.coverage, 1.0);
  EXPECT_EQ(c.covered_cells, counter.reachable_cells());
  EXPECT_GT(c.explored_volume_m3, counter.reachable_volume_m3());
  // Measuring again changes nothing.
  const CoverageSample again = counter.measure(map);
  EXPECT_EQ(again.explored_cells, c.explored_cells);
  EXPECT_DOUBLE_EQ(again.coverage, 1.0);
}

TEST(Coverage, MapAtAnotherResolutionIsCountedOnItsVoxelCentres) {
  SplitBox s;
  CoverageCounter counter(s.world, s.start, s.bounds);
  octomap::OcTree map(0.1);
  observe(map, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.0, 2.0, 1.0));
  const CoverageSample c = counter.measure(map);
  EXPECT_EQ(c.explored_cells, 16U);
  EXPECT_DOUBLE_EQ(c.coverage, 0.5);
}

TEST(Coverage, MapCoarserThanACellMarksOnlyCellsHoldingAVoxelCentre) {
  SplitBox s;
  CoverageCounter counter(s.world, s.start, s.bounds);
  octomap::OcTree map(1.0);
  // One 1 m voxel [0, 1)^3: its centre (0.5, 0.5, 0.5) lies in cell (1, 1, 1).
  map.updateNode(octomap::point3d(0.5F, 0.5F, 0.5F), false);
  const CoverageSample c = counter.measure(map);
  EXPECT_EQ(c.explored_cells, 1U);
  EXPECT_EQ(c.covered_cells, 1U);
}

TEST(Coverage, IncrementalMeasureMatchesAFreshCountAndBruteForce) {
  SplitBox s;
  CoverageCounter incremental(s.world, s.start, s.bounds);
  octomap::OcTree map(kRes);
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-3.0, 7.0);
  std::bernoulli_distribution occ(0.3);
  for (int round = 0; round < 5; ++round) {
    // A few random blocks (pruned into larger leaves) and scattered voxels.
    for (int b = 0; b < 4; ++b) {
      const Eigen::Vector3d lo(std::floor(u(rng)), std::floor(u(rng) / 2.0),
                               std::floor(u(rng) / 4.0));
      observe(map, lo, lo + Eigen::Vector3d(1.0, 1.0, 1.0), occ(rng));
    }
    for (int v = 0; v < 300; ++v) {
      map.updateNode(octomap::point3d(static_cast<float>(u(rng)), static_cast<float>(u(rng) / 2.0),
                                      static_cast<float>(u(rng) / 4.0)),
                     occ(rng));
    }
    const CoverageSample inc = incremental.measure(map);
    CoverageCounter fresh(s.world, s.start, s.bounds);
    const CoverageSample full = fresh.measure(map);
    const auto cells = brute_force_cells(map, s.bounds.min_m);
    std::size_t covered = 0;
    for (const auto& [i, j, k] : cells) {
      const Eigen::Vector3d centre =
          s.bounds.min_m + kVolumeCellM * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
      if (fresh.is_reachable(centre)) ++covered;
    }
    EXPECT_EQ(inc.explored_cells, cells.size()) << "round " << round;
    EXPECT_EQ(full.explored_cells, cells.size()) << "round " << round;
    EXPECT_EQ(inc.covered_cells, covered) << "round " << round;
    EXPECT_EQ(full.covered_cells, covered) << "round " << round;
    EXPECT_LE(inc.nodes_visited, full.nodes_visited);
  }
}

TEST(Coverage, ADifferentTreeOrResetStartsTheCountAgain) {
  SplitBox s;
  CoverageCounter counter(s.world, s.start, s.bounds);
  octomap::OcTree big(kRes);
  observe(big, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(2.0, 2.0, 1.0));
  EXPECT_DOUBLE_EQ(counter.measure(big).coverage, 1.0);
  const octomap::OcTree empty(kRes);
  const CoverageSample e = counter.measure(empty);
  EXPECT_EQ(e.explored_cells, 0U);
  EXPECT_DOUBLE_EQ(e.coverage, 0.0);
  EXPECT_DOUBLE_EQ(counter.measure(big).coverage, 1.0);
  big.clear();
  counter.reset();
  EXPECT_EQ(counter.measure(big).explored_cells, 0U);
}

TEST(Coverage, DegenerateBoundsGiveZeroReachableAndZeroCoverage) {
  SplitBox s;
  CoverageCounter counter(s.world, s.start, Box{});
  EXPECT_EQ(counter.reachable_cells(), 0U);
  octomap::OcTree map(kRes);
  observe(map, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.0, 1.0, 1.0));
  const CoverageSample c = counter.measure(map);
  EXPECT_DOUBLE_EQ(c.coverage, 0.0);
  EXPECT_EQ(c.explored_cells, 8U);
}

TEST(Coverage, WorldModelOverloadFlushesTheLocalWindowFirst) {
  SplitBox s;
  map::MapConfig cfg;
  cfg.resolution_m = kRes;
  cfg.window_x_m = 8.0;
  cfg.window_y_m = 8.0;
  cfg.window_z_m = 4.0;
  cfg.flush_every_scans = 100;
  cfg.max_tree_nodes = 1'000'000;
  cfg.max_memory_mb = 64;
  map::WorldModel model(cfg);
  // Rays along the reachable half at z = 0.5, from x = 0.1 to x = 1.9.
  std::vector<map::WorldRay> rays;
  for (double y = 0.125; y < 2.0; y += 0.25) {
    map::WorldRay r;
    r.origin = Eigen::Vector3f(0.1F, static_cast<float>(y), 0.6F);
    r.end = Eigen::Vector3f(1.9F, static_cast<float>(y), 0.6F);
    rays.push_back(r);
  }
  const map::IntegrateStatus st = model.insert_rays(rays);
  ASSERT_TRUE(st.ok);
  ASSERT_GT(model.dirty_voxels(), 0U);
  CoverageCounter counter(s.world, s.start, s.bounds);
  const CoverageSample c = counter.measure(model);
  EXPECT_EQ(model.dirty_voxels(), 0U);
  // The rays cross x in [0.1, 1.9] at z = 0.6 for every y row: cells x 0..3,
  // y 0..3, z 1.
  EXPECT_EQ(c.covered_cells, 16U);
  EXPECT_DOUBLE_EQ(c.coverage, 0.5);
  CoverageCounter fresh(s.world, s.start, s.bounds);
  EXPECT_EQ(fresh.measure(model.tree()).explored_cells, c.explored_cells);
}

}  // namespace
}  // namespace stage::sim
