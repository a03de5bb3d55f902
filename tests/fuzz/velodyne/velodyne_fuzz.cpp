// libFuzzer target: arbitrary bytes into the VLP-16 data-packet decoder (both
// conventions), the position-packet parser, the device time mapper and the
// scan assembler. The input is used whole (any size: the decoder must return
// a status) and as a stream of 1206-byte packets, so that sequences of
// packets reach the assembler's cut/gap/missing-packet logic. Invariants are
// checked with __builtin_trap (a crash for libFuzzer). The ros stream also
// goes through the product path (decode_header + add_payload, decoding
// straight into the scan): its published scans must equal add_packet()'s.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include "stage/velodyne/decoder.hpp"
#include "stage/velodyne/scan_assembler.hpp"
#include "stage/velodyne/time_sync.hpp"

namespace {

using namespace stage::velodyne;

/// Two fixed buffers (one assembler per sink); checks every published scan.
class CheckingSink final : public ScanSink {
 public:
  explicit CheckingSink(std::size_t capacity) : a_(capacity), b_(capacity) {}
  Scan* acquire() noexcept override {
    Scan* s = use_a_ ? &a_ : &b_;
    use_a_ = !use_a_;
    s->clear();
    return s;
  }
  void publish(Scan& s) noexcept override {
    if (s.size() > s.capacity()) __builtin_trap();
    if (s.stamp_end < s.stamp_start) __builtin_trap();
    if (s.azimuth_travel_cdeg > kAzimuthUnitsPerTurn) __builtin_trap();  // never more than a turn
    for (const Point& p : s.points()) {
      if (p.azimuth_cdeg >= kAzimuthUnitsPerTurn || p.ring >= kLasers) __builtin_trap();
      std::uint32_t words[3] = {};
      std::memcpy(words, &p, sizeof(words));  // x y z
      mix(words[0]);
      mix(words[1]);
      mix(words[2]);
      mix(p.time_offset_ns);
      mix(p.azimuth_cdeg | (std::uint32_t{p.intensity} << 16) | (std::uint32_t{p.ring} << 24));
    }
    mix(static_cast<std::uint32_t>(s.size()));
    mix(s.flags);
    mix(s.packet_count);
    mix(s.missing_packets);
    mix(s.dropped_points);
    mix(s.azimuth_travel_cdeg);
    mix(static_cast<std::uint32_t>(s.stamp_start.time_since_epoch().count()));
    mix(static_cast<std::uint32_t>(s.stamp_end.time_since_epoch().count()));
  }
  /// FNV-1a over everything published.
  std::uint64_t digest = 1469598103934665603ULL;
  void release(Scan&) noexcept override {}

 private:
  void mix(std::uint32_t v) noexcept {
    for (int i = 0; i < 4; ++i) {
      digest = (digest ^ ((v >> (8 * i)) & 0xFFU)) * 1099511628211ULL;
    }
  }
  Scan a_;
  Scan b_;
  bool use_a_ = true;
};

void check_packet(const PacketPoints& pts) {
  if (pts.point_count > kMaxPointsPerPacket || pts.firing_count > kFiringsPerPacket) __builtin_trap();
  for (std::size_t i = 0; i < pts.point_count; ++i) {
    const Point& p = pts.points[i];
    if (p.azimuth_cdeg >= kAzimuthUnitsPerTurn || p.ring >= kLasers) __builtin_trap();
    if (p.time_offset_ns > 1'330'000U) __builtin_trap();
    if (!(p.x_m == p.x_m) || !(p.y_m == p.y_m) || !(p.z_m == p.z_m)) __builtin_trap();  // NaN
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const Decoder ros_decoder{DecoderOptions{}};
  static const Decoder vv_decoder{[] {
    DecoderOptions o;
    o.convention = Convention::kVeloView;
    o.min_range_m = 0.0F;
    return o;
  }()};
  static PacketPoints points;
  static PositionPacket position;

  const std::span<const std::uint8_t> input(data, size);
  (void)ros_decoder.decode(input, points);
  check_packet(points);
  (void)vv_decoder.decode(input, points);
  check_packet(points);
  (void)parse_position_packet(input, position);
  if (position.nmea_length > kPosNmeaSize || position.nmea[position.nmea_length] != '\0') __builtin_trap();

  // As a stream: 1206-byte data packets, a 512-byte position packet when the
  // remainder has one, stamps from the packets' own device times.
  AssemblerOptions options;
  options.max_points_per_scan = 4096;
  options.publish_partial_scans = (size & 1U) != 0;
  if (size > 0) {
    options.cut_azimuth_deg = static_cast<double>(data[0]) * (360.0 / 256.0);
    options.fov_start_deg = static_cast<double>(data[size - 1]) * (360.0 / 256.0);
    options.fov_end_deg = 270.0;
  }
  CheckingSink ros_sink(options.max_points_per_scan);
  CheckingSink vv_sink(options.max_points_per_scan);
  CheckingSink in_place_sink(options.max_points_per_scan);
  ScanAssembler ros_asm(options, ros_sink, CutRule::kCrossing);
  ScanAssembler in_place_asm(options, in_place_sink, CutRule::kCrossing);
  static PacketPoints header;
  ScanAssembler vv_asm(options, vv_sink, CutRule::kAzimuthDecrease);
  DeviceTimeMapper mapper;
  std::int64_t host_ns = 1'000'000'000;
  for (std::size_t off = 0; off + kDataPacketSize <= size; off += kDataPacketSize) {
    const auto pkt = input.subspan(off, kDataPacketSize);
    host_ns += 1'327'104 + (pkt[0] % 7) * 100'000;
    const auto rx = stage::core::time_from_ns(host_ns);
    if (ros_decoder.decode(pkt, points) == DecodeStatus::kOk) {
      check_packet(points);
      const stage::core::Time stamp = mapper.update(points.device_time_us, rx);
      ros_asm.add_packet(points, stamp);
      if (ros_decoder.decode_header(pkt, header) != DecodeStatus::kOk) __builtin_trap();
      if (in_place_asm.add_payload(ros_decoder, pkt, header, stamp) != points.point_count) __builtin_trap();
    } else if (ros_decoder.decode_header(pkt, header) == DecodeStatus::kOk) {
      __builtin_trap();  // the two stages accept exactly what decode() accepts
    }
    if (vv_decoder.decode(pkt, points) == DecodeStatus::kOk) {
      check_packet(points);
      vv_asm.add_packet(points, rx);
    }
  }
  const std::size_t rest = size % kDataPacketSize;
  if (rest >= kPositionPacketSize &&
      parse_position_packet(input.subspan(size - rest, kPositionPacketSize), position) == DecodeStatus::kOk) {
    mapper.set_pps(position.pps);
    (void)mapper.update(position.device_time_us, stage::core::time_from_ns(host_ns),
                        stage::core::WallTime{stage::core::Duration{host_ns}});
  }
  ros_asm.flush();
  vv_asm.flush();
  in_place_asm.flush();
  if (in_place_sink.digest != ros_sink.digest) __builtin_trap();
  return 0;
}
