// integrate_sweep (link_io.hpp), the one sweep placement of the planner
// thread and stage_sim lockstep (docs/world_model.md, "Pose history and
// deskew"): a sweep whose end is after the newest pose waits while allowed
// and fresh, then is given up; a covered one is integrated; one before the
// oldest pose never waits. Time is passed in.
#include <gtest/gtest.h>

#include <vector>

#include "stage/app/link_io.hpp"
#include "stage/map/world_model.hpp"

namespace stage::app {
namespace {

core::Time at_ms(double ms) { return core::time_from_ns(1'000'000'000 + static_cast<std::int64_t>(ms * 1e6)); }

Eigen::Isometry3d at_x(double x) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(x, 0.0, 0.0);
  return t;
}

struct Rig {
  map::MapConfig config{};
  map::WorldModel world{config};
  map::PoseHistory history{map::PoseHistoryConfig{}};
  std::vector<map::PointXYZT> points;
  map::ScanView view;
  Eigen::Isometry3d mount = Eigen::Isometry3d::Identity();
  Rig() {
    for (int i = 0; i < 100; ++i) {
      points.push_back({3.0F, -1.0F + 0.02F * static_cast<float>(i), 0.5F, static_cast<std::uint32_t>(i) * 1'000'000U});
    }
    view = map::ScanView{points, at_ms(100), at_ms(199)};
  }
};

TEST(SweepPlacement, WaitsForTheCoveringPoseThenIntegrates) {
  Rig r;
  const core::Duration wait = core::from_ms(200);
  // No pose yet: wait.
  EXPECT_EQ(integrate_sweep(r.world, r.view, r.history, r.mount, at_ms(200), wait, true), SweepOutcome::kWait);
  for (int ms = 0; ms <= 180; ms += 20) (void)r.history.push(at_ms(ms), at_x(0.01 * ms));
  // The newest pose (180 ms) is before the sweep's end (199 ms): wait.
  EXPECT_EQ(integrate_sweep(r.world, r.view, r.history, r.mount, at_ms(205), wait, true), SweepOutcome::kWait);
  // Not allowed to wait (at stop), or waited longer than max_wait: no pose.
  EXPECT_EQ(integrate_sweep(r.world, r.view, r.history, r.mount, at_ms(205), wait, false), SweepOutcome::kNoPose);
  EXPECT_EQ(integrate_sweep(r.world, r.view, r.history, r.mount, at_ms(400), wait, true), SweepOutcome::kNoPose);
  // The state of 200 ms arrives: integrated.
  (void)r.history.push(at_ms(200), at_x(2.0));
  EXPECT_EQ(integrate_sweep(r.world, r.view, r.history, r.mount, at_ms(210), wait, true), SweepOutcome::kIntegrated);
}

TEST(SweepPlacement, BeforeTheOldestPoseOrAcrossAGapNeverWaits) {
  Rig r;
  const core::Duration wait = core::from_ms(200);
  (void)r.history.push(at_ms(150), at_x(0.0));
  (void)r.history.push(at_ms(400), at_x(1.0));
  EXPECT_EQ(integrate_sweep(r.world, r.view, r.history, r.mount, at_ms(410), wait, true), SweepOutcome::kNoPose);
  map::PoseHistory gap{map::PoseHistoryConfig{}};
  (void)gap.push(at_ms(50), at_x(0.0));
  (void)gap.push(at_ms(400), at_x(1.0));  // 350 ms without a state > max_gap
  EXPECT_EQ(integrate_sweep(r.world, r.view, gap, r.mount, at_ms(410), wait, true), SweepOutcome::kNoPose);
}

}  // namespace
}  // namespace stage::app
