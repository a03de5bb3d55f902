// The traversability core on synthetic depth frames (docs/traversability.md
// "Tests"): classes match the geometry, the grid keeps what it saw, the
// refinement of RefinePathSegment, bad input, options.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>

#include "stage/core/config.hpp"
#include "stage/traversability/frame_processor.hpp"
#include "stage/traversability/refine.hpp"
#include "synthetic_depth.hpp"

namespace stage::traversability {
namespace {

using testing::camera_pose;
using testing::render;

const depth::DepthIntrinsics kSmall = depth::DepthIntrinsics::d455().scaled(424, 240);

/// Share of each class among the measured (not unknown) grid cells whose
/// centres lie in [x0, x1] x [y0, y1]; `known`: the share of measured cells.
struct Shares {
  std::array<double, 5> share{};
  int cells = 0;
  double known = 0.0;
  double operator[](TerrainClass c) const { return share[static_cast<std::size_t>(c)]; }
};
Shares shares(const TraversabilityGrid& g, double x0, double x1, double y0, double y1) {
  Shares s;
  std::array<int, 5> n{};
  for (double y = y0 + 0.05; y < y1; y += g.cell_m()) {
    for (double x = x0 + 0.05; x < x1; x += g.cell_m()) {
      ++n[static_cast<std::size_t>(g.class_at({x, y}))];
      ++s.cells;
    }
  }
  const int known = s.cells - n[0];
  s.known = s.cells ? double(known) / s.cells : 0.0;
  for (std::size_t i = 1; i < 5; ++i) s.share[i] = known ? double(n[i]) / known : 0.0;
  return s;
}

struct Scene {
  TraversabilityOptions opt = defaults_for(Profile::kLegged);
  FrameProcessor proc{opt, kSmall};
  FrameResult run(const testing::HeightField& h, double yaw = 0.0, const testing::NoiseModel& n = {}) {
    const Eigen::Isometry3d pose = camera_pose(opt.base_from_camera(), 0.0, 0.0, yaw);
    const auto img = render(proc.intrinsics(), pose, h, n);
    return proc.process(img, pose);
  }
};

TEST(Traversability, FlatFloorIsFlat) {
  Scene s;
  ASSERT_EQ(s.run(testing::flat()), FrameResult::kOk);
  const Shares sh = shares(s.proc.grid(), 1.2, 3.0, -0.5, 0.5);
  EXPECT_GT(sh.known, 0.99);
  EXPECT_GT(sh[TerrainClass::kFlat], 0.99);
  EXPECT_GT(s.proc.counters().last_cells_measured, 200U);
  // The class image: every pixel with depth is flat.
  const cv::Mat& cls = s.proc.class_image();
  int flat = 0;
  int other = 0;
  for (int v = 0; v < cls.rows; ++v) {
    for (int u = 0; u < cls.cols; ++u) {
      const auto c = static_cast<TerrainClass>(cls.at<std::uint8_t>(v, u));
      if (c == TerrainClass::kFlat) ++flat;
      else if (c != TerrainClass::kUnknown) ++other;
    }
  }
  EXPECT_GT(flat, 20000);
  EXPECT_LT(other, flat / 100);
  EXPECT_LT(s.proc.grid().cost_at({2.0, 0.0}), 0.1F);
}

TEST(Traversability, RampUnderTheSlopeLimitIsFlat) {
  Scene s;
  ASSERT_EQ(s.run(testing::ramp(s.opt.max_slope_deg - 2.0)), FrameResult::kOk);
  const Shares sh = shares(s.proc.grid(), 1.6, 2.6, -0.4, 0.4);
  EXPECT_GT(sh[TerrainClass::kFlat], 0.95);
  const CellState* c = s.proc.grid().cell_at({2.0, 0.0});
  ASSERT_NE(c, nullptr);
  EXPECT_NEAR(c->slope_deg, s.opt.max_slope_deg - 2.0, 1.0);
}

TEST(Traversability, RampOverTheSlopeLimitIsObstacle) {
  Scene s;
  ASSERT_EQ(s.run(testing::ramp(s.opt.max_slope_deg + 2.0)), FrameResult::kOk);
  const Shares sh = shares(s.proc.grid(), 1.6, 2.6, -0.4, 0.4);
  EXPECT_GT(sh[TerrainClass::kObstacle], 0.95);
  // The ground before the ramp stays flat.
  EXPECT_GT(shares(s.proc.grid(), 0.8, 1.0, -0.3, 0.3)[TerrainClass::kFlat], 0.95);
}

TEST(Traversability, StepUnderTheLimitIsStepOverIsObstacle) {
  // The edge on a cell boundary (x = 2.0) and inside a cell (x = 2.05).
  for (const double x0 : {2.0, 2.05}) {
    for (const double dh : {-0.03, +0.03}) {
      Scene s;
      const double h = s.opt.max_step_m + dh;
      ASSERT_EQ(s.run(testing::step(h, x0)), FrameResult::kOk);
      const TerrainClass expect = dh < 0 ? TerrainClass::kStep : TerrainClass::kObstacle;
      // At cell resolution: the worst class within one cell of the edge is
      // the expected one, and the edge is found on both sides of it.
      auto worst = [&](double xa, double xb) {
        TerrainClass w = TerrainClass::kFlat;
        for (double x = xa; x <= xb + 1e-9; x += 0.05) w = std::max(w, s.proc.grid().class_at({x, 0.0}));
        return w;
      };
      EXPECT_EQ(worst(x0 - 0.1, x0 + 0.1), expect) << h << " at " << x0;
      EXPECT_NE(s.proc.grid().class_at({x0 - 0.01, 0.0}), TerrainClass::kFlat) << h << " at " << x0;
      EXPECT_NE(s.proc.grid().class_at({x0 + 0.01, 0.0}), TerrainClass::kFlat) << h << " at " << x0;
      // Away from the edge (beyond the 5 x 5 plane window): flat on both levels.
      EXPECT_GT(shares(s.proc.grid(), 1.2, 1.7, -0.3, 0.3)[TerrainClass::kFlat], 0.95) << h;
      EXPECT_GT(shares(s.proc.grid(), 2.4, 3.0, -0.3, 0.3)[TerrainClass::kFlat], 0.95) << h;
      const CellState* top = s.proc.grid().cell_at({2.5, 0.0});
      ASSERT_NE(top, nullptr);
      EXPECT_NEAR(top->height_m, h, 0.01);
    }
  }
}

TEST(Traversability, GravelIsRough) {
  Scene s;
  ASSERT_EQ(s.run(testing::gravel(0.15, 42, 0.1)), FrameResult::kOk);
  const Shares sh = shares(s.proc.grid(), 1.4, 2.6, -0.5, 0.5);
  EXPECT_GT(sh.known, 0.5);  // the rest hides behind stones
  EXPECT_LT(sh[TerrainClass::kFlat], 0.3);  // measured 0.23 (seed 42)
  EXPECT_GT(sh[TerrainClass::kRough] + sh[TerrainClass::kStep], 0.7);
  EXPECT_LT(sh[TerrainClass::kObstacle], 0.05);
}

TEST(Traversability, WallIsObstacleAndTheFloorBeforeItFlat) {
  Scene s;
  ASSERT_EQ(s.run(testing::wall(2.5)), FrameResult::kOk);
  EXPECT_EQ(s.proc.grid().class_at({2.55, 0.0}), TerrainClass::kObstacle);
  EXPECT_EQ(s.proc.grid().class_at({2.45, 0.0}), TerrainClass::kObstacle);  // the cell next to it
  EXPECT_GT(shares(s.proc.grid(), 1.2, 2.3, -0.4, 0.4)[TerrainClass::kFlat], 0.95);
  // Behind the wall: never seen.
  EXPECT_EQ(s.proc.grid().class_at({3.5, 0.0}), TerrainClass::kUnknown);
}

TEST(Traversability, MissingDepthIsUnknown) {
  Scene s;
  const std::vector<std::uint16_t> zeros(kSmall.pixel_count(), 0);
  ASSERT_EQ(s.proc.process(zeros, camera_pose(s.opt.base_from_camera(), 0, 0, 0)), FrameResult::kOk);
  EXPECT_EQ(cv::countNonZero(s.proc.class_image()), 0);  // kUnknown == 0
  EXPECT_EQ(s.proc.counters().last_valid_pixels, 0U);
  EXPECT_EQ(s.proc.grid().count(TerrainClass::kUnknown),
            s.proc.grid().cells_per_side() * s.proc.grid().cells_per_side());
  EXPECT_FLOAT_EQ(s.proc.cost_image().at<float>(100, 100), kUnknownCost);
}

TEST(Traversability, D455NoiseModelKeepsTheFloorFlatAndTheWallAnObstacle) {
  // The depth simulator's model and default subpixel 0.08 at the native
  // 848x480 size (emulated: synthetic_depth.hpp), cells out to 3.5 m.
  TraversabilityOptions opt = defaults_for(Profile::kLegged);
  FrameProcessor proc(opt, depth::DepthIntrinsics::d455());
  const Eigen::Isometry3d pose = camera_pose(opt.base_from_camera(), 0, 0, 0);
  auto img = render(proc.intrinsics(), pose, testing::flat(), {0.08, depth::DepthIntrinsics::kD455BaselineM, 7});
  ASSERT_EQ(proc.process(img, pose), FrameResult::kOk);
  EXPECT_GT(shares(proc.grid(), 1.2, 3.5, -0.6, 0.6)[TerrainClass::kFlat], 0.97);
  img = render(proc.intrinsics(), pose, testing::wall(3.0), {0.08, depth::DepthIntrinsics::kD455BaselineM, 8});
  ASSERT_EQ(proc.process(img, pose), FrameResult::kOk);
  EXPECT_EQ(proc.grid().class_at({3.05, 0.0}), TerrainClass::kObstacle);
  EXPECT_GT(shares(proc.grid(), 1.2, 2.7, -0.4, 0.4)[TerrainClass::kFlat], 0.95);
}

TEST(Traversability, AerialProfileIsObstacleOrFree) {
  TraversabilityOptions opt = defaults_for(Profile::kAerial);
  opt.mount_z_m = 0.5;
  opt.mount_pitch_deg = 20.0;
  FrameProcessor proc(opt, kSmall);
  const Eigen::Isometry3d pose = camera_pose(opt.base_from_camera(), 0, 0, 0);
  ASSERT_EQ(proc.process(render(kSmall, pose, testing::step(0.2, 2.05)), pose), FrameResult::kOk);
  EXPECT_EQ(proc.grid().class_at({2.05, 0.0}), TerrainClass::kFlat);  // free: a 0.2 m step is no obstacle
  EXPECT_EQ(proc.grid().count(TerrainClass::kStep) + proc.grid().count(TerrainClass::kRough), 0U);
  ASSERT_EQ(proc.process(render(kSmall, pose, testing::wall(2.5)), pose), FrameResult::kOk);
  EXPECT_EQ(proc.grid().class_at({2.55, 0.0}), TerrainClass::kObstacle);
}

TEST(Traversability, GridKeepsAClassAfterTheCameraTurnsAway) {
  Scene s;
  ASSERT_EQ(s.run(testing::wall(2.5)), FrameResult::kOk);
  ASSERT_EQ(s.proc.grid().class_at({2.55, 0.0}), TerrainClass::kObstacle);
  // Turned around: the camera now sees the floor behind the robot.
  for (int i = 0; i < 3; ++i) ASSERT_EQ(s.run(testing::wall(2.5), std::numbers::pi), FrameResult::kOk);
  EXPECT_EQ(s.proc.grid().class_at({2.55, 0.0}), TerrainClass::kObstacle);
  EXPECT_EQ(s.proc.grid().class_at({1.5, 0.0}), TerrainClass::kFlat);
  EXPECT_EQ(s.proc.grid().class_at({-1.5, 0.0}), TerrainClass::kFlat);
}

TEST(TraversabilityGrid, ScrollsByRingIndexingAndForgetsWhatLeaves) {
  TraversabilityGrid g(120, 0.1);
  const CellKey k = g.key_of({2.0, 1.0});
  const std::int32_t idx = g.index_of(k);
  ASSERT_GE(idx, 0);
  g.at_index(idx).cls = TerrainClass::kObstacle;
  g.recenter({3.0, -2.0});  // 3 m east, 2 m south: the cell is still inside
  EXPECT_EQ(g.class_at({2.0, 1.0}), TerrainClass::kObstacle);
  EXPECT_EQ(g.index_of(k), idx);  // the storage did not move
  EXPECT_EQ(g.count(TerrainClass::kObstacle), 1U);
  g.recenter({-5.0, 0.0});  // the cell (x = 2) is now outside [-11, 1)
  EXPECT_EQ(g.class_at({2.0, 1.0}), TerrainClass::kUnknown);
  g.recenter({3.0, -2.0});  // back: it entered again, cleared
  EXPECT_EQ(g.class_at({2.0, 1.0}), TerrainClass::kUnknown);
  EXPECT_EQ(g.count(TerrainClass::kObstacle), 0U);
  g.recenter({1000.0, 1000.0});
  EXPECT_NEAR(g.center_m().x(), 1000.0, 0.1);
  EXPECT_EQ(g.class_at({std::numeric_limits<double>::quiet_NaN(), 0.0}), TerrainClass::kUnknown);
}

TEST(Refinement, MovesAnEndPointOffAnObstacleOntoFlatGroundAndLeavesAFlatOneAlone) {
  Scene s;
  ASSERT_EQ(s.run(testing::wall(2.5)), FrameResult::kOk);
  const TraversabilityGrid& g = s.proc.grid();
  SegmentEndRefiner r(g.cells_per_side());
  // On the wall: moved to flat ground in front of it (reachable from the robot's
  // neighbourhood, not behind the wall, which is unknown).
  const Eigen::Vector2d on_wall(2.6, 0.0);
  const RefineResult moved = r.refine(g, on_wall, 0.6, Eigen::Vector2d(1.2, 0.0));
  ASSERT_TRUE(moved.found);
  EXPECT_TRUE(moved.moved);
  EXPECT_EQ(moved.cls, TerrainClass::kFlat);
  EXPECT_EQ(g.class_at(moved.end_m), TerrainClass::kFlat);
  EXPECT_LT(moved.end_m.x(), 2.5);
  EXPECT_LE(moved.distance_m, 0.6 + 1e-9);
  // The same without a robot position: from the end point's neighbourhood.
  const RefineResult near = r.refine(g, on_wall, 0.6);
  ASSERT_TRUE(near.found);
  EXPECT_EQ(near.cls, TerrainClass::kFlat);
  // Flat: stays exactly where it is.
  const Eigen::Vector2d flat(1.73, 0.11);
  const RefineResult same = refine_segment_end(g, flat, 0.6);
  ASSERT_TRUE(same.found);
  EXPECT_FALSE(same.moved);
  EXPECT_EQ(same.end_m, flat);
  // Nothing traversable near: no alternative.
  const RefineResult none = r.refine(g, {3.8, 0.0}, 0.3);
  EXPECT_FALSE(none.found);
  EXPECT_EQ(none.end_m, Eigen::Vector2d(3.8, 0.0));
}

TEST(Refinement, PrefersTheLowestCostThenTheNearest) {
  TraversabilityGrid g(40, 0.1);
  for (double y = -1.0; y < 1.0; y += 0.1) {
    for (double x = -1.0; x < 1.0; x += 0.1) {
      const std::int32_t i = g.index_of(g.key_of({x + 0.05, y + 0.05}));
      g.at_index(i).cls = TerrainClass::kRough;
      g.at_index(i).cost = 0.4F;
    }
  }
  auto set = [&](double x, double y, TerrainClass c, float cost) {
    CellState& cs = g.at_index(g.index_of(g.key_of({x, y})));
    cs.cls = c;
    cs.cost = cost;
  };
  set(0.05, 0.05, TerrainClass::kObstacle, kObstacleCost);
  set(0.35, 0.05, TerrainClass::kFlat, 0.1F);
  set(-0.25, 0.05, TerrainClass::kFlat, 0.1F);  // same cost, nearer: chosen
  const RefineResult r = refine_segment_end(g, {0.05, 0.05}, 0.5);
  ASSERT_TRUE(r.found);
  EXPECT_NEAR(r.end_m.x(), -0.25, 1e-9);
  EXPECT_NEAR(r.end_m.y(), 0.05, 1e-9);
}

TEST(Traversability, BadInputIsACountedDropNeverACrash) {
  Scene s;
  const Eigen::Isometry3d good = camera_pose(s.opt.base_from_camera(), 0, 0, 0);
  const auto img = render(kSmall, good, testing::flat());
  Eigen::Isometry3d nan_pose = good;
  nan_pose.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(s.proc.process(img, nan_pose), FrameResult::kBadPose);
  Eigen::Isometry3d scaled = good;
  scaled.linear() *= 2.0;
  EXPECT_EQ(s.proc.process(img, scaled), FrameResult::kBadPose);
  EXPECT_EQ(s.proc.counters().dropped_pose, 2U);
  const std::vector<std::uint16_t> small(100, 1000);
  EXPECT_EQ(s.proc.process(small, good), FrameResult::kBadSize);
  EXPECT_EQ(s.proc.process(std::span<const std::uint16_t>{}, good), FrameResult::kBadSize);
  EXPECT_EQ(s.proc.process(cv::Mat(10, 10, CV_32FC1, cv::Scalar(1.0)), good), FrameResult::kBadSize);
  EXPECT_EQ(s.proc.process(cv::Mat(240, 424, CV_16UC1, cv::Scalar(1000)), good), FrameResult::kBadSize);
  EXPECT_EQ(s.proc.counters().dropped_size, 4U);
  depth::DepthFrameView view{1, {}, depth::DepthIntrinsics::d455(), {}, img};
  EXPECT_EQ(s.proc.process(view), FrameResult::kBadIntrinsics);
  view.intrinsics = kSmall;
  EXPECT_EQ(s.proc.process(view), FrameResult::kBadPose);  // pose not valid
  EXPECT_EQ(s.proc.counters().frames, 0U);
  EXPECT_EQ(s.proc.grid().count(TerrainClass::kUnknown), 120U * 120U);
  // A good frame through the view: as the direct call.
  const Eigen::Quaterniond q(good.linear());
  view.pose = {true, {good.translation().x(), good.translation().y(), good.translation().z()}, {q.w(), q.x(), q.y(), q.z()}};
  EXPECT_EQ(s.proc.process(view), FrameResult::kOk);
  EXPECT_EQ(s.proc.grid().class_at({2.0, 0.0}), TerrainClass::kFlat);
}

TEST(Traversability, FloatMetresGiveTheSameAsMillimetres) {
  Scene a;
  Scene b;
  const Eigen::Isometry3d pose = camera_pose(a.opt.base_from_camera(), 0, 0, 0);
  const auto img = render(kSmall, pose, testing::step(0.12, 2.05));
  cv::Mat metres(static_cast<int>(kSmall.height), static_cast<int>(kSmall.width), CV_32FC1);
  for (std::size_t i = 0; i < img.size(); ++i) metres.ptr<float>(0)[i] = static_cast<float>(img[i] * 0.001);
  ASSERT_EQ(a.proc.process(img, pose), FrameResult::kOk);
  ASSERT_EQ(b.proc.process(metres, pose), FrameResult::kOk);
  cv::Mat diff;
  cv::compare(a.proc.class_image(), b.proc.class_image(), diff, cv::CMP_NE);
  EXPECT_LT(cv::countNonZero(diff), static_cast<int>(img.size() / 1000));
}

TEST(Traversability, BaselineGivesTheSameOutputs) {
  for (const auto& scene : {testing::flat(), testing::step(0.12, 2.05), testing::wall(2.5), testing::gravel(0.15, 3, 0.1)}) {
    Scene a;
    Scene b;
    const Eigen::Isometry3d pose = camera_pose(a.opt.base_from_camera(), 0.31, -0.17, 0.2);
    const auto img = render(kSmall, pose, scene);
    ASSERT_EQ(a.proc.process(img, pose), FrameResult::kOk);
    ASSERT_EQ(b.proc.process_baseline(img, pose), FrameResult::kOk);
    cv::Mat diff;
    cv::compare(a.proc.class_image(), b.proc.class_image(), diff, cv::CMP_NE);
    EXPECT_LE(cv::countNonZero(diff), static_cast<int>(img.size() / 2000));
    EXPECT_EQ(a.proc.counters().last_valid_pixels, b.proc.counters().last_valid_pixels);
  }
}

TEST(TraversabilityOptions, ReadConfigIsStrictWithRangesAndProfileDefaults) {
  TraversabilityOptions o;
  core::config::load_string("profile: aerial\ncell_m: 0.05\ngrid_size_m: 14\n", "t.yaml",
                            [&](core::config::Node& n) { read_config(n, o); });
  EXPECT_EQ(o.profile, Profile::kAerial);
  EXPECT_DOUBLE_EQ(o.max_step_m, defaults_for(Profile::kAerial).max_step_m);
  EXPECT_DOUBLE_EQ(o.cell_m, 0.05);
  EXPECT_EQ(o.cells_per_side(), 280U);
  auto bad = [](const std::string& text) {
    TraversabilityOptions x;
    EXPECT_THROW(core::config::load_string(text, "t.yaml", [&](core::config::Node& n) { read_config(n, x); }),
                 core::config::ConfigError)
        << text;
  };
  bad("cell_m: 5\n");
  bad("no_such_key: 1\n");
  bad("profile: boat\n");
  bad("step_min_m: 0.3\nmax_step_m: 0.2\n");
  bad("grid_size_m: 6\nmax_range_m: 6\n");
  EXPECT_THROW(FrameProcessor(TraversabilityOptions{.cell_m = 0.0}, kSmall), std::invalid_argument);
}

}  // namespace
}  // namespace stage::traversability
