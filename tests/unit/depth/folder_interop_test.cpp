// Recording folders with PNGs from another encoder (OpenCV's imwrite, as
// Python RealSense recorders write them; docs/depth.md "Recording folder"):
// 16-bit gray reads back exactly; 8-bit, colour (rs-convert's colourised
// depth) and 16-bit colour images are counted lost, naming what they are.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "stage/depth/folder_source.hpp"
#include "test_folders.hpp"

namespace stage::depth {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using testing::ScratchDir;

TEST(DepthFolderInterop, OpenCvSixteenBitGrayReadsBackExactly) {
  ScratchDir dir;
  const auto frames = testing::write_test_folder(dir.str(), 1);
  const auto& f0 = frames[0];
  cv::Mat image(48, 64, CV_16UC1);
  for (int v = 0; v < 48; ++v) {
    for (int u = 0; u < 64; ++u) image.at<std::uint16_t>(v, u) = f0.pixels[v * 64 + u];
  }
  image.at<std::uint16_t>(0, 0) = 65535;  // the full range survives
  ASSERT_TRUE(cv::imwrite(dir / "depth_000000.png", image));
  FolderSourceOptions o;
  o.path = dir.str();
  o.realtime = false;
  FolderDepthSource source(o);
  ASSERT_EQ(source.poll(0ms), 1) << source.last_problem();
  const DepthFrame* f = source.acquire_latest();
  ASSERT_NE(f, nullptr);
  std::vector<std::uint16_t> want = f0.pixels;
  want[0] = 65535;
  EXPECT_EQ(std::vector<std::uint16_t>(f->depth().begin(), f->depth().end()), want);
  source.release(f);
}

TEST(DepthFolderInterop, OtherPixelFormatsAreLostNamingWhatTheyAre) {
  struct Case {
    int type;
    const char* problem;
  };
  for (const Case& c : {Case{CV_8UC1, "is a 8-bit gray PNG, not 16-bit gray"},
                        Case{CV_8UC3, "is a 8-bit RGB PNG"},
                        Case{CV_16UC3, "is a 16-bit RGB PNG"}}) {
    SCOPED_TRACE(c.problem);
    ScratchDir dir;
    testing::write_test_folder(dir.str(), 1);
    ASSERT_TRUE(cv::imwrite(dir / "depth_000000.png", cv::Mat(48, 64, c.type, cv::Scalar::all(7))));
    FolderSourceOptions o;
    o.path = dir.str();
    o.realtime = false;
    FolderDepthSource source(o);
    EXPECT_EQ(source.poll(0ms), 0);
    EXPECT_THAT(source.last_problem(), HasSubstr(c.problem));
    EXPECT_EQ(source.counters().lost, 1U);
    EXPECT_EQ(source.acquire_latest(), nullptr);
  }
}

}  // namespace
}  // namespace stage::depth
