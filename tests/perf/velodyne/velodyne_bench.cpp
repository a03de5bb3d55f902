// VLP-16 decode + scan assembly throughput on the real capture
// (vlp16_veloview_90deg.pcap, 1902 data packets loaded into memory first),
// one thread. items/s = packets/s; counters: points/s and allocations per
// packet (0 expected; needs stage::alloc_guard). BM_BaselineScalarDecode is
// the reference: a plain scalar loop with sine/cosine tables (block
// azimuth only, no interpolation, no filtering) into a flat xyz array.
//   build/release/bench/velodyne_bench --benchmark_format=json
// Fixed-work mode for instruction counts (valgrind --tool=callgrind): runs
// `passes` passes over the capture of one path and exits:
//   velodyne_bench --fixed-passes=N --path=decode_assemble|decode_copy_assemble|decode|baseline
//                  [--convention=veloview]
// decode_assemble is the product path (LidarRx: Decoder::decode_header,
// DeviceTimeMapper::update, ScanAssembler::add_payload); decode_copy_assemble
// (BM_DecodeAssemble/*_copy) is decode() into PacketPoints + add_packet().
#include <benchmark/benchmark.h>

#include "../../support/allocation_count.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "stage/core/pool.hpp"
#include "stage/velodyne/decoder.hpp"
#include "stage/velodyne/pcap_reader.hpp"
#include "stage/velodyne/scan_assembler.hpp"
#include "stage/velodyne/time_sync.hpp"

namespace {

using namespace stage::velodyne;

struct Capture {
  std::vector<std::uint8_t> bytes;          // data packet payloads back to back
  std::vector<stage::core::Time> rx;        // capture time of each
  std::size_t count() const { return rx.size(); }
  std::span<const std::uint8_t> packet(std::size_t i) const {
    return {bytes.data() + i * kDataPacketSize, kDataPacketSize};
  }
};

const Capture& capture() {
  static const Capture c = [] {
    Capture out;
    PcapReader reader(std::string(STAGE_SHARED_DATA_DIR) + "/velodyne/vlp16_veloview_90deg.pcap");
    UdpRecord rec;
    while (reader.next(rec)) {
      if (rec.payload.size() != kDataPacketSize) continue;
      out.bytes.insert(out.bytes.end(), rec.payload.begin(), rec.payload.end());
      out.rx.push_back(stage::core::Time{rec.timestamp.time_since_epoch()});
    }
    if (out.count() == 0) throw std::runtime_error("no data packets in the capture");
    return out;
  }();
  return c;
}

using stage::test_support::allocations_now;

void report(benchmark::State& state, std::uint64_t packets, std::uint64_t points, std::uint64_t allocs) {
  state.SetItemsProcessed(static_cast<std::int64_t>(packets));
  state.counters["points_per_s"] =
      benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsRate);
  state.counters["allocs_per_packet"] =
      benchmark::Counter(packets ? static_cast<double>(allocs) / static_cast<double>(packets) : 0.0);
}

void BM_Decode(benchmark::State& state, Convention convention) {
  const Capture& cap = capture();
  DecoderOptions o;
  o.convention = convention;
  const Decoder decoder(o);
  PacketPoints points;
  std::uint64_t packets = 0;
  std::uint64_t n_points = 0;
  const std::uint64_t a0 = allocations_now();
  for (auto _ : state) {
    for (std::size_t i = 0; i < cap.count(); ++i) {
      const DecodeStatus s = decoder.decode(cap.packet(i), points);
      benchmark::DoNotOptimize(s);
      n_points += points.point_count;
    }
    benchmark::ClobberMemory();
    packets += cap.count();
  }
  report(state, packets, n_points, allocations_now() - a0);
}

/// One data packet through the product path (LidarRx): header, time
/// mapping, points decoded by the assembler (straight into the scan when the
/// packet stays in it). Returns the decoded points.
std::size_t product_path(const Decoder& decoder, ScanAssembler& assembler, DeviceTimeMapper& mapper,
                         PacketPoints& points, std::span<const std::uint8_t> payload,
                         stage::core::Time rx) noexcept {
  if (decoder.decode_header(payload, points) != DecodeStatus::kOk) return 0;
  return assembler.add_payload(decoder, payload, points, mapper.update(points.device_time_us, rx));
}

/// decode() into PacketPoints, then add_packet() (copies the points).
std::size_t copy_path(const Decoder& decoder, ScanAssembler& assembler, DeviceTimeMapper& mapper,
                      PacketPoints& points, std::span<const std::uint8_t> payload,
                      stage::core::Time rx) noexcept {
  if (decoder.decode(payload, points) != DecodeStatus::kOk) return 0;
  assembler.add_packet(points, mapper.update(points.device_time_us, rx));
  return points.point_count;
}

using PathFn = std::size_t (*)(const Decoder&, ScanAssembler&, DeviceTimeMapper&, PacketPoints&,
                               std::span<const std::uint8_t>, stage::core::Time) noexcept;

void BM_DecodeAssemble(benchmark::State& state, Convention convention, PathFn path) {
  const Capture& cap = capture();
  DriverConfig cfg;
  cfg.decoder.convention = convention;
  const Decoder decoder(cfg.decoder);
  stage::core::Pool<Scan> pool = make_scan_pool(cfg.scan);
  PooledScanSink<4>::Queue queue;
  PooledScanSink<4> sink(pool, queue);
  ScanAssembler assembler(cfg.scan, sink, cut_rule_for(convention));
  DeviceTimeMapper mapper(cfg.time);
  PacketPoints points;
  std::uint64_t packets = 0;
  std::uint64_t n_points = 0;
  // Warm-up pass outside the timing (first-touch of the scan buffers).
  for (std::size_t i = 0; i < cap.count(); ++i) {
    (void)path(decoder, assembler, mapper, points, cap.packet(i), cap.rx[i]);
    PooledScanSink<4>::Handle h;
    while (queue.pop(h)) (void)pool.release(h);
  }
  const std::uint64_t a0 = allocations_now();
  for (auto _ : state) {
    for (std::size_t i = 0; i < cap.count(); ++i) {
      n_points += path(decoder, assembler, mapper, points, cap.packet(i), cap.rx[i]);
      PooledScanSink<4>::Handle h;
      while (queue.pop(h)) (void)pool.release(h);
    }
    packets += cap.count();
  }
  report(state, packets, n_points, allocations_now() - a0);
  state.counters["scans"] = benchmark::Counter(static_cast<double>(assembler.stats().scans_published));
  state.counters["in_place"] = benchmark::Counter(
      static_cast<double>(assembler.packets_in_place()) / static_cast<double>(assembler.stats().packets));
}

/// The baseline: per block one table lookup of the block azimuth,
/// per record distance * 2 mm, x = r cos(az), y = -r sin(az) with
/// r = d cos(w), z = d sin(w), into a flat array of 384 xyz triples.
class BaselineScalarDecoder {
 public:
  BaselineScalarDecoder() : cos_(kAzimuthUnitsPerTurn), sin_(kAzimuthUnitsPerTurn) {
    for (std::uint32_t i = 0; i < kAzimuthUnitsPerTurn; ++i) {
      const double a = static_cast<double>(i) * std::numbers::pi / 18'000.0;
      cos_[i] = static_cast<float>(std::cos(a));
      sin_[i] = static_cast<float>(std::sin(a));
    }
    const Calibration cal;
    for (std::size_t l = 0; l < kLasers; ++l) {
      cos_w_[l] = static_cast<float>(cal.cos_vertical(l));
      sin_w_[l] = static_cast<float>(cal.sin_vertical(l));
    }
  }
  /// Returns the returns with a distance > 0; xyz gets 384 * 3 floats [m].
  std::uint32_t decode(const std::uint8_t* data, float* xyz) const noexcept {
    std::uint32_t valid = 0;
    for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
      const std::uint8_t* block = data + b * kBlockSize;
      const std::uint32_t az = static_cast<std::uint32_t>(block[2] | (block[3] << 8)) % kAzimuthUnitsPerTurn;
      const float ca = cos_[az];
      const float sa = sin_[az];
      for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
        const std::uint8_t* rec = block + 4 + 3 * j;
        const std::uint32_t raw = static_cast<std::uint32_t>(rec[0] | (rec[1] << 8));
        const float d = static_cast<float>(raw) * 0.002F;
        const float r = d * cos_w_[j % kLasers];
        float* p = xyz + 3 * (b * kRecordsPerBlock + j);
        p[0] = r * ca;
        p[1] = -r * sa;
        p[2] = d * sin_w_[j % kLasers];
        valid += raw != 0 ? 1U : 0U;
      }
    }
    return valid;
  }

 private:
  std::vector<float> cos_;
  std::vector<float> sin_;
  std::array<float, kLasers> cos_w_{};
  std::array<float, kLasers> sin_w_{};
};

void BM_BaselineScalarDecode(benchmark::State& state) {
  const Capture& cap = capture();
  const BaselineScalarDecoder decoder;
  std::vector<float> xyz(kMaxPointsPerPacket * 3);
  std::uint64_t packets = 0;
  std::uint64_t n_points = 0;
  const std::uint64_t a0 = allocations_now();
  for (auto _ : state) {
    for (std::size_t i = 0; i < cap.count(); ++i) {
      n_points += decoder.decode(cap.packet(i).data(), xyz.data());
      benchmark::DoNotOptimize(xyz.data());
    }
    benchmark::ClobberMemory();
    packets += cap.count();
  }
  report(state, packets, n_points, allocations_now() - a0);
}

BENCHMARK_CAPTURE(BM_Decode, ros, Convention::kRos);
BENCHMARK_CAPTURE(BM_Decode, veloview, Convention::kVeloView);
BENCHMARK_CAPTURE(BM_DecodeAssemble, ros, Convention::kRos, &product_path);
BENCHMARK_CAPTURE(BM_DecodeAssemble, veloview, Convention::kVeloView, &product_path);
BENCHMARK_CAPTURE(BM_DecodeAssemble, ros_copy, Convention::kRos, &copy_path);
BENCHMARK_CAPTURE(BM_DecodeAssemble, veloview_copy, Convention::kVeloView, &copy_path);
BENCHMARK(BM_BaselineScalarDecode);

/// Fixed-work mode: `passes` passes of one path over the capture, no timing;
/// prints packets and points so instruction counts can be divided.
int run_fixed(long passes, std::string_view path, Convention convention) {
  const Capture& cap = capture();
  std::uint64_t packets = 0;
  std::uint64_t n_points = 0;
  if (path == "baseline") {
    const BaselineScalarDecoder decoder;
    std::vector<float> xyz(kMaxPointsPerPacket * 3);
    for (long k = 0; k < passes; ++k) {
      for (std::size_t i = 0; i < cap.count(); ++i) {
        n_points += decoder.decode(cap.packet(i).data(), xyz.data());
        benchmark::DoNotOptimize(xyz.data());
      }
      packets += cap.count();
    }
  } else if (path == "decode" || path == "decode_assemble" || path == "decode_copy_assemble") {
    DriverConfig cfg;
    cfg.decoder.convention = convention;
    const Decoder decoder(cfg.decoder);
    stage::core::Pool<Scan> pool = make_scan_pool(cfg.scan);
    PooledScanSink<4>::Queue queue;
    PooledScanSink<4> sink(pool, queue);
    ScanAssembler assembler(cfg.scan, sink, cut_rule_for(convention));
    DeviceTimeMapper mapper(cfg.time);
    PacketPoints points;
    for (long k = 0; k < passes; ++k) {
      for (std::size_t i = 0; i < cap.count(); ++i) {
        if (path == "decode_assemble") {
          n_points += product_path(decoder, assembler, mapper, points, cap.packet(i), cap.rx[i]);
        } else if (path == "decode_copy_assemble") {
          n_points += copy_path(decoder, assembler, mapper, points, cap.packet(i), cap.rx[i]);
        } else if (decoder.decode(cap.packet(i), points) == DecodeStatus::kOk) {
          n_points += points.point_count;
        }
        PooledScanSink<4>::Handle h;
        while (queue.pop(h)) (void)pool.release(h);
      }
      packets += cap.count();
    }
  } else {
    std::fprintf(stderr, "unknown --path=%.*s\n", static_cast<int>(path.size()), path.data());
    return 2;
  }
  std::printf("path=%.*s packets=%llu points=%llu\n", static_cast<int>(path.size()), path.data(),
              static_cast<unsigned long long>(packets), static_cast<unsigned long long>(n_points));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  long passes = 0;
  std::string_view path = "decode_assemble";
  Convention convention = Convention::kRos;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a.starts_with("--fixed-passes=")) passes = std::stol(std::string(a.substr(15)));
    if (a.starts_with("--path=")) path = a.substr(7);
    if (a == "--convention=veloview") convention = Convention::kVeloView;
  }
  if (passes > 0) return run_fixed(passes, path, convention);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
