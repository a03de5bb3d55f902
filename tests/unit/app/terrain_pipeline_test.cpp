// TerrainPipeline (stage/app/terrain.hpp), the one processing step of
// stage_planner's depth thread and stage_sim lockstep: the camera pose at a
// frame's exposure comes from the base pose history times the mount; a frame
// newer than the newest pose waits while allowed and fresh, then is given up;
// a frame of another camera stream is rejected. Time is passed in.
#include <gtest/gtest.h>

#include <numbers>
#include <vector>

#include "stage/app/link_io.hpp"
#include "stage/app/terrain.hpp"
#include "stage/map/world_model.hpp"
#include "stage/traversability/snapshot.hpp"
#include "synthetic_depth.hpp"

namespace stage::app {
namespace {

namespace trav = stage::traversability;

core::Time at_ms(double ms) { return core::time_from_ns(1'000'000'000 + static_cast<std::int64_t>(ms * 1e6)); }

Eigen::Isometry3d base_at(double x, double y, double yaw) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(x, y, 0.0);
  t.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return t;
}

struct Rig {
  trav::TraversabilityOptions opt = trav::defaults_for(trav::Profile::kLegged);
  depth::DepthIntrinsics k = depth::DepthIntrinsics::d455().scaled(212, 120);
  TerrainPipeline pipeline{opt, k};
  map::PoseHistory history{map::PoseHistoryConfig{}};
  std::vector<std::uint16_t> pixels;
  depth::DepthFrameView frame(std::uint32_t seq, core::Time stamp) const {
    return {seq, stamp, k, depth::CameraPose{}, pixels};
  }
};

// A wall 2.5 m ahead of a robot at (x0, 0) facing +x, rendered from the
// pose the history will give at the frame's stamp.
std::vector<std::uint16_t> wall_ahead(const Rig& r, double x0) {
  const Eigen::Isometry3d cam = base_at(x0, 0.0, 0.0) * r.opt.base_from_camera();
  return trav::testing::render(r.k, cam, trav::testing::wall(x0 + 2.5));
}

TEST(TerrainPipeline, TheCameraPoseComesFromTheHistoryAtTheFramesStamp) {
  Rig r;
  // The robot drives along x at 4 m/s; the frame is exposed at 150 ms (x =
  // 0.6), the newest pose is at 300 ms (x = 1.2).
  for (int ms = 0; ms <= 300; ms += 20) (void)r.history.push(at_ms(ms), base_at(0.004 * ms, 0.0, 0.0));
  r.pixels = wall_ahead(r, 0.6);
  ASSERT_EQ(r.pipeline.offer(r.frame(1, at_ms(150)), r.history, at_ms(160), core::from_ms(100), true),
            FrameOutcome::kProcessed);
  const Eigen::Isometry3d expect = base_at(0.6, 0.0, 0.0) * r.opt.base_from_camera();
  EXPECT_LT((r.pipeline.last_camera_pose().translation() - expect.translation()).norm(), 1e-9);
  // The wall's face lands at x = 3.1 (an obstacle there; with the newest
  // pose it would be at 3.7), the floor before it flat.
  const auto& g = r.pipeline.grid();
  EXPECT_EQ(g.class_at({3.15, 0.0}), trav::TerrainClass::kObstacle);
  EXPECT_EQ(g.class_at({2.6, 0.0}), trav::TerrainClass::kFlat);
  EXPECT_EQ(r.pipeline.counters().processed, 1U);
}

TEST(TerrainPipeline, AFrameNewerThanTheNewestPoseWaitsThenIsProcessedOrGivenUp) {
  Rig r;
  r.pixels = wall_ahead(r, 0.0);
  const core::Duration wait = core::from_ms(100);
  // No pose at all yet: wait.
  EXPECT_EQ(r.pipeline.offer(r.frame(1, at_ms(100)), r.history, at_ms(101), wait, true), FrameOutcome::kWait);
  for (int ms = 0; ms <= 80; ms += 20) (void)r.history.push(at_ms(ms), base_at(0.0, 0.0, 0.0));
  EXPECT_EQ(r.pipeline.offer(r.frame(1, at_ms(100)), r.history, at_ms(105), wait, true), FrameOutcome::kWait);
  EXPECT_EQ(r.pipeline.counters().waits, 1U);  // one frame, however often it waits
  (void)r.history.push(at_ms(100), base_at(0.0, 0.0, 0.0));
  EXPECT_EQ(r.pipeline.offer(r.frame(1, at_ms(100)), r.history, at_ms(110), wait, true),
            FrameOutcome::kProcessed);
  // Too old to wait any longer, or not allowed to wait (at stop): no pose.
  EXPECT_EQ(r.pipeline.offer(r.frame(2, at_ms(150)), r.history, at_ms(251), wait, true), FrameOutcome::kNoPose);
  EXPECT_EQ(r.pipeline.offer(r.frame(3, at_ms(150)), r.history, at_ms(151), wait, false), FrameOutcome::kNoPose);
  // Before the oldest pose: never covered, no waiting.
  EXPECT_EQ(r.pipeline.offer(r.frame(4, at_ms(-50)), r.history, at_ms(151), wait, true), FrameOutcome::kNoPose);
  EXPECT_EQ(r.pipeline.counters().no_pose, 3U);
  EXPECT_EQ(r.pipeline.counters().processed, 1U);
}

TEST(TerrainPipeline, AFrameOfAnotherCameraStreamIsRejected) {
  Rig r;
  (void)r.history.push(at_ms(0), base_at(0.0, 0.0, 0.0));
  (void)r.history.push(at_ms(100), base_at(0.0, 0.0, 0.0));
  r.pixels = wall_ahead(r, 0.0);
  depth::DepthFrameView f = r.frame(1, at_ms(50));
  f.intrinsics.fx *= 1.01;  // another calibration
  EXPECT_EQ(r.pipeline.offer(f, r.history, at_ms(60), core::from_ms(100), true), FrameOutcome::kRejected);
  std::vector<std::uint16_t> small(100, 1000);
  depth::DepthFrameView g = r.frame(2, at_ms(50));
  g.depth = small;  // fewer pixels than the stream's size
  EXPECT_EQ(r.pipeline.offer(g, r.history, at_ms(60), core::from_ms(100), true), FrameOutcome::kRejected);
  EXPECT_EQ(r.pipeline.counters().rejected, 2U);
  EXPECT_EQ(r.pipeline.counters().processed, 0U);
}

// A legged robot standing on a 10 degree ramp (pitched 10 degrees nose up,
// REP 103: pitch -10 deg) looks up the ramp: with the full 6-DoF base pose
// the depth camera maps the ramp (cells of the ramp's height and slope,
// traversable) and the lidar's sweep lands on the ramp's surface; with the
// yaw-only pose the product had before, the same ramp would be placed 10
// degrees too low (0.5 m at 3 m ahead) and its slope read as level.
TEST(PitchedOnARamp, TheFullPoseMapsTheRampNotAWall) {
  Rig r;
  const double slope = 10.0 * std::numbers::pi / 180.0;
  // The ramp rises along +x from x = -5 (the robot stands on it at x = 0).
  const auto ramp = [slope](double x, double) { return (x + 5.0) * std::tan(slope); };
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() = Eigen::Vector3d(0.0, 0.0, ramp(0.0, 0.0));
  base.linear() = Eigen::AngleAxisd(-slope, Eigen::Vector3d::UnitY()).toRotationMatrix();
  for (int ms = 0; ms <= 200; ms += 20) (void)r.history.push(at_ms(ms), base);
  r.pixels = trav::testing::render(r.k, base * r.opt.base_from_camera(), ramp);
  ASSERT_EQ(r.pipeline.offer(r.frame(1, at_ms(100)), r.history, at_ms(110), core::from_ms(100), true),
            FrameOutcome::kProcessed);
  int cells = 0;
  for (double x = 1.5; x <= 3.5; x += 0.1) {
    const trav::CellState* c = r.pipeline.grid().cell_at({x, 0.0});
    ASSERT_NE(c, nullptr);
    if (c->cls == trav::TerrainClass::kUnknown) continue;
    ++cells;
    EXPECT_TRUE(trav::traversable(c->cls)) << "x " << x << ": " << trav::to_string(c->cls);
    EXPECT_NEAR(c->height_m, ramp(x, 0.0), 0.05) << "x " << x;
    EXPECT_NEAR(c->slope_deg, 10.0, 3.0) << "x " << x;
  }
  EXPECT_GT(cells, 10);

  // The lidar (0.6 m above the base) sees the ramp surface 2..6 m ahead.
  map::MapConfig mc{};
  map::WorldModel world(mc);
  std::vector<map::PointXYZT> pts;
  Eigen::Isometry3d mount = Eigen::Isometry3d::Identity();
  mount.translation() = Eigen::Vector3d(0.0, 0.0, 0.6);
  const Eigen::Isometry3d sensor_from_world = (base * mount).inverse();
  for (double x = 2.0; x <= 6.0; x += 0.05) {
    for (double y = -1.0; y <= 1.0; y += 0.05) {
      const Eigen::Vector3d p = sensor_from_world * Eigen::Vector3d(x, y, ramp(x, y));
      pts.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), 0U});
    }
  }
  const map::ScanView view{pts, at_ms(100), at_ms(100)};
  ASSERT_EQ(integrate_sweep(world, view, r.history, mount, at_ms(110), core::from_ms(100), true),
            SweepOutcome::kIntegrated);
  for (double x = 3.0; x <= 5.0; x += 0.5) {
    // Occupied voxels at the ramp's surface (within a voxel), nothing
    // occupied from 0.4 m above it up to the robot's height (no wall).
    bool surface = false;
    for (double dz = -0.25; dz <= 0.25; dz += 0.05) {
      surface |= world.occupancy({x, 0.0, ramp(x, 0.0) + dz}) == map::Occupancy::kOccupied;
    }
    EXPECT_TRUE(surface) << "x " << x;
    for (double dz = 0.4; dz <= 1.5; dz += 0.1) {
      EXPECT_NE(world.occupancy({x, 0.0, ramp(x, 0.0) + dz}), map::Occupancy::kOccupied) << "x " << x << " dz " << dz;
    }
  }
  // The yaw-only pose would put the point 3 m up the ramp this much lower.
  const Eigen::Vector3d seen = sensor_from_world * Eigen::Vector3d(3.0, 0.0, ramp(3.0, 0.0));
  Eigen::Isometry3d yaw_only = base;
  yaw_only.linear().setIdentity();
  EXPECT_GT(((base * mount) * seen - (yaw_only * mount) * seen).norm(), 0.5);
}

TEST(TerrainSnapshots, TheGridPictureIsAMapSeenFromAboveAndReadsBack) {
  Rig r;
  for (int ms = 0; ms <= 100; ms += 20) (void)r.history.push(at_ms(ms), base_at(0.0, 0.0, 0.0));
  r.pixels = wall_ahead(r, 0.0);
  ASSERT_EQ(r.pipeline.offer(r.frame(1, at_ms(50)), r.history, at_ms(60), core::from_ms(100), true),
            FrameOutcome::kProcessed);
  const auto& g = r.pipeline.grid();
  const cv::Mat img = trav::grid_class_image(g);
  ASSERT_EQ(img.rows, static_cast<int>(g.cells_per_side()));
  // Row 0 is the northern edge: the cell at world (2.55, 0.0) (the wall's
  // face) is at column ix - origin.ix, row (origin.iy + n - 1) - iy.
  ASSERT_EQ(g.class_at({2.55, 0.0}), trav::TerrainClass::kObstacle);
  const trav::CellKey k = g.key_of({2.55, 0.0});
  const int col = k.ix - g.origin().ix;
  const int row = g.origin().iy + img.rows - 1 - k.iy;
  EXPECT_EQ(img.at<std::uint8_t>(row, col), static_cast<std::uint8_t>(trav::TerrainClass::kObstacle));
  const std::string path = ::testing::TempDir() + "/terrain_grid_test.pgm";
  ASSERT_EQ(trav::write_pgm(img, path), "");
  const trav::PgmImage back = trav::read_pgm(path);
  ASSERT_EQ(back.width, img.cols);
  ASSERT_EQ(back.height, img.rows);
  EXPECT_TRUE(std::equal(back.pixels.begin(), back.pixels.end(), img.datastart));
  EXPECT_THROW((void)trav::read_pgm(path + ".missing"), std::runtime_error);
}

}  // namespace
}  // namespace stage::app
