// Render time of the depth camera simulator (docs/depth.md) on a procedural
// cave at 0.2 m, seen from the world's start pose, camera 0.6 m above the
// floor looking along the start yaw; at 848x480, 424x240 and 212x120, every
// pixel and with a pixel stride of 2; max range 6 m (D455 ideal range) and
// 20 m. Also the wire format: encode + assemble one frame.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "stage/depth/assembler.hpp"
#include "stage/depth/encoder.hpp"
#include "stage/sim/depth_sim.hpp"
#include "stage/sim/generator.hpp"

namespace {

using namespace stage;

const sim::World& cave() {
  static const sim::World w = [] {
    sim::GeneratorOptions o;
    o.type = sim::WorldType::kCave;
    o.seed = 3;
    o.resolution_m = 0.2;
    return sim::generate_world(o).world;
  }();
  return w;
}

sim::Pose camera_pose(const sim::World& w, double yaw_offset_rad) {
  sim::Pose p;
  p.position_m = w.meta().start.position_m + Eigen::Vector3d(0.0, 0.0, 0.6);
  p.orientation = Eigen::Quaterniond(
      Eigen::AngleAxisd(w.meta().start.yaw_rad + yaw_offset_rad, Eigen::Vector3d::UnitZ()));
  return p;
}

// Args: width, stride, max range [m].
void BM_Render(benchmark::State& state) {
  const auto width = static_cast<std::uint32_t>(state.range(0));
  sim::DepthSimOptions o;
  o.intrinsics = depth::DepthIntrinsics::d455().scaled(width, width * 480 / 848);
  o.pixel_stride = static_cast<std::uint32_t>(state.range(1));
  o.intrinsics.max_range_m = static_cast<double>(state.range(2));
  const sim::World& w = cave();
  sim::DepthCameraSimulator cam(w, o, core::Time{});
  std::vector<std::uint16_t> img(o.intrinsics.pixel_count());
  core::Time t{};
  int i = 0;
  for (auto _ : state) {
    // Turn on the spot so the view changes from frame to frame.
    const bool ok = cam.render(t, camera_pose(w, 0.3 * static_cast<double>(i++ % 8)), img);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(img.data());
    t = cam.next_frame_due();
  }
  const double frames = static_cast<double>(cam.counters().frames);
  state.counters["returns_pct"] =
      frames > 0 ? 100.0 * static_cast<double>(cam.counters().returns) /
                       (frames * static_cast<double>(o.intrinsics.pixel_count()))
                 : 0.0;
  state.counters["rays_per_s"] = benchmark::Counter(static_cast<double>(cam.counters().rays),
                                                    benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Render)
    ->ArgNames({"width", "stride", "range_m"})
    ->Args({848, 1, 6})
    ->Args({848, 2, 6})
    ->Args({424, 1, 6})
    ->Args({424, 2, 6})
    ->Args({212, 1, 6})
    ->Args({424, 1, 20})
    ->Unit(benchmark::kMillisecond);

void BM_EncodeAssemble(benchmark::State& state) {
  const auto width = static_cast<std::uint32_t>(state.range(0));
  const depth::DepthIntrinsics k = depth::DepthIntrinsics::d455().scaled(width, width * 480 / 848);
  std::vector<std::uint16_t> px(k.pixel_count(), 1234);
  const depth::DepthFrameEncoder enc;
  depth::DepthFrameAssembler asm_({k.width, k.height, 2});
  const std::size_t n = enc.chunk_count(k);
  std::vector<std::uint8_t> buf(n * enc.max_datagram_bytes());
  std::vector<std::size_t> sizes(n);
  std::uint32_t seq = 0;
  for (auto _ : state) {
    const depth::DepthFrameView v{seq++, core::Time{}, k, {}, px};
    std::size_t chunks = 0;
    (void)enc.encode(v, buf, sizes, chunks);
    for (std::size_t i = 0; i < chunks; ++i) {
      (void)asm_.add({buf.data() + i * enc.max_datagram_bytes(), sizes[i]});
    }
    if (const depth::DepthFrame* f = asm_.acquire()) asm_.release(f);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(k.pixel_count() * 2));
}
BENCHMARK(BM_EncodeAssemble)->Arg(848)->Arg(424)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
