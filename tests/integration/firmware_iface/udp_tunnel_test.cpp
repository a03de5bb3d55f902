// CAN over UDP on loopback (docs/firmware_protocol.md section 7.2): the
// datagram format, send/receive both ways, batches, malformed and foreign
// datagrams counted, and the fw_rx loop fed by a simulated base over UDP.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <random>
#include <thread>
#include <vector>

#include "stage/fw/base_link.hpp"
#include "stage/fw/command_encoder.hpp"
#include "stage/fw/fw_rx.hpp"
#include "stage/fw/transport_factory.hpp"
#include "stage/fw/udp_tunnel.hpp"

#ifdef STAGE_FW_HAVE_ALLOC_GUARD
#include "stage/core/alloc_guard.hpp"
#endif

namespace stage::fw {
namespace {

constexpr const char* kLoopback = "127.0.0.1";

/// Two tunnels on free loopback ports, each the other's peer.
struct TunnelPair {
  UdpCanTunnel planner{kLoopback, 0, kLoopback, 9};
  UdpCanTunnel base{kLoopback, 0, kLoopback, planner.bound_port()};
  TunnelPair() { planner.set_peer(kLoopback, base.bound_port()); }
};

/// Receives until `want` frames arrived or 50 polls of up to 1 s passed.
std::vector<CanFrame> receive_n(CanTransport& t, std::size_t want) {
  std::vector<CanFrame> got;
  std::array<CanFrame, 16> buf{};
  for (int i = 0; i < 50 && got.size() < want; ++i) {
    const RxResult r = t.receive(buf, core::from_ms(1000));
    got.insert(got.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(r.count));
  }
  return got;
}

/// Raw UDP sender for malformed datagrams.
class RawSender {
 public:
  explicit RawSender(std::uint16_t bind_port = 0) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    sa.sin_port = htons(bind_port);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<const sockaddr*>(&sa), sizeof sa), 0);
    socklen_t len = sizeof sa;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&sa), &len);
    port_ = ntohs(sa.sin_port);
  }
  ~RawSender() { ::close(fd_); }
  RawSender(const RawSender&) = delete;
  RawSender& operator=(const RawSender&) = delete;
  void send_to(std::uint16_t port, const std::vector<std::uint8_t>& bytes) const {
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    to.sin_port = htons(port);
    ASSERT_EQ(::sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to),
              static_cast<ssize_t>(bytes.size()));
  }
  std::uint16_t port() const { return port_; }

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
};

TEST(UdpTunnelFormat, RoundTripsFramesAndFlags) {
  std::array<CanFrame, 3> in{};
  in[0] = CommandEncoder{}.velocity(VelocityCommand{1.0, 0, 0, 0}, core::time_from_ns(42));
  in[1].id = 0x1ABCDE;
  in[1].flags = can_flag::kExtended;
  in[1].dlc = 3;
  in[1].data = {1, 2, 3, 0, 0, 0, 0, 0};
  in[2].id = 0x123;
  in[2].flags = can_flag::kRemote;
  std::array<std::uint8_t, udp_tunnel::kMaxDatagramBytes> buf{};
  const std::size_t len = udp_tunnel::encode_datagram(in, 7, buf);
  ASSERT_EQ(len, udp_tunnel::kHeaderBytes + 3 * udp_tunnel::kRecordBytes);
  EXPECT_EQ(buf[0], 0x53);  // "SC" little-endian
  EXPECT_EQ(buf[1], 0x43);
  EXPECT_EQ(buf[2], udp_tunnel::kVersion);
  EXPECT_EQ(buf[3], 3);
  std::array<CanFrame, 32> out{};
  std::size_t n = 0;
  std::uint32_t seq = 0;
  ASSERT_EQ(udp_tunnel::decode_datagram(std::span(buf.data(), len), out, n, seq),
            udp_tunnel::DatagramStatus::kOk);
  ASSERT_EQ(n, 3u);
  EXPECT_EQ(seq, 7u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(out[i].id, in[i].id);
    EXPECT_EQ(out[i].flags, in[i].flags);
    EXPECT_EQ(out[i].dlc, in[i].dlc);
    EXPECT_EQ(out[i].data, in[i].data);
  }
  EXPECT_EQ(out[0].timestamp, core::time_from_ns(42));
}

TEST(UdpTunnelFormat, RejectsMalformedDatagrams) {
  const CanFrame f = CommandEncoder{}.stop();
  std::array<std::uint8_t, udp_tunnel::kMaxDatagramBytes> good{};
  const std::size_t len = udp_tunnel::encode_datagram(std::span(&f, 1), 0, good);
  std::array<CanFrame, 32> out{};
  std::size_t n = 0;
  std::uint32_t seq = 0;
  auto status = [&](std::vector<std::uint8_t> d) {
    return udp_tunnel::decode_datagram(d, out, n, seq);
  };
  std::vector<std::uint8_t> d(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(len));
  using S = udp_tunnel::DatagramStatus;
  EXPECT_EQ(status({1, 2, 3}), S::kTooShort);
  auto bad = d;
  bad[0] = 0;
  EXPECT_EQ(status(bad), S::kBadMagic);
  bad = d;
  bad[2] = 2;
  EXPECT_EQ(status(bad), S::kBadVersion);
  bad = d;
  bad[3] = 0;
  EXPECT_EQ(status(bad), S::kBadCount);
  bad = d;
  bad[3] = 2;
  EXPECT_EQ(status(bad), S::kBadLength);
  bad = d;
  bad.push_back(0);
  EXPECT_EQ(status(bad), S::kBadLength);
  bad = d;
  bad[udp_tunnel::kHeaderBytes + 4] = 9;
  EXPECT_EQ(status(bad), S::kBadDlc);
  bad = d;
  bad[udp_tunnel::kHeaderBytes + 1] = 0x08;  // standard id 0x800
  EXPECT_EQ(status(bad), S::kBadId);
  EXPECT_EQ(n, 0u);
  EXPECT_EQ(status(d), S::kOk);
  EXPECT_EQ(n, 1u);
}

TEST(UdpTunnelFormat, RandomDatagramsNeverDecodeOutOfRange) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<std::size_t> length(0, udp_tunnel::kMaxDatagramBytes + 8);
  std::array<CanFrame, udp_tunnel::kMaxFramesPerDatagram> out{};
  int ok = 0;
  for (int i = 0; i < 20000; ++i) {
    std::vector<std::uint8_t> d(length(rng));
    for (auto& b : d) b = static_cast<std::uint8_t>(byte(rng));
    if (i % 2 == 0 && d.size() >= udp_tunnel::kHeaderBytes) {  // a plausible header
      d[0] = 0x53;
      d[1] = 0x43;
      d[2] = udp_tunnel::kVersion;
      d[3] = static_cast<std::uint8_t>((d.size() - udp_tunnel::kHeaderBytes) / udp_tunnel::kRecordBytes);
      d.resize(udp_tunnel::kHeaderBytes + udp_tunnel::kRecordBytes * d[3]);
    }
    std::size_t n = 0;
    std::uint32_t seq = 0;
    if (udp_tunnel::decode_datagram(d, out, n, seq) != udp_tunnel::DatagramStatus::kOk) {
      EXPECT_EQ(n, 0u);
      continue;
    }
    ++ok;
    ASSERT_LE(n, out.size());
    for (std::size_t k = 0; k < n; ++k) {
      EXPECT_TRUE(is_valid_frame(out[k]));
      for (std::size_t b = out[k].dlc; b < 8; ++b) EXPECT_EQ(out[k].data[b], 0);
    }
  }
  EXPECT_GT(ok, 0);
}

TEST(UdpCanTunnel, SendsAndReceivesBothWaysOnLoopback) {
  TunnelPair p;
  CommandEncoder planner;
  BaseFrameEncoder base;
  const core::Time before = core::MonotonicClock::now();
  ASSERT_EQ(p.planner.send(planner.velocity(VelocityCommand{0.5, 0, 0, 0.2})), TxStatus::kOk);
  ASSERT_EQ(p.planner.send(planner.heartbeat(PlannerHeartbeat{PlannerState::kRunning, false, 3})), TxStatus::kOk);
  const auto at_base = receive_n(p.base, 2);
  ASSERT_EQ(at_base.size(), 2u);
  EXPECT_EQ(at_base[0].id, can_id::kPlannerVelocityCmd);
  EXPECT_EQ(at_base[1].id, can_id::kPlannerHeartbeat);
  EXPECT_EQ(decode(at_base[0]).status, DecodeStatus::kOk);
  // Receive time on the monotonic clock (ordering only, no wall-time bound).
  EXPECT_GE(at_base[0].timestamp, before - core::from_ms(1));
  EXPECT_LE(at_base[0].timestamp, core::MonotonicClock::now() + core::from_ms(1));

  const StateFrames s = base.state(StatePoseXy{1, 2, true}, StatePoseZYaw{}, StateVel{}, StateAttitude{});
  ASSERT_EQ(p.base.send_batch(s.all()), TxStatus::kOk);
  const auto at_planner = receive_n(p.planner, 4);
  ASSERT_EQ(at_planner.size(), 4u);
  EXPECT_EQ(at_planner[2].id, can_id::kBaseStateVel);
  EXPECT_EQ(at_planner[3].id, can_id::kBaseStateAttitude);
  EXPECT_EQ(at_planner[0].timestamp, at_planner[3].timestamp);  // one datagram
  EXPECT_EQ(p.planner.counters().tx_frames, 2u);
  EXPECT_EQ(p.planner.counters().rx_frames, 4u);
  EXPECT_EQ(p.planner.counters().rx_gaps, 0u);
}

TEST(UdpCanTunnel, SmallCallerBufferKeepsTheRestOfADatagram) {
  TunnelPair p;
  BaseFrameEncoder base;
  std::vector<CanFrame> frames;
  for (int i = 0; i < 10; ++i) frames.push_back(base.heartbeat(BaseHeartbeat{}));
  ASSERT_EQ(p.base.send_batch(frames), TxStatus::kOk);
  std::array<CanFrame, 4> buf{};
  std::vector<std::uint8_t> counters;
  for (int i = 0; i < 50 && counters.size() < 10; ++i) {
    const RxResult r = p.planner.receive(buf, core::from_ms(1000));
    EXPECT_LE(r.count, 4u);
    for (std::size_t k = 0; k < r.count; ++k) counters.push_back(frame_counter(buf[k]));
  }
  ASSERT_EQ(counters.size(), 10u);
  for (std::size_t i = 0; i < 10; ++i) EXPECT_EQ(counters[i], i);
}

TEST(UdpCanTunnel, MalformedAndForeignDatagramsAreCountedAndDropped) {
  RawSender peer;
  RawSender stranger;
  UdpCanTunnel planner(kLoopback, 0, kLoopback, peer.port());
  const CanFrame f = BaseFrameEncoder{}.heartbeat(BaseHeartbeat{});
  std::array<std::uint8_t, udp_tunnel::kMaxDatagramBytes> buf{};
  const std::size_t len = udp_tunnel::encode_datagram(std::span(&f, 1), 0, buf);
  const std::vector<std::uint8_t> good(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(len));
  stranger.send_to(planner.bound_port(), good);  // well-formed, wrong sender
  peer.send_to(planner.bound_port(), {0xde, 0xad});
  peer.send_to(planner.bound_port(), std::vector<std::uint8_t>(64, 0x55));
  peer.send_to(planner.bound_port(), std::vector<std::uint8_t>(good.begin(), good.end() - 1));
  peer.send_to(planner.bound_port(), good);
  const auto got = receive_n(planner, 1);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].id, can_id::kBaseHeartbeat);
  // Everything sent was processed by now (loopback keeps order per sender;
  // the stranger's datagram was queued first).
  const TransportCounters c = planner.counters();
  EXPECT_EQ(c.rx_malformed, 3u);
  EXPECT_EQ(c.rx_foreign, 1u);
  EXPECT_EQ(c.rx_frames, 1u);
}

TEST(UdpCanTunnel, MissingDatagramsAreCountedFromTheSequence) {
  RawSender peer;
  UdpCanTunnel planner(kLoopback, 0, kLoopback, peer.port());
  const CanFrame f = BaseFrameEncoder{}.heartbeat(BaseHeartbeat{});
  std::array<std::uint8_t, udp_tunnel::kMaxDatagramBytes> buf{};
  for (const std::uint32_t seq : {10u, 11u, 14u, 15u}) {  // 12 and 13 lost
    const std::size_t len = udp_tunnel::encode_datagram(std::span(&f, 1), seq, buf);
    peer.send_to(planner.bound_port(), std::vector<std::uint8_t>(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(len)));
  }
  EXPECT_EQ(receive_n(planner, 4).size(), 4u);
  EXPECT_EQ(planner.counters().rx_gaps, 2u);
}

TEST(UdpCanTunnel, ReceiveTimesOutWithoutTraffic) {
  TunnelPair p;
  std::array<CanFrame, 4> buf{};
  const RxResult r = p.planner.receive(buf, core::from_ms(1));
  EXPECT_EQ(r.status, RxStatus::kTimeout);
  EXPECT_EQ(r.count, 0u);
}

TEST(UdpCanTunnel, BadAddressesThrowClearErrors) {
  EXPECT_THROW(UdpCanTunnel("not-an-ip", 0, kLoopback, 1), std::invalid_argument);
  EXPECT_THROW(UdpCanTunnel(kLoopback, 0, "robot.local", 1), std::invalid_argument);
  UdpCanTunnel first(kLoopback, 0, kLoopback, 1);
  EXPECT_THROW(UdpCanTunnel(kLoopback, first.bound_port(), kLoopback, 1), std::system_error);
}

TEST(TransportFactory, BuildsTheConfiguredTransport) {
  FirmwareConfig c{};
  c.transport = TransportKind::kUdpTunnel;
  c.udp_bind_port = 0;
  const auto t = make_transport(c);
  ASSERT_NE(t, nullptr);
  EXPECT_NE(dynamic_cast<UdpCanTunnel*>(t.get()), nullptr);
  EXPECT_GE(t->poll_fd(), 0);
  c.transport = TransportKind::kSocketCan;
  c.can_interface = "nosuchcan9";
  EXPECT_THROW((void)make_transport(c), std::system_error);  // no AF_CAN or no such interface
}

TEST(UdpCanTunnel, FwRxSupervisesASimulatedBaseOverUdp) {
  TunnelPair p;
  BaseLink link(FirmwareConfig{});
  FwRx rx(p.planner, link, 32);
  BaseFrameEncoder base;
  BaseHeartbeat hb{};
  hb.mode = BaseMode::kFlying;
  hb.kind = BaseKind::kAerial;
  hb.ready = true;
  // The base thread sends a heartbeat, an e-stop frame and a state sample,
  // then an active e-stop; joined before the checks.
  std::thread base_thread([&] {
    EXPECT_EQ(p.base.send(base.heartbeat(hb)), TxStatus::kOk);
    EXPECT_EQ(p.base.send(base.estop(EStop{})), TxStatus::kOk);
    const StateFrames s = base.state(StatePoseXy{100.0, -50.0, true}, StatePoseZYaw{2.5, 0.3},
                                     StateVel{1.0, 0, 0.2, 0}, StateAttitude{0.1, -0.05});
    EXPECT_EQ(p.base.send_batch(s.all()), TxStatus::kOk);
  });
  base_thread.join();
  std::size_t accepted = 0;
  FwRx::RunResult r{};
  for (int i = 0; i < 50 && accepted < 6; ++i) {
    r = rx.run_once(core::from_ms(1000));
    accepted += r.accepted;
  }
  ASSERT_EQ(accepted, 6u);
  EXPECT_TRUE(r.link.link_up);
  EXPECT_EQ(r.link.base_mode, BaseMode::kFlying);
  EXPECT_TRUE(r.link.ok());
  RobotState st{};
  ASSERT_TRUE(link.state_box().read(st));
  EXPECT_NEAR(st.x_m, 100.0, 1e-9);
  EXPECT_NEAR(st.z_m, 2.5, 1e-9);
  EXPECT_NEAR(st.vz_mps, 0.2, 1e-9);
  EXPECT_NEAR(st.roll_rad, 0.1, 1e-4);
  EXPECT_NEAR(st.pitch_rad, -0.05, 1e-4);

  ASSERT_EQ(p.base.send(base.estop(EStop{true, false, true, false})), TxStatus::kOk);
  accepted = 0;
  for (int i = 0; i < 50 && accepted < 1; ++i) {
    r = rx.run_once(core::from_ms(1000));
    accepted += r.accepted;
  }
  EXPECT_TRUE(r.link.estop_latched);
  EXPECT_FALSE(r.link.ok());
}

#ifdef STAGE_FW_HAVE_ALLOC_GUARD
TEST(UdpCanTunnel, SendAndReceiveAllocateNothing) {
  TunnelPair p;
  BaseLink link(FirmwareConfig{});
  FwRx rx(p.planner, link, 32);
  BaseFrameEncoder base;
  CommandEncoder planner;
  std::array<CanFrame, 16> buf{};
  (void)rx.run_once(core::Duration::zero());  // warm-up
  const core::AllocationGuard guard;
  std::size_t at_base = 0;
  std::size_t accepted = 0;
  for (int i = 0; i < 100; ++i) {
    const StateFrames s =
        base.state(StatePoseXy{0.1 * i, 0, true}, StatePoseZYaw{}, StateVel{}, StateAttitude{});
    const auto batch = s.all();
    ASSERT_EQ(p.base.send_batch(batch), TxStatus::kOk);
    ASSERT_EQ(p.planner.send(planner.velocity(VelocityCommand{0.1, 0, 0, 0})), TxStatus::kOk);
    for (int k = 0; k < 50 && accepted < StateFrames::kCount * static_cast<std::size_t>(i + 1); ++k) {
      accepted += rx.run_once(core::from_ms(1000)).accepted;
    }
    for (int k = 0; k < 50 && at_base < static_cast<std::size_t>(i + 1); ++k) {
      at_base += p.base.receive(buf, core::from_ms(1000)).count;
    }
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(accepted, 400u);
  EXPECT_EQ(at_base, 100u);
}
#endif

}  // namespace
}  // namespace stage::fw
