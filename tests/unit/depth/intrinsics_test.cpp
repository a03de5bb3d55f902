// DepthIntrinsics: the D455 defaults from its datasheet field of view, scaling
// to other resolutions, validation.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "stage/depth/frame.hpp"

namespace stage::depth {
namespace {

double deg(double d) { return d * std::numbers::pi / 180.0; }

TEST(DepthIntrinsics, D455DefaultsGiveTheDatasheetFieldOfView) {
  const DepthIntrinsics k = DepthIntrinsics::d455();
  EXPECT_EQ(k.width, 848U);
  EXPECT_EQ(k.height, 480U);
  EXPECT_NEAR(k.fx, 424.0 / std::tan(deg(43.5)), 1e-9);
  EXPECT_NEAR(k.fy, 240.0 / std::tan(deg(29.0)), 1e-9);
  EXPECT_DOUBLE_EQ(k.cx, 423.5);
  EXPECT_DOUBLE_EQ(k.cy, 239.5);
  EXPECT_DOUBLE_EQ(k.depth_unit_m, 0.001);
  // Horizontal FOV from the pixel edges back to 87 deg, vertical to 58 deg.
  EXPECT_NEAR(2.0 * std::atan((k.cx + 0.5) / k.fx) * 180.0 / std::numbers::pi, 87.0, 1e-9);
  EXPECT_NEAR(2.0 * std::atan((k.cy + 0.5) / k.fy) * 180.0 / std::numbers::pi, 58.0, 1e-9);
  EXPECT_EQ(k.problem(), nullptr);
  EXPECT_EQ(k.pixel_count(), 848U * 480U);
}

TEST(DepthIntrinsics, ScaledKeepsTheFieldOfView) {
  const DepthIntrinsics k = DepthIntrinsics::d455().scaled(424, 240);
  EXPECT_EQ(k.width, 424U);
  EXPECT_EQ(k.height, 240U);
  EXPECT_NEAR(k.fx, DepthIntrinsics::d455().fx / 2.0, 1e-9);
  EXPECT_NEAR(k.fy, DepthIntrinsics::d455().fy / 2.0, 1e-9);
  EXPECT_DOUBLE_EQ(k.cx, 211.5);
  EXPECT_DOUBLE_EQ(k.cy, 119.5);
  EXPECT_NEAR(2.0 * std::atan((k.cx + 0.5) / k.fx) * 180.0 / std::numbers::pi, 87.0, 1e-9);
  const DepthIntrinsics back = k.scaled(848, 480);
  EXPECT_NEAR(back.fx, DepthIntrinsics::d455().fx, 1e-9);
  EXPECT_NEAR(back.cx, 423.5, 1e-9);
}

TEST(DepthIntrinsics, ProblemNamesBadValues) {
  DepthIntrinsics k;
  k.width = 0;
  EXPECT_NE(k.problem(), nullptr);
  EXPECT_THROW(k.validate(), std::invalid_argument);
  k = {};
  k.fx = std::nan("");
  EXPECT_NE(k.problem(), nullptr);
  k = {};
  k.depth_unit_m = 0.0;
  EXPECT_NE(k.problem(), nullptr);
  k = {};
  k.min_range_m = 7.0;  // above max
  EXPECT_NE(k.problem(), nullptr);
  k = {};
  k.width = 9000;
  EXPECT_NE(k.problem(), nullptr);
  EXPECT_NO_THROW(DepthIntrinsics{}.validate());
}

TEST(DepthIntrinsics, PixelsDeprojectIntoTheOpticalAndBodyFrames) {
  const DepthIntrinsics k = DepthIntrinsics::d455();
  const auto centre = pixel_to_optical(k, k.cx, k.cy, 2.0);
  EXPECT_DOUBLE_EQ(centre[0], 0.0);
  EXPECT_DOUBLE_EQ(centre[1], 0.0);
  EXPECT_DOUBLE_EQ(centre[2], 2.0);
  // Right edge, top row: x right (> 0), y down (< 0 above the centre).
  const auto p = pixel_to_optical(k, 847.0, 0.0, 2.0);
  EXPECT_NEAR(p[0], 2.0 * 423.5 / k.fx, 1e-12);
  EXPECT_NEAR(p[1], -2.0 * 239.5 / k.fy, 1e-12);
  const auto b = optical_to_body(p);
  EXPECT_DOUBLE_EQ(b[0], 2.0);    // forward
  EXPECT_LT(b[1], 0.0);           // right of the camera: y < 0
  EXPECT_GT(b[2], 0.0);           // above: z > 0
}

TEST(CameraPose, WellFormedNeedsFiniteValuesAndAUnitQuaternion) {
  CameraPose p;
  EXPECT_TRUE(is_well_formed(p));
  p.valid = true;
  EXPECT_TRUE(is_well_formed(p));
  p.orientation_wxyz = {2, 0, 0, 0};
  EXPECT_FALSE(is_well_formed(p));
  p.orientation_wxyz = {1, 0, 0, 0};
  p.position_m[1] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(is_well_formed(p));
  p.valid = false;  // unknown poses are not checked
  EXPECT_TRUE(is_well_formed(p));
}

}  // namespace
}  // namespace stage::depth
