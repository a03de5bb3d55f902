// VLP-16 data and position packet decoding (VLP-16 User Manual chapter 9:
// packet structure, 9.5 precise azimuth and point timing). Pure: no sockets,
// no clock, no allocation after construction.
//
// Conventions (config.hpp Convention):
//  kRos:      x forward, y left, z up (REP 103): x = r cos(a), y = -r sin(a),
//             z = d sin(w) + o cos(w), with r = d cos(w) - o sin(w)
//             (a: azimuth clockwise from forward, w: vertical angle,
//             o: the laser's vertical offset). Each laser's azimuth is
//             interpolated from its firing time between this block's azimuth
//             and the next one's (the packet's median step for the last block
//             or an implausible gap). Firing::cut_azimuth = the firing azimuth.
//  kVeloView: VeloView's frame: x = d cos(w) sin(a), y = d cos(w) cos(a),
//             z = d sin(w), no vertical offset; per-laser azimuth = block
//             azimuth + round(median step * t_laser / 110.592 us), looked up
//             in a 0.01 deg table. Firing::cut_azimuth = the block azimuth
//             (VeloView starts a frame where the block azimuth decreases).
//  Both: distance 0 (no return) and returns outside [min_range_m,
//  max_range_m] are dropped; points are stored block by block, firing by
//  firing, in laser-index order (16 per firing); Point::ring is the
//  elevation rank. Relation: ros (x, y) = (veloview y, -veloview x) when the
//  vertical offsets are zero.
// Per-point time offset from the packet timestamp: 55.296 us per firing
// sequence (two per block; dual mode: the block pair shares its times) plus
// 2.304 us per laser.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "stage/velodyne/calibration.hpp"
#include "stage/velodyne/config.hpp"
#include "stage/velodyne/packet.hpp"

namespace stage::velodyne {

class Decoder {
 public:
  /// Builds the azimuth trig table (not real-time safe).
  Decoder(const Calibration& calibration, const DecoderOptions& options);
  explicit Decoder(const DecoderOptions& options)
      : Decoder(Calibration::from_options(options), options) {}

  /// Decodes one 1206-byte data packet payload into `out` (overwritten):
  /// decode_header() then decode_points() into out.points with time base 0.
  /// Any status but kOk leaves out.point_count == 0. Real-time safe.
  DecodeStatus decode(std::span<const std::uint8_t> payload, PacketPoints& out) const noexcept;

  /// Stage 1 of decode(): validates the payload and fills everything of `out`
  /// but the points: header fields, block_azimuth_step_cdeg, block_step_cdeg,
  /// cut_travel_cdeg, cut_azimuth_decreases and each firing's azimuth, cut
  /// azimuth and time offset (first_point and point_count 0, out.point_count
  /// 0). Real-time safe.
  DecodeStatus decode_header(std::span<const std::uint8_t> payload, PacketPoints& out) const noexcept;

  /// Stage 2: the points of a payload that decode_header() accepted into
  /// `out`, written to dst[0..n) with time_offset_ns + time_base_ns (wrapping
  /// 32-bit) [ns]; dst needs room for kMaxPointsPerPacket points (the records
  /// dropped by the range gate are overwritten in place). Sets the firings'
  /// first_point / point_count (indices into dst) and out.point_count = n.
  /// Returns n (0 for a payload that is not 1206 bytes or an `out` that
  /// decode_header() did not accept). Lets the scan assembler decode
  /// straight into a scan buffer. Real-time safe.
  std::size_t decode_points(std::span<const std::uint8_t> payload, PacketPoints& out, Point* dst,
                            std::uint32_t time_base_ns) const noexcept;

  const Calibration& calibration() const noexcept { return calibration_; }
  const DecoderOptions& options() const noexcept { return options_; }

 private:
  template <Convention kConv>
  std::uint32_t decode_records(const std::uint8_t* data, PacketPoints& out, Point* dst,
                               std::uint32_t time_base_ns) const noexcept;
  /// decode_records per convention (built for the baseline ISA and for AVX2
  /// where the compiler supports function multiversioning).
  std::uint32_t decode_records_ros(const std::uint8_t* data, PacketPoints& out, Point* dst,
                                   std::uint32_t time_base_ns) const noexcept;
  std::uint32_t decode_records_veloview(const std::uint8_t* data, PacketPoints& out, Point* dst,
                                        std::uint32_t time_base_ns) const noexcept;

  Calibration calibration_;
  DecoderOptions options_;
  std::uint32_t min_range_raw_ = 1;   ///< in 2 mm units
  std::uint32_t max_range_raw_ = 0xFFFF;
  std::vector<double> cos_table_;     ///< cos of i * 0.01 deg, i in 0..35999
  std::vector<double> sin_table_;
  /// The ros record pass's per-block values: (float cos, float sin) of the
  /// table above (one cache line per block), and per interpolation step
  /// (0..4095): step * pi / 18000 / 48 [rad per 2.304 us] and half its square.
  std::vector<std::array<float, 2>> cos_sin_f_;
  std::vector<std::array<float, 2>> step_f_;
  /// Per record of a block (laser = record % 16), for the vectorised loop:
  /// o*sin(w), o*cos(w) [m], cos(w), sin(w) per raw distance unit and the ring.
  struct PerRecord {
    alignas(64) std::array<float, kRecordsPerBlock> offset_sin_m{};
    alignas(64) std::array<float, kRecordsPerBlock> offset_cos_m{};
    /// cos(w), sin(w) times the distance unit (0.002 m): per raw distance unit.
    alignas(64) std::array<float, kRecordsPerBlock> cos_w_per_raw{};
    alignas(64) std::array<float, kRecordsPerBlock> sin_w_per_raw{};
    std::array<std::uint8_t, kRecordsPerBlock> ring{};
    alignas(16) std::array<std::uint32_t, kRecordsPerBlock> ring_bits{};  ///< ring << 24
  };
  PerRecord per_record_{};
  /// The AVX2 clone runs (x86-64 multiversioned builds): byte shuffles are
  /// single instructions there.
  [[maybe_unused]] bool byte_shuffle_ = false;
};

/// Parses a 512-byte position packet payload. A zero/absent NMEA sentence is
/// accepted (nmea_type kNone). Real-time safe.
DecodeStatus parse_position_packet(std::span<const std::uint8_t> payload,
                                   PositionPacket& out) noexcept;

/// Classifies a UDP payload by size: 1206 data, 512 position.
enum class PacketKind : std::uint8_t { kData, kPosition, kUnknown };
constexpr PacketKind classify_payload(std::size_t size) noexcept {
  return size == kDataPacketSize       ? PacketKind::kData
         : size == kPositionPacketSize ? PacketKind::kPosition
                                       : PacketKind::kUnknown;
}

}  // namespace stage::velodyne
