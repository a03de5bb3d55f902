// VLP-16 packet formats (VLP-16 User Manual, chapter 9 "Sensor Data"):
//  - data packet, 1206-byte UDP payload: 12 data blocks of 100 bytes (flag
//    0xFFEE, azimuth uint16 LE in 0.01 deg, 32 data points of uint16 LE
//    distance in 2 mm units + uint8 calibrated reflectivity), then a 4-byte
//    timestamp (us past the hour, LE) and two factory bytes (return mode,
//    product id);
//  - position (telemetry) packet, 512-byte payload: temperatures and ADC
//    status (bytes 187..197), timestamp (198..201, us past the hour), PPS
//    status (202), thermal status (203), temperatures (204, 205), the last
//    NMEA sentence GPRMC/GPGGA (206..333, NUL padded; all zero without GPS).
// Also the fixed-capacity output types of the decoder. Plain data, no
// allocation: real-time safe.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace stage::velodyne {

inline constexpr std::size_t kDataPacketSize = 1206;
inline constexpr std::size_t kPositionPacketSize = 512;
inline constexpr std::size_t kBlocksPerPacket = 12;
inline constexpr std::size_t kBlockSize = 100;
inline constexpr std::size_t kRecordsPerBlock = 32;
inline constexpr std::size_t kLasers = 16;
inline constexpr std::size_t kFiringsPerBlock = 2;
inline constexpr std::size_t kFiringsPerPacket = kBlocksPerPacket * kFiringsPerBlock;  // 24
inline constexpr std::size_t kMaxPointsPerPacket = kBlocksPerPacket * kRecordsPerBlock;  // 384
inline constexpr std::uint16_t kBlockFlag = 0xEEFF;  ///< bytes FF EE read as uint16 LE
inline constexpr std::size_t kTimestampOffset = 1200;
inline constexpr std::size_t kReturnModeOffset = 1204;
inline constexpr std::size_t kProductOffset = 1205;
inline constexpr std::uint32_t kAzimuthUnitsPerTurn = 36'000;  ///< 0.01 deg
inline constexpr std::uint32_t kUsPerHour = 3'600'000'000U;
/// Distance unit of a data point [m].
inline constexpr double kDistanceResolutionM = 0.002;

/// Firing timing (manual 9.5 "Precision azimuth calculation" / timing table) [ns].
inline constexpr std::uint32_t kLaserPeriodNs = 2'304;     ///< between lasers of a firing
inline constexpr std::uint32_t kFiringPeriodNs = 55'296;   ///< between firing sequences
inline constexpr std::uint32_t kBlockPeriodNs = 2 * kFiringPeriodNs;  ///< 110.592 us

/// Position packet field offsets.
inline constexpr std::size_t kPosTimestampOffset = 198;
inline constexpr std::size_t kPosPpsOffset = 202;
inline constexpr std::size_t kPosThermalOffset = 203;
inline constexpr std::size_t kPosNmeaOffset = 206;
inline constexpr std::size_t kPosNmeaSize = 128;

/// Factory byte 1204.
enum class ReturnMode : std::uint8_t { kStrongest = 0x37, kLast = 0x38, kDual = 0x39 };

/// Factory byte 1205 (reported, never used to reject: early VLP-16 firmware
/// reports 0x21, the HDL-32E id).
enum class ProductId : std::uint8_t {
  kHdl32e = 0x21,
  kVlp16 = 0x22,
  kPuckLite = 0x23,
  kPuckHiRes = 0x24,
  kVlp32c = 0x28,
};

/// Which return a point is.
enum class ReturnType : std::uint8_t {
  kStrongest = 0,
  kLast = 1,
  kDualLast = 2,       ///< dual mode, first block of a pair (even block): last return
  kDualStrongest = 3,  ///< dual mode, second block (odd): strongest or second strongest
};

/// Result of decoding one packet. Everything but kOk is counted by the caller.
enum class DecodeStatus : std::uint8_t {
  kOk = 0,
  kWrongSize,        ///< payload is not 1206 (data) / 512 (position) bytes
  kBadBlockFlag,     ///< a block does not start with 0xFFEE
  kBadAzimuth,       ///< a block azimuth > 36000 (36000 itself is read as 0)
  kBadReturnMode,    ///< factory byte 1204 is not 0x37, 0x38 or 0x39
  kBadTimestamp,     ///< timestamp >= 3.6e9 us
  kBadPps,           ///< position packet PPS byte > 3
};
inline constexpr std::size_t kDecodeStatusCount = 7;

const char* to_string(DecodeStatus status) noexcept;

/// One point. In PacketPoints, time_offset_ns counts from the packet
/// timestamp; in a Scan, from the scan's stamp_start.
struct Point {
  float x_m = 0.0F;
  float y_m = 0.0F;
  float z_m = 0.0F;
  std::uint32_t time_offset_ns = 0;
  std::uint16_t azimuth_cdeg = 0;  ///< firing azimuth of this laser [0.01 deg], 0..35999
  std::uint8_t intensity = 0;      ///< calibrated reflectivity 0..255
  /// Ring: laser ordered by elevation, 0 = lowest beam (ROS velodyne "ring").
  /// Points are stored in laser-index (firing) order; Calibration::laser_of_ring maps back.
  std::uint8_t ring = 0;
  ReturnType return_type = ReturnType::kStrongest;
};

/// One firing sequence of 16 lasers (two per block).
struct Firing {
  std::uint16_t azimuth_cdeg = 0;  ///< azimuth of the firing's first laser [0.01 deg]
  std::uint16_t cut_azimuth_cdeg = 0;  ///< azimuth the scan assembler cuts on (decoder.hpp);
                                       ///< veloview: the raw block azimuth (may be 36000)
  std::uint16_t first_point = 0;   ///< index of its first point in PacketPoints::points
  std::uint16_t point_count = 0;   ///< points kept (returns with distance 0 or out of range dropped)
  std::uint32_t time_offset_ns = 0;  ///< from the packet timestamp
};

/// Decoder output for one data packet: fixed storage, filled in place.
struct PacketPoints {
  std::array<Point, kMaxPointsPerPacket> points{};
  std::array<Firing, kFiringsPerPacket> firings{};  ///< in packet order
  std::uint16_t point_count = 0;
  std::uint16_t firing_count = 0;       ///< 24 (single return) or 24 with pairs sharing time (dual)
  std::uint16_t unique_firings = 0;     ///< distinct firing times: 24 single, 12 dual
  std::uint32_t device_time_us = 0;     ///< timestamp: us past the hour of the first firing
  ReturnMode return_mode = ReturnMode::kStrongest;
  std::uint8_t product_id = 0;
  /// Median azimuth step between consecutive firing-time blocks (110.592 us
  /// apart: block to block in single return, pair to pair in dual) [0.01 deg].
  std::uint16_t block_azimuth_step_cdeg = 0;
  /// Azimuth step each block's lasers are interpolated over (decoder.hpp;
  /// <= 4095) [0.01 deg].
  std::array<std::uint16_t, kBlocksPerPacket> block_step_cdeg{};
  /// Sum of the forward steps between consecutive firings' cut azimuths,
  /// first firing to last (36000 read as 0) [0.01 deg], and whether a raw cut
  /// azimuth is below the one before it: ScanAssembler::add_payload's
  /// once-per-packet test.
  std::uint32_t cut_travel_cdeg = 0;
  bool cut_azimuth_decreases = false;
};

/// PPS status byte of the position packet.
enum class PpsStatus : std::uint8_t { kAbsent = 0, kSynchronizing = 1, kLocked = 2, kError = 3 };

enum class NmeaType : std::uint8_t { kNone, kGprmc, kGpgga, kOther };

/// Parsed position packet.
struct PositionPacket {
  std::uint32_t device_time_us = 0;  ///< us past the hour
  PpsStatus pps = PpsStatus::kAbsent;
  std::uint8_t thermal_status = 0;   ///< 0 ok, 1 thermal shutdown
  NmeaType nmea_type = NmeaType::kNone;
  bool nmea_checksum_ok = false;     ///< "*hh" present and correct
  /// From a GPRMC sentence: UTC time of day and date, when present and valid.
  bool utc_valid = false;
  std::uint8_t utc_hour = 0, utc_minute = 0, utc_second = 0;
  std::uint8_t utc_day = 0, utc_month = 0;
  std::uint16_t utc_year = 0;
  bool fix_valid = false;            ///< GPRMC status 'A'
  std::uint8_t nmea_length = 0;      ///< characters in nmea (without CR/LF)
  std::array<char, kPosNmeaSize + 1> nmea{};  ///< NUL-terminated sentence text
};

}  // namespace stage::velodyne
