// One full VLP-16 revolution (DESIGN.md section 3: ScanQueue payload, a
// pooled buffer; what crosses the queue is a handle to it). Capacity is fixed
// at construction (allocates: not real-time safe); clear/push are real-time safe.
#pragma once

#include <cstddef>
#include <cstring>
#include <cstdint>
#include <memory>
#include <span>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "stage/core/time.hpp"
#include "stage/velodyne/packet.hpp"

namespace stage::velodyne {

/// Scan::flags bits.
enum ScanFlag : std::uint32_t {
  kScanComplete = 1U << 0,        ///< started and ended at a cut: one full revolution
  kScanPartial = 1U << 1,         ///< did not start or end at a cut (start-up, gap, flush)
  kScanMissingPackets = 1U << 2,  ///< packets were lost inside the scan (see missing_packets)
  kScanTruncated = 1U << 3,       ///< more points than capacity; the rest dropped
  kScanClosedByGap = 1U << 4,     ///< closed by a device-time gap > max_packet_gap_ms
  kScanDualReturn = 1U << 5,      ///< dual-return packets
};

struct Scan {
  /// An empty scan without storage (for core::Pool<Scan>; call allocate()).
  Scan() = default;
  explicit Scan(std::size_t capacity_points) { allocate(capacity_points); }
  /// (Re)allocates storage for `capacity_points` and clears. Not real-time safe.
  void allocate(std::size_t capacity_points) {
    points_ = std::make_unique<Point[]>(capacity_points);
    capacity_ = capacity_points;
    clear();
  }
  Scan(Scan&&) noexcept = default;
  Scan& operator=(Scan&&) noexcept = default;
  Scan(const Scan&) = delete;
  Scan& operator=(const Scan&) = delete;

  /// Resets the metadata; keeps the storage. Real-time safe.
  void clear() noexcept;
  /// Appends a point; false (and dropped_points++) when full. Real-time safe.
  bool push(const Point& p) noexcept {
    if (point_count_ == capacity_) {
      ++dropped_points;
      flags |= kScanTruncated;
      return false;
    }
    points_[point_count_++] = p;
    return true;
  }

  /// Appends `count` points, adding `offset_ns` to each time offset; the
  /// points past capacity are dropped (dropped_points, kScanTruncated).
  /// Returns how many were stored. Real-time safe.
  std::size_t append(const Point* src, std::size_t count, std::uint32_t offset_ns) noexcept {
    const std::size_t room = capacity_ - point_count_;
    const std::size_t n = count < room ? count : room;
    if (n < count) {
      dropped_points += static_cast<std::uint32_t>(count - n);
      flags |= kScanTruncated;
    }
    Point* dst = points_.get() + point_count_;
    copy_offset(src, dst, n, offset_ns);
    point_count_ += n;
    return n;
  }

  /// Free storage after the last point, free_points() long, for writing
  /// points in place (the decoder's destination); commit() adds them.
  /// Real-time safe.
  Point* free_begin() noexcept { return points_.get() + point_count_; }
  std::size_t free_points() const noexcept { return capacity_ - point_count_; }
  /// Adds the `count` points written at free_begin() (at most free_points()).
  /// Real-time safe.
  void commit(std::size_t count) noexcept {
    const std::size_t room = capacity_ - point_count_;
    point_count_ += count < room ? count : room;
  }

  std::span<const Point> points() const noexcept { return {points_.get(), point_count_}; }
  std::span<Point> points() noexcept { return {points_.get(), point_count_}; }
  std::size_t size() const noexcept { return point_count_; }
  std::size_t capacity() const noexcept { return capacity_; }
  /// Host time of a point: stamp_start + its offset.
  core::Time point_time(const Point& p) const noexcept {
    return stamp_start + core::Duration{static_cast<std::int64_t>(p.time_offset_ns)};
  }

  std::uint64_t sequence = 0;         ///< scans closed by the assembler, from 0
  core::Time stamp_start{};           ///< host time of the first firing
  core::Time stamp_end{};             ///< host time of the last firing
  std::uint32_t device_time_start_us = 0;  ///< device stamp of the first firing (us past the hour)
  double rpm = 0.0;                   ///< azimuth travelled / duration
  std::uint32_t packet_count = 0;     ///< packets that contributed firings
  std::uint32_t missing_packets = 0;  ///< estimated lost packets inside the field of view
  std::uint32_t dropped_points = 0;   ///< lost to capacity
  std::uint16_t start_azimuth_cdeg = 0;
  std::uint16_t end_azimuth_cdeg = 0;
  std::uint32_t azimuth_travel_cdeg = 0;  ///< forward azimuth covered, gaps included
  std::uint32_t flags = 0;            ///< ScanFlag bits

 private:
  /// dst[i] = src[i] with time_offset_ns += offset_ns (wrapping), one pass.
  static void copy_offset(const Point* src, Point* dst, std::size_t n,
                          std::uint32_t offset_ns) noexcept {
    std::size_t i = 0;
#if defined(__SSE2__)
    // Two 24-byte Points are three 16-byte chunks; the time offsets are
    // 32-bit lane 3 of the first chunk and lane 1 of the third.
    static_assert(sizeof(Point) == 24 && offsetof(Point, time_offset_ns) == 12);
    const auto off = static_cast<int>(offset_ns);
    const __m128i add0 = _mm_set_epi32(off, 0, 0, 0);
    const __m128i add2 = _mm_set_epi32(0, 0, off, 0);
    const auto* s = reinterpret_cast<const __m128i*>(src);
    auto* d = reinterpret_cast<__m128i*>(dst);
    for (; i + 2 <= n; i += 2, s += 3, d += 3) {
      const __m128i c0 = _mm_loadu_si128(s);
      const __m128i c1 = _mm_loadu_si128(s + 1);
      const __m128i c2 = _mm_loadu_si128(s + 2);
      _mm_storeu_si128(d, _mm_add_epi32(c0, add0));
      _mm_storeu_si128(d + 1, c1);
      _mm_storeu_si128(d + 2, _mm_add_epi32(c2, add2));
    }
#endif
    for (; i < n; ++i) {
      dst[i] = src[i];
      dst[i].time_offset_ns += offset_ns;  // wraps mod 2^32
    }
  }

  std::unique_ptr<Point[]> points_{};
  std::size_t capacity_ = 0;
  std::size_t point_count_ = 0;
};

inline void Scan::clear() noexcept {
  point_count_ = 0;
  sequence = 0;
  stamp_start = {};
  stamp_end = {};
  device_time_start_us = 0;
  rpm = 0.0;
  packet_count = 0;
  missing_packets = 0;
  dropped_points = 0;
  start_azimuth_cdeg = 0;
  end_azimuth_cdeg = 0;
  azimuth_travel_cdeg = 0;
  flags = 0;
}

}  // namespace stage::velodyne
