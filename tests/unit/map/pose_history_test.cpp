// The pose history ring and the per-point deskew (docs/world_model.md, "Pose
// history and deskew"): ring semantics (interpolation, slerp, wrap-around,
// out-of-interval answers, a gap, bad input, one writer and one reader
// thread), and sweeps from a robot turning at 1 rad/s and moving at 1.5 m/s,
// singly and as a backlog of eight, against the ground truth. Time is passed in.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <iostream>
#include <limits>
#include <numbers>
#include <thread>
#include <vector>

#include "stage/map/deskew.hpp"
#include "stage/map/pose_history.hpp"
#include "stage/map/world_model.hpp"
#include "synthetic_scans.hpp"

namespace stage::map {
namespace {

using testing::pose_at;

core::Time at_ms(double ms) { return core::time_from_ns(1'000'000'000 + static_cast<std::int64_t>(ms * 1e6)); }

PoseHistory history_of(std::size_t capacity, double max_gap_ms = 100.0) {
  return PoseHistory(PoseHistoryConfig{capacity, core::from_ms(max_gap_ms)});
}

double yaw_of(const Eigen::Quaterniond& q) {
  const Eigen::Matrix3d r = q.toRotationMatrix();
  return std::atan2(r(1, 0), r(0, 0));
}

TEST(PoseHistory, EmptyAnswersEmpty) {
  const PoseHistory h = history_of(8);
  EXPECT_EQ(h.lookup(at_ms(0)).status, PoseLookupStatus::kEmpty);
}

TEST(PoseHistory, ExactSamplesAndLinearSlerpInterpolation) {
  PoseHistory h = history_of(8);
  ASSERT_EQ(h.push(at_ms(0), pose_at(0.0, 0.0, 0.0, 0.0)), PosePushResult::kOk);
  ASSERT_EQ(h.push(at_ms(20), pose_at(2.0, -1.0, 0.5, 0.5)), PosePushResult::kOk);
  ASSERT_EQ(h.push(at_ms(40), pose_at(4.0, 0.0, 0.0, 1.0)), PosePushResult::kOk);

  const PoseLookup e = h.lookup(at_ms(20));
  ASSERT_TRUE(e.ok());
  EXPECT_TRUE(e.position.isApprox(Eigen::Vector3d(2.0, -1.0, 0.5), 1e-12));
  EXPECT_NEAR(yaw_of(e.orientation), 0.5, 1e-12);

  const PoseLookup q = h.lookup(at_ms(5));  // a quarter of the way from sample 0 to 1
  ASSERT_TRUE(q.ok());
  EXPECT_NEAR(q.position.x(), 0.5, 1e-12);
  EXPECT_NEAR(q.position.y(), -0.25, 1e-12);
  EXPECT_NEAR(q.position.z(), 0.125, 1e-12);
  EXPECT_NEAR(yaw_of(q.orientation), 0.125, 1e-12);  // slerp about one axis: linear in angle

  // A general rotation: the result is Eigen's slerp of the two samples.
  PoseHistory g = history_of(8);
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d b = Eigen::Isometry3d::Identity();
  a.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  b.linear() = Eigen::AngleAxisd(-0.7, Eigen::Vector3d(-1, 0.5, 2).normalized()).toRotationMatrix();
  ASSERT_EQ(g.push(at_ms(0), a), PosePushResult::kOk);
  ASSERT_EQ(g.push(at_ms(10), b), PosePushResult::kOk);
  const PoseLookup s = g.lookup(at_ms(7));
  ASSERT_TRUE(s.ok());
  const Eigen::Quaterniond want = Eigen::Quaterniond(a.rotation()).slerp(0.7, Eigen::Quaterniond(b.rotation()));
  EXPECT_NEAR(s.orientation.angularDistance(want), 0.0, 1e-12);
}

TEST(PoseHistory, OutsideTheIntervalSaysWhereAndHowFar) {
  PoseHistory h = history_of(8);
  ASSERT_EQ(h.push(at_ms(100), pose_at(0, 0, 0)), PosePushResult::kOk);
  ASSERT_EQ(h.push(at_ms(120), pose_at(1, 0, 0)), PosePushResult::kOk);
  const PoseLookup before = h.lookup(at_ms(90));
  EXPECT_EQ(before.status, PoseLookupStatus::kBeforeOldest);
  EXPECT_EQ(before.by, core::from_ms(10));
  const PoseLookup after = h.lookup(at_ms(125));
  EXPECT_EQ(after.status, PoseLookupStatus::kAfterNewest);
  EXPECT_EQ(after.by, core::from_ms(5));
  EXPECT_FALSE(after.ok());
}

TEST(PoseHistory, WrapAroundKeepsTheNewestCapacityMinusOne) {
  PoseHistory h = history_of(4);
  for (int i = 0; i < 10; ++i) ASSERT_EQ(h.push(at_ms(10.0 * i), pose_at(i, 0, 0)), PosePushResult::kOk);
  EXPECT_EQ(h.size_written(), 10U);
  // One slot of slack for the writer: samples 7, 8, 9 are answered.
  EXPECT_EQ(h.lookup(at_ms(65)).status, PoseLookupStatus::kBeforeOldest);
  EXPECT_EQ(h.lookup(at_ms(65)).by, core::from_ms(5));
  for (const double ms : {70.0, 75.0, 83.0, 90.0}) {
    const PoseLookup l = h.lookup(at_ms(ms));
    ASSERT_TRUE(l.ok()) << ms;
    EXPECT_NEAR(l.position.x(), ms / 10.0, 1e-12) << ms;
  }
}

TEST(PoseHistory, AGapLargerThanMaxGapIsNotInterpolated) {
  PoseHistory h = history_of(16, 100.0);
  ASSERT_EQ(h.push(at_ms(0), pose_at(0, 0, 0)), PosePushResult::kOk);
  ASSERT_EQ(h.push(at_ms(20), pose_at(1, 0, 0)), PosePushResult::kOk);
  ASSERT_EQ(h.push(at_ms(520), pose_at(5, 0, 0)), PosePushResult::kOk);
  EXPECT_TRUE(h.lookup(at_ms(10)).ok());
  const PoseLookup g = h.lookup(at_ms(200));
  EXPECT_EQ(g.status, PoseLookupStatus::kGap);
  EXPECT_EQ(g.by, core::from_ms(500));
  EXPECT_TRUE(h.lookup(at_ms(520)).ok());  // a sample itself is answered
}

TEST(PoseHistory, BadInputIsCountedAndIgnored) {
  PoseHistory h = history_of(8);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ASSERT_EQ(h.push(at_ms(0), pose_at(0, 0, 0)), PosePushResult::kOk);
  EXPECT_EQ(h.push(at_ms(10), Eigen::Vector3d(nan, 0, 0), Eigen::Quaterniond::Identity()),
            PosePushResult::kNotFinite);
  EXPECT_EQ(h.push(at_ms(10), Eigen::Vector3d::Zero(), Eigen::Quaterniond(0, 0, 0, 0)),
            PosePushResult::kNotFinite);
  EXPECT_EQ(h.push(at_ms(10), Eigen::Vector3d::Zero(), Eigen::Quaterniond(nan, 0, 0, 0)),
            PosePushResult::kNotFinite);
  EXPECT_EQ(h.push(at_ms(-5), pose_at(9, 9, 9)), PosePushResult::kNotNewer);  // time going backwards
  EXPECT_EQ(h.push(at_ms(0), pose_at(9, 9, 9)), PosePushResult::kNotNewer);   // repeated stamp
  ASSERT_EQ(h.push(at_ms(20), Eigen::Vector3d(2, 0, 0), Eigen::Quaterniond(2, 0, 0, 0)), PosePushResult::kOk);
  const PoseHistoryCounters c = h.counters();
  EXPECT_EQ(c.pushed, 2U);
  EXPECT_EQ(c.not_finite, 3U);
  EXPECT_EQ(c.not_newer, 2U);
  const PoseLookup l = h.lookup(at_ms(10));
  ASSERT_TRUE(l.ok());
  EXPECT_NEAR(l.position.x(), 1.0, 1e-12);
  EXPECT_NEAR(l.orientation.norm(), 1.0, 1e-12);  // normalised on push
  EXPECT_THROW(history_of(1), std::invalid_argument);
}

// One writer thread, one reader thread: every answer the reader gets is
// consistent (position and yaw linear in time, so interpolation is exact).
TEST(PoseHistory, ConcurrentWriterAndReaderNeverSeeATornSample) {
  PoseHistory h = history_of(64);
  constexpr int kSamples = 200000;
  constexpr double kRate = 1e-3;  // rad per ms
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (int i = 0; i < kSamples; ++i) {
      (void)h.push(at_ms(i), pose_at(i, -2.0 * i, 0.5, kRate * i));
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t ok = 0;
  std::uint64_t bad = 0;
  std::uint64_t k = 0;
  while (!done.load(std::memory_order_acquire)) {
    const std::uint64_t n = h.size_written();
    if (n < 2) continue;
    const double newest = static_cast<double>(n - 1);
    const double t = newest - static_cast<double>(k++ % 50) - 0.25;  // inside the ring, between samples
    const PoseLookup l = h.lookup(at_ms(t));
    if (!l.ok()) continue;  // before the oldest (lapped): allowed
    ++ok;
    if (std::abs(l.position.x() - t) > 1e-6 || std::abs(l.position.y() + 2.0 * t) > 1e-6 ||
        std::abs(std::remainder(yaw_of(l.orientation) - kRate * t, 2.0 * std::numbers::pi)) > 1e-6) {
      ++bad;
    }
  }
  writer.join();
  EXPECT_EQ(bad, 0U);
  // However the two threads were scheduled, the ring ends consistent.
  const PoseLookup last = h.lookup(at_ms(kSamples - 10.5));
  ASSERT_TRUE(last.ok());
  EXPECT_NEAR(last.position.x(), kSamples - 10.5, 1e-6);
  std::cout << ok << " concurrent lookups answered\n";
}

// --- deskew -------------------------------------------------------------------

// A robot on an arc: 1.5 m/s forward, turning at 1 rad/s, from the origin at t = 0.
constexpr double kSpeed = 1.5;
constexpr double kTurn = 1.0;
constexpr std::int64_t kSweepNs = 100'000'000;  // 10 Hz
const core::Time kT0 = at_ms(0);

Eigen::Isometry3d base_truth(core::Time t) {
  return testing::arc_pose(core::to_seconds(t - kT0), kSpeed, kTurn);
}

Eigen::Isometry3d mount() {
  Eigen::Isometry3d m = pose_at(0.2, 0.0, 0.6, 0.0);
  m.linear() = (Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY())).toRotationMatrix();
  return m;
}

/// The history fw_rx would record: a base state every 20 ms (50 Hz).
void record(PoseHistory& h, double from_ms, double to_ms) {
  for (double ms = from_ms; ms <= to_ms + 1e-9; ms += 20.0) (void)h.push(at_ms(ms), base_truth(at_ms(ms)));
}

struct Sweep {
  std::vector<PointXYZT> points;
  std::vector<Eigen::Vector3d> truth;  // world end points
  ScanView view;
};

/// A sweep in a tunnel (radius 4 m, axis 2 m above the floor, along the
/// robot's start direction) starting at `start`; the truth places each point
/// with the sensor's true pose at its own time.
Sweep make_sweep(core::Time start) {
  Sweep s;
  const auto pose = [&](double fraction) {
    return base_truth(start + core::Duration{static_cast<std::int64_t>(fraction * kSweepNs)}) * mount();
  };
  testing::SensorModel m;
  m.sweep_ns = kSweepNs;
  m.max_return_m = 60.0;
  s.points = testing::make_scan(testing::tunnel(4.0, 2.0), pose, m);
  for (const PointXYZT& p : s.points) {
    const core::Time t = start + core::Duration{static_cast<std::int64_t>(p.offset_ns)};
    s.truth.push_back(base_truth(t) * mount() * Eigen::Vector3d(p.x, p.y, p.z));
  }
  s.view = ScanView{s.points, start, start + core::Duration{static_cast<std::int64_t>(s.points.back().offset_ns)}};
  return s;
}

double max_error(const Sweep& s, const std::vector<WorldRay>& rays, std::size_t n) {
  double e = 0.0;
  for (std::size_t i = 0; i < n; ++i) e = std::max(e, (rays[i].end.cast<double>() - s.truth[i]).norm());
  return e;
}

TEST(Deskew, TurningAndMovingSweepLandsWithinTwoCentimetres) {
  const Sweep s = make_sweep(at_ms(1000));
  PoseHistory h{PoseHistoryConfig{}};
  record(h, 0.0, 1200.0);
  std::vector<WorldRay> rays(s.points.size());
  SweepDeskewer d;
  const DeskewResult r = d.convert(s.view, h, mount(), 0.1, rays);
  ASSERT_TRUE(r.ok);
  ASSERT_EQ(r.conversion.rays, s.points.size());
  EXPECT_GE(r.knots, 100U);
  const double deskewed = max_error(s, rays, r.conversion.rays);

  // Without deskew (what stage_planner did before: the newest base state at
  // the sweep's end, the state of t = 1080 ms, for every point).
  const Eigen::Isometry3d one = h.lookup(at_ms(1080)).pose() * mount();
  std::vector<WorldRay> skewed(s.points.size());
  const ScanConversion c = scan_to_world(s.view, one, one, false, 0.1, skewed);
  const double one_pose = max_error(s, skewed, c.rays);
  std::cout << "sweep of " << s.points.size() << " points at 1 rad/s, 1.5 m/s: max error "
            << deskewed * 1000.0 << " mm deskewed, " << one_pose * 1000.0 << " mm with one pose\n";
  EXPECT_LT(deskewed, 0.02);
  EXPECT_GT(one_pose, 0.5);

  // The per-point baseline gives the same rays.
  std::vector<WorldRay> naive(s.points.size());
  const DeskewResult b = SweepDeskewer::convert_per_point(s.view, h, mount(), 0.1, naive);
  ASSERT_TRUE(b.ok);
  for (std::size_t i = 0; i < b.conversion.rays; ++i) {
    ASSERT_LT((naive[i].end - rays[i].end).norm(), 1e-3F) << i;
    ASSERT_LT((naive[i].origin - rays[i].origin).norm(), 1e-3F) << i;
  }
}

TEST(Deskew, BacklogOfEightSweepsIsPlacedAsAccuratelyAsOne) {
  // Eight consecutive sweeps integrated late: all poses are in the history
  // before the first is converted.
  PoseHistory h{PoseHistoryConfig{}};
  record(h, 0.0, 2000.0);
  SweepDeskewer d;
  double worst = 0.0;
  double first = 0.0;
  for (int k = 0; k < 8; ++k) {
    const Sweep s = make_sweep(at_ms(1000.0 + 100.0 * k));
    std::vector<WorldRay> rays(s.points.size());
    const DeskewResult r = d.convert(s.view, h, mount(), 0.1, rays);
    ASSERT_TRUE(r.ok) << k;
    const double e = max_error(s, rays, r.conversion.rays);
    if (k == 0) first = e;
    worst = std::max(worst, e);
  }
  EXPECT_LT(worst, 0.02);
  EXPECT_LT(worst, first + 0.002);
}

TEST(Deskew, UncoveredSweepIsRefusedWithTheFailedLookup) {
  const Sweep s = make_sweep(at_ms(1000));
  std::vector<WorldRay> rays(s.points.size());
  SweepDeskewer d;
  PoseHistory late{PoseHistoryConfig{}};
  record(late, 0.0, 1060.0);  // ends before the sweep does
  DeskewResult r = d.convert(s.view, late, mount(), 0.1, rays);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failed.status, PoseLookupStatus::kAfterNewest);
  PoseHistory early{PoseHistoryConfig{}};
  record(early, 1040.0, 1200.0);  // starts after the sweep did
  r = d.convert(s.view, early, mount(), 0.1, rays);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failed.status, PoseLookupStatus::kBeforeOldest);

  // Through the world model: refused, no_pose, nothing written.
  MapConfig c;
  WorldModel world(c);
  const IntegrateStatus st = world.integrate(s.view, late, mount());
  EXPECT_FALSE(st.ok);
  EXPECT_TRUE(st.no_pose);
  EXPECT_EQ(st.pose_lookup.status, PoseLookupStatus::kAfterNewest);
  PoseHistory all{PoseHistoryConfig{}};
  record(all, 0.0, 1200.0);
  const IntegrateStatus ok = world.integrate(s.view, all, mount());
  EXPECT_TRUE(ok.ok);
  EXPECT_GT(ok.rays, 0U);
}

}  // namespace
}  // namespace stage::map
