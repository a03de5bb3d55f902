// The base firmware simulator against the project's planner side over the
// UDP CAN tunnel on loopback (docs/firmware_protocol.md sections 5-7,
// docs/base_firmware_sim.md): PlannerTx + CommandEncoder and FwRx + BaseLink
// on one end, BaseFirmwareNode on the other, both on free ports.
//
// Driven step by step in one thread: the base side runs on explicit
// simulated times (20 ms per step); the planner side keeps its own clock
// (kernel receive stamps and FwRx's monotonic clock), so its timeouts are set
// generously for loaded machines. Each hand-over waits with poll(2) and a
// timeout; nothing sleeps.
#include <gtest/gtest.h>
#include <poll.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>

#include "stage/fw/base_link.hpp"
#include "stage/fw/fw_rx.hpp"
#include "stage/fw/planner_tx.hpp"
#include "stage/fw/udp_tunnel.hpp"
#include "stage/sim/base_firmware_sim.hpp"

#ifdef STAGE_SIM_HAVE_ALLOC_GUARD
#include "stage/core/alloc_guard.hpp"
#endif

namespace stage::sim {
namespace {

constexpr const char* kLoopback = "127.0.0.1";
constexpr core::Duration kStep = core::from_ms(20);

bool wait_readable(int fd, int timeout_ms) {
  pollfd p{fd, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) == 1 && (p.revents & POLLIN) != 0;
}

fw::FirmwareConfig planner_config() {
  fw::FirmwareConfig c;
  c.transport = fw::TransportKind::kUdpTunnel;
  // The planner side runs on the wall clock while the test steps the base
  // faster than real time: generous timeouts so a loaded CI machine passes.
  c.heartbeat_timeout = core::from_ms(3000);
  c.state_timeout = core::from_ms(3000);
  c.estop_timeout = core::from_ms(3000);
  c.state_assembly_window = core::from_ms(100);
  return c;
}

/// Planner and base on free loopback ports, each the other's peer.
struct Link {
  fw::FirmwareConfig cfg = planner_config();
  fw::UdpCanTunnel planner{kLoopback, 0, kLoopback, 9};
  std::unique_ptr<BaseFirmwareNode> base;
  fw::BaseLink link{cfg};
  fw::FwRx rx{planner, link, 32};
  fw::PlannerTx tx{cfg};
  core::Time now{};  // the base's simulated time
  RobotState truth{};

  explicit Link(const BaseFirmwareSimOptions& options = {}) {
    BaseTunnelOptions t;
    t.bind_port = 0;
    t.peer_port = planner.bound_port();
    base = make_udp_base_firmware_node(options, t, now);
    planner.set_peer(kLoopback, base->udp_tunnel()->bound_port());
  }

  /// One 20 ms step: the planner sends what PlannerTx schedules (unless
  /// `planner_alive` is false), the base steps and sends, the planner's
  /// fw_rx takes all of it, the truth integrates the applied command.
  BaseStepResult step(const fw::VelocityCommand& cmd, bool planner_alive = true) {
    if (planner_alive) {
      std::array<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> out{};
      const fw::PlannerHeartbeat hb{fw::PlannerState::kRunning, false, 1};
      const std::size_t n = tx.tick(now, cmd, hb, out);
      for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(planner.send(out[i]), fw::TxStatus::kOk);
      if (n > 0) {
        EXPECT_TRUE(wait_readable(base->udp_tunnel()->poll_fd(), 2000));
      }
    }
    const BaseStepResult r = base->step(now, truth);
    std::size_t accepted = 0;
    for (int i = 0; i < 20 && accepted < r.sent; ++i) {
      accepted += rx.run_once(core::from_ms(1000)).accepted;
    }
    EXPECT_EQ(accepted, r.sent);
    const VelocityCommand a = base->applied_command(now);
    const double dt = core::to_seconds(kStep);
    const double c = std::cos(truth.yaw_rad);
    const double s = std::sin(truth.yaw_rad);
    truth.position_m.x() += (c * a.vx_mps - s * a.vy_mps) * dt;
    truth.position_m.y() += (s * a.vx_mps + c * a.vy_mps) * dt;
    truth.position_m.z() += a.vz_mps * dt;
    truth.yaw_rad += a.yaw_rate_rps * dt;
    // Attitude of a robot walking across a slope that steepens (roll) and
    // rises ahead (pitch): what the base sends in BASE_STATE_ATTITUDE.
    truth.roll_rad = std::min(truth.roll_rad + 0.002, 0.3);
    truth.pitch_rad = std::max(truth.pitch_rad - 0.001, -0.2);
    truth.body_velocity_mps = Eigen::Vector3d(a.vx_mps, a.vy_mps, a.vz_mps);
    truth.yaw_rate_rps = a.yaw_rate_rps;
    now += kStep;
    return r;
  }
};

TEST(BaseFirmwareSimLink, PlannerSeesLiveStateEqualToTruthAndTheBaseAppliesItsVelocity) {
  Link l;
  const fw::VelocityCommand cmd{0.5, 0.1, 0.0, 0.2};
  RobotState sent_truth{};
  for (int k = 0; k < 100; ++k) {
    sent_truth = l.truth;  // what this step's state sample reports
    const BaseStepResult r = l.step(cmd);
    EXPECT_GE(r.sent, fw::StateFrames::kCount) << k;  // a state sample every step
    EXPECT_EQ(r.send_failures, 0U);
  }
  const fw::LinkStatus& st = l.link.status();
  EXPECT_TRUE(st.ok());
  EXPECT_EQ(st.base_kind, fw::BaseKind::kLegged);
  EXPECT_EQ(st.base_mode, fw::BaseMode::kWalking);
  EXPECT_TRUE(st.base_ready);
  EXPECT_FALSE(st.base_command_timeout);

  fw::RobotState s{};
  ASSERT_TRUE(l.link.state_box().read(s));
  ASSERT_TRUE(s.valid);
  EXPECT_NEAR(s.x_m, sent_truth.position_m.x(), 1e-3);
  EXPECT_NEAR(s.y_m, sent_truth.position_m.y(), 1e-3);
  EXPECT_NEAR(s.yaw_rad, std::remainder(sent_truth.yaw_rad, 2.0 * std::numbers::pi), 1e-4);
  EXPECT_NEAR(s.roll_rad, sent_truth.roll_rad, 1e-4);
  EXPECT_NEAR(s.pitch_rad, sent_truth.pitch_rad, 1e-4);
  EXPECT_GT(s.roll_rad, 0.19);  // it did change over the run
  EXPECT_LT(s.pitch_rad, -0.09);
  EXPECT_EQ(l.link.counters().states_incomplete, 0U);
  EXPECT_EQ(l.link.counters().of(fw::MessageKind::kBaseStateAttitude).accepted,
            l.link.counters().of(fw::MessageKind::kBaseStatePoseXy).accepted);
  EXPECT_NEAR(s.vx_mps, 0.5, 2e-3);
  EXPECT_NEAR(s.yaw_rate_radps, 0.2, 1e-3);
  // The robot moved under the planner's command: about 2 s at 0.5 m/s.
  EXPECT_GT(std::hypot(l.truth.position_m.x(), l.truth.position_m.y()), 0.9);
  const VelocityCommand a = l.base->applied_command(l.now - kStep);
  EXPECT_NEAR(a.vx_mps, 0.5, 2e-3);
  EXPECT_NEAR(a.vy_mps, 0.1, 2e-3);
  EXPECT_NEAR(a.yaw_rate_rps, 0.2, 1e-3);

  // Nothing was rejected on either side, nothing was lost on the wire.
  EXPECT_EQ(l.base->sim().counters().rejected(), 0U);
  EXPECT_GE(l.base->sim().counters().commands_accepted, 99U);
  std::uint64_t link_rejected = l.link.counters().unknown_id + l.link.counters().not_data_frame;
  for (const auto& k : l.link.counters().kind) link_rejected += k.rejected() + k.lost_by_counter;
  EXPECT_EQ(link_rejected, 0U);
  EXPECT_EQ(l.planner.counters().rx_gaps, 0U);
}


TEST(BaseFirmwareSimLink, PlannerDetectsABaseSpeakingProtocolVersionOne) {
  // docs/firmware_protocol.md section 4.1: no attitude frame, version bits 0.
  BaseFirmwareSimOptions old;
  old.protocol_version = 1;
  Link l(old);
  for (int k = 0; k < 50; ++k) (void)l.step(fw::VelocityCommand{0.5, 0, 0, 0});
  const fw::LinkStatus& st = l.link.update(l.now);
  EXPECT_TRUE(st.link_up);
  EXPECT_TRUE(st.protocol_mismatch);
  EXPECT_EQ(st.base_protocol_version, 0);
  EXPECT_FALSE(st.state_fresh);
  EXPECT_FALSE(st.ok());
  const fw::LinkCounters& c = l.link.counters();
  EXPECT_EQ(c.states_published, 0U);
  EXPECT_GE(c.states_missing_attitude, 49U);  // every sample, the last once its window is over
  EXPECT_EQ(c.states_missing_attitude, c.states_incomplete);
  EXPECT_GT(c.heartbeats_wrong_version, 0U);
  EXPECT_EQ(c.of(fw::MessageKind::kBaseStateAttitude).accepted, 0U);
}
TEST(BaseFirmwareSimLink, AnEStopFromTheBaseLatchesInBaseLinkUntilReleasedAndReset) {
  Link l;
  const fw::VelocityCommand cmd{0.4, 0.0, 0.0, 0.0};
  for (int k = 0; k < 10; ++k) (void)l.step(cmd);
  ASSERT_TRUE(l.link.status().ok());
  l.base->sim().set_estop(l.now, true);
  for (int k = 0; k < 5; ++k) (void)l.step(cmd);
  EXPECT_TRUE(l.link.status().estop_active);
  EXPECT_TRUE(l.link.status().estop_latched);
  EXPECT_FALSE(l.link.status().ok());
  EXPECT_TRUE(l.base->sim().estop_active());
  const double x_stopped = l.truth.position_m.x();
  (void)l.step(cmd);
  EXPECT_EQ(l.truth.position_m.x(), x_stopped);  // the base does not move
  EXPECT_EQ(l.link.reset_estop(core::MonotonicClock::now()), fw::EStopResetResult::kStillActive);

  l.base->sim().set_estop(l.now, false);
  for (int k = 0; k < 5; ++k) (void)l.step(cmd);
  EXPECT_FALSE(l.link.status().estop_active);
  EXPECT_TRUE(l.link.status().estop_latched);  // latched until the planner resets it
  EXPECT_EQ(l.link.reset_estop(core::MonotonicClock::now()), fw::EStopResetResult::kAccepted);
  (void)l.step(cmd);
  EXPECT_TRUE(l.link.status().ok());
  EXPECT_GT(l.truth.position_m.x(), x_stopped);  // moving again
}

TEST(BaseFirmwareSimLink, SilentPlannerStopsTheBaseAndThePlannerSeesTheFault) {
  Link l;
  const fw::VelocityCommand cmd{0.4, 0.0, 0.0, 0.0};
  for (int k = 0; k < 10; ++k) (void)l.step(cmd);
  ASSERT_FALSE(l.link.status().fault_present);
  for (int k = 0; k < 25; ++k) (void)l.step(cmd, /*planner_alive=*/false);  // 500 ms
  EXPECT_TRUE(l.base->sim().planner_heartbeat_lost());
  const fw::LinkStatus& st = l.link.status();
  EXPECT_TRUE(st.fault_present);
  EXPECT_TRUE(st.last_fault.active);
  EXPECT_EQ(st.last_fault.code, kPlannerHeartbeatLostFault);
  EXPECT_FALSE(st.base_ready);
  EXPECT_TRUE(st.base_command_timeout);
  const double x = l.truth.position_m.x();
  (void)l.step(cmd, false);
  EXPECT_EQ(l.truth.position_m.x(), x);
}

#ifdef STAGE_SIM_HAVE_ALLOC_GUARD
TEST(BaseFirmwareSimLink, StepOverTheTunnelAllocatesNothing) {
  Link l;
  const fw::VelocityCommand cmd{0.4, 0.0, 0.0, 0.1};
  for (int k = 0; k < 5; ++k) (void)l.step(cmd);
  // Only the base's step is measured; the planner side sends from here.
  std::array<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> out{};
  std::size_t sent = 0;
  core::AllocationGuard guard;
  for (int k = 0; k < 50; ++k) {
    const std::size_t n = l.tx.tick(l.now, cmd, {fw::PlannerState::kRunning, false, 1}, out);
    for (std::size_t i = 0; i < n; ++i) (void)l.planner.send(out[i]);
    (void)wait_readable(l.base->udp_tunnel()->poll_fd(), 2000);
    sent += l.base->step(l.now, l.truth).sent;
    (void)l.rx.run_once(core::from_ms(1000));
    l.now += kStep;
  }
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_GE(sent, 150U);
}
#endif

}  // namespace
}  // namespace stage::sim
