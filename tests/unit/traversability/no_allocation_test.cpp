// The per-frame path allocates nothing after construction (docs/
// traversability.md "Real-time properties"): process() on 16-bit and float
// frames at both D455 sizes, the baseline, bad input, the grid's scrolling
// and the refinement; counted by stage::alloc_guard (operator new and malloc).
#include <gtest/gtest.h>

#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/traversability/frame_processor.hpp"
#include "stage/traversability/refine.hpp"
#include "synthetic_depth.hpp"

namespace stage::traversability {
namespace {

void benchmark_sink(const RefineResult& r) { asm volatile("" : : "g"(&r) : "memory"); }

TEST(TraversabilityNoAllocation, GuardSeesARealAllocation) {
  core::AllocationGuard guard;
  auto* v = new std::vector<int>(10);
  asm volatile("" : : "g"(v) : "memory");
  delete v;
  EXPECT_GE(guard.allocations(), 1U);
}

TEST(TraversabilityNoAllocation, ProcessRefineAndScrollAllocateNothing) {
  for (const auto& k : {depth::DepthIntrinsics::d455(), depth::DepthIntrinsics::d455().scaled(424, 240)}) {
    const TraversabilityOptions opt = defaults_for(Profile::kLegged);
    FrameProcessor proc(opt, k);
    SegmentEndRefiner refiner(proc.grid().cells_per_side());
    std::vector<std::vector<std::uint16_t>> frames;
    std::vector<Eigen::Isometry3d> poses;
    for (int i = 0; i < 3; ++i) {
      poses.push_back(testing::camera_pose(opt.base_from_camera(), 0.4 * i, 0.1 * i, 0.3 * i));
      frames.push_back(testing::render(k, poses.back(), i == 1 ? testing::wall(2.5) : testing::step(0.12)));
    }
    cv::Mat metres(static_cast<int>(k.height), static_cast<int>(k.width), CV_32FC1, cv::Scalar(2.0));
    const std::vector<std::uint16_t> wrong(10, 0);
    Eigen::Isometry3d nan_pose = poses[0];
    nan_pose(0, 0) = std::numeric_limits<double>::quiet_NaN();

    core::AllocationGuard guard;
    for (int round = 0; round < 2; ++round) {
      for (std::size_t i = 0; i < frames.size(); ++i) {
        EXPECT_EQ(proc.process(frames[i], poses[i]), FrameResult::kOk);
        EXPECT_EQ(proc.process_baseline(frames[i], poses[i]), FrameResult::kOk);
      }
      EXPECT_EQ(proc.process(metres, poses[0]), FrameResult::kOk);
      EXPECT_EQ(proc.process(wrong, poses[0]), FrameResult::kBadSize);
      EXPECT_EQ(proc.process(frames[0], nan_pose), FrameResult::kBadPose);
      const RefineResult r = refiner.refine(proc.grid(), {2.6, 0.0}, 0.8, Eigen::Vector2d(0.0, 0.0));
      benchmark_sink(r);
      proc.grid().recenter({5.0, -3.0});
      proc.grid().recenter({0.0, 0.0});
    }
    EXPECT_EQ(guard.allocations(), 0U) << k.width;
    EXPECT_EQ(guard.deallocations(), 0U) << k.width;
  }
}

}  // namespace
}  // namespace stage::traversability
