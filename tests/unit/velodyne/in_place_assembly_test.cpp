// The product path of lidar_rx (Decoder::decode_header, then
// ScanAssembler::add_payload decoding straight into the scan buffer) must
// give exactly what decode() + add_packet() give: same scans, same metadata,
// same points bit for bit, same statistics. Checked on the real capture for
// several cut / field-of-view / capacity settings and on synthetic streams
// with lost packets, time gaps, backward steps and dual return.
#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <string>
#include <vector>

#include "stage/velodyne/decoder.hpp"
#include "stage/velodyne/scan_assembler.hpp"
#include "stage/velodyne/time_sync.hpp"
#include "test_packet_builder.hpp"
#include "test_scan_sink.hpp"

namespace stage::velodyne {
namespace {

using testing::FakeScanSink;
using testing::PublishedScan;

/// One packet with its host stamp (already mapped).
struct StampedPayload {
  std::vector<std::uint8_t> payload;
  core::Time stamp{};
};

/// Two assemblers over the same options, one fed by each path.
struct TwoPaths {
  TwoPaths(const DecoderOptions& decoder_options, const AssemblerOptions& options, CutRule rule)
      : decoder(decoder_options),
        copy_sink(3, options.max_points_per_scan),
        in_place_sink(3, options.max_points_per_scan),
        copy(options, copy_sink, rule),
        in_place(options, in_place_sink, rule) {}

  void add(std::span<const std::uint8_t> payload, core::Time stamp) {
    const DecodeStatus a = decoder.decode(payload, copy_points);
    const DecodeStatus b = decoder.decode_header(payload, in_place_points);
    ASSERT_EQ(a, b);
    if (a != DecodeStatus::kOk) return;
    copy.add_packet(copy_points, stamp);
    const std::size_t n = in_place.add_payload(decoder, payload, in_place_points, stamp);
    ASSERT_EQ(n, copy_points.point_count);
  }
  void flush() {
    copy.flush();
    in_place.flush();
  }

  Decoder decoder;
  FakeScanSink copy_sink;
  FakeScanSink in_place_sink;
  ScanAssembler copy;
  ScanAssembler in_place;
  PacketPoints copy_points;
  PacketPoints in_place_points;
};

bool same_point(const Point& a, const Point& b) {
  return std::bit_cast<std::uint32_t>(a.x_m) == std::bit_cast<std::uint32_t>(b.x_m) &&
         std::bit_cast<std::uint32_t>(a.y_m) == std::bit_cast<std::uint32_t>(b.y_m) &&
         std::bit_cast<std::uint32_t>(a.z_m) == std::bit_cast<std::uint32_t>(b.z_m) &&
         a.time_offset_ns == b.time_offset_ns && a.azimuth_cdeg == b.azimuth_cdeg &&
         a.intensity == b.intensity && a.ring == b.ring && a.return_type == b.return_type;
}

/// Index of the first differing point of two equally long runs, or n.
std::size_t first_difference(const Point* a, const Point* b, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    if (!same_point(a[i], b[i])) return i;
  }
  return n;
}

void expect_same_scans(const TwoPaths& t) {
  const std::vector<PublishedScan>& a = t.copy_sink.published;
  const std::vector<PublishedScan>& b = t.in_place_sink.published;
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(t.copy_sink.released, t.in_place_sink.released);
  for (std::size_t s = 0; s < a.size(); ++s) {
    EXPECT_EQ(a[s].sequence, b[s].sequence);
    EXPECT_EQ(a[s].stamp_start, b[s].stamp_start) << "scan " << s;
    EXPECT_EQ(a[s].stamp_end, b[s].stamp_end) << "scan " << s;
    EXPECT_EQ(std::bit_cast<std::uint64_t>(a[s].rpm), std::bit_cast<std::uint64_t>(b[s].rpm)) << "scan " << s;
    EXPECT_EQ(a[s].packet_count, b[s].packet_count) << "scan " << s;
    EXPECT_EQ(a[s].missing_packets, b[s].missing_packets) << "scan " << s;
    EXPECT_EQ(a[s].dropped_points, b[s].dropped_points) << "scan " << s;
    EXPECT_EQ(a[s].start_azimuth_cdeg, b[s].start_azimuth_cdeg) << "scan " << s;
    EXPECT_EQ(a[s].end_azimuth_cdeg, b[s].end_azimuth_cdeg) << "scan " << s;
    EXPECT_EQ(a[s].azimuth_travel_cdeg, b[s].azimuth_travel_cdeg) << "scan " << s;
    EXPECT_EQ(a[s].flags, b[s].flags) << "scan " << s;
    ASSERT_EQ(a[s].points.size(), b[s].points.size()) << "scan " << s;
    const std::size_t n = a[s].points.size();
    EXPECT_EQ(first_difference(a[s].points.data(), b[s].points.data(), n), n) << "scan " << s;
  }
  const AssemblerStats& x = t.copy.stats();
  const AssemblerStats& y = t.in_place.stats();
  EXPECT_EQ(x.packets, y.packets);
  EXPECT_EQ(x.scans_published, y.scans_published);
  EXPECT_EQ(x.scans_partial_dropped, y.scans_partial_dropped);
  EXPECT_EQ(x.scans_no_buffer, y.scans_no_buffer);
  EXPECT_EQ(x.points_truncated, y.points_truncated);
  EXPECT_EQ(x.missing_packets, y.missing_packets);
  EXPECT_EQ(x.time_gaps, y.time_gaps);
  EXPECT_EQ(x.backward_steps, y.backward_steps);
  EXPECT_EQ(t.copy.packets_in_place(), 0U);
}

std::vector<StampedPayload> real_capture_data_packets() {
  std::vector<StampedPayload> out;
  DeviceTimeMapper mapper;
  PacketPoints header;
  const Decoder decoder{DecoderOptions{}};
  for (const auto& p : testing::load_capture(testing::veloview_capture_path())) {
    if (classify_payload(p.payload.size()) != PacketKind::kData) continue;
    if (decoder.decode_header(p.payload, header) != DecodeStatus::kOk) continue;
    const core::Time rx{p.wall.time_since_epoch()};
    out.push_back({p.payload, mapper.update(header.device_time_us, rx, p.wall)});
  }
  return out;
}

struct Setting {
  std::string name;
  double cut_deg = 0.0;
  double fov_start_deg = 0.0;
  double fov_end_deg = 360.0;
  std::uint32_t max_points = 60'000;
  bool partial = false;
};

TEST(InPlaceAssembly, AddPayloadGivesTheSameScansAsDecodeAndAddPacketOnTheRealCapture) {
  const std::vector<StampedPayload> packets = real_capture_data_packets();
  ASSERT_GT(packets.size(), 1800U);
  const std::vector<Setting> settings = {
      {"default", 0.0, 0.0, 360.0, 60'000, false},
      {"cut_90_partial", 90.0, 0.0, 360.0, 60'000, true},
      {"cut_359.99", 359.99, 0.0, 360.0, 60'000, true},
      {"fov_45_270", 180.0, 45.0, 270.0, 60'000, true},
      {"truncated_5000", 0.0, 0.0, 360.0, 5'000, true},
      {"nearly_full_13700", 0.0, 0.0, 360.0, 13'700, false},
  };
  for (Convention convention : {Convention::kRos, Convention::kVeloView}) {
    for (const Setting& s : settings) {
      SCOPED_TRACE(s.name + (convention == Convention::kRos ? " ros" : " veloview"));
      DecoderOptions d;
      d.convention = convention;
      AssemblerOptions a;
      a.cut_azimuth_deg = s.cut_deg;
      a.fov_start_deg = s.fov_start_deg;
      a.fov_end_deg = s.fov_end_deg;
      a.max_points_per_scan = s.max_points;
      a.publish_partial_scans = s.partial;
      TwoPaths t(d, a, cut_rule_for(convention));
      for (const StampedPayload& p : packets) t.add(p.payload, p.stamp);
      t.flush();
      EXPECT_GE(t.copy_sink.published.size(), 40U);
      expect_same_scans(t);
      if (s.max_points >= 60'000) {
        // The in-place path carried nearly every packet (all but those at a cut).
        EXPECT_GT(t.in_place.packets_in_place(), packets.size() * 9 / 10);
      }
    }
  }
}

TEST(InPlaceAssembly, LostPacketsTimeGapsAndBackwardStepsGiveTheSameScans) {
  AssemblerOptions a;
  a.publish_partial_scans = true;
  a.fov_start_deg = 30.0;
  a.fov_end_deg = 300.0;
  DecoderOptions d;
  d.min_range_m = 1.0F;  // the range gate drops the short returns below
  TwoPaths t(d, a, CutRule::kCrossing);
  testing::FakeSensor sensor(600.0, ReturnMode::kStrongest, 10.0, 1'000);
  testing::PacketBuilder b;
  std::int64_t host_ns = 5'000'000'000;
  for (int i = 0; i < 1200; ++i) {
    if (i % 97 == 50) sensor.skip(3);  // lost packets inside a scan
    if (i == 600) sensor.skip(200);    // a device-time gap (> max_packet_gap_ms)
    const std::uint16_t raw = static_cast<std::uint16_t>(i % 5 == 0 ? 300 : 2000 + (i % 13) * 100);
    const bool in_fov = sensor.next(b, raw);
    if (i % 131 == 70) {
      // Jitter: block azimuths of this packet one degree back.
      for (std::size_t blk = 0; blk < kBlocksPerPacket; ++blk) {
        const std::uint16_t az = static_cast<std::uint16_t>(b.bytes()[blk * kBlockSize + 2] |
                                                            (b.bytes()[blk * kBlockSize + 3] << 8));
        b.block_azimuth(blk, static_cast<std::uint16_t>((az + 36'000 - 100) % 36'000));
      }
    }
    host_ns += 1'327'104;
    if (in_fov) t.add(b.span(), core::time_from_ns(host_ns));
  }
  t.flush();
  EXPECT_GE(t.copy_sink.published.size(), 5U);
  EXPECT_GT(t.copy.stats().missing_packets, 0U);
  EXPECT_GT(t.copy.stats().time_gaps, 0U);
  EXPECT_GT(t.copy.stats().backward_steps, 0U);
  EXPECT_GT(t.in_place.packets_in_place(), 0U);
  expect_same_scans(t);
}

TEST(InPlaceAssembly, DualReturnTakesTheCopyPathWithTheSameScans) {
  AssemblerOptions a;
  TwoPaths t(DecoderOptions{}, a, CutRule::kCrossing);
  testing::FakeSensor sensor(1200.0, ReturnMode::kDual, 0.0, 0);
  testing::PacketBuilder b;
  std::int64_t host_ns = 1'000'000'000;
  for (int i = 0; i < 600; ++i) {
    (void)sensor.next(b, static_cast<std::uint16_t>(1000 + i));
    host_ns += 663'552;
    t.add(b.span(), core::time_from_ns(host_ns));
  }
  t.flush();
  EXPECT_GE(t.copy_sink.published.size(), 2U);
  EXPECT_EQ(t.in_place.packets_in_place(), 0U);
  expect_same_scans(t);
}

TEST(InPlaceAssembly, DecodePointsWithATimeBaseEqualsDecodeWithTheBaseAdded) {
  const Decoder decoder{DecoderOptions{}};
  PacketPoints whole;
  PacketPoints staged;
  std::vector<Point> dst(kMaxPointsPerPacket);
  std::size_t checked = 0;
  for (const auto& p : testing::load_capture(testing::veloview_capture_path())) {
    if (classify_payload(p.payload.size()) != PacketKind::kData) continue;
    ASSERT_EQ(decoder.decode(p.payload, whole), DecodeStatus::kOk);
    ASSERT_EQ(decoder.decode_header(p.payload, staged), DecodeStatus::kOk);
    EXPECT_EQ(staged.point_count, 0U);
    for (std::size_t f = 0; f < kFiringsPerPacket; ++f) {
      EXPECT_EQ(staged.firings[f].azimuth_cdeg, whole.firings[f].azimuth_cdeg);
      EXPECT_EQ(staged.firings[f].cut_azimuth_cdeg, whole.firings[f].cut_azimuth_cdeg);
      EXPECT_EQ(staged.firings[f].time_offset_ns, whole.firings[f].time_offset_ns);
    }
    const std::uint32_t base = 0xFFFF'0000U + static_cast<std::uint32_t>(checked);  // wraps
    const std::size_t n = decoder.decode_points(p.payload, staged, dst.data(), base);
    ASSERT_EQ(n, whole.point_count);
    std::vector<Point> expected(whole.points.begin(), whole.points.begin() + static_cast<std::ptrdiff_t>(n));
    for (Point& e : expected) e.time_offset_ns += base;
    ASSERT_EQ(first_difference(dst.data(), expected.data(), n), n) << "packet " << checked;
    for (std::size_t f = 0; f < kFiringsPerPacket; ++f) {
      EXPECT_EQ(staged.firings[f].first_point, whole.firings[f].first_point);
      EXPECT_EQ(staged.firings[f].point_count, whole.firings[f].point_count);
    }
    ++checked;
  }
  EXPECT_GT(checked, 1800U);
}

TEST(InPlaceAssembly, BadPayloadIsRejectedByTheHeaderStageAndNotDecodedLater) {
  const Decoder decoder{DecoderOptions{}};
  testing::PacketBuilder b;
  b.azimuths(100.0, 40.0).fill(1000, 5).timestamp(10);
  PacketPoints out;
  ASSERT_EQ(decoder.decode_header(b.span(), out), DecodeStatus::kOk);
  EXPECT_EQ(out.firing_count, kFiringsPerPacket);
  b.raw(5 * kBlockSize, 0x00);  // block 5 flag broken
  EXPECT_EQ(decoder.decode_header(b.span(), out), DecodeStatus::kBadBlockFlag);
  EXPECT_EQ(out.firing_count, 0U);
  EXPECT_EQ(out.point_count, 0U);
  EXPECT_EQ(decoder.decode_header(b.span().first(1000), out), DecodeStatus::kWrongSize);

  // The later stages refuse what the header stage refused, without reading the payload.
  std::vector<Point> dst(kMaxPointsPerPacket);
  EXPECT_EQ(decoder.decode_points(b.span().first(1000), out, dst.data(), 0), 0U);
  FakeScanSink sink(2, 1000);
  ScanAssembler assembler(AssemblerOptions{}, sink);
  EXPECT_EQ(assembler.add_payload(decoder, b.span().first(1000), out, core::time_from_ns(1)), 0U);
  EXPECT_EQ(assembler.stats().bad_payloads, 1U);
  EXPECT_EQ(assembler.stats().packets, 0U);
  EXPECT_EQ(assembler.pending_points(), 0U);
}

TEST(InPlaceAssembly, ScanCommitAddsWrittenPointsAndNeverPassesCapacity) {
  Scan scan(10);
  ASSERT_EQ(scan.free_points(), 10U);
  Point p;
  p.time_offset_ns = 7;
  scan.free_begin()[0] = p;
  scan.free_begin()[1] = p;
  scan.commit(2);
  EXPECT_EQ(scan.size(), 2U);
  EXPECT_EQ(scan.points()[1].time_offset_ns, 7U);
  EXPECT_EQ(scan.free_points(), 8U);
  scan.commit(100);  // more than written room: clamped
  EXPECT_EQ(scan.size(), 10U);
  EXPECT_EQ(scan.free_points(), 0U);
}

}  // namespace
}  // namespace stage::velodyne
