// The per-scan path (insert_scan + update_frontiers, without a write-back)
// and the planner queries of stage::map::WorldModel allocate nothing
// (CONVENTIONS: prove it with a counting operator new, stage::alloc_guard).
// Write-back (flush) creates OctoMap nodes and is excluded on purpose.
#include <gtest/gtest.h>

#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/map/world_model.hpp"
#include "synthetic_scans.hpp"

namespace stage::map {
namespace {

TEST(WorldModelAllocation, ScanIntegrationAndQueriesAllocateNothingAfterWarmUp) {
  MapConfig c;
  c.resolution_m = 0.2;
  c.max_hit_range_m = 10.0;
  c.max_free_range_m = 10.0;
  c.window_x_m = 12.0;
  c.window_y_m = 12.0;
  c.window_z_m = 6.0;
  c.flush_every_scans = 1000;  // no write-back inside the measured scans
  c.max_frontiers = 1u << 14;
  c.max_outside_keys = 1u << 14;
  WorldModel map(c);
  const auto world = testing::box_room({-2.1, -2.1, 0.1}, {2.1, 2.1, 2.3});
  testing::SensorModel m;
  m.rings = 32;
  m.min_elevation_deg = -60;
  m.max_elevation_deg = 60;
  m.azimuths = 240;
  const Eigen::Isometry3d T0 = testing::pose_at(0.03, 0.07, 1.05);
  const Eigen::Isometry3d T1 = testing::pose_at(0.33, -0.2, 1.05, 0.3);
  const auto p0 = testing::make_scan(world, [&](double) { return T0; }, m);
  const auto p1 = testing::make_scan(world, [&](double) { return T1; }, m);
  const ScanView s0{p0, stage::core::time_from_ns(0), stage::core::time_from_ns(100'000'000)};
  const ScanView s1{p1, stage::core::time_from_ns(0), stage::core::time_from_ns(100'000'000)};
  ASSERT_TRUE(map.integrate(s0, T0).ok);  // warm-up: places the window, first touches
  std::vector<FrontierCluster> clusters(32);
  std::vector<Eigen::Vector3f> box_frontiers(1024);
  const GainRays rays{GainRayOptions{}};
  PoseHistory history{PoseHistoryConfig{512, stage::core::from_ms(200)}};  // T0 before the sweep, T1 after
  ASSERT_EQ(history.push(stage::core::time_from_ns(-10'000'000), T0), PosePushResult::kOk);

  stage::core::AllocationGuard guard;
  // fw_rx's side (PoseFeed pushes) and the planner's per-point deskew.
  EXPECT_EQ(history.push(stage::core::time_from_ns(110'000'000), T1), PosePushResult::kOk);
  EXPECT_TRUE(map.integrate(s1, history, Eigen::Isometry3d::Identity()).ok);
  IntegrateStatus st = map.integrate(s1, T0, T1);  // deskewed, new voxels, frontier changes
  EXPECT_TRUE(st.ok);
  EXPECT_GT(st.updated_voxels, 0u);
  st = map.integrate(s0, T0);
  EXPECT_TRUE(st.ok);
  const VolumetricGain g = map.gain({0.5, 0.5, 1.1});
  const bool free_segment = map.segment_free({-1.0, 0.0, 1.1}, {1.0, 0.0, 1.1});
  const RayHit hit = map.cast_ray({0.0, 0.0, 1.1}, {1.0, 0.0, 0.0}, 5.0);
  const auto ground = map.ground_height({0.5, 0.5, 1.1});
  const std::size_t n = map.frontier_clusters(clusters);
  const VolumetricGain rg = map.ray_gain({0.5, 0.5, 1.1}, 0.3, rays);
  const std::size_t in_box = map.frontiers_in_box({-3.0, -3.0, 0.0}, {3.0, 3.0, 3.0}, box_frontiers);
  const std::size_t in_big_box = map.frontiers_in_box({-1e3, -1e3, -1e3}, {1e3, 1e3, 1e3}, box_frontiers);
  EXPECT_EQ(guard.allocations(), 0u);

  // The answers are real (the guard did not just measure an idle map).
  EXPECT_GT(g.free, 0u);
  EXPECT_TRUE(free_segment);
  EXPECT_EQ(hit.kind, RayHit::Kind::kOccupied);
  EXPECT_TRUE(ground.has_value());
  EXPECT_GT(n, 0u);
  EXPECT_GT(rg.free, 0u);
  EXPECT_GT(in_box, 0u);
  EXPECT_EQ(in_big_box, map.frontier_count());
}

}  // namespace
}  // namespace stage::map
