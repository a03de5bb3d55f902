// Proves the lidar_rx hot path allocates nothing: decoding, time mapping,
// position packets and scan assembly into a core::Pool + SpscQueue over the
// whole real capture, after warm-up, counted by stage::alloc_guard.
#include <gtest/gtest.h>

#include "stage/core/alloc_guard.hpp"
#include "stage/core/pool.hpp"
#include "stage/velodyne/decoder.hpp"
#include "stage/velodyne/scan_assembler.hpp"
#include "stage/velodyne/time_sync.hpp"
#include "test_scan_sink.hpp"

namespace stage::velodyne {
namespace {

TEST(NoAllocation, DecodeMapAndAssembleTheWholeCaptureAllocateNothing) {
  const auto capture = testing::load_capture(testing::veloview_capture_path());
  ASSERT_GT(capture.size(), 2000U);
  // in_place: the lidar_rx path (decode_header + add_payload); else decode() + add_packet().
  for (const bool in_place : {true, false}) {
  for (Convention convention : {Convention::kRos, Convention::kVeloView}) {
    SCOPED_TRACE(in_place ? "add_payload" : "add_packet");
    DriverConfig cfg;
    cfg.decoder.convention = convention;
    cfg.scan.publish_partial_scans = true;
    const Decoder decoder(cfg.decoder);
    core::Pool<Scan> pool = make_scan_pool(cfg.scan);
    PooledScanSink<4>::Queue queue;
    PooledScanSink<4> sink(pool, queue);
    ScanAssembler assembler(cfg.scan, sink, cut_rule_for(convention));
    DeviceTimeMapper mapper(cfg.time);
    PacketPoints points;
    PositionPacket position;
    std::uint64_t scans = 0;
    std::uint64_t total_points = 0;

    const auto run = [&] {
      for (const auto& p : capture) {
        const core::Time rx{p.wall.time_since_epoch()};
        switch (classify_payload(p.payload.size())) {
          case PacketKind::kData:
            if (in_place) {
              if (decoder.decode_header(p.payload, points) == DecodeStatus::kOk) {
                (void)assembler.add_payload(decoder, p.payload, points,
                                            mapper.update(points.device_time_us, rx, p.wall));
              }
            } else if (decoder.decode(p.payload, points) == DecodeStatus::kOk) {
              assembler.add_packet(points, mapper.update(points.device_time_us, rx, p.wall));
            }
            break;
          case PacketKind::kPosition:
            if (parse_position_packet(p.payload, position) == DecodeStatus::kOk) mapper.set_pps(position.pps);
            break;
          case PacketKind::kUnknown:
            break;
        }
        PooledScanSink<4>::Handle h;
        while (queue.pop(h)) {  // the planner side, same thread here
          ++scans;
          total_points += pool.get(h).size();
          (void)pool.release(h);
        }
      }
      assembler.flush();
    };
    run();  // warm-up
    scans = 0;
    total_points = 0;
    mapper.reset();
    const core::AllocationGuard guard;
    run();
    EXPECT_EQ(guard.allocations(), 0U);
    EXPECT_EQ(guard.deallocations(), 0U);
    EXPECT_GE(scans, 50U);
    EXPECT_GT(total_points, 600'000U);
    EXPECT_EQ(sink.queue_full(), 0U);
    if (in_place) {
      EXPECT_GT(assembler.packets_in_place(), 0U);
    }
  }
  }
}

}  // namespace
}  // namespace stage::velodyne
