// SocketCAN transport (docs/firmware_protocol.md section 7.1).
#include "stage/fw/socketcan.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>
#include <vector>

#include "socket_time.hpp"
#include "stage/fw/messages.hpp"

namespace stage::fw {
namespace {

constexpr std::array<std::uint32_t, 8> kBaseIds{
    can_id::kBaseEStop,         can_id::kBaseHeartbeat,     can_id::kBaseStatePoseXy,
    can_id::kBaseStatePoseZYaw, can_id::kBaseStateVel,      can_id::kBaseStateAttitude,
    can_id::kBaseFault,         can_id::kBaseBattery};

[[noreturn]] void fail(int fd, const std::string& what) {
  const int err = errno;
  if (fd >= 0) ::close(fd);
  throw std::system_error(err, std::generic_category(), "SocketCanTransport: " + what);
}

}  // namespace

std::span<const std::uint32_t> base_to_planner_ids() noexcept { return kBaseIds; }

SocketCanTransport::SocketCanTransport(const std::string& interface,
                                       std::span<const std::uint32_t> rx_ids) {
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) fail(-1, "socket(PF_CAN, SOCK_RAW, CAN_RAW)");
  if (interface.empty() || interface.size() >= IFNAMSIZ) {
    errno = EINVAL;
    fail(fd_, "bad interface name '" + interface + "'");
  }
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, interface.c_str(), interface.size());
  if (::ioctl(fd_, SIOCGIFINDEX, &ifr) != 0) fail(fd_, "no CAN interface '" + interface + "'");

  // Standard data frames with exactly these IDs.
  std::vector<can_filter> filters;
  filters.reserve(rx_ids.size());
  for (const std::uint32_t id : rx_ids) {
    filters.push_back(can_filter{id & CAN_SFF_MASK, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG});
  }
  const can_err_mask_t err_mask =
      CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED;
  const int on = 1;
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                   static_cast<socklen_t>(filters.size() * sizeof(can_filter))) != 0) {
    fail(fd_, "CAN_RAW_FILTER");
  }
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0) {
    fail(fd_, "CAN_RAW_ERR_FILTER");
  }
  if (::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) != 0) fail(fd_, "SO_TIMESTAMPNS");

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    fail(fd_, "bind to '" + interface + "'");
  }
}

SocketCanTransport::~SocketCanTransport() {
  if (fd_ >= 0) ::close(fd_);
}

TxStatus SocketCanTransport::send(const CanFrame& frame) noexcept {
  if (!is_valid_frame(frame) || (frame.flags & can_flag::kError) != 0) {
    counters_.add(TransportCounterSet::kTxErrors);
    return TxStatus::kInvalidFrame;
  }
  can_frame cf{};
  cf.can_id = frame.id;
  if ((frame.flags & can_flag::kExtended) != 0) cf.can_id |= CAN_EFF_FLAG;
  if ((frame.flags & can_flag::kRemote) != 0) cf.can_id |= CAN_RTR_FLAG;
  cf.len = frame.dlc;
  std::memcpy(cf.data, frame.data.data(), frame.dlc);
  const ssize_t n = ::send(fd_, &cf, sizeof cf, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof cf)) {
    counters_.add(TransportCounterSet::kTxFrames);
    return TxStatus::kOk;
  }
  if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
    counters_.add(TransportCounterSet::kTxWouldBlock);
    return TxStatus::kWouldBlock;
  }
  counters_.add(TransportCounterSet::kTxErrors);
  if (n < 0 && (errno == ENETDOWN || errno == ENXIO)) return TxStatus::kBusOff;
  return TxStatus::kError;
}

BusState bus_state_after_error_frame(std::uint32_t can_id, const std::array<std::uint8_t, 8>& data,
                                     BusState current) noexcept {
  if ((can_id & CAN_ERR_FLAG) == 0) return current;
  if ((can_id & CAN_ERR_BUSOFF) != 0) return BusState::kBusOff;
  if ((can_id & CAN_ERR_RESTARTED) != 0) return BusState::kActive;
  if ((can_id & CAN_ERR_CRTL) != 0) {
    const std::uint8_t c = data[1];
    if ((c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0) return BusState::kErrorPassive;
    if ((c & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0) return BusState::kErrorWarning;
    if (c == CAN_ERR_CRTL_ACTIVE) return BusState::kActive;  // recovered to error-active
  }
  return current;
}

void SocketCanTransport::on_error_frame(std::uint32_t id, const std::array<std::uint8_t, 8>& data) noexcept {
  counters_.add(TransportCounterSet::kRxErrorFrames);
  const BusState next = bus_state_after_error_frame(id, data, state_.load());
  if (state_.exchange(next) != BusState::kBusOff && next == BusState::kBusOff) {
    counters_.add(TransportCounterSet::kBusOffEvents);
  }
}

RxResult SocketCanTransport::receive(std::span<CanFrame> out, core::Duration timeout) noexcept {
  if (out.empty()) return {0, RxStatus::kTimeout};
  pollfd pfd{fd_, POLLIN, 0};
  const int r = ::poll(&pfd, 1, detail::poll_timeout_ms(timeout));
  if (r < 0 && errno != EINTR) {
    counters_.add(TransportCounterSet::kRxErrors);
    return {0, RxStatus::kError};
  }
  if (r <= 0) return {0, RxStatus::kTimeout};

  const std::size_t batch = out.size() < kMaxBatch ? out.size() : kMaxBatch;
  std::array<can_frame, kMaxBatch> frames{};
  std::array<iovec, kMaxBatch> iov{};
  std::array<mmsghdr, kMaxBatch> msgs{};
  struct alignas(cmsghdr) Control {
    char bytes[detail::kTimestampCmsgBytes];
  };
  std::array<Control, kMaxBatch> control{};
  for (std::size_t i = 0; i < batch; ++i) {
    iov[i] = iovec{&frames[i], sizeof(can_frame)};
    msgs[i].msg_hdr.msg_iov = &iov[i];
    msgs[i].msg_hdr.msg_iovlen = 1;
    msgs[i].msg_hdr.msg_control = control[i].bytes;
    msgs[i].msg_hdr.msg_controllen = sizeof control[i].bytes;
  }
  const int got = ::recvmmsg(fd_, msgs.data(), static_cast<unsigned>(batch), MSG_DONTWAIT, nullptr);
  if (got < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return {0, RxStatus::kTimeout};
    counters_.add(TransportCounterSet::kRxErrors);
    if (errno == ENETDOWN) state_.store(BusState::kDown);
    return {0, RxStatus::kError};
  }
  const std::int64_t offset_ns = detail::realtime_minus_monotonic_ns();
  const core::Time fallback = core::MonotonicClock::now();
  std::size_t n = 0;
  for (int i = 0; i < got; ++i) {
    const can_frame& cf = frames[static_cast<std::size_t>(i)];
    if (msgs[static_cast<std::size_t>(i)].msg_len < sizeof(can_frame) || cf.len > CAN_MAX_DLEN) {
      counters_.add(TransportCounterSet::kRxMalformed);
      continue;
    }
    if ((cf.can_id & CAN_ERR_FLAG) != 0) {
      std::array<std::uint8_t, 8> data{};
      std::memcpy(data.data(), cf.data, sizeof cf.data);
      on_error_frame(cf.can_id, data);
      continue;
    }
    CanFrame f{};
    const bool eff = (cf.can_id & CAN_EFF_FLAG) != 0;
    f.id = cf.can_id & (eff ? CAN_EFF_MASK : CAN_SFF_MASK);
    f.flags = static_cast<std::uint8_t>((eff ? can_flag::kExtended : 0) |
                                        ((cf.can_id & CAN_RTR_FLAG) != 0 ? can_flag::kRemote : 0));
    f.dlc = cf.len;
    std::memcpy(f.data.data(), cf.data, cf.len);
    f.timestamp = detail::receive_time(msgs[static_cast<std::size_t>(i)].msg_hdr, offset_ns, fallback);
    out[n++] = f;
  }
  counters_.add(TransportCounterSet::kRxFrames, n);
  return {n, n > 0 ? RxStatus::kOk : RxStatus::kTimeout};
}

}  // namespace stage::fw
