// Scan assembly: decoded VLP-16 packets -> full revolutions in pooled buffers
// (DESIGN.md section 3, lidar_rx -> ScanQueue). Pure: no threads, no clock;
// the packet's host stamp is passed in.
//
// Closing rule (docs/velodyne.md "Scan closing rule"), evaluated per firing
// on Firing::cut_azimuth_cdeg, a = this firing, p = the previous one:
//  1. kCrossing (product): a scan closes before the first firing whose
//     forward azimuth arc (p, a] contains the cut azimuth; that firing opens
//     the next scan. Every revolution crosses the cut exactly once whatever
//     the rpm, the packet rate, lost packets or a restricted field of view
//     (a gap over the blind sector still crosses a cut placed in it), so
//     scans never overlap and never cover more than 360 deg.
//     kAzimuthDecrease (VeloView): a scan closes where the raw block azimuth
//     decreases (cut at 0 deg).
//  2. A backward azimuth step (a step of more than 180 deg forward taken in
//     less than 25 ms, half a turn at 1200 rpm: sensor jitter) neither
//     crosses nor advances p; its points stay in the current scan.
//     Dual return: the cut is decided on the even block of each pair; the
//     odd block's points (same firing) follow it into the same scan.
//  3. A device-time gap between packets larger than max_packet_gap_ms (or a
//     device time going backwards) closes the scan flagged kScanClosedByGap;
//     the next scan then starts mid-revolution.
//  4. Missing packets inside a scan: a forward azimuth step between packets
//     larger than 3 firing steps is a gap; its part inside the configured
//     field of view divided by the azimuth span of one packet (a remainder
//     of 3/4 packet or more counts one) is the estimated number of lost
//     packets (missing_packets, kScanMissingPackets).
//     The scan is still closed at the cut.
//  5. A scan that started and ended at a cut is kScanComplete; others
//     (start-up, after a gap, flush()) are kScanPartial and are published
//     only with publish_partial_scans, else released and counted.
//  6. Points past the scan capacity are dropped (kScanTruncated, counted).
// Time: Scan::stamp_start is the host time of its first firing; a point's
// host time is stamp_start + Point::time_offset_ns.
// Two entry points with identical results: add_packet() takes a decoded
// packet and copies its points; add_payload() (the product path) takes the
// payload after Decoder::decode_header() and, when no firing of the packet
// can close or open a scan (checked once per packet), decodes the points
// straight into the scan buffer with no per-firing work; other packets (a
// cut, a gap, dual return, a nearly full scan) take the add_packet() path.
// add_packet(), add_payload() and flush() are noexcept and allocate nothing:
// real-time safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "stage/core/pool.hpp"
#include "stage/core/spsc_queue.hpp"
#include "stage/core/time.hpp"
#include "stage/velodyne/config.hpp"
#include "stage/velodyne/decoder.hpp"
#include "stage/velodyne/packet.hpp"
#include "stage/velodyne/scan.hpp"

namespace stage::velodyne {

/// Where the assembler gets empty scan buffers and delivers full ones. At
/// most one buffer is out at a time. All methods called from the assembler's
/// thread and must be real-time safe.
class ScanSink {
 public:
  virtual ~ScanSink() = default;
  /// An empty (cleared) buffer, or nullptr when none is free (scan dropped, counted).
  virtual Scan* acquire() noexcept = 0;
  /// A finished scan; ownership returns to the sink.
  virtual void publish(Scan& scan) noexcept = 0;
  /// A buffer given back unpublished (a dropped partial scan).
  virtual void release(Scan& scan) noexcept = 0;
};

enum class CutRule : std::uint8_t { kCrossing, kAzimuthDecrease };

/// kCrossing for the ros convention, kAzimuthDecrease for veloview.
constexpr CutRule cut_rule_for(Convention convention) noexcept {
  return convention == Convention::kVeloView ? CutRule::kAzimuthDecrease : CutRule::kCrossing;
}

struct AssemblerStats {
  std::uint64_t packets = 0;
  std::uint64_t scans_published = 0;
  std::uint64_t scans_partial_dropped = 0;  ///< partial scans released (publish_partial_scans off)
  std::uint64_t scans_no_buffer = 0;        ///< scans lost because acquire() returned nullptr
  std::uint64_t points_truncated = 0;
  std::uint64_t missing_packets = 0;
  std::uint64_t time_gaps = 0;
  std::uint64_t backward_steps = 0;
  /// add_payload() calls with a payload / packet decode_header() had not
  /// accepted (ignored).
  std::uint64_t bad_payloads = 0;
};

class ScanAssembler {
 public:
  /// Validates the options (throws std::invalid_argument). Not real-time safe.
  ScanAssembler(const AssemblerOptions& options, ScanSink& sink,
                CutRule rule = CutRule::kCrossing);

  /// Adds one decoded packet stamped `packet_stamp` (host time of the packet
  /// timestamp, from DeviceTimeMapper). Real-time safe.
  void add_packet(const PacketPoints& packet, core::Time packet_stamp) noexcept;
  /// Decodes and adds one data packet: `packet` holds what
  /// decoder.decode_header(payload, packet) filled (status kOk). Same result
  /// as decoder.decode_points(payload, packet, packet.points.data(), 0)
  /// followed by add_packet(packet, packet_stamp), without the copy when the
  /// packet stays inside the scan being filled (packet.points is then not
  /// written). Returns the packet's decoded point count. A payload that is
  /// not 1206 bytes or a packet decode_header() refused is ignored and
  /// counted (stats().bad_payloads). Real-time safe.
  std::size_t add_payload(const Decoder& decoder, std::span<const std::uint8_t> payload,
                          PacketPoints& packet, core::Time packet_stamp) noexcept;
  /// Closes the scan in progress (end of stream); it is partial. Real-time safe.
  void flush() noexcept;

  const AssemblerStats& stats() const noexcept { return stats_; }
  /// Packets add_payload() decoded straight into a scan buffer (diagnostics).
  std::uint64_t packets_in_place() const noexcept { return packets_in_place_; }
  /// Points in the scan being filled (0 when none).
  std::size_t pending_points() const noexcept { return current_ ? current_->size() : 0; }

 private:
  /// add_payload()'s per-packet test: true when the packet neither closes
  /// nor opens a scan and fits in the current one; `travel` gets the forward
  /// azimuth its firings cover from the previous firing [0.01 deg].
  bool stays_in_scan(const PacketPoints& packet, std::uint32_t& travel) const noexcept;
  void close(bool at_cut) noexcept;
  void open(const PacketPoints& packet, const Firing& firing, core::Time firing_time,
            bool at_cut) noexcept;
  std::uint32_t in_fov_cdeg(std::uint32_t start, std::uint32_t length) const noexcept;

  AssemblerOptions options_;
  ScanSink& sink_;
  CutRule rule_;
  std::uint32_t cut_cdeg_ = 0;
  std::uint32_t fov_start_cdeg_ = 0;
  std::uint32_t fov_length_cdeg_ = kAzimuthUnitsPerTurn;
  std::uint32_t max_gap_us_ = 100'000;

  Scan* current_ = nullptr;
  bool dropping_ = false;          ///< no buffer for the scan in progress
  bool current_started_at_cut_ = false;
  bool current_packet_counted_ = false;
  std::uint64_t sequence_ = 0;

  bool have_prev_ = false;         ///< a previous firing exists (reset by a time gap)
  std::uint32_t prev_cut_az_ = 0;  ///< raw cut azimuth of the previous firing
  std::uint32_t prev_device_us_ = 0;
  std::uint32_t prev_firing_us_ = 0;  ///< device time of the previous firing (us past the hour)
  std::uint64_t scan_duration_ns_ = 0;
  AssemblerStats stats_{};
  std::uint64_t packets_in_place_ = 0;
};

/// A ScanSink over a core::Pool<Scan> and a reject-newest SpscQueue of
/// handles (the ScanQueue). A scan that finds the queue full is released
/// back to the pool and counted. Real-time safe.
template <std::size_t QueueCapacity>
class PooledScanSink final : public ScanSink {
 public:
  using Handle = core::PoolHandle<Scan>;
  using Queue = core::SpscQueue<Handle, QueueCapacity, core::QueuePolicy::kRejectNewest>;

  PooledScanSink(core::Pool<Scan>& pool, Queue& queue) noexcept : pool_(pool), queue_(queue) {}

  Scan* acquire() noexcept override {
    const auto handle = pool_.acquire();
    if (!handle) return nullptr;
    current_ = *handle;
    Scan& scan = pool_.get(current_);
    scan.clear();
    return &scan;
  }
  void publish(Scan&) noexcept override {
    if (!queue_.push(current_)) {
      (void)pool_.release(current_);
      ++queue_full_;
    }
    current_ = Handle{};
  }
  void release(Scan&) noexcept override {
    (void)pool_.release(current_);
    current_ = Handle{};
  }
  /// Scans lost to a full queue.
  std::uint64_t queue_full() const noexcept { return queue_full_; }

 private:
  core::Pool<Scan>& pool_;
  Queue& queue_;
  Handle current_{};
  std::uint64_t queue_full_ = 0;
};

/// Allocates a pool of `options.scan_pool_size` scans of
/// `options.max_points_per_scan` points each. Not real-time safe.
inline core::Pool<Scan> make_scan_pool(const AssemblerOptions& options) {
  const std::size_t points = options.max_points_per_scan;
  return core::Pool<Scan>(options.scan_pool_size, [points](Scan& s) { s.allocate(points); });
}

}  // namespace stage::velodyne
