// Depth camera simulator: geometry (a wall at a known distance, a box at the
// pixels the pinhole model puts it, the optical/body axes), the D455 noise
// model's statistics, dropouts, range gates, frame timing, determinism for a
// seed, and a rendered frame through the depth wire format.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "stage/depth/assembler.hpp"
#include "stage/depth/encoder.hpp"
#include "stage/sim/depth_sim.hpp"
#ifdef STAGE_SIM_HAVE_ALLOC_GUARD
#include "stage/core/alloc_guard.hpp"
#endif

namespace stage::sim {
namespace {

using core::from_ms;

/// A wall across x = wall_x_m .. wall_x_m + 0.2 (voxel aligned at 0.1 m),
/// optionally a box in front of it.
World wall_world(double wall_x_m, const Box* box = nullptr) {
  World w(0.1);
  Box wall;
  wall.min_m = {wall_x_m + 0.01, -12.0, -8.0};
  wall.max_m = {wall_x_m + 0.19, 12.0, 8.0};
  w.set_box(wall, true);
  if (box != nullptr) w.set_box(*box, true);
  w.finish_edits();
  return w;
}

DepthSimOptions quiet_options(std::uint32_t width = 212, std::uint32_t height = 120) {
  DepthSimOptions o;
  o.intrinsics = depth::DepthIntrinsics::d455().scaled(width, height);
  o.intrinsics.max_range_m = 10.0;
  o.noise_scale = 0.0;
  o.pixel_stride = 1;
  o.left_invalid_band = false;
  return o;
}

/// Camera body at the origin looking along +x (identity orientation).
Pose at_origin() { return Pose{}; }

double depth_m(const std::vector<std::uint16_t>& img, const depth::DepthIntrinsics& k,
               std::uint32_t u, std::uint32_t v) {
  return static_cast<double>(img[std::size_t{v} * k.width + u]) * k.depth_unit_m;
}

TEST(DepthSim, FlatWallGivesItsDistanceInEveryPixel) {
  const World w = wall_world(3.0);
  const DepthSimOptions o = quiet_options();
  DepthCameraSimulator sim(w, o, core::Time{});
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count(), 7);
  ASSERT_TRUE(sim.render(core::Time{}, at_origin(), img));
  // Depth along the optical axis, not the ray length: the same everywhere.
  for (std::uint32_t v = 0; v < o.intrinsics.height; ++v) {
    for (std::uint32_t u = 0; u < o.intrinsics.width; ++u) {
      ASSERT_NEAR(depth_m(img, o.intrinsics, u, v), 3.0, 0.0015) << u << "," << v;
    }
  }
  EXPECT_EQ(sim.counters().returns, o.intrinsics.pixel_count());
  EXPECT_EQ(sim.counters().rays, o.intrinsics.pixel_count());
}

TEST(DepthSim, BoxAppearsAtThePixelsThePinholeModelPredicts) {
  // Box up and to the left of the optical axis (body y > 0, z > 0).
  Box box;
  box.min_m = {2.01, 0.21, 0.21};
  box.max_m = {2.39, 0.79, 0.59};  // voxels span x 2.0..2.4, y 0.2..0.8, z 0.2..0.6
  const World w = wall_world(5.0, &box);
  const DepthSimOptions o = quiet_options(424, 240);
  const depth::DepthIntrinsics& k = o.intrinsics;
  DepthCameraSimulator sim(w, o, core::Time{});
  std::vector<std::uint16_t> img(k.pixel_count());
  ASSERT_TRUE(sim.render(core::Time{}, at_origin(), img));
  // Front face at x = 2.0: optical x = -y, optical y = -z.
  const double u_left = k.cx + k.fx * (-0.8 / 2.0);
  const double u_right = k.cx + k.fx * (-0.2 / 2.0);
  const double v_top = k.cy + k.fy * (-0.6 / 2.0);
  const double v_bottom = k.cy + k.fy * (-0.2 / 2.0);
  ASSERT_GT(u_left, 2.0);
  std::size_t on_box = 0;
  std::size_t on_wall = 0;
  for (std::uint32_t v = 0; v < k.height; ++v) {
    for (std::uint32_t u = 0; u < k.width; ++u) {
      const double d = depth_m(img, k, u, v);
      const bool inside = u > u_left + 1.5 && u < u_right - 1.5 && v > v_top + 1.5 && v < v_bottom - 1.5;
      // Well outside the silhouette (its inner side and bottom faces, seen
      // from the origin, reach ~4 px beyond the front face).
      const bool outside = u < u_left - 40 || u > u_right + 8 || v < v_top - 40 || v > v_bottom + 8;
      if (inside) {
        ++on_box;
        ASSERT_NEAR(d, 2.0, 0.0015) << u << "," << v;
      } else if (outside) {
        ++on_wall;
        ASSERT_NEAR(d, 5.0, 0.0015) << u << "," << v;
      }
    }
  }
  EXPECT_GT(on_box, 500U);
  EXPECT_GT(on_wall, 50'000U);
  // The box is in the upper-left quadrant of the image.
  EXPECT_LT(u_right, k.cx);
  EXPECT_LT(v_bottom, k.cy);
}

TEST(DepthSim, YawedCameraSeesTheWallOnItsLeft) {
  const World w = wall_world(3.0);
  const DepthSimOptions o = quiet_options();
  DepthCameraSimulator sim(w, o, core::Time{});
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  // Yaw 180 deg: the body x axis points to world -x, away from the wall...
  Pose away;
  away.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitZ()));
  ASSERT_TRUE(sim.render(core::Time{}, away, img));
  EXPECT_TRUE(std::all_of(img.begin(), img.end(), [](std::uint16_t d) { return d == 0; }));
  // ...yaw +45 deg: the wall (world +x) is to the camera's right: the right
  // half of the image (u > cx) sees it nearer than the left half.
  Pose diag;
  diag.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 4, Eigen::Vector3d::UnitZ()));
  ASSERT_TRUE(sim.render(sim.next_frame_due(), diag, img));
  const auto& k = o.intrinsics;
  const double right = depth_m(img, k, k.width - 1, k.height / 2);
  const double left = depth_m(img, k, 0, k.height / 2);
  EXPECT_GT(right, 0.0);
  EXPECT_TRUE(left == 0.0 || left > right);
  // Centre pixel: the optical axis meets the wall at 3 / cos(45 deg).
  EXPECT_NEAR(depth_m(img, k, static_cast<std::uint32_t>(k.cx + 0.5), static_cast<std::uint32_t>(k.cy + 0.5)),
              3.0 * std::sqrt(2.0), 0.05);
}

TEST(DepthSim, FloorBelowFillsTheLowerRowsOnly) {
  World w(0.1);
  Box floor;
  floor.min_m = {-1.0, -10.0, -0.19};
  floor.max_m = {12.0, 10.0, -0.01};  // top surface at z = 0
  w.set_box(floor, true);
  w.finish_edits();
  const DepthSimOptions o = quiet_options();
  const auto& k = o.intrinsics;
  DepthCameraSimulator sim(w, o, core::Time{});
  std::vector<std::uint16_t> img(k.pixel_count());
  Pose cam;
  cam.position_m = {0.0, 0.0, 0.5};
  ASSERT_TRUE(sim.render(core::Time{}, cam, img));
  for (std::uint32_t u = 0; u < k.width; u += 10) {
    EXPECT_EQ(img[u], 0U) << "top row sees the floor at u=" << u;
    EXPECT_GT(img[std::size_t{k.height - 1} * k.width + u], 0U) << "bottom row misses it at u=" << u;
  }
  // Bottom-centre pixel: depth z = 0.5 / tan(angle below the axis).
  const double y_over_z = (static_cast<double>(k.height - 1) - k.cy) / k.fy;
  EXPECT_NEAR(depth_m(img, k, k.width / 2, k.height - 1), 0.5 / y_over_z, 0.01);
}

TEST(DepthSim, NoiseStatisticsMatchTheD455Model) {
  const World w = wall_world(3.0);
  DepthSimOptions o = quiet_options(424, 240);
  o.noise_scale = 1.0;
  DepthCameraSimulator sim(w, o, core::Time{});
  const double sigma = 9.0 * 0.08 / (o.intrinsics.fx * 0.095);
  EXPECT_NEAR(sim.sigma_m(3.0), sigma, 1e-12);
  EXPECT_NEAR(sigma, 0.0339, 0.0005);  // ~1.1 % of 3 m at 424x240
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  ASSERT_TRUE(sim.render(core::Time{}, at_origin(), img));
  double sum = 0.0;
  double sum2 = 0.0;
  for (std::uint16_t d : img) {
    const double z = static_cast<double>(d) * 0.001;
    sum += z;
    sum2 += z * z;
  }
  const double n = static_cast<double>(img.size());
  const double mean = sum / n;
  const double sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 3.0, 0.001);
  EXPECT_NEAR(sd, sigma, 0.05 * sigma);
  // Quadratic in z: at 6 m four times the error at 3 m.
  EXPECT_NEAR(sim.sigma_m(6.0) / sim.sigma_m(3.0), 4.0, 1e-9);
}

TEST(DepthSim, SameSeedSameFrameOtherSeedOtherFrame) {
  const World w = wall_world(4.0);
  DepthSimOptions o = quiet_options();
  o.noise_scale = 1.0;
  o.dropout_probability = 0.05;
  std::vector<std::uint16_t> a(o.intrinsics.pixel_count());
  std::vector<std::uint16_t> b(a.size());
  std::vector<std::uint16_t> c(a.size());
  DepthCameraSimulator s1(w, o, core::Time{});
  DepthCameraSimulator s2(w, o, core::Time{});
  o.seed = 2;
  DepthCameraSimulator s3(w, o, core::Time{});
  ASSERT_TRUE(s1.render(core::Time{}, at_origin(), a));
  ASSERT_TRUE(s2.render(core::Time{}, at_origin(), b));
  ASSERT_TRUE(s3.render(core::Time{}, at_origin(), c));
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // Frame 1 of one simulator equals frame 1 of another: noise depends on (seed, seq).
  ASSERT_TRUE(s1.render(s1.next_frame_due(), at_origin(), a));
  ASSERT_TRUE(s2.render(s2.next_frame_due(), at_origin(), b));
  EXPECT_EQ(a, b);
}

TEST(DepthSim, DropoutsAndRangeGatesZeroPixels) {
  const World w = wall_world(3.0);
  DepthSimOptions o = quiet_options();
  o.dropout_probability = 0.3;
  DepthCameraSimulator sim(w, o, core::Time{});
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  ASSERT_TRUE(sim.render(core::Time{}, at_origin(), img));
  const auto zeros = static_cast<double>(std::count(img.begin(), img.end(), std::uint16_t{0}));
  EXPECT_NEAR(zeros / static_cast<double>(img.size()), 0.3, 0.02);
  EXPECT_EQ(sim.counters().dropouts + sim.counters().returns, img.size());

  DepthSimOptions near = quiet_options();
  near.intrinsics.max_range_m = 2.5;  // the wall at 3 m is beyond it
  DepthCameraSimulator short_sim(w, near, core::Time{});
  ASSERT_TRUE(short_sim.render(core::Time{}, at_origin(), img));
  EXPECT_TRUE(std::all_of(img.begin(), img.end(), [](std::uint16_t d) { return d == 0; }));

  DepthSimOptions far = quiet_options();
  far.intrinsics.min_range_m = 3.5;  // nearer than min-Z
  DepthCameraSimulator far_sim(w, far, core::Time{});
  ASSERT_TRUE(far_sim.render(core::Time{}, at_origin(), img));
  EXPECT_TRUE(std::all_of(img.begin(), img.end(), [](std::uint16_t d) { return d == 0; }));
  EXPECT_EQ(far_sim.counters().out_of_range, img.size());
}

TEST(DepthSim, LeftEdgeBandHasNoDepthWhereTheRightImagerCannotSee) {
  const World w = wall_world(2.0);
  DepthSimOptions o = quiet_options(848, 480);
  o.left_invalid_band = true;
  DepthCameraSimulator sim(w, o, core::Time{});
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  ASSERT_TRUE(sim.render(core::Time{}, at_origin(), img));
  const double band_px = o.intrinsics.fx * 0.095 / 2.0;  // 21.2 px at 2 m
  const auto& k = o.intrinsics;
  for (std::uint32_t v = 0; v < k.height; v += 7) {
    for (std::uint32_t u = 0; u < 40; ++u) {
      const double d = depth_m(img, k, u, v);
      if (static_cast<double>(u) < band_px - 0.5) {
        ASSERT_EQ(d, 0.0) << u << "," << v;
      } else if (static_cast<double>(u) > band_px + 0.5) {
        ASSERT_NEAR(d, 2.0, 0.0015) << u << "," << v;
      }
    }
  }
  EXPECT_EQ(sim.counters().no_match, std::size_t{22} * k.height);  // u = 0..21
}

TEST(DepthSim, FramesAreDueAtTheConfiguredRate) {
  const World w = wall_world(3.0);
  DepthSimOptions o = quiet_options(32, 24);
  o.rate_hz = 10.0;
  const core::Time t0 = core::time_from_ns(5'000'000'000);
  DepthCameraSimulator sim(w, o, t0);
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  std::vector<std::uint16_t> small(10);
  EXPECT_EQ(sim.next_frame_due(), t0);
  EXPECT_FALSE(sim.render(t0 - from_ms(1), at_origin(), img));  // not due
  EXPECT_FALSE(sim.render(t0, at_origin(), small));             // buffer too small
  ASSERT_TRUE(sim.render(t0 + from_ms(3), at_origin(), img));
  EXPECT_EQ(sim.last_seq(), 0U);
  EXPECT_EQ(sim.last_stamp(), t0 + from_ms(3));
  EXPECT_EQ(sim.next_frame_due(), t0 + from_ms(100));
  EXPECT_FALSE(sim.render(t0 + from_ms(99), at_origin(), img));
  ASSERT_TRUE(sim.render(t0 + from_ms(350), at_origin(), img));  // slots 100 and 200 missed
  EXPECT_EQ(sim.last_seq(), 1U);
  EXPECT_EQ(sim.next_frame_due(), t0 + from_ms(400));
  EXPECT_EQ(sim.counters().skipped_slots, 2U);
  EXPECT_EQ(sim.counters().frames, 2U);
  // A broken pose is refused and counted, the frame stays due.
  Pose nan_pose;
  nan_pose.position_m.x() = std::nan("");
  EXPECT_FALSE(sim.render(t0 + from_ms(400), nan_pose, img));
  Pose zero_q;
  zero_q.orientation.coeffs().setZero();
  EXPECT_FALSE(sim.render(t0 + from_ms(400), zero_q, img));
  EXPECT_EQ(sim.counters().bad_poses, 2U);
  EXPECT_EQ(sim.next_frame_due(), t0 + from_ms(400));
}

TEST(DepthSim, PixelStrideKeepsTheDepthWithFewerRays) {
  const World w = wall_world(3.0);
  DepthSimOptions o = quiet_options();
  o.pixel_stride = 4;
  DepthCameraSimulator sim(w, o, core::Time{});
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  ASSERT_TRUE(sim.render(core::Time{}, at_origin(), img));
  for (std::uint16_t d : img) ASSERT_NEAR(static_cast<double>(d) * 0.001, 3.0, 0.0015);
  EXPECT_EQ(sim.counters().rays, std::size_t{(212 + 3) / 4} * (120 / 4));
}

TEST(DepthSim, OpticalAxesMapToTheBodyFrame) {
  using V = Eigen::Vector3d;
  EXPECT_TRUE(DepthCameraSimulator::optical_to_body(V(0, 0, 1)).isApprox(V(1, 0, 0)));   // forward
  EXPECT_TRUE(DepthCameraSimulator::optical_to_body(V(1, 0, 0)).isApprox(V(0, -1, 0)));  // right
  EXPECT_TRUE(DepthCameraSimulator::optical_to_body(V(0, 1, 0)).isApprox(V(0, 0, -1)));  // down
}

TEST(DepthSim, ReadConfigRescalesTheD455AndRejectsBadValues) {
  DepthSimOptions o;
  core::config::load_string("{width: 848, height: 480, rate_hz: 30, max_range_m: 8, dropout_probability: 0.01,"
                            " pixel_stride: 2, seed: 9, noise_scale: 0.5}",
                            "sim.yaml", [&](core::config::Node& n) { read_config(n, o); });
  EXPECT_EQ(o.intrinsics.width, 848U);
  EXPECT_NEAR(o.intrinsics.fx, depth::DepthIntrinsics::d455().fx, 1e-9);
  EXPECT_DOUBLE_EQ(o.rate_hz, 30.0);
  EXPECT_DOUBLE_EQ(o.intrinsics.max_range_m, 8.0);
  EXPECT_EQ(o.pixel_stride, 2U);
  EXPECT_EQ(o.seed, 9U);
  DepthSimOptions d;
  EXPECT_EQ(d.intrinsics.width, 424U);  // the recommended sim default
  EXPECT_EQ(d.intrinsics.height, 240U);
  EXPECT_EQ(d.pixel_stride, 2U);
  EXPECT_TRUE(d.left_invalid_band);
  EXPECT_DOUBLE_EQ(d.rate_hz, 15.0);
  auto load = [](const char* yaml) {
    DepthSimOptions x;
    core::config::load_string(yaml, "sim.yaml", [&](core::config::Node& n) { read_config(n, x); });
  };
  EXPECT_THROW(load("{rate_hz: 0}"), core::config::ConfigError);
  EXPECT_THROW(load("{width: 5000}"), core::config::ConfigError);
  EXPECT_THROW(load("{min_range_m: 5, max_range_m: 4}"), core::config::ConfigError);
  EXPECT_THROW(load("{fov: 90}"), core::config::ConfigError);
  const World w(0.1);
  DepthSimOptions bad;
  bad.rate_hz = 0.0;
  EXPECT_THROW(DepthCameraSimulator(w, bad, core::Time{}), std::invalid_argument);
  bad = {};
  bad.intrinsics.fx = 0.0;
  EXPECT_THROW(DepthCameraSimulator(w, bad, core::Time{}), std::invalid_argument);
}

TEST(DepthSim, RenderedFrameRoundTripsThroughTheWireFormat) {
  const World w = wall_world(3.0);
  DepthSimOptions o = quiet_options(424, 240);
  o.noise_scale = 1.0;
  DepthCameraSimulator sim(w, o, core::time_from_ns(123));
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  Pose cam;
  cam.position_m = {0.1, 0.2, 0.3};
  ASSERT_TRUE(sim.render(core::time_from_ns(456), cam, img));
  const depth::DepthFrameView view = sim.last_frame_view(img);
  EXPECT_TRUE(view.pose.valid);
  EXPECT_EQ(view.stamp, core::time_from_ns(456));
  const depth::DepthFrameEncoder enc;
  depth::DepthFrameAssembler asm_({424, 240, 2});
  std::vector<std::uint8_t> buf(enc.max_datagram_bytes());
  const std::size_t n = enc.chunk_count(view.intrinsics);
  ASSERT_GT(n, 1U);
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t bytes = 0;
    ASSERT_EQ(enc.encode_chunk(view, i, buf, bytes), depth::EncodeStatus::kOk);
    (void)asm_.add({buf.data(), bytes});
  }
  const depth::DepthFrame* f = asm_.acquire();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->intrinsics, o.intrinsics);
  EXPECT_DOUBLE_EQ(f->pose.position_m[1], 0.2);
  EXPECT_TRUE(std::equal(img.begin(), img.end(), f->depth().begin()));
}

#ifdef STAGE_SIM_HAVE_ALLOC_GUARD
TEST(DepthSim, RenderAllocatesNothing) {
  Box box;
  box.min_m = {2.01, 0.21, 0.21};
  box.max_m = {2.39, 0.79, 0.59};
  const World w = wall_world(5.0, &box);
  DepthSimOptions o = quiet_options();
  o.noise_scale = 1.0;
  o.dropout_probability = 0.1;
  DepthCameraSimulator sim(w, o, core::Time{});
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  Pose cam;
  core::AllocationGuard guard;
  int rendered = 0;
  for (int i = 0; i < 5; ++i) {
    cam.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ()));
    rendered += sim.render(sim.next_frame_due(), cam, img) ? 1 : 0;
    const depth::DepthFrameView v = sim.last_frame_view(img);
    EXPECT_EQ(v.depth.size(), img.size());
  }
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_EQ(rendered, 5);
}
#endif

}  // namespace
}  // namespace stage::sim
