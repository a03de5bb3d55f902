// The realsense source's build-independent part (docs/depth.md "RealSense
// camera"): a build without librealsense2 says so when the source is asked
// for; the options load from YAML.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "stage/core/config.hpp"
#include "stage/depth/realsense_source.hpp"

namespace stage::depth {
namespace {

TEST(DepthRealsense, ABuildWithoutLibrealsenseFailsClearly) {
  if (realsense_available()) GTEST_SKIP() << "built with librealsense2: needs a camera";
  try {
    (void)make_realsense_source({});
    FAIL() << "make_realsense_source did not throw";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("this build has no librealsense2"));
  }
}

TEST(DepthRealsense, OptionsFromYaml) {
  RealsenseSourceOptions o;
  EXPECT_EQ(o.width, 848U);
  EXPECT_EQ(o.height, 480U);
  EXPECT_EQ(o.fps, 30U);
  core::config::load_string("serial: '123456789012'\nwidth: 424\nheight: 240\nfps: 15\n",
                            "rs.yaml", [&](core::config::Node& n) { read_config(n, o); });
  EXPECT_EQ(o.serial, "123456789012");
  EXPECT_EQ(o.width, 424U);
  EXPECT_EQ(o.height, 240U);
  EXPECT_EQ(o.fps, 15U);
  EXPECT_THROW(core::config::load_string("fps: 0\n", "rs.yaml",
                                         [&](core::config::Node& n) { read_config(n, o); }),
               core::config::ConfigError);
}

}  // namespace
}  // namespace stage::depth
