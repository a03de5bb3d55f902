// VLP-16 data / position packet decoding (decoder.hpp; VLP-16 User Manual
// chapter 9: data packet structure, precise azimuth and timing; position
// packet structure, PPS status, NMEA sentence).
#include "stage/velodyne/decoder.hpp"

#include <algorithm>
#include <bit>
#include <cstddef>
#include <cmath>
#include <cstring>
#include <numbers>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace stage::velodyne {
namespace {

inline std::uint16_t rd16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
inline std::uint32_t rd32(const std::uint8_t* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

/// Forward step from `from` to `to`, both in 0..35999 [0.01 deg].
inline std::uint32_t forward_cdeg(std::uint32_t from, std::uint32_t to) noexcept {
  return to >= from ? to - from : to + kAzimuthUnitsPerTurn - from;
}

constexpr double kCdegToRad = std::numbers::pi / 18'000.0;

// Distances are read with 16-bit loads.
static_assert(std::endian::native == std::endian::little, "little-endian hosts only");
// Largest block-to-block azimuth step used for interpolation [0.01 deg]
// (a real sensor steps 0.2..0.8 deg; larger steps are clamped).
constexpr std::uint32_t kMaxBlockStepCdeg = 4095;

// Interpolation index of record j of a block: laser time / (2.304 us) = 24 f + l.
constexpr std::array<std::uint32_t, kRecordsPerBlock> kInterpK = [] {
  std::array<std::uint32_t, kRecordsPerBlock> k{};
  for (std::size_t j = 0; j < kRecordsPerBlock; ++j) k[j] = static_cast<std::uint32_t>(24 * (j / 16) + j % 16);
  return k;
}();
constexpr std::array<float, kRecordsPerBlock> kInterpKf = [] {
  std::array<float, kRecordsPerBlock> k{};
  for (std::size_t j = 0; j < kRecordsPerBlock; ++j) k[j] = static_cast<float>(kInterpK[j]);
  return k;
}();
constexpr std::array<float, kRecordsPerBlock> kInterpK2f = [] {
  std::array<float, kRecordsPerBlock> k{};
  for (std::size_t j = 0; j < kRecordsPerBlock; ++j) k[j] = static_cast<float>(kInterpK[j] * kInterpK[j]);
  return k;
}();

// Laser time within a block of record j: 55.296 us per firing + 2.304 us per laser [ns].
alignas(16) constexpr std::array<std::uint32_t, kRecordsPerBlock> kRecordTimeNs = [] {
  std::array<std::uint32_t, kRecordsPerBlock> t{};
  for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
    t[j] = static_cast<std::uint32_t>(j / 16) * kFiringPeriodNs + static_cast<std::uint32_t>(j % 16) * kLaserPeriodNs;
  }
  return t;
}();

// Phase 2 writes whole Points: x y z time_offset_ns | azimuth, intensity,
// ring, return type, padding (SSE2: a 16-byte and an 8-byte store; portable:
// three 64-bit words).
static_assert(sizeof(Point) == 24 && alignof(Point) == 4, "Point layout assumed by the packer");
static_assert(offsetof(Point, y_m) == 4 && offsetof(Point, z_m) == 8 &&
              offsetof(Point, time_offset_ns) == 12 && offsetof(Point, azimuth_cdeg) == 16 &&
              offsetof(Point, intensity) == 18 && offsetof(Point, ring) == 19 &&
              offsetof(Point, return_type) == 20, "Point layout assumed by the packer");


/// Element `pick` of the first n (<= 11) values sorted (the median step).
/// A real packet's steps differ by a few 0.01 deg: then a 16-bin histogram
/// from the smallest (no data-dependent branches but the final scan);
/// otherwise an insertion sort of a copy.
inline std::uint32_t select_sorted(std::array<std::uint32_t, kBlocksPerPacket> v, std::size_t n,
                                   std::size_t pick) noexcept {
  std::uint32_t lo = v[0];
  std::uint32_t hi = v[0];
  for (std::size_t i = 1; i < n; ++i) {
    lo = std::min(lo, v[i]);
    hi = std::max(hi, v[i]);
  }
  if (hi - lo < 16) {
    std::array<std::uint8_t, 16> count{};
    for (std::size_t i = 0; i < n; ++i) ++count[v[i] - lo];
    std::size_t seen = 0;
    for (std::uint32_t k = 0; k < 16; ++k) {
      seen += count[k];
      if (seen > pick) return lo + k;
    }
  }
  for (std::size_t i = 1; i < n; ++i) {
    const std::uint32_t x = v[i];
    std::size_t k = i;
    while (k > 0 && v[k - 1] > x) {
      v[k] = v[k - 1];
      --k;
    }
    v[k] = x;
  }
  return v[pick];
}

}  // namespace

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__ELF__) && \
    !defined(STAGE_VELODYNE_NO_MULTIVERSION)
// Two clones picked once at load time (ifunc): AVX2 (8-lane record passes,
// 3-operand encoding) where the CPU has it, else the baseline x86-64 (SSE2).
// Same operations, no FMA contraction in either: identical results.
// -DSTAGE_VELODYNE_NO_MULTIVERSION builds the baseline only (to test it on
// an AVX2 machine).
#define STAGE_VLP_CLONES [[gnu::target_clones("avx2", "default")]]
#define STAGE_VLP_INLINE [[gnu::always_inline]] inline
#define STAGE_VLP_MULTIVERSIONED 1
#define STAGE_VLP_LAMBDA_INLINE __attribute__((always_inline))
namespace {
// Generic vectors for the AVX2 clone's paths (see byte_shuffle_).
using V16u8 = std::uint8_t __attribute__((vector_size(16)));
using V8f = float __attribute__((vector_size(32)));
using V8i = std::int32_t __attribute__((vector_size(32)));
}  // namespace
#else
#define STAGE_VLP_CLONES
#define STAGE_VLP_INLINE inline
#define STAGE_VLP_LAMBDA_INLINE
#endif

const char* to_string(DecodeStatus status) noexcept {
  switch (status) {
    case DecodeStatus::kOk: return "ok";
    case DecodeStatus::kWrongSize: return "wrong_size";
    case DecodeStatus::kBadBlockFlag: return "bad_block_flag";
    case DecodeStatus::kBadAzimuth: return "bad_azimuth";
    case DecodeStatus::kBadReturnMode: return "bad_return_mode";
    case DecodeStatus::kBadTimestamp: return "bad_timestamp";
    case DecodeStatus::kBadPps: return "bad_pps";
  }
  return "unknown";
}

Decoder::Decoder(const Calibration& calibration, const DecoderOptions& options)
    : calibration_(calibration),
      options_(options),
      cos_table_(kAzimuthUnitsPerTurn),
      sin_table_(kAzimuthUnitsPerTurn),
      cos_sin_f_(kAzimuthUnitsPerTurn),
      step_f_(kMaxBlockStepCdeg + 1) {
  const double min_raw = std::ceil(static_cast<double>(options.min_range_m) / kDistanceResolutionM);
  const double max_raw = std::floor(static_cast<double>(options.max_range_m) / kDistanceResolutionM);
  min_range_raw_ = static_cast<std::uint32_t>(std::clamp(min_raw, 1.0, 65535.0));
  max_range_raw_ = static_cast<std::uint32_t>(std::clamp(max_raw, 0.0, 65535.0));
  if (max_range_raw_ < min_range_raw_) {  // empty gate: nothing passes
    min_range_raw_ = 0x10000;
    max_range_raw_ = 0x10000;
  }
#if defined(STAGE_VLP_MULTIVERSIONED)
  byte_shuffle_ = __builtin_cpu_supports("avx2");  // the condition the ifunc resolver uses
#endif
  for (std::uint32_t i = 0; i < kAzimuthUnitsPerTurn; ++i) {
    cos_table_[i] = std::cos(static_cast<double>(i) * kCdegToRad);
    sin_table_[i] = std::sin(static_cast<double>(i) * kCdegToRad);
    cos_sin_f_[i] = {static_cast<float>(cos_table_[i]), static_cast<float>(sin_table_[i])};
  }
  for (std::uint32_t gap = 0; gap <= kMaxBlockStepCdeg; ++gap) {
    const auto rad_per_k = static_cast<float>(static_cast<double>(gap) * kCdegToRad / 48.0);
    step_f_[gap] = {rad_per_k, 0.5F * rad_per_k * rad_per_k};
  }
  for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
    const std::size_t l = j % kLasers;
    const double o_m = calibration_.vertical_offset_mm(l) * 1e-3;
    per_record_.offset_sin_m[j] = static_cast<float>(o_m * calibration_.sin_vertical(l));
    per_record_.offset_cos_m[j] = static_cast<float>(o_m * calibration_.cos_vertical(l));
    per_record_.cos_w_per_raw[j] = static_cast<float>(kDistanceResolutionM * calibration_.cos_vertical(l));
    per_record_.sin_w_per_raw[j] = static_cast<float>(kDistanceResolutionM * calibration_.sin_vertical(l));
    per_record_.ring[j] = calibration_.ring_of_laser(l);
    per_record_.ring_bits[j] = static_cast<std::uint32_t>(per_record_.ring[j]) << 24;
  }
}


DecodeStatus Decoder::decode(std::span<const std::uint8_t> payload,
                             PacketPoints& out) const noexcept {
  const DecodeStatus status = decode_header(payload, out);
  if (status != DecodeStatus::kOk) return status;
  (void)decode_points(payload, out, out.points.data(), 0);
  return DecodeStatus::kOk;
}

DecodeStatus Decoder::decode_header(std::span<const std::uint8_t> payload,
                                    PacketPoints& out) const noexcept {
  out.point_count = 0;
  out.firing_count = 0;
  out.unique_firings = 0;
  if (payload.size() != kDataPacketSize) return DecodeStatus::kWrongSize;
  const std::uint8_t* data = payload.data();
  std::array<std::uint16_t, kBlocksPerPacket> raw_az{};
  for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
    const std::uint8_t* block = data + b * kBlockSize;
    if (rd16(block) != kBlockFlag) return DecodeStatus::kBadBlockFlag;
    raw_az[b] = rd16(block + 2);
    // 36000 occurs in real captures (= 0 deg); larger values are corrupt.
    if (raw_az[b] > kAzimuthUnitsPerTurn) return DecodeStatus::kBadAzimuth;
  }
  const std::uint8_t mode = data[kReturnModeOffset];
  if (mode != static_cast<std::uint8_t>(ReturnMode::kStrongest) &&
      mode != static_cast<std::uint8_t>(ReturnMode::kLast) &&
      mode != static_cast<std::uint8_t>(ReturnMode::kDual)) {
    return DecodeStatus::kBadReturnMode;
  }
  const std::uint32_t stamp = rd32(data + kTimestampOffset);
  if (stamp >= kUsPerHour) return DecodeStatus::kBadTimestamp;
  out.device_time_us = stamp;
  out.return_mode = static_cast<ReturnMode>(mode);
  out.product_id = data[kProductOffset];

  const bool ros = options_.convention == Convention::kRos;
  const bool dual = out.return_mode == ReturnMode::kDual;
  const std::size_t stride = dual ? 2 : 1;               // blocks sharing one firing time
  const std::size_t unique = kBlocksPerPacket / stride;  // 12 or 6 distinct azimuths
  std::array<std::uint32_t, kBlocksPerPacket> az{};
  for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {  // 36000 is 0 (checked <= 36000)
    az[b] = raw_az[b] - (raw_az[b] >= kAzimuthUnitsPerTurn ? kAzimuthUnitsPerTurn : 0U);
  }

  // Forward steps between consecutive distinct azimuths and their median.
  std::array<std::uint32_t, kBlocksPerPacket> gaps{};
  const std::size_t n_gaps = unique - 1;
  for (std::size_t u = 0; u < n_gaps; ++u) {
    gaps[u] = forward_cdeg(az[u * stride], az[(u + 1) * stride]);
  }
  // kRos: the true median (index 5 of 11). kVeloView: VeloView takes element
  // unique / 2 of the sorted steps (index 6 of 11), reproduced here.
  const std::size_t pick = ros ? n_gaps / 2 : std::min(unique / 2, n_gaps - 1);
  const std::uint32_t median = select_sorted(gaps, n_gaps, pick);
  out.block_azimuth_step_cdeg = static_cast<std::uint16_t>(std::min<std::uint32_t>(median, 0xFFFF));

  // Per block: the interpolation step, and its two firings. The second
  // firing's first laser is at k = 24 (kInterpK): block azimuth +
  // floor((24 gap + 24) / 48), the value the record pass computes for it.
  // Also the forward travel of the cut azimuths through the packet (36000
  // read as 0) and whether the raw cut azimuth ever decreases, for the
  // assembler's once-per-packet test.
  std::uint32_t travel = 0;
  bool decreases = false;
  std::uint32_t prev_raw = 0;   // previous firing's cut azimuth, raw
  std::uint32_t prev_norm = 0;  // and in 0..35999
  for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
    const std::size_t u = dual ? b / 2 : b;
    std::uint32_t gap = median;
    if (ros && u < n_gaps && gaps[u] <= 2 * median + 10) gap = gaps[u];
    gap = std::min(gap, kMaxBlockStepCdeg);
    out.block_step_cdeg[b] = static_cast<std::uint16_t>(gap);
    const std::uint32_t t_block_ns = static_cast<std::uint32_t>(2 * u) * kFiringPeriodNs;
    std::uint32_t az1 = az[b] + (gap * 24 + 24) / 48;
    az1 -= az1 >= kAzimuthUnitsPerTurn ? kAzimuthUnitsPerTurn : 0U;
    const std::uint32_t cut0 = ros ? az[b] : raw_az[b];
    const std::uint32_t cut1 = ros ? az1 : raw_az[b];
    const std::uint32_t norm1 = ros ? az1 : az[b];
    if (b > 0) {
      travel += forward_cdeg(prev_norm, az[b]);
      decreases |= cut0 < prev_raw;
    }
    travel += forward_cdeg(az[b], norm1);
    decreases |= cut1 < cut0;
    prev_raw = cut1;
    prev_norm = norm1;
    out.firings[b * kFiringsPerBlock] =
        Firing{static_cast<std::uint16_t>(az[b]), static_cast<std::uint16_t>(cut0), 0, 0, t_block_ns};
    out.firings[b * kFiringsPerBlock + 1] = Firing{static_cast<std::uint16_t>(az1),
                                                   static_cast<std::uint16_t>(cut1), 0, 0,
                                                   t_block_ns + kFiringPeriodNs};
  }
  out.cut_travel_cdeg = travel;
  out.cut_azimuth_decreases = decreases;
  out.firing_count = static_cast<std::uint16_t>(kFiringsPerPacket);
  out.unique_firings = static_cast<std::uint16_t>(unique * kFiringsPerBlock);
  return DecodeStatus::kOk;
}

std::size_t Decoder::decode_points(std::span<const std::uint8_t> payload, PacketPoints& out,
                                   Point* dst, std::uint32_t time_base_ns) const noexcept {
  if (payload.size() != kDataPacketSize || out.firing_count != kFiringsPerPacket || dst == nullptr) {
    out.point_count = 0;  // not a packet decode_header() accepted
    return 0;
  }
  const std::uint32_t n = options_.convention == Convention::kRos
                              ? decode_records_ros(payload.data(), out, dst, time_base_ns)
                              : decode_records_veloview(payload.data(), out, dst, time_base_ns);
  out.point_count = static_cast<std::uint16_t>(n);
  return n;
}

template <Convention kConv>
STAGE_VLP_INLINE std::uint32_t Decoder::decode_records(const std::uint8_t* data, PacketPoints& out,
                                                       Point* dst,
                                                       std::uint32_t time_base_ns) const noexcept {
  const bool dual = out.return_mode == ReturnMode::kDual;
  const ReturnType single_type =
      out.return_mode == ReturnMode::kLast ? ReturnType::kLast : ReturnType::kStrongest;
  const auto min_raw = static_cast<std::int32_t>(min_range_raw_);
  const auto max_raw = static_cast<std::int32_t>(max_range_raw_);
  Point* pts = dst;
  std::uint32_t n = 0;

  for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
    const std::uint8_t* rec = data + b * kBlockSize + 4;
    const std::size_t u = dual ? b / 2 : b;  // firing-time block (pairs share one in dual mode)
    // decode_header() wrote both in range; kept in range whatever `out` holds.
    const std::uint32_t block_az =
        std::min<std::uint32_t>(out.firings[b * kFiringsPerBlock].azimuth_cdeg, kAzimuthUnitsPerTurn - 1);
    const std::uint32_t gap = std::min<std::uint32_t>(out.block_step_cdeg[b], kMaxBlockStepCdeg);
    const ReturnType type =
        dual ? ((b % 2 == 0) ? ReturnType::kDualLast : ReturnType::kDualStrongest) : single_type;
    // Time of the block's first firing, plus the caller's base (wrapping) [ns].
    const std::uint32_t t_block_ns = static_cast<std::uint32_t>(2 * u) * kFiringPeriodNs + time_base_ns;

    // Phase 1, branch-free over the 32 records (vectorisable): coordinates,
    // azimuth and validity of every record. (Scratch arrays: every element
    // is written before it is read.)
    alignas(64) std::array<float, kRecordsPerBlock> xs;
    alignas(64) std::array<float, kRecordsPerBlock> ys;
    alignas(64) std::array<float, kRecordsPerBlock> zs;
    alignas(64) std::array<std::int32_t, kRecordsPerBlock> azs;
    alignas(64) std::array<std::int32_t, kRecordsPerBlock> valid;
    alignas(64) std::array<std::uint32_t, kRecordsPerBlock> words;
    // words[j] = distance (16 bit LE) | reflectivity << 16 | next byte << 24
    // (little-endian host, asserted).
#if defined(__SSE2__)
    // 16 bytes at record 4k hold records 4k..4k+3 at byte offsets 0, 3, 6, 9;
    // the last load ends at payload byte 1204.
#if defined(STAGE_VLP_MULTIVERSIONED)
    if (byte_shuffle_) {
      // Only true in the AVX2 clone, which emits this shuffle as one vpshufb
      // (the baseline clone would lower it to byte moves).
      for (std::size_t j = 0; j < kRecordsPerBlock; j += 4) {
        V16u8 v;
        std::memcpy(&v, rec + 3 * j, sizeof(v));
        const V16u8 w = __builtin_shufflevector(v, v, 0, 1, 2, 3, 3, 4, 5, 6, 6, 7, 8, 9, 9, 10, 11, 12);
        std::memcpy(words.data() + j, &w, sizeof(w));
      }
    } else
#endif
    {
      for (std::size_t j = 0; j < kRecordsPerBlock; j += 4) {
        const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rec + 3 * j));
        const __m128i d01 = _mm_unpacklo_epi32(v, _mm_srli_si128(v, 3));
        const __m128i d23 = _mm_unpacklo_epi32(_mm_srli_si128(v, 6), _mm_srli_si128(v, 9));
        _mm_store_si128(reinterpret_cast<__m128i*>(words.data() + j), _mm_unpacklo_epi64(d01, d23));
      }
    }
#else
    for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
      // The 4-byte read of the last record ends inside the payload (<= byte 1201).
      std::memcpy(&words[j], rec + 3 * j, sizeof(std::uint32_t));
    }
#endif
    // Per-laser azimuth offset floor((gap * k + 24) / 48) in float (vectorises
    // under SSE2): (x + 0.5) / 48 keeps exact multiples of 48 clear of the
    // floor boundary; x < 2^24 is exact and the product's error is < 0.003
    // (checked exhaustively for every gap <= 4095 and k < 40).
    const float gap_f = static_cast<float>(gap);
    // Signed 32-bit lanes: SSE2 converts and compares those directly.
    alignas(64) std::array<std::int32_t, kRecordsPerBlock> raws;
    for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
      raws[j] = static_cast<std::int32_t>(words[j] & 0xFFFFU);
    }
    for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
      const float xf = gap_f * kInterpKf[j] + 24.5F;
      azs[j] = static_cast<std::int32_t>(block_az) + static_cast<std::int32_t>(xf * (1.0F / 48.0F));
      azs[j] -= azs[j] >= static_cast<std::int32_t>(kAzimuthUnitsPerTurn)
                    ? static_cast<std::int32_t>(kAzimuthUnitsPerTurn) : 0;
    }
    for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
      valid[j] = (raws[j] >= min_raw && raws[j] <= max_raw) ? -1 : 0;  // all ones: kept
    }
    if constexpr (kConv == Convention::kRos) {
      const float ca = cos_sin_f_[block_az][0];
      const float sa = cos_sin_f_[block_az][1];
      const float gap_rad_per_k = step_f_[gap][0];
      const float half_sq = step_f_[gap][1];
      for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
        const float raw_f = static_cast<float>(raws[j]);
        const float delta = gap_rad_per_k * kInterpKf[j];
        const float c_half = 1.0F - half_sq * kInterpK2f[j];  // cos/sin of the small
        const float c = ca * c_half - sa * delta;              // interpolation angle,
        const float sn = sa * c_half + ca * delta;             // to 1e-9 rad
        const float r = raw_f * per_record_.cos_w_per_raw[j] - per_record_.offset_sin_m[j];
        xs[j] = r * c;
        ys[j] = -r * sn;
        zs[j] = raw_f * per_record_.sin_w_per_raw[j] + per_record_.offset_cos_m[j];
      }
    } else {
      for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
        const std::size_t l = j % kLasers;
        const double d_m = static_cast<double>(raws[j]) * kDistanceResolutionM;
        const double xy = d_m * calibration_.cos_vertical(l);
        const auto a = static_cast<std::size_t>(azs[j]);
        xs[j] = static_cast<float>(xy * sin_table_[a]);
        ys[j] = static_cast<float>(xy * cos_table_[a]);
        zs[j] = static_cast<float>(d_m * calibration_.sin_vertical(l));
      }
    }
    // The Point's last two words but the return type: azimuth | intensity << 16 | ring << 24.
    alignas(64) std::array<std::uint32_t, kRecordsPerBlock> tails;
    for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
      tails[j] = static_cast<std::uint32_t>(azs[j]) | (words[j] & 0x00FF'0000U) | per_record_.ring_bits[j];
    }

#if defined(__SSE2__)
    // Phase 2 (SSE2): four records at a time are transposed into four Points
    // (x y z t | azimuth, intensity, ring, type) and stored at the running
    // output index; a dropped record's Point is overwritten by the next one.
    // In the AVX2 clone, eight records that are all kept are written with
    // six 32-byte stores (the same transpose, one per 128-bit lane).
    const __m128i t_block_v = _mm_set1_epi32(static_cast<int>(t_block_ns));
    const __m128 type_v = _mm_castsi128_ps(_mm_set1_epi32(static_cast<int>(type)));
    const auto group4 = [&](std::size_t g, std::uint32_t mask) STAGE_VLP_LAMBDA_INLINE {
      const __m128 x = _mm_load_ps(xs.data() + g);
      const __m128 y = _mm_load_ps(ys.data() + g);
      const __m128 z = _mm_load_ps(zs.data() + g);
      const __m128 t = _mm_castsi128_ps(_mm_add_epi32(
          t_block_v, _mm_load_si128(reinterpret_cast<const __m128i*>(kRecordTimeNs.data() + g))));
      const __m128 tail =
          _mm_castsi128_ps(_mm_load_si128(reinterpret_cast<const __m128i*>(tails.data() + g)));
      // 4x4 transpose of x, y, z, t.
      const __m128 xy_lo = _mm_unpacklo_ps(x, y);  // x0 y0 x1 y1
      const __m128 xy_hi = _mm_unpackhi_ps(x, y);  // x2 y2 x3 y3
      const __m128 zt_lo = _mm_unpacklo_ps(z, t);  // z0 t0 z1 t1
      const __m128 zt_hi = _mm_unpackhi_ps(z, t);  // z2 t2 z3 t3
      const __m128 r0 = _mm_movelh_ps(xy_lo, zt_lo);
      const __m128 r2 = _mm_movelh_ps(xy_hi, zt_hi);
      const __m128 ac_lo = _mm_unpacklo_ps(tail, type_v);  // a0 c0 a1 c1
      const __m128 ac_hi = _mm_unpackhi_ps(tail, type_v);  // a2 c2 a3 c3
      float* p = reinterpret_cast<float*>(pts + n);
      if (mask == 0xFU) {
        // All four kept (most groups): four consecutive Points, six 16-byte stores.
        _mm_storeu_ps(p, r0);                                                          // x0 y0 z0 t0
        _mm_storeu_ps(p + 4, _mm_shuffle_ps(ac_lo, xy_lo, _MM_SHUFFLE(3, 2, 1, 0)));   // a0 c0 x1 y1
        _mm_storeu_ps(p + 8, _mm_shuffle_ps(zt_lo, ac_lo, _MM_SHUFFLE(3, 2, 3, 2)));   // z1 t1 a1 c1
        _mm_storeu_ps(p + 12, r2);                                                     // x2 y2 z2 t2
        _mm_storeu_ps(p + 16, _mm_shuffle_ps(ac_hi, xy_hi, _MM_SHUFFLE(3, 2, 1, 0)));  // a2 c2 x3 y3
        _mm_storeu_ps(p + 20, _mm_shuffle_ps(zt_hi, ac_hi, _MM_SHUFFLE(3, 2, 3, 2)));  // z3 t3 a3 c3
        n += 4;
        return;
      }
      _mm_storeu_ps(p, r0);
      _mm_storel_epi64(reinterpret_cast<__m128i*>(p + 4), _mm_castps_si128(ac_lo));
      n += mask & 1U;
      p = reinterpret_cast<float*>(pts + n);
      _mm_storeu_ps(p, _mm_movehl_ps(zt_lo, xy_lo));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(p + 4), _mm_castps_si128(_mm_movehl_ps(ac_lo, ac_lo)));
      n += (mask >> 1) & 1U;
      p = reinterpret_cast<float*>(pts + n);
      _mm_storeu_ps(p, r2);
      _mm_storel_epi64(reinterpret_cast<__m128i*>(p + 4), _mm_castps_si128(ac_hi));
      n += (mask >> 2) & 1U;
      p = reinterpret_cast<float*>(pts + n);
      _mm_storeu_ps(p, _mm_movehl_ps(zt_hi, xy_hi));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(p + 4), _mm_castps_si128(_mm_movehl_ps(ac_hi, ac_hi)));
      n += (mask >> 3) & 1U;
    };
    for (std::size_t f = 0; f < kFiringsPerBlock; ++f) {
      Firing& firing = out.firings[b * kFiringsPerBlock + f];
      const std::uint32_t first = n;
      for (std::size_t g = f * kLasers; g < (f + 1) * kLasers; g += 8) {
        const auto* valid_v = reinterpret_cast<const __m128i*>(valid.data() + g);
        const auto mask8 =
            static_cast<std::uint32_t>(_mm_movemask_ps(_mm_castsi128_ps(_mm_load_si128(valid_v))) |
                                       (_mm_movemask_ps(_mm_castsi128_ps(_mm_load_si128(valid_v + 1))) << 4));
#if defined(STAGE_VLP_MULTIVERSIONED)
        if (byte_shuffle_ && mask8 == 0xFFU) {
          // Eight kept records, AVX2 clone only (generic 32-byte vectors: one
          // instruction each there). Per 128-bit lane the same transpose as
          // group4 (lane 0: points 0..3, lane 1: points 4..7); the 32-byte
          // stores then pair the lanes' 16-byte chunks.
          V8f x8, y8, z8, a8;
          V8i t8;
          std::memcpy(&x8, xs.data() + g, sizeof(x8));
          std::memcpy(&y8, ys.data() + g, sizeof(y8));
          std::memcpy(&z8, zs.data() + g, sizeof(z8));
          std::memcpy(&a8, tails.data() + g, sizeof(a8));
          std::memcpy(&t8, kRecordTimeNs.data() + g, sizeof(t8));
          t8 += static_cast<std::int32_t>(t_block_ns);
          V8f tf8;
          std::memcpy(&tf8, &t8, sizeof(tf8));
          V8f c8;
          const V8i c8i = {static_cast<std::int32_t>(type), static_cast<std::int32_t>(type),
                           static_cast<std::int32_t>(type), static_cast<std::int32_t>(type),
                           static_cast<std::int32_t>(type), static_cast<std::int32_t>(type),
                           static_cast<std::int32_t>(type), static_cast<std::int32_t>(type)};
          std::memcpy(&c8, &c8i, sizeof(c8));
          const V8f xy_lo = __builtin_shufflevector(x8, y8, 0, 8, 1, 9, 4, 12, 5, 13);
          const V8f xy_hi = __builtin_shufflevector(x8, y8, 2, 10, 3, 11, 6, 14, 7, 15);
          const V8f zt_lo = __builtin_shufflevector(z8, tf8, 0, 8, 1, 9, 4, 12, 5, 13);
          const V8f zt_hi = __builtin_shufflevector(z8, tf8, 2, 10, 3, 11, 6, 14, 7, 15);
          const V8f ac_lo = __builtin_shufflevector(a8, c8, 0, 8, 1, 9, 4, 12, 5, 13);
          const V8f ac_hi = __builtin_shufflevector(a8, c8, 2, 10, 3, 11, 6, 14, 7, 15);
          const V8f k0 = __builtin_shufflevector(xy_lo, zt_lo, 0, 1, 8, 9, 4, 5, 12, 13);   // x0 y0 z0 t0
          const V8f k1 = __builtin_shufflevector(ac_lo, xy_lo, 0, 1, 10, 11, 4, 5, 14, 15);  // a0 c0 x1 y1
          const V8f k2 = __builtin_shufflevector(zt_lo, ac_lo, 2, 3, 10, 11, 6, 7, 14, 15);  // z1 t1 a1 c1
          const V8f k3 = __builtin_shufflevector(xy_hi, zt_hi, 0, 1, 8, 9, 4, 5, 12, 13);   // x2 y2 z2 t2
          const V8f k4 = __builtin_shufflevector(ac_hi, xy_hi, 0, 1, 10, 11, 4, 5, 14, 15);  // a2 c2 x3 y3
          const V8f k5 = __builtin_shufflevector(zt_hi, ac_hi, 2, 3, 10, 11, 6, 7, 14, 15);  // z3 t3 a3 c3
          const V8f o0 = __builtin_shufflevector(k0, k1, 0, 1, 2, 3, 8, 9, 10, 11);
          const V8f o1 = __builtin_shufflevector(k2, k3, 0, 1, 2, 3, 8, 9, 10, 11);
          const V8f o2 = __builtin_shufflevector(k4, k5, 0, 1, 2, 3, 8, 9, 10, 11);
          const V8f o3 = __builtin_shufflevector(k0, k1, 4, 5, 6, 7, 12, 13, 14, 15);
          const V8f o4 = __builtin_shufflevector(k2, k3, 4, 5, 6, 7, 12, 13, 14, 15);
          const V8f o5 = __builtin_shufflevector(k4, k5, 4, 5, 6, 7, 12, 13, 14, 15);
          auto* p = reinterpret_cast<unsigned char*>(pts + n);
          std::memcpy(p, &o0, 32);
          std::memcpy(p + 32, &o1, 32);
          std::memcpy(p + 64, &o2, 32);
          std::memcpy(p + 96, &o3, 32);
          std::memcpy(p + 128, &o4, 32);
          std::memcpy(p + 160, &o5, 32);
          n += 8;
          continue;
        }
#endif
        group4(g, mask8 & 0xFU);
        group4(g + 4, mask8 >> 4);
      }
      firing.first_point = static_cast<std::uint16_t>(first);
      firing.point_count = static_cast<std::uint16_t>(n - first);
    }
#else
    // Phase 1b, vectorisable: each record as the three 64-bit words of its Point.
    alignas(64) std::array<std::uint64_t, kRecordsPerBlock> w_xy;
    alignas(64) std::array<std::uint64_t, kRecordsPerBlock> w_zt;
    alignas(64) std::array<std::uint64_t, kRecordsPerBlock> w_tail;
    const std::uint64_t type_bits = std::uint64_t{static_cast<std::uint8_t>(type)} << 32;
    for (std::size_t j = 0; j < kRecordsPerBlock; ++j) {
      w_xy[j] = std::uint64_t{std::bit_cast<std::uint32_t>(xs[j])} |
                (std::uint64_t{std::bit_cast<std::uint32_t>(ys[j])} << 32);
      w_zt[j] = std::uint64_t{std::bit_cast<std::uint32_t>(zs[j])} |
                (std::uint64_t{t_block_ns + kRecordTimeNs[j]} << 32);
      w_tail[j] = std::uint64_t{tails[j]} | type_bits;
    }

    // Phase 2 (portable): firings and compaction (records out of range are overwritten).
    for (std::size_t f = 0; f < kFiringsPerBlock; ++f) {
      Firing& firing = out.firings[b * kFiringsPerBlock + f];
      const std::uint32_t first = n;
      firing.first_point = static_cast<std::uint16_t>(first);
      for (std::size_t l = 0; l < kLasers; ++l) {
        const std::size_t j = f * kLasers + l;
        const std::uint64_t words3[3] = {w_xy[j], w_zt[j], w_tail[j]};
        std::memcpy(static_cast<void*>(pts + n), words3, sizeof(Point));
        n += static_cast<std::uint32_t>(valid[j]) & 1U;
      }
      firing.point_count = static_cast<std::uint16_t>(n - first);
    }
#endif
  }
  return n;
}

STAGE_VLP_CLONES std::uint32_t Decoder::decode_records_ros(const std::uint8_t* data, PacketPoints& out,
                                                           Point* dst,
                                                           std::uint32_t time_base_ns) const noexcept {
  return decode_records<Convention::kRos>(data, out, dst, time_base_ns);
}

STAGE_VLP_CLONES std::uint32_t Decoder::decode_records_veloview(
    const std::uint8_t* data, PacketPoints& out, Point* dst, std::uint32_t time_base_ns) const noexcept {
  return decode_records<Convention::kVeloView>(data, out, dst, time_base_ns);
}

namespace {

int hex_value(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

bool two_digits(const char* s, std::size_t len, std::size_t pos, int& value) noexcept {
  if (pos + 2 > len) return false;
  if (s[pos] < '0' || s[pos] > '9' || s[pos + 1] < '0' || s[pos + 1] > '9') return false;
  value = (s[pos] - '0') * 10 + (s[pos + 1] - '0');
  return true;
}

// GPRMC: $GPRMC,hhmmss[.ss],A|V,lat,N,lon,E,speed,course,ddmmyy,...
void parse_rmc(PositionPacket& out) noexcept {
  const char* s = out.nmea.data();
  const std::size_t len = out.nmea_length;
  std::size_t field_start[16] = {};
  std::size_t field_count = 0;
  for (std::size_t i = 0; i < len && field_count < 16; ++i) {
    if (s[i] == ',') field_start[field_count++] = i + 1;
    if (s[i] == '*') break;
  }
  if (field_count < 9) return;
  int hh = 0, mm = 0, ss = 0, day = 0, mon = 0, yy = 0;
  const std::size_t t = field_start[0];
  const std::size_t d = field_start[8];
  if (!two_digits(s, len, t, hh) || !two_digits(s, len, t + 2, mm) ||
      !two_digits(s, len, t + 4, ss) || !two_digits(s, len, d, day) ||
      !two_digits(s, len, d + 2, mon) || !two_digits(s, len, d + 4, yy)) {
    return;
  }
  if (hh > 23 || mm > 59 || ss > 60 || day < 1 || day > 31 || mon < 1 || mon > 12) return;
  out.fix_valid = field_start[1] < len && s[field_start[1]] == 'A';
  out.utc_hour = static_cast<std::uint8_t>(hh);
  out.utc_minute = static_cast<std::uint8_t>(mm);
  out.utc_second = static_cast<std::uint8_t>(ss);
  out.utc_day = static_cast<std::uint8_t>(day);
  out.utc_month = static_cast<std::uint8_t>(mon);
  out.utc_year = static_cast<std::uint16_t>(2000 + yy);
  out.utc_valid = true;
}

}  // namespace

DecodeStatus parse_position_packet(std::span<const std::uint8_t> payload,
                                   PositionPacket& out) noexcept {
  out = PositionPacket{};
  if (payload.size() != kPositionPacketSize) return DecodeStatus::kWrongSize;
  const std::uint8_t* data = payload.data();
  const std::uint32_t stamp = rd32(data + kPosTimestampOffset);
  if (stamp >= kUsPerHour) return DecodeStatus::kBadTimestamp;
  const std::uint8_t pps = data[kPosPpsOffset];
  if (pps > 3) return DecodeStatus::kBadPps;
  out.device_time_us = stamp;
  out.pps = static_cast<PpsStatus>(pps);
  out.thermal_status = data[kPosThermalOffset];

  // The sentence: printable ASCII up to NUL / CR / LF.
  std::size_t len = 0;
  while (len < kPosNmeaSize) {
    const std::uint8_t c = data[kPosNmeaOffset + len];
    if (c < 0x20 || c > 0x7E) break;
    out.nmea[len] = static_cast<char>(c);
    ++len;
  }
  out.nmea[len] = '\0';
  out.nmea_length = static_cast<std::uint8_t>(len);
  if (len == 0) return DecodeStatus::kOk;  // no GPS attached: accepted

  const char* s = out.nmea.data();
  const auto starts = [&](const char* prefix) {
    return len >= 6 && std::memcmp(s, prefix, 6) == 0;
  };
  if (starts("$GPRMC") || starts("$GNRMC")) {
    out.nmea_type = NmeaType::kGprmc;
  } else if (starts("$GPGGA") || starts("$GNGGA")) {
    out.nmea_type = NmeaType::kGpgga;
  } else {
    out.nmea_type = NmeaType::kOther;
  }
  if (s[0] == '$') {
    std::uint8_t sum = 0;
    std::size_t i = 1;
    for (; i < len && s[i] != '*'; ++i) sum = static_cast<std::uint8_t>(sum ^ static_cast<std::uint8_t>(s[i]));
    if (i + 2 < len) {  // '*' followed by two hex digits
      const int hi = hex_value(s[i + 1]);
      const int lo = hex_value(s[i + 2]);
      out.nmea_checksum_ok = hi >= 0 && lo >= 0 && ((hi << 4) | lo) == sum;
    }
  }
  if (out.nmea_type == NmeaType::kGprmc) parse_rmc(out);
  return DecodeStatus::kOk;
}

}  // namespace stage::velodyne
