// Traversability core, one depth frame per iteration (docs/perf/
// traversability.md): FrameProcessor::process (the product path) and
// process_baseline (plain per-pixel: Eigen transform and grid lookup by world
// position for every pixel, same outputs) at 848x480 and 424x240, grid fusion
// and the class / cost images included. Eight synthetic frames (floor, step,
// wall, gravel; the robot moving 5 cm and turning 2 degrees a frame, so the
// grid scrolls) are rendered before timing and replayed in turn.
// Counters: p50/p99/max of wall time and of thread CPU time per frame [us],
// allocations per frame (0 expected; needs stage::alloc_guard).
// Targets: p99 <= 5 ms (848x480), <= 1.5 ms (424x240) on one core.
#include <benchmark/benchmark.h>

#include "../../support/allocation_count.hpp"

#include <algorithm>
#include <ctime>
#include <vector>

#include "stage/core/time.hpp"
#include "stage/traversability/frame_processor.hpp"
#include "synthetic_depth.hpp"

namespace {

using namespace stage::traversability;

double thread_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

using stage::test_support::allocations_now;

struct Frames {
  std::vector<std::vector<std::uint16_t>> depth;
  std::vector<Eigen::Isometry3d> pose;
};

const Frames& frames(const stage::depth::DepthIntrinsics& k, const TraversabilityOptions& opt) {
  static std::vector<std::pair<std::uint32_t, Frames>> cache;
  for (const auto& [w, f] : cache) {
    if (w == k.width) return f;
  }
  Frames f;
  const testing::HeightField scenes[] = {testing::flat(), testing::step(0.12), testing::wall(2.5),
                                         testing::gravel(0.15, 5, 0.1)};
  for (int i = 0; i < 8; ++i) {
    f.pose.push_back(testing::camera_pose(opt.base_from_camera(), 0.05 * i, 0.0, testing::deg(2.0 * i)));
    f.depth.push_back(testing::render(k, f.pose.back(), scenes[i % 4], {0.08, 0.095, static_cast<std::uint64_t>(i)}));
  }
  cache.emplace_back(k.width, std::move(f));
  return cache.back().second;
}

void bench(benchmark::State& state, bool baseline) {
  const auto w = static_cast<std::uint32_t>(state.range(0));
  const stage::depth::DepthIntrinsics k = stage::depth::DepthIntrinsics::d455().scaled(w, w * 480 / 848);
  const TraversabilityOptions opt = defaults_for(Profile::kLegged);
  const Frames& f = frames(k, opt);
  FrameProcessor proc(opt, k);
  std::vector<double> wall_us;
  std::vector<double> cpu_us;
  wall_us.reserve(1 << 20);
  cpu_us.reserve(1 << 20);
  std::size_t i = 0;
  std::uint64_t frames_done = 0;
  const std::uint64_t a0 = allocations_now();
  for (auto _ : state) {
    const std::size_t j = i++ % f.depth.size();
    const double c0 = thread_cpu_us();
    const auto t0 = stage::core::MonotonicClock::now();
    const FrameResult r = baseline ? proc.process_baseline(f.depth[j], f.pose[j]) : proc.process(f.depth[j], f.pose[j]);
    const auto t1 = stage::core::MonotonicClock::now();
    const double c1 = thread_cpu_us();
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(proc.class_image().data);
    const double us = stage::core::to_us(t1 - t0);
    state.SetIterationTime(us * 1e-6);
    if (wall_us.size() < wall_us.capacity()) {
      wall_us.push_back(us);
      cpu_us.push_back(c1 - c0);
    }
    ++frames_done;
  }
  const std::uint64_t allocs = allocations_now() - a0;
  std::sort(wall_us.begin(), wall_us.end());
  std::sort(cpu_us.begin(), cpu_us.end());
  auto pct = [](const std::vector<double>& v, double p) {
    if (v.empty()) return 0.0;
    return v[static_cast<std::size_t>(p / 100.0 * static_cast<double>(v.size() - 1))];
  };
  state.counters["p50_us"] = pct(wall_us, 50);
  state.counters["p99_us"] = pct(wall_us, 99);
  state.counters["max_us"] = wall_us.empty() ? 0.0 : wall_us.back();
  state.counters["cpu_p50_us"] = pct(cpu_us, 50);
  state.counters["cpu_p99_us"] = pct(cpu_us, 99);
  state.counters["cpu_max_us"] = cpu_us.empty() ? 0.0 : cpu_us.back();
  state.counters["frames"] = static_cast<double>(frames_done);
  state.counters["allocs_per_frame"] =
      frames_done ? static_cast<double>(allocs) / static_cast<double>(frames_done) : 0.0;
  state.counters["cells_measured"] = static_cast<double>(proc.counters().last_cells_measured);
}

void BM_Process(benchmark::State& s) { bench(s, false); }
void BM_BaselinePerPixel(benchmark::State& s) { bench(s, true); }

BENCHMARK(BM_Process)->Arg(848)->Arg(424)->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BaselinePerPixel)->Arg(848)->Arg(424)->UseManualTime()->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
