// Per-point deskew of one VLP-16 sweep with the pose history (docs/perf/deskew.md):
// a 30 000-point sweep (16 rings x 1875 azimuths, 100 ms) in a tunnel, taken
// from a base turning at 1 rad/s and moving at 1.5 m/s, the history filled at
// the base's 50 Hz for 10 s (512 samples).
// BM_Deskew/knots: SweepDeskewer::convert (a history lookup every 1 ms, a
//   linear blend of the two knot transforms per point) - the implementation;
// BM_Deskew/per_point: SweepDeskewer::convert_per_point (one history lookup,
//   i.e. a binary search and a slerp, per point) - the baseline.
// Counters: points, time_per_point (seconds per point). Pin to one core (scripts/run-benchmarks.sh does).
#include <benchmark/benchmark.h>

#include <vector>

#include "stage/map/deskew.hpp"
#include "stage/map/pose_history.hpp"
#include "synthetic_scans.hpp"

namespace {

using namespace stage;
using namespace stage::map;

constexpr std::int64_t kSweepNs = 100'000'000;
const core::Time kStart = core::time_from_ns(5'000'000'000);

Eigen::Isometry3d base(core::Time t) { return testing::arc_pose(core::to_seconds(t - core::Time{}), 1.5, 1.0); }

struct Fixture {
  PoseHistory history{PoseHistoryConfig{}};
  std::vector<PointXYZT> points;
  std::vector<WorldRay> rays;
  Eigen::Isometry3d mount = testing::pose_at(0.2, 0.0, 0.6);
  ScanView view;
  Fixture() {
    for (std::int64_t ms = 0; ms <= 10'000; ms += 20) {
      const core::Time t = core::time_from_ns(ms * 1'000'000);
      (void)history.push(t, base(t));
    }
    testing::SensorModel m;
    m.azimuths = 1875;
    m.sweep_ns = kSweepNs;
    m.max_return_m = 1e9;  // every ray returns (the floor or the wall): 30 000 points
    points = testing::make_scan(
        testing::tunnel(4.0, 2.0),
        [&](double f) { return base(kStart + core::Duration{static_cast<std::int64_t>(f * kSweepNs)}) * mount; }, m);
    rays.resize(points.size());
    view = ScanView{points, kStart, kStart + core::Duration{static_cast<std::int64_t>(points.back().offset_ns)}};
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

template <bool kPerPoint>
void BM_Deskew(benchmark::State& state) {
  Fixture& f = fixture();
  SweepDeskewer d;
  for (auto _ : state) {
    const DeskewResult r = kPerPoint ? SweepDeskewer::convert_per_point(f.view, f.history, f.mount, 0.1, f.rays)
                                     : d.convert(f.view, f.history, f.mount, 0.1, f.rays);
    if (!r.ok) state.SkipWithError("sweep not covered");
    benchmark::DoNotOptimize(f.rays.data());
    benchmark::ClobberMemory();
  }
  state.counters["points"] = static_cast<double>(f.points.size());
  state.counters["time_per_point"] = benchmark::Counter(
      static_cast<double>(f.points.size()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

BENCHMARK(BM_Deskew<false>)->Name("BM_Deskew/knots")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Deskew<true>)->Name("BM_Deskew/per_point")->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
