// lidar_rx: see stage/velodyne/lidar_rx.hpp. Packet sizes and fields from the
// VLP-16 User Manual chapter 9; socket handling in udp_receiver.cpp.
#include "stage/velodyne/lidar_rx.hpp"

#include <poll.h>

#include <array>
#include <cerrno>
#include <ctime>
#include <stdexcept>
#include <string>

#include "stage/velodyne/pcap_reader.hpp"

namespace stage::velodyne {
namespace {

/// Batches read per socket per run_once before returning (with 32-datagram
/// batches about 1.7 revolutions): bounds the work of one call, so a flood
/// neither delays the liveness report nor closes more scans in one go than
/// the ScanQueue holds.
constexpr int kMaxBatchesPerPoll = 4;

UdpSocketOptions socket_options(const NetworkOptions& net, std::uint16_t port) {
  UdpSocketOptions opt;
  opt.bind_address = net.bind_address;
  opt.port = port;
  opt.rcvbuf_bytes = net.rcvbuf_bytes;
  opt.multicast_group = net.multicast_group;
  opt.batch_size = net.batch_size;
  opt.max_datagram_bytes = LidarRx::kDatagramBufferBytes;
  return opt;
}

const NetworkOptions& validated(const NetworkOptions& net) {
  if (net.data_port != 0 && net.data_port == net.position_port) {
    throw std::invalid_argument("velodyne.network: data_port and position_port must differ (both " +
                                std::to_string(net.data_port) + ")");
  }
  if (net.batch_size == 0) throw std::invalid_argument("velodyne.network: batch_size must be > 0");
  if (net.poll_timeout_ms == 0) {
    throw std::invalid_argument("velodyne.network: poll_timeout_ms must be > 0");
  }
  return net;
}

std::int64_t clock_ns(clockid_t id) noexcept {
  timespec ts{};
  clock_gettime(id, &ts);
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

LidarRx::LidarRx(const DriverConfig& config)
    : config_(config),
      decoder_(config.decoder),
      time_(config.time),
      pool_(make_scan_pool(config.scan)),
      sink_(pool_, queue_),
      assembler_(config.scan, sink_, cut_rule_for(config.decoder.convention)),
      data_rx_(socket_options(validated(config.network), config.network.data_port)),
      position_rx_(socket_options(config.network, config.network.position_port)) {
  if (!config.network.sensor_address.empty()) {
    if (!parse_ipv4(config.network.sensor_address, sensor_addr_)) {
      throw std::invalid_argument("velodyne.network.sensor_address '" +
                                  config.network.sensor_address + "' is not an IPv4 address");
    }
    filter_source_ = true;
  }
}

RunOnceResult LidarRx::run_once(core::Duration timeout) noexcept {
  RunOnceResult result;
  polls_.add();
  std::array<pollfd, 2> fds{{{data_rx_.fd(), POLLIN, 0}, {position_rx_.fd(), POLLIN, 0}}};
  const std::int64_t timeout_ms_64 = (timeout.count() + 999'999) / 1'000'000;
  const int timeout_ms =
      timeout_ms_64 < 0 ? 0 : (timeout_ms_64 > 60'000 ? 60'000 : static_cast<int>(timeout_ms_64));
  const int rc = ::poll(fds.data(), fds.size(), timeout_ms);
  if (rc < 0) {
    if (errno != EINTR) {
      socket_errors_.add();
      result.error = errno;
    }
    return result;
  }
  if (rc == 0) {
    poll_timeouts_.add();
    result.timed_out = true;
    return result;
  }
  const core::Time woke = core::MonotonicClock::now();
  // The kernel stamps with CLOCK_REALTIME; the pipeline runs on CLOCK_MONOTONIC.
  const core::Duration wall_minus_mono{clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC)};
  for (std::size_t i = 0; i < fds.size(); ++i) {
    if ((fds[i].revents & (POLLIN | POLLERR)) == 0) continue;
    UdpReceiver& rx = i == 0 ? data_rx_ : position_rx_;
    const int n = drain(rx, i == 0 ? Port::kData : Port::kPosition, wall_minus_mono);
    if (n < 0) {
      result.error = -n;
    } else {
      result.datagrams += n;
    }
  }
  mirror_assembler_stats();
  if (result.datagrams > 0) cycle_latency_.record(core::MonotonicClock::now() - woke);
  return result;
}

int LidarRx::drain(UdpReceiver& rx, Port port, core::Duration wall_minus_mono) noexcept {
  int total = 0;
  for (int batch = 0; batch < kMaxBatchesPerPoll; ++batch) {
    const int n = rx.receive();
    if (n < 0) {
      socket_errors_.add();
      return total > 0 ? total : n;
    }
    if (n == 0) break;
    batches_.add();
    const core::Time read_time = core::MonotonicClock::now();
    for (int k = 0; k < n; ++k) {
      handle(rx.datagram(static_cast<std::size_t>(k)), port, wall_minus_mono, read_time);
    }
    total += n;
    if (static_cast<std::size_t>(n) < rx.batch_size()) break;
  }
  return total;
}

void LidarRx::handle(const Datagram& d, Port port, core::Duration wall_minus_mono,
                     core::Time read_time) noexcept {
  datagrams_.add();
  if (filter_source_ && d.src_addr != sensor_addr_) {
    foreign_.add();
    return;
  }
  if (d.truncated) {
    truncated_.add();
    return;
  }
  core::Time host_rx = read_time;
  core::WallTime wall_rx{read_time.time_since_epoch() + wall_minus_mono};
  if (d.has_kernel_time) {
    wall_rx = d.kernel_time;
    host_rx = core::Time{d.kernel_time.time_since_epoch() - wall_minus_mono};
  } else {
    no_kernel_time_.add();
  }
  if (port == Port::kPosition) {
    if (d.payload.size() != kPositionPacketSize) {
      wrong_size_.add();
      return;
    }
    const DecodeStatus status = parse_position_packet(d.payload, position_);
    if (status != DecodeStatus::kOk) {
      decode_errors_[static_cast<std::size_t>(status)].add();
      return;
    }
    time_.set_pps(position_.pps);
    position_packets_.add();
    return;
  }
  if (d.payload.size() != kDataPacketSize) {
    wrong_size_.add();
    return;
  }
  // Header first (the stamp needs the device time), then the points decoded
  // straight into the scan buffer by the assembler.
  const DecodeStatus status = decoder_.decode_header(d.payload, packet_);
  if (status != DecodeStatus::kOk) {
    decode_errors_[static_cast<std::size_t>(status)].add();
    return;
  }
  const core::Time stamp = time_.update(packet_.device_time_us, host_rx, wall_rx);
  (void)assembler_.add_payload(decoder_, d.payload, packet_, stamp);
  data_packets_.add();
  if (d.has_kernel_time) packet_latency_.record(core::MonotonicClock::now() - host_rx);
}

void LidarRx::mirror_assembler_stats() noexcept {
  const AssemblerStats& a = assembler_.stats();
  scans_published_.set(a.scans_published - sink_.queue_full());
  scans_queue_full_.set(sink_.queue_full());
  scans_no_buffer_.set(a.scans_no_buffer);
  scans_partial_dropped_.set(a.scans_partial_dropped);
  missing_packets_.set(a.missing_packets);
  points_truncated_.set(a.points_truncated);
}

void LidarRx::flush() noexcept {
  assembler_.flush();
  mirror_assembler_stats();
}

void LidarRx::run(std::stop_token stop, core::LivenessRegistry* liveness,
                  core::LivenessRegistry::Slot slot) noexcept {
  const core::Duration timeout = core::from_ms(config_.network.poll_timeout_ms);
  while (!stop.stop_requested()) {
    (void)run_once(timeout);
    if (liveness != nullptr) liveness->heartbeat(slot, core::MonotonicClock::now());
  }
  // Orderly stop: count what the kernel already holds, so that every datagram
  // that reached the sockets ends in a counter. Bounded: stops at the first
  // empty poll, or after one receive buffer's worth when a sensor keeps sending.
  for (int i = 0; i < kStopDrainRounds && run_once(core::Duration::zero()).datagrams > 0; ++i) {
  }
  if (liveness != nullptr) liveness->heartbeat(slot, core::MonotonicClock::now());
  flush();
}

LidarRxStats LidarRx::stats() const noexcept {
  LidarRxStats s;
  s.polls = polls_.get();
  s.poll_timeouts = poll_timeouts_.get();
  s.batches = batches_.get();
  s.datagrams = datagrams_.get();
  s.data_packets = data_packets_.get();
  s.position_packets = position_packets_.get();
  s.foreign = foreign_.get();
  s.wrong_size = wrong_size_.get();
  s.truncated = truncated_.get();
  for (std::size_t i = 0; i < kDecodeStatusCount; ++i) s.decode_errors[i] = decode_errors_[i].get();
  s.socket_errors = socket_errors_.get();
  s.no_kernel_time = no_kernel_time_.get();
  s.scans_published = scans_published_.get();
  s.scans_queue_full = scans_queue_full_.get();
  s.scans_no_buffer = scans_no_buffer_.get();
  s.scans_partial_dropped = scans_partial_dropped_.get();
  s.missing_packets = missing_packets_.get();
  s.points_truncated = points_truncated_.get();
  return s;
}

core::ThreadSpec LidarRx::default_thread_spec(const NetworkOptions& network) {
  core::ThreadSpec spec;
  spec.name = "lidar_rx";
  spec.policy = core::SchedPolicy::kFifo;
  spec.priority = 80;
  spec.stack_size_bytes = 256U * 1024U;
  spec.prefault_stack = true;
  spec.liveness_deadline = core::from_ms(4.0 * static_cast<double>(network.poll_timeout_ms));
  return spec;
}

}  // namespace stage::velodyne
