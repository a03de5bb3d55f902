// Scan assembly (scan_assembler.hpp): closing rule, missing-packet estimate,
// per-point host time offsets.
#include "stage/velodyne/scan_assembler.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace stage::velodyne {
namespace {

constexpr std::uint32_t kTurn = kAzimuthUnitsPerTurn;

std::uint32_t to_cdeg(double deg) noexcept {
  const double c = std::round(deg * 100.0);
  return static_cast<std::uint32_t>(std::clamp(c, 0.0, 36'000.0));
}

/// Forward (direction of rotation) distance from `from` to `to`, both in
/// 0..36000 (36000 is 0) [0.01 deg].
inline std::uint32_t forward(std::uint32_t from, std::uint32_t to) noexcept {
  from -= from >= kTurn ? kTurn : 0U;
  to -= to >= kTurn ? kTurn : 0U;
  return to >= from ? to - from : to + kTurn - from;
}

/// x mod 3.6e9 for x < 7.2e9 (a device time plus less than an hour) [us].
inline std::uint32_t wrap_hour(std::uint64_t x) noexcept {
  return static_cast<std::uint32_t>(x >= kUsPerHour ? x - kUsPerHour : x);
}

std::uint32_t overlap(std::int64_t a0, std::int64_t a1, std::int64_t b0, std::int64_t b1) noexcept {
  const std::int64_t lo = std::max(a0, b0);
  const std::int64_t hi = std::min(a1, b1);
  return hi > lo ? static_cast<std::uint32_t>(hi - lo) : 0U;
}

}  // namespace

ScanAssembler::ScanAssembler(const AssemblerOptions& options, ScanSink& sink, CutRule rule)
    : options_(options), sink_(sink), rule_(rule) {
  const auto in_range = [](double deg) { return std::isfinite(deg) && deg >= 0.0 && deg <= 360.0; };
  if (!in_range(options.cut_azimuth_deg) || !in_range(options.fov_start_deg) ||
      !in_range(options.fov_end_deg)) {
    throw std::invalid_argument("ScanAssembler: azimuths must be within 0..360 deg");
  }
  if (!(options.max_packet_gap_ms >= 1.0 && options.max_packet_gap_ms <= 10'000.0)) {
    throw std::invalid_argument("ScanAssembler: max_packet_gap_ms must be within 1..10000");
  }
  cut_cdeg_ = to_cdeg(options.cut_azimuth_deg) % kTurn;
  fov_start_cdeg_ = to_cdeg(options.fov_start_deg) % kTurn;
  const std::uint32_t fov_end = to_cdeg(options.fov_end_deg) % kTurn;
  fov_length_cdeg_ = fov_end == fov_start_cdeg_ ? kTurn : forward(fov_start_cdeg_, fov_end);
  max_gap_us_ = static_cast<std::uint32_t>(options.max_packet_gap_ms * 1000.0);
}

std::uint32_t ScanAssembler::in_fov_cdeg(std::uint32_t start, std::uint32_t length) const noexcept {
  if (fov_length_cdeg_ >= kTurn) return length;
  const std::int64_t a0 = start % kTurn;
  const std::int64_t a1 = a0 + length;
  std::uint32_t total = 0;
  for (std::int64_t shift = -std::int64_t{kTurn}; shift <= std::int64_t{kTurn}; shift += kTurn) {
    const std::int64_t f0 = fov_start_cdeg_ + shift;
    total += overlap(a0, a1, f0, f0 + fov_length_cdeg_);
  }
  return std::min(total, length);
}

void ScanAssembler::close(bool at_cut) noexcept {
  if (current_ == nullptr) {
    dropping_ = false;
    return;
  }
  Scan& scan = *current_;
  current_ = nullptr;
  const bool complete = current_started_at_cut_ && at_cut;
  scan.flags |= complete ? kScanComplete : kScanPartial;
  scan.sequence = sequence_++;
  if (scan_duration_ns_ > 0) {
    scan.rpm = (static_cast<double>(scan.azimuth_travel_cdeg) / kTurn) /
               (static_cast<double>(scan_duration_ns_) * 1e-9) * 60.0;
  }
  stats_.points_truncated += scan.dropped_points;
  if (!complete && !options_.publish_partial_scans) {
    ++stats_.scans_partial_dropped;
    sink_.release(scan);
    return;
  }
  ++stats_.scans_published;
  sink_.publish(scan);
}

void ScanAssembler::open(const PacketPoints& packet, const Firing& firing, core::Time firing_time,
                         bool at_cut) noexcept {
  current_ = sink_.acquire();
  if (current_ == nullptr) {
    if (!dropping_) ++stats_.scans_no_buffer;
    dropping_ = true;
    return;
  }
  dropping_ = false;
  Scan& scan = *current_;
  scan.stamp_start = firing_time;
  scan.stamp_end = firing_time;
  scan.device_time_start_us = static_cast<std::uint32_t>(
      (std::uint64_t{packet.device_time_us} + firing.time_offset_ns / 1000U) % kUsPerHour);
  scan.start_azimuth_cdeg = static_cast<std::uint16_t>(firing.azimuth_cdeg);
  scan.end_azimuth_cdeg = scan.start_azimuth_cdeg;
  if (packet.return_mode == ReturnMode::kDual) scan.flags |= kScanDualReturn;
  current_started_at_cut_ = at_cut;
  current_packet_counted_ = false;
  scan_duration_ns_ = 0;
}

void ScanAssembler::add_packet(const PacketPoints& packet, core::Time packet_stamp) noexcept {
  ++stats_.packets;
  const std::size_t n_firings = std::min<std::size_t>(packet.firing_count, kFiringsPerPacket);
  if (n_firings == 0) return;

  // Rule 3: device-time gap (or device time going backwards).
  if (have_prev_) {
    const auto dt_us = static_cast<std::uint32_t>(
        (std::uint64_t{packet.device_time_us} + kUsPerHour - prev_device_us_) % kUsPerHour);
    if (dt_us > max_gap_us_) {
      ++stats_.time_gaps;
      if (current_ != nullptr) current_->flags |= kScanClosedByGap;
      close(false);
      have_prev_ = false;
    }
  }
  prev_device_us_ = packet.device_time_us;
  const std::uint32_t firing_step = packet.block_azimuth_step_cdeg / 2U;
  const std::uint32_t unique_firings = std::max<std::uint32_t>(packet.unique_firings, 1U);
  if (current_ != nullptr) current_packet_counted_ = false;

  // Firing times in order; in dual mode blocks 2k and 2k+1 share each one
  // (the odd block repeats the even block's azimuths): the cut is decided on
  // the even block's firing and both blocks' points follow it.
  const bool dual = packet.return_mode == ReturnMode::kDual;
  const std::size_t limit = std::min<std::size_t>(packet.point_count, kMaxPointsPerPacket);
  // Single return: consecutive firings of one scan are one contiguous run of
  // points, appended at once (before the scan closes, and at the end).
  Scan* run_scan = nullptr;
  std::size_t run_first = 0;
  std::size_t run_last = 0;
  std::uint32_t run_base = 0;
  const auto flush_run = [&]() noexcept {
    if (run_scan != nullptr && run_last > run_first) {
      (void)run_scan->append(packet.points.data() + run_first, run_last - run_first, run_base);
    }
    run_scan = nullptr;
  };
  for (std::size_t i = 0; i < n_firings; ++i) {
    if (dual && (i / kFiringsPerBlock) % 2 == 1) continue;
    const Firing& firing = packet.firings[i];
    const std::uint32_t a = firing.cut_azimuth_cdeg;
    const core::Time firing_time =
        packet_stamp + core::Duration{static_cast<std::int64_t>(firing.time_offset_ns)};
    // device time < 2^32 us and offset < 4.3e6 us: below two hours.
    const std::uint32_t firing_us =
        wrap_hour(std::uint64_t{packet.device_time_us} + firing.time_offset_ns / 1000U);
    bool cut = false;
    bool backward = false;
    std::uint32_t step = 0;
    if (have_prev_) {
      step = forward(prev_cut_az_, a);
      // Both firing times are below an hour.
      const std::uint32_t fwd_us =
          wrap_hour(std::uint64_t{firing_us} + kUsPerHour - prev_firing_us_);
      const std::uint32_t abs_dt_us = std::min(fwd_us, kUsPerHour - fwd_us);
      // Rule 2: more than half a turn forward within less time than half a
      // turn takes at 1200 rpm (25 ms) is a step backwards.
      if (step > kTurn / 2 && abs_dt_us < 25'000U) {
        backward = true;
        ++stats_.backward_steps;
        step = 0;
      } else if (rule_ == CutRule::kCrossing) {
        // The cut lies in the forward arc (prev, a] of length `step`.
        const std::uint32_t to_cut = forward(prev_cut_az_, cut_cdeg_);
        cut = step != 0 && to_cut != 0 && to_cut <= step;
      } else {
        cut = a < prev_cut_az_;
      }
    }
    if (cut) {
      flush_run();
      close(true);
    }
    if (current_ == nullptr && !(dropping_ && !cut)) {
      open(packet, firing, firing_time, cut);
      step = 0;
    }
    if (!backward) {
      have_prev_ = true;
      prev_cut_az_ = a;
      prev_firing_us_ = firing_us;
    }
    if (current_ == nullptr) continue;

    Scan& scan = *current_;
    // Rule 4: lost packets between this packet and the previous one.
    if (i == 0 && step > 3 * firing_step && firing_step > 0) {
      const std::uint32_t gap = step - firing_step;
      const std::uint32_t inside = in_fov_cdeg((a + kTurn - gap) % kTurn, gap);
      const std::uint32_t per_packet = firing_step * unique_firings;
      const std::uint32_t missing = (inside + per_packet / 4) / per_packet;  // >= 3/4 packet
      if (missing > 0) {
        scan.missing_packets += missing;
        scan.flags |= kScanMissingPackets;
        stats_.missing_packets += missing;
      }
    }
    scan.azimuth_travel_cdeg += step;
    const std::int64_t since_start = (firing_time - scan.stamp_start).count();
    if (since_start > 0 && static_cast<std::uint64_t>(since_start) > scan_duration_ns_) {
      scan_duration_ns_ = static_cast<std::uint64_t>(since_start);
      scan.stamp_end = firing_time;
      scan.end_azimuth_cdeg = firing.azimuth_cdeg;
    }
    if (!current_packet_counted_) {
      ++scan.packet_count;
      current_packet_counted_ = true;
    }
    // Offset of the packet stamp from the scan start (negative, > -1.4 ms,
    // when the scan starts inside this packet); points keep their
    // packet-relative offsets plus this, in wrapping 32-bit arithmetic
    // (every point of the scan is at or after its start).
    const auto base_of = [&]() noexcept {
      const std::int64_t base_ns = (packet_stamp - scan.stamp_start).count();
      return static_cast<std::uint32_t>(
          std::clamp<std::int64_t>(base_ns, -(std::int64_t{1} << 31), 0xFFE0'0000LL));
    };
    if (!dual) {
      const std::size_t first = std::min<std::size_t>(firing.first_point, limit);
      const std::size_t last = std::min<std::size_t>(first + firing.point_count, limit);
      if (run_scan == &scan && first == run_last) {
        run_last = last;
      } else {
        flush_run();
        run_scan = &scan;
        run_first = first;
        run_last = last;
        run_base = base_of();
      }
      continue;
    }
    const std::uint32_t base = base_of();
    for (std::size_t f = i; f <= i + kFiringsPerBlock && f < n_firings; f += kFiringsPerBlock) {
      const Firing& src = packet.firings[f];  // the firing and its odd-block partner
      const std::size_t first = std::min<std::size_t>(src.first_point, limit);
      const std::size_t last = std::min<std::size_t>(first + src.point_count, limit);
      (void)scan.append(packet.points.data() + first, last - first, base);
    }
  }
  flush_run();
}

bool ScanAssembler::stays_in_scan(const PacketPoints& packet, std::uint32_t& travel) const noexcept {
  if (current_ == nullptr || !have_prev_ || packet.firing_count != kFiringsPerPacket ||
      packet.return_mode == ReturnMode::kDual || current_->free_points() < kMaxPointsPerPacket) {
    return false;
  }
  // Rule 3: no device-time gap.
  const auto dt_us = static_cast<std::uint32_t>(
      (std::uint64_t{packet.device_time_us} + kUsPerHour - prev_device_us_) % kUsPerHour);
  if (dt_us > max_gap_us_) return false;
  // Rules 1 and 2 for the whole packet at once: the firings' forward steps
  // from the previous firing chain into one arc (p, p + travel]. While it is
  // at most half a turn no step can be a backward one, and a firing crosses
  // the cut exactly when the arc contains it (kCrossing); kAzimuthDecrease
  // needs a non-decreasing raw azimuth. The decoder summed the steps inside
  // the packet (PacketPoints::cut_travel_cdeg).
  const std::uint32_t first_raw = packet.firings[0].cut_azimuth_cdeg;
  travel = forward(prev_cut_az_, first_raw) + packet.cut_travel_cdeg;
  const bool decrease = first_raw < prev_cut_az_ || packet.cut_azimuth_decreases;
  if (travel > kTurn / 2) return false;
  if (rule_ == CutRule::kCrossing) {
    const std::uint32_t to_cut = forward(prev_cut_az_, cut_cdeg_);
    return to_cut == 0 || to_cut > travel;
  }
  return !decrease;
}

std::size_t ScanAssembler::add_payload(const Decoder& decoder, std::span<const std::uint8_t> payload,
                                       PacketPoints& packet, core::Time packet_stamp) noexcept {
  if (payload.size() != kDataPacketSize || packet.firing_count != kFiringsPerPacket) {
    ++stats_.bad_payloads;  // not a payload decode_header() accepted into `packet`
    return 0;
  }
  std::uint32_t travel = 0;  // forward azimuth the packet's firings cover
  if (!stays_in_scan(packet, travel)) {
    const std::size_t n = decoder.decode_points(payload, packet, packet.points.data(), 0);
    add_packet(packet, packet_stamp);
    return n;
  }
  // What add_packet() does for a packet whose firings all stay in the
  // current scan (single return, no gap, no cut, no backward step), per
  // packet instead of per firing.
  ++stats_.packets;
  ++packets_in_place_;
  prev_device_us_ = packet.device_time_us;
  Scan& scan = *current_;
  const Firing& first = packet.firings[0];
  const Firing& last = packet.firings[kFiringsPerPacket - 1];
  // Rule 4 on the packet's first firing.
  const std::uint32_t firing_step = packet.block_azimuth_step_cdeg / 2U;
  const std::uint32_t step0 = forward(prev_cut_az_, first.cut_azimuth_cdeg);
  if (step0 > 3 * firing_step && firing_step > 0) {
    const std::uint32_t unique_firings = std::max<std::uint32_t>(packet.unique_firings, 1U);
    const std::uint32_t gap = step0 - firing_step;
    const std::uint32_t inside = in_fov_cdeg((first.cut_azimuth_cdeg + kTurn - gap) % kTurn, gap);
    const std::uint32_t per_packet = firing_step * unique_firings;
    const std::uint32_t missing = (inside + per_packet / 4) / per_packet;
    if (missing > 0) {
      scan.missing_packets += missing;
      scan.flags |= kScanMissingPackets;
      stats_.missing_packets += missing;
    }
  }
  scan.azimuth_travel_cdeg += travel;
  // Firing times increase through the packet: only the last one can extend the scan.
  const core::Time last_time =
      packet_stamp + core::Duration{static_cast<std::int64_t>(last.time_offset_ns)};
  const std::int64_t since_start = (last_time - scan.stamp_start).count();
  if (since_start > 0 && static_cast<std::uint64_t>(since_start) > scan_duration_ns_) {
    scan_duration_ns_ = static_cast<std::uint64_t>(since_start);
    scan.stamp_end = last_time;
    scan.end_azimuth_cdeg = last.azimuth_cdeg;
  }
  ++scan.packet_count;
  current_packet_counted_ = true;
  prev_cut_az_ = last.cut_azimuth_cdeg;
  prev_firing_us_ = wrap_hour(std::uint64_t{packet.device_time_us} + last.time_offset_ns / 1000U);
  // The points, straight into the scan with the same time base as add_packet().
  const std::int64_t base_ns = (packet_stamp - scan.stamp_start).count();
  const auto base = static_cast<std::uint32_t>(
      std::clamp<std::int64_t>(base_ns, -(std::int64_t{1} << 31), 0xFFE0'0000LL));
  const std::size_t n = decoder.decode_points(payload, packet, scan.free_begin(), base);
  scan.commit(n);
  return n;
}

void ScanAssembler::flush() noexcept {
  close(false);
  have_prev_ = false;
}

}  // namespace stage::velodyne
