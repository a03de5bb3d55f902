// Base firmware simulator (sim/include/stage/sim/base_firmware_sim.hpp): the
// base side of docs/firmware_protocol.md checked through the project's own
// planner side (fw::CommandEncoder produces the planner's frames, fw::BaseLink
// and fw::decode read the simulator's frames). Time is passed in; nothing
// here sleeps.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <variant>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/fw/base_link.hpp"
#include "stage/fw/codec.hpp"
#include "stage/fw/command_encoder.hpp"
#include "stage/fw/in_process_bus.hpp"
#include "stage/sim/base_firmware_sim.hpp"

#ifdef STAGE_SIM_HAVE_ALLOC_GUARD
#include "stage/core/alloc_guard.hpp"
#endif

namespace stage::sim {
namespace {

using core::Time;

Time at_ms(std::int64_t ms) { return Time{} + core::Duration{ms * 1'000'000}; }

RobotState truth_at(double x, double y, double z, double yaw) {
  RobotState s;
  s.position_m = Eigen::Vector3d(x, y, z);
  s.yaw_rad = yaw;
  s.body_velocity_mps = Eigen::Vector3d(0.5, -0.25, 0.125);
  s.yaw_rate_rps = 0.2;
  s.roll_rad = 0.05;
  s.pitch_rad = -0.1745;
  return s;
}

/// The planner's side of the link, built from the project's encoder.
struct FakePlanner {
  fw::CommandEncoder encoder{};
  fw::PlannerHeartbeat hb{fw::PlannerState::kRunning, false, 1};

  void heartbeat(BaseFirmwareSim& base, Time now) { base.on_frame(now, encoder.heartbeat(hb, now)); }
  void command(BaseFirmwareSim& base, Time now, const fw::VelocityCommand& c) {
    base.on_frame(now, encoder.velocity(c, now));
  }
  /// Heartbeat and command, as PlannerTx's first tick sends them.
  void both(BaseFirmwareSim& base, Time now, const fw::VelocityCommand& c) {
    heartbeat(base, now);
    command(base, now, c);
  }
};

const fw::VelocityCommand kCmd{0.8, -0.2, 0.3, 0.4};

bool is_zero(const VelocityCommand& c) {
  return c.vx_mps == 0.0 && c.vy_mps == 0.0 && c.vz_mps == 0.0 && c.yaw_rate_rps == 0.0;
}

/// Polls once and returns the decoded frames by kind.
std::vector<fw::Decoded> poll_decoded(BaseFirmwareSim& base, Time now, const RobotState& truth) {
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  const std::size_t n = base.poll(now, truth, out);
  std::vector<fw::Decoded> d;
  for (std::size_t i = 0; i < n; ++i) {
    d.push_back(fw::decode(out[i]));
    EXPECT_EQ(d.back().status, fw::DecodeStatus::kOk);
  }
  return d;
}

template <class M>
const M* find_msg(const std::vector<fw::Decoded>& frames) {
  for (const auto& d : frames) {
    if (const auto* m = std::get_if<M>(&d.message)) return m;
  }
  return nullptr;
}

// ---------------------------------------------------------------- state
TEST(BaseFirmwareSimState, StateFramesDecodeBackToTheTruthThroughBaseLink) {
  BaseFirmwareSim base({}, Time{});
  fw::BaseLink link(fw::FirmwareConfig{});
  const RobotState truth = truth_at(12.345, -6.789, 0.25, 1.5);
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  const std::size_t n = base.poll(at_ms(0), truth, out);
  ASSERT_GE(n, 5U);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(link.on_frame(out[i]), fw::FrameVerdict::kAccepted) << i;
  }
  const fw::LinkStatus& st = link.update(at_ms(1));
  EXPECT_TRUE(st.ok());
  EXPECT_EQ(st.base_kind, fw::BaseKind::kLegged);
  EXPECT_EQ(st.base_mode, fw::BaseMode::kStanding);
  const fw::RobotState& s = link.latest_state();
  ASSERT_TRUE(s.valid);
  EXPECT_TRUE(s.pose_valid);
  EXPECT_NEAR(s.x_m, 12.345, 1e-3);
  EXPECT_NEAR(s.y_m, -6.789, 1e-3);
  EXPECT_NEAR(s.z_m, 0.25, 1e-3);
  EXPECT_NEAR(s.yaw_rad, 1.5, 1e-4);
  EXPECT_NEAR(s.roll_rad, 0.05, 1e-4);    // attitude frame (protocol version 2)
  EXPECT_NEAR(s.pitch_rad, -0.1745, 1e-4);
  EXPECT_EQ(st.base_protocol_version, fw::kProtocolVersion);
  EXPECT_FALSE(st.protocol_mismatch);
  EXPECT_NEAR(s.vx_mps, 0.5, 2e-3);
  EXPECT_NEAR(s.vy_mps, -0.25, 2e-3);
  EXPECT_EQ(s.vz_mps, 0.0);  // legged: no vertical velocity
  EXPECT_NEAR(s.yaw_rate_radps, 0.2, 1e-3);
}

TEST(BaseFirmwareSimState, AerialBaseReportsVerticalVelocityAndWrapsYaw) {
  BaseFirmwareSimOptions o;
  o.kind = fw::BaseKind::kAerial;
  BaseFirmwareSim base(o, Time{});
  const auto d = poll_decoded(base, at_ms(0), truth_at(1, 2, 3, 3.0 * std::numbers::pi));
  const auto* vel = find_msg<fw::StateVel>(d);
  const auto* zyaw = find_msg<fw::StatePoseZYaw>(d);
  const auto* hb = find_msg<fw::BaseHeartbeat>(d);
  ASSERT_TRUE(vel && zyaw && hb);
  EXPECT_NEAR(vel->vz_mps, 0.125, 2e-3);
  EXPECT_NEAR(std::abs(zyaw->yaw_rad), std::numbers::pi, 2e-4);
  EXPECT_EQ(hb->kind, fw::BaseKind::kAerial);
  EXPECT_EQ(hb->mode, fw::BaseMode::kFlying);
}

TEST(BaseFirmwareSimState, SendsEachMessageAtTheProtocolRate) {
  BaseFirmwareSim base({}, Time{});
  std::map<std::uint32_t, int> count;
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  for (int ms = 0; ms < 1000; ++ms) {
    const std::size_t n = base.poll(at_ms(ms), truth_at(0, 0, 0, 0), out);
    for (std::size_t i = 0; i < n; ++i) ++count[out[i].id];
  }
  // Polled every 1 ms: a frame goes out half a period before its deadline
  // (PlannerTx's jitter tolerance), so one second holds N or N + 1 frames.
  EXPECT_NEAR(count[fw::can_id::kBaseStatePoseXy], 50, 1);
  EXPECT_EQ(count[fw::can_id::kBaseStatePoseZYaw], count[fw::can_id::kBaseStatePoseXy]);
  EXPECT_EQ(count[fw::can_id::kBaseStateVel], count[fw::can_id::kBaseStatePoseXy]);
  EXPECT_EQ(count[fw::can_id::kBaseStateAttitude], count[fw::can_id::kBaseStatePoseXy]);
  EXPECT_NEAR(count[fw::can_id::kBaseHeartbeat], 10, 1);
  EXPECT_NEAR(count[fw::can_id::kBaseEStop], 20, 1);
  EXPECT_NEAR(count[fw::can_id::kBaseBattery], 1, 1);
  EXPECT_EQ(count[fw::can_id::kBaseFault], 0);  // no fault: nothing to report
}

TEST(BaseFirmwareSimState, StateSampleFramesShareOneCounterThatAdvancesPerSample) {
  BaseFirmwareSim base({}, Time{});
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  int previous = -1;
  for (int k = 0; k < 20; ++k) {
    const std::size_t n = base.poll(at_ms(20 * k), truth_at(0, 0, 0, 0), out);
    std::vector<std::uint8_t> counters;
    for (std::size_t i = 0; i < n; ++i) {
      if (out[i].id >= fw::can_id::kBaseStatePoseXy && out[i].id <= fw::can_id::kBaseStateAttitude) {
        counters.push_back(fw::frame_counter(out[i]));
      }
    }
    ASSERT_EQ(counters.size(), fw::StateFrames::kCount);
    for (const std::uint8_t c : counters) EXPECT_EQ(c, counters[0]);
    if (previous >= 0) {
      EXPECT_EQ(counters[0], (previous + 1) % 16);
    }
    previous = counters[0];
  }
}

TEST(BaseFirmwareSimState, TooSmallBufferDropsWholeFramesAndCountsThem) {
  BaseFirmwareSim base({}, Time{});
  std::array<fw::CanFrame, 2> out{};
  const std::size_t n = base.poll(at_ms(0), truth_at(0, 0, 0, 0), out);
  EXPECT_EQ(n, 2U);  // e-stop, heartbeat; the four state frames do not fit
  EXPECT_EQ(out[0].id, fw::can_id::kBaseEStop);
  EXPECT_EQ(out[1].id, fw::can_id::kBaseHeartbeat);
  EXPECT_GE(base.counters().frames_dropped_no_space, fw::StateFrames::kCount);
}

TEST(BaseFirmwareSimState, NonFiniteTruthIsReportedAsInvalidPose) {
  BaseFirmwareSim base({}, Time{});
  const auto d = poll_decoded(base, at_ms(0), truth_at(std::nan(""), 0, 0, 0));
  const auto* xy = find_msg<fw::StatePoseXy>(d);
  ASSERT_NE(xy, nullptr);
  EXPECT_FALSE(xy->pose_valid);
}

// ---------------------------------------------------------------- commands
TEST(BaseFirmwareSimCommand, CommandIsAppliedOnlyWithAFreshPlannerHeartbeat) {
  BaseFirmwareSim base({}, Time{});
  FakePlanner planner;
  planner.command(base, at_ms(0), kCmd);
  EXPECT_TRUE(is_zero(base.applied_command(at_ms(1))));  // no planner heartbeat yet
  planner.heartbeat(base, at_ms(10));
  const VelocityCommand c = base.applied_command(at_ms(11));
  EXPECT_NEAR(c.vx_mps, 0.8, 2e-3);
  EXPECT_NEAR(c.vy_mps, -0.2, 2e-3);
  EXPECT_EQ(c.vz_mps, 0.0);  // legged ignores vz
  EXPECT_NEAR(c.yaw_rate_rps, 0.4, 1e-3);
  EXPECT_EQ(base.counters().commands_accepted, 1U);
}

TEST(BaseFirmwareSimCommand, AerialBaseAppliesVerticalVelocity) {
  BaseFirmwareSimOptions o;
  o.kind = fw::BaseKind::kAerial;
  BaseFirmwareSim base(o, Time{});
  FakePlanner planner;
  planner.both(base, at_ms(0), kCmd);
  EXPECT_NEAR(base.applied_command(at_ms(1)).vz_mps, 0.3, 2e-3);
}

TEST(BaseFirmwareSimCommand, StaleCommandStopsTheBaseAndIsReported) {
  BaseFirmwareSim base({}, Time{});
  FakePlanner planner;
  planner.both(base, at_ms(0), kCmd);
  bool timeout_bit_seen = false;
  bool ready_while_timed_out = false;
  // Heartbeats keep coming every 100 ms, commands stop after t = 0.
  for (int ms = 10; ms <= 400; ms += 10) {
    if (ms % 100 == 0) planner.heartbeat(base, at_ms(ms));
    const auto d = poll_decoded(base, at_ms(ms), truth_at(0, 0, 0, 0));
    EXPECT_EQ(is_zero(base.applied_command(at_ms(ms))), ms > 200) << ms;
    if (const auto* hb = find_msg<fw::BaseHeartbeat>(d); hb != nullptr && hb->command_timeout) {
      timeout_bit_seen = true;
      ready_while_timed_out = hb->ready;  // it would accept a fresh command
    }
  }
  EXPECT_TRUE(timeout_bit_seen);
  EXPECT_TRUE(ready_while_timed_out);
  EXPECT_EQ(base.counters().command_timeouts, 1U);
  EXPECT_TRUE(base.command_timed_out());
  // A fresh command moves it again.
  planner.command(base, at_ms(410), kCmd);
  EXPECT_FALSE(is_zero(base.applied_command(at_ms(411))));
  EXPECT_FALSE(base.command_timed_out());
}

TEST(BaseFirmwareSimCommand, PlannerHeartbeatLossStopsTheBaseAndRaisesAFault) {
  BaseFirmwareSim base({}, Time{});
  FakePlanner planner;
  planner.both(base, at_ms(0), kCmd);
  int fault_reported_ms = -1;
  bool heartbeat_says_not_ready = false;
  // Commands keep coming every 20 ms, the planner heartbeat does not.
  for (int ms = 0; ms <= 600; ms += 20) {
    planner.command(base, at_ms(ms), kCmd);
    const auto d = poll_decoded(base, at_ms(ms), truth_at(0, 0, 0, 0));
    if (const auto* f = find_msg<fw::FaultReport>(d); f != nullptr && fault_reported_ms < 0) {
      fault_reported_ms = ms;
      EXPECT_EQ(f->code, kPlannerHeartbeatLostFault);
      EXPECT_EQ(f->subsystem, kPlannerLinkSubsystem);
      EXPECT_EQ(f->severity, fw::FaultSeverity::kError);
      EXPECT_TRUE(f->active);
      EXPECT_EQ(f->active_count, 1);
    }
    if (const auto* hb = find_msg<fw::BaseHeartbeat>(d); hb != nullptr && ms > 300) {
      heartbeat_says_not_ready = !hb->ready && hb->fault_present;
    }
    EXPECT_EQ(is_zero(base.applied_command(at_ms(ms))), ms > 300) << ms;
  }
  EXPECT_EQ(fault_reported_ms, 320);  // the first poll after the 300 ms timeout
  EXPECT_TRUE(heartbeat_says_not_ready);
  EXPECT_TRUE(base.planner_heartbeat_lost());
  EXPECT_EQ(base.counters().planner_heartbeat_losses, 1U);
  EXPECT_EQ(base.active_fault_count(), 1U);
  // The next heartbeat clears the fault, and the clear is reported at once.
  planner.both(base, at_ms(620), kCmd);
  const auto d = poll_decoded(base, at_ms(620), truth_at(0, 0, 0, 0));
  const auto* f = find_msg<fw::FaultReport>(d);
  ASSERT_NE(f, nullptr);
  EXPECT_FALSE(f->active);
  EXPECT_EQ(f->active_count, 0);
  EXPECT_FALSE(base.planner_heartbeat_lost());
  EXPECT_FALSE(is_zero(base.applied_command(at_ms(621))));
}

TEST(BaseFirmwareSimCommand, CommandsBeyondTheBasesLimitsAreScaledKeepingDirection) {
  BaseFirmwareSimOptions o;
  o.kind = fw::BaseKind::kAerial;
  o.max_horizontal_speed_mps = 0.5;
  o.max_vertical_speed_mps = 0.2;
  o.max_yaw_rate_radps = 0.3;
  BaseFirmwareSim base(o, Time{});
  FakePlanner planner;
  planner.both(base, at_ms(0), fw::VelocityCommand{0.8, -0.6, -0.5, -1.0});
  const VelocityCommand c = base.applied_command(at_ms(1));
  EXPECT_NEAR(c.vx_mps, 0.4, 1e-3);  // |(0.8, -0.6)| = 1.0 -> 0.5
  EXPECT_NEAR(c.vy_mps, -0.3, 1e-3);
  EXPECT_NEAR(c.vz_mps, -0.2, 1e-9);
  EXPECT_NEAR(c.yaw_rate_rps, -0.3, 1e-9);
  planner.command(base, at_ms(20), fw::VelocityCommand{0.3, 0.0, 0.1, 0.1});  // within limits
  EXPECT_NEAR(base.applied_command(at_ms(21)).vx_mps, 0.3, 2e-3);
  EXPECT_EQ(base.counters().commands_limited, 1U);
}

TEST(BaseFirmwareSimCommand, PlannerStopRequestStopsTheBase) {
  BaseFirmwareSim base({}, Time{});
  FakePlanner planner;
  planner.both(base, at_ms(0), kCmd);
  planner.hb.stop_request = true;
  planner.both(base, at_ms(20), kCmd);
  EXPECT_TRUE(is_zero(base.applied_command(at_ms(21))));
  EXPECT_EQ(base.counters().planner_stop_requests, 1U);
  planner.hb.stop_request = false;
  planner.both(base, at_ms(40), kCmd);
  EXPECT_FALSE(is_zero(base.applied_command(at_ms(41))));
}

// ---------------------------------------------------------------- e-stop
TEST(BaseFirmwareSimEStop, ScheduledEStopSendsFramesAtOnceStopsAndReleases) {
  BaseFirmwareSimOptions o;
  o.estops.push_back({core::from_ms(1000), core::from_ms(500), EStopSource::kButton});
  BaseFirmwareSim base(o, Time{});
  fw::BaseLink link(fw::FirmwareConfig{});
  FakePlanner planner;
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  int first_active_ms = -1;
  int first_inactive_after_ms = -1;
  for (int ms = 0; ms <= 2000; ms += 5) {
    const Time t = at_ms(ms);
    if (ms % 20 == 0) planner.command(base, t, kCmd);
    if (ms % 100 == 0) planner.heartbeat(base, t);
    const std::size_t n = base.poll(t, truth_at(0, 0, 0, 0), out);
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_EQ(link.on_frame(out[i]), fw::FrameVerdict::kAccepted);
      const fw::Decoded d = fw::decode(out[i]);
      if (const auto* e = std::get_if<fw::EStop>(&d.message)) {
        if (e->active && first_active_ms < 0) {
          first_active_ms = ms;
          EXPECT_TRUE(e->source_button);
        }
        if (!e->active && first_active_ms >= 0 && first_inactive_after_ms < 0) {
          first_inactive_after_ms = ms;
        }
      }
    }
    (void)link.update(t);
    const bool in_window = ms >= 1000 && ms < 1500;
    EXPECT_EQ(base.estop_active(), in_window) << ms;
    EXPECT_EQ(is_zero(base.applied_command(t)), in_window) << ms;
    if (ms == 1200) {
      EXPECT_TRUE(link.status().estop_latched);
      EXPECT_FALSE(link.status().ok());
    }
  }
  EXPECT_EQ(first_active_ms, 1000);  // on change, not on the 20 Hz grid only
  EXPECT_EQ(first_inactive_after_ms, 1500);
  EXPECT_EQ(base.counters().estop_activations, 1U);
  // Released: the planner side may reset its latch.
  EXPECT_EQ(link.reset_estop(at_ms(2000)), fw::EStopResetResult::kAccepted);
  EXPECT_TRUE(link.update(at_ms(2000)).ok());
}

TEST(BaseFirmwareSimEStop, OperatorEStopHoldsUntilReleasedAndMirrorsInHeartbeat) {
  BaseFirmwareSim base({}, Time{});
  FakePlanner planner;
  planner.both(base, at_ms(0), kCmd);
  (void)poll_decoded(base, at_ms(0), truth_at(0, 0, 0, 0));
  base.set_estop(at_ms(3), true);
  EXPECT_TRUE(base.estop_active());
  EXPECT_TRUE(is_zero(base.applied_command(at_ms(3))));
  const auto d = poll_decoded(base, at_ms(4), truth_at(0, 0, 0, 0));
  const auto* e = find_msg<fw::EStop>(d);
  ASSERT_NE(e, nullptr);
  EXPECT_TRUE(e->active);
  EXPECT_TRUE(e->source_remote);
  // Still held 100 ms later; the heartbeat mirrors it.
  planner.both(base, at_ms(100), kCmd);
  const auto d2 = poll_decoded(base, at_ms(100), truth_at(0, 0, 0, 0));
  const auto* hb = find_msg<fw::BaseHeartbeat>(d2);
  ASSERT_NE(hb, nullptr);
  EXPECT_TRUE(hb->estop_active);
  EXPECT_FALSE(hb->ready);
  EXPECT_FALSE(hb->motors_powered);
  base.set_estop(at_ms(110), false);
  EXPECT_FALSE(base.estop_active());
  EXPECT_FALSE(is_zero(base.applied_command(at_ms(110))));
}

TEST(BaseFirmwareSimEStop, HeldScheduledEStopIsReleasedByTheOperator) {
  BaseFirmwareSimOptions o;
  o.estops.push_back({core::from_ms(100), core::Duration::zero(), EStopSource::kBase});
  BaseFirmwareSim base(o, Time{});
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  (void)base.poll(at_ms(5000), truth_at(0, 0, 0, 0), out);
  EXPECT_TRUE(base.estop_active());
  base.set_estop(at_ms(5001), false);
  (void)base.poll(at_ms(5002), truth_at(0, 0, 0, 0), out);
  EXPECT_FALSE(base.estop_active());
}

// ---------------------------------------------------------------- faults
TEST(BaseFirmwareSimFault, ScheduledCriticalFaultSwitchesToFaultModeAndClears) {
  BaseFirmwareSimOptions o;
  o.faults.push_back({core::from_ms(200), core::from_ms(300), 0x0102, 4, fw::FaultSeverity::kCritical});
  o.faults.push_back({core::from_ms(100), core::Duration::zero(), 0x0007, 1, fw::FaultSeverity::kInfo});
  BaseFirmwareSim base(o, Time{});
  FakePlanner planner;
  for (int ms = 0; ms <= 800; ms += 10) {
    const Time t = at_ms(ms);
    if (ms % 20 == 0) planner.command(base, t, kCmd);
    if (ms % 100 == 0) planner.heartbeat(base, t);
    const auto d = poll_decoded(base, t, truth_at(0, 0, 0, 0));
    const auto* f = find_msg<fw::FaultReport>(d);
    if (ms == 100) {
      ASSERT_NE(f, nullptr);  // on change
      EXPECT_EQ(f->code, 0x0007);
      EXPECT_EQ(f->active_count, 1);
    }
    if (ms == 200) {
      ASSERT_NE(f, nullptr);
      EXPECT_EQ(f->code, 0x0102);  // the most severe one
      EXPECT_EQ(f->subsystem, 4);
      EXPECT_EQ(f->severity, fw::FaultSeverity::kCritical);
      EXPECT_EQ(f->active_count, 2);
    }
    if (ms == 500) {
      ASSERT_NE(f, nullptr);
      EXPECT_EQ(f->code, 0x0007);
      EXPECT_EQ(f->active_count, 1);
    }
    const bool critical = ms >= 200 && ms < 500;
    EXPECT_EQ(base.mode() == fw::BaseMode::kFault, critical) << ms;
    EXPECT_EQ(is_zero(base.applied_command(t)), critical) << ms;  // info does not stop
  }
  EXPECT_EQ(base.counters().faults_raised, 2U);
  EXPECT_EQ(base.active_fault_count(), 1U);
  EXPECT_TRUE(base.clear_fault(at_ms(900), 0x0007));
  EXPECT_FALSE(base.clear_fault(at_ms(900), 0x0007));
}

TEST(BaseFirmwareSimFault, ActiveFaultIsRepeatedAtOneHertz) {
  BaseFirmwareSim base({}, Time{});
  ASSERT_TRUE(base.inject_fault(at_ms(0), 42, fw::FaultSeverity::kWarning));
  int reports = 0;
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  for (int ms = 0; ms < 10000; ms += 10) {
    const std::size_t n = base.poll(at_ms(ms), truth_at(0, 0, 0, 0), out);
    for (std::size_t i = 0; i < n; ++i) reports += out[i].id == fw::can_id::kBaseFault ? 1 : 0;
  }
  EXPECT_NEAR(reports, 10, 1);
}

TEST(BaseFirmwareSimFault, FullFaultListIsCounted) {
  BaseFirmwareSim base({}, Time{});
  for (std::uint16_t c = 1; c <= BaseFirmwareSim::kMaxActiveFaults; ++c) {
    ASSERT_TRUE(base.inject_fault(at_ms(0), c, fw::FaultSeverity::kInfo));
  }
  EXPECT_FALSE(base.inject_fault(at_ms(0), 999, fw::FaultSeverity::kInfo));
  EXPECT_FALSE(base.inject_fault(at_ms(0), 0, fw::FaultSeverity::kInfo));  // 0 = no fault
  EXPECT_EQ(base.counters().faults_dropped, 1U);
}

// ---------------------------------------------------------------- modes
TEST(BaseFirmwareSimMode, IdleLeggedBaseStandsUpOnRequestAndWalksWhileMoving) {
  BaseFirmwareSimOptions o;
  o.initial_mode = BaseInitialMode::kIdle;
  BaseFirmwareSim base(o, Time{});
  FakePlanner planner;
  EXPECT_EQ(base.mode(), fw::BaseMode::kSitting);
  planner.both(base, at_ms(0), kCmd);
  EXPECT_TRUE(is_zero(base.applied_command(at_ms(1))));  // sitting: no motion
  base.on_frame(at_ms(10), planner.encoder.mode(fw::ModeRequest::kStand, at_ms(10)));
  base.on_frame(at_ms(110), planner.encoder.mode(fw::ModeRequest::kStand, at_ms(110)));  // repeat
  EXPECT_EQ(base.counters().mode_requests_accepted, 2U);
  planner.both(base, at_ms(500), kCmd);
  EXPECT_EQ(base.mode(), fw::BaseMode::kSitting);  // still standing up (1 s)
  EXPECT_TRUE(is_zero(base.applied_command(at_ms(500))));
  planner.both(base, at_ms(1010), kCmd);
  EXPECT_EQ(base.mode(), fw::BaseMode::kWalking);
  EXPECT_FALSE(is_zero(base.applied_command(at_ms(1011))));
  planner.both(base, at_ms(1030), fw::VelocityCommand{});
  EXPECT_EQ(base.mode(), fw::BaseMode::kStanding);
  base.on_frame(at_ms(1040), planner.encoder.mode(fw::ModeRequest::kSit, at_ms(1040)));
  EXPECT_EQ(base.mode(), fw::BaseMode::kSitting);
  // An aerial request is refused by a legged base.
  base.on_frame(at_ms(1050), planner.encoder.mode(fw::ModeRequest::kTakeOff, at_ms(1050)));
  EXPECT_EQ(base.counters().mode_requests_refused, 1U);
}

TEST(BaseFirmwareSimMode, IdleAerialBaseArmsTakesOffFliesAndLands) {
  BaseFirmwareSimOptions o;
  o.kind = fw::BaseKind::kAerial;
  o.initial_mode = BaseInitialMode::kIdle;
  o.mode_transition = core::from_ms(200);
  BaseFirmwareSim base(o, Time{});
  FakePlanner planner;
  auto request = [&](int ms, fw::ModeRequest r) {
    base.on_frame(at_ms(ms), planner.encoder.mode(r, at_ms(ms)));
  };
  EXPECT_EQ(base.mode(), fw::BaseMode::kDisarmed);
  request(0, fw::ModeRequest::kTakeOff);  // not armed: refused
  EXPECT_EQ(base.counters().mode_requests_refused, 1U);
  request(10, fw::ModeRequest::kArm);
  EXPECT_EQ(base.mode(), fw::BaseMode::kArmed);
  request(20, fw::ModeRequest::kTakeOff);
  EXPECT_EQ(base.mode(), fw::BaseMode::kTakingOff);
  planner.both(base, at_ms(100), kCmd);
  EXPECT_TRUE(is_zero(base.applied_command(at_ms(100))));
  planner.both(base, at_ms(230), kCmd);
  EXPECT_EQ(base.mode(), fw::BaseMode::kFlying);
  EXPECT_FALSE(is_zero(base.applied_command(at_ms(230))));
  request(240, fw::ModeRequest::kLand);
  EXPECT_EQ(base.mode(), fw::BaseMode::kLanding);
  planner.both(base, at_ms(450), kCmd);
  EXPECT_EQ(base.mode(), fw::BaseMode::kArmed);
  EXPECT_TRUE(is_zero(base.applied_command(at_ms(450))));
  request(460, fw::ModeRequest::kDisarm);
  EXPECT_EQ(base.mode(), fw::BaseMode::kDisarmed);
  request(470, fw::ModeRequest::kWalk);  // legged request: refused
  EXPECT_EQ(base.counters().mode_requests_refused, 2U);
}

// ---------------------------------------------------------------- bad frames
TEST(BaseFirmwareSimFrames, MalformedFramesAreRejectedCountedAndHaveNoEffect) {
  BaseFirmwareSim base({}, Time{});
  FakePlanner planner;
  planner.heartbeat(base, at_ms(0));
  fw::CanFrame good = planner.encoder.velocity(kCmd, at_ms(1));

  fw::CanFrame bad_crc = good;
  bad_crc.data[0] ^= 0x01;
  EXPECT_FALSE(base.on_frame(at_ms(1), bad_crc));
  fw::CanFrame unknown = good;
  unknown.id = 0x555;
  EXPECT_FALSE(base.on_frame(at_ms(1), unknown));
  fw::CanFrame extended = good;
  extended.flags = fw::can_flag::kExtended;
  EXPECT_FALSE(base.on_frame(at_ms(1), extended));
  fw::CanFrame short_dlc = good;
  short_dlc.dlc = 4;
  EXPECT_FALSE(base.on_frame(at_ms(1), short_dlc));
  // A base -> planner frame (our own traffic echoed).
  EXPECT_FALSE(base.on_frame(at_ms(1), fw::BaseFrameEncoder{}.estop(fw::EStop{}, at_ms(1))));
  // An undefined mode request value with a valid CRC.
  fw::CanFrame bad_mode = planner.encoder.mode(fw::ModeRequest::kStand, at_ms(1));
  fw::set_raw_bits(bad_mode.data, 0, 8, 200);
  fw::seal_frame(bad_mode, fw::frame_counter(bad_mode));
  EXPECT_FALSE(base.on_frame(at_ms(1), bad_mode));
  EXPECT_TRUE(is_zero(base.applied_command(at_ms(2))));  // nothing was applied

  EXPECT_TRUE(base.on_frame(at_ms(2), good));
  EXPECT_FALSE(base.on_frame(at_ms(3), good));  // repeated counter
  // A counter far ahead (stale / out of order).
  fw::CanFrame jump = planner.encoder.velocity(fw::VelocityCommand{}, at_ms(4));
  for (int i = 0; i < 5; ++i) jump = planner.encoder.velocity(fw::VelocityCommand{}, at_ms(4));
  EXPECT_FALSE(base.on_frame(at_ms(4), jump));
  EXPECT_FALSE(is_zero(base.applied_command(at_ms(5))));  // still the good command

  const auto& c = base.counters();
  EXPECT_EQ(c.bad_crc, 1U);
  EXPECT_EQ(c.unknown_id, 1U);
  EXPECT_EQ(c.not_data_frame, 1U);
  EXPECT_EQ(c.bad_dlc, 1U);
  EXPECT_EQ(c.wrong_direction, 1U);
  EXPECT_EQ(c.bad_value, 1U);
  EXPECT_EQ(c.repeated_counter, 1U);
  EXPECT_EQ(c.stale_counter, 1U);
  EXPECT_EQ(c.rejected(), 8U);
  EXPECT_EQ(c.frames_accepted, 2U);  // heartbeat and the good command
  EXPECT_EQ(c.frames_in, 10U);
}

TEST(BaseFirmwareSimFrames, LostFramesWithinTheJumpAreAcceptedAndCounted) {
  BaseFirmwareSim base({}, Time{});
  FakePlanner planner;
  EXPECT_TRUE(base.on_frame(at_ms(0), planner.encoder.velocity(kCmd, at_ms(0))));
  (void)planner.encoder.velocity(kCmd, at_ms(20));  // lost on the wire
  EXPECT_TRUE(base.on_frame(at_ms(40), planner.encoder.velocity(kCmd, at_ms(40))));
  EXPECT_EQ(base.counters().lost_by_counter, 1U);
  // After a silence longer than the heartbeat timeout the counter is re-learned.
  for (int i = 0; i < 6; ++i) (void)planner.encoder.velocity(kCmd, at_ms(50));
  EXPECT_TRUE(base.on_frame(at_ms(1000), planner.encoder.velocity(kCmd, at_ms(1000))));
  EXPECT_EQ(base.counters().counter_resyncs, 1U);
}

// ---------------------------------------------------------------- drift
std::vector<std::array<double, 4>> reported_track(const BaseFirmwareSimOptions& o) {
  BaseFirmwareSim base(o, Time{});
  std::vector<std::array<double, 4>> track;
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  for (int k = 0; k <= 500; ++k) {
    const RobotState truth = truth_at(2.0 + 0.01 * k, 1.0, 0.5, 0.0);
    const std::size_t n = base.poll(at_ms(20 * k), truth, out);
    std::array<double, 4> row{};
    for (std::size_t i = 0; i < n; ++i) {
      const fw::Decoded d = fw::decode(out[i]);
      if (const auto* xy = std::get_if<fw::StatePoseXy>(&d.message)) {
        row[0] = xy->x_m;
        row[1] = xy->y_m;
      } else if (const auto* zy = std::get_if<fw::StatePoseZYaw>(&d.message)) {
        row[2] = zy->z_m;
        row[3] = zy->yaw_rad;
      }
    }
    track.push_back(row);
  }
  return track;
}

TEST(BaseFirmwareSimDrift, NoDriftByDefaultReportsTheTruth) {
  const auto track = reported_track({});
  ASSERT_EQ(track.size(), 501U);
  EXPECT_NEAR(track.back()[0], 7.0, 1e-3);
  EXPECT_NEAR(track.back()[1], 1.0, 1e-3);
  EXPECT_NEAR(track.back()[2], 0.5, 1e-3);
  EXPECT_NEAR(track.back()[3], 0.0, 1e-4);
}

TEST(BaseFirmwareSimDrift, RandomWalkIsDeterministicForASeedAndDiffersAcrossSeeds) {
  BaseFirmwareSimOptions o;
  o.drift_xy_sigma_m_per_sqrt_s = 0.05;
  o.drift_z_sigma_m_per_sqrt_s = 0.01;
  o.drift_seed = 7;
  const auto a = reported_track(o);
  const auto b = reported_track(o);
  o.drift_seed = 8;
  const auto c = reported_track(o);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // 10 s at 0.05 m/sqrt(s): about 0.16 m per axis; clearly off the truth,
  // not absurdly so.
  const double ex = a.back()[0] - 7.0;
  const double ey = a.back()[1] - 1.0;
  const double e = std::hypot(ex, ey);
  EXPECT_GT(e, 0.005);
  EXPECT_LT(e, 1.5);
  BaseFirmwareSim base(o, Time{});
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  (void)base.poll(at_ms(0), truth_at(0, 0, 0, 0), out);
  (void)base.poll(at_ms(1000), truth_at(0, 0, 0, 0), out);
  EXPECT_NE(base.drift().dx_m, 0.0);
}

TEST(BaseFirmwareSimDrift, YawDriftRotatesHeadingAndTrackAboutTheStart) {
  BaseFirmwareSimOptions o;
  o.yaw_drift_rate_radps = 0.01;
  const auto track = reported_track(o);
  // After 10 s: heading off by 0.1 rad; the 5 m travelled along x from
  // (2, 1) appear rotated by 0.1 rad about (2, 1).
  EXPECT_NEAR(track.back()[3], 0.1, 2e-4);
  EXPECT_NEAR(track.back()[0], 2.0 + 5.0 * std::cos(0.1), 2e-3);
  EXPECT_NEAR(track.back()[1], 1.0 + 5.0 * std::sin(0.1), 2e-3);
  EXPECT_NEAR(track.front()[0], 2.0, 1e-3);  // no jump at the start
}

// ---------------------------------------------------------------- outages, lossy bus
/// Runs `base` for `ms_total` with a live planner (command 50 Hz, heartbeat
/// 10 Hz), feeds its frames to `link` and calls `check(ms, status)` every 10 ms.
template <class Check>
void run_with_link(BaseFirmwareSim& base, fw::BaseLink& link, int ms_total, Check check) {
  FakePlanner planner;
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  for (int ms = 0; ms <= ms_total; ms += 10) {
    const Time t = at_ms(ms);
    if (ms % 20 == 0) planner.command(base, t, kCmd);
    if (ms % 100 == 0) planner.heartbeat(base, t);
    const std::size_t n = base.poll(t, truth_at(1, 2, 0, 0), out);
    for (std::size_t i = 0; i < n; ++i) (void)link.on_frame(out[i]);
    check(ms, link.update(t));
  }
}

TEST(BaseFirmwareSimOutage, StateOutageMakesThePlannersStateStaleWhileTheLinkStaysUp) {
  BaseFirmwareSimOptions o;
  o.outages.push_back({core::from_ms(500), core::from_ms(400), OutageKind::kState});
  BaseFirmwareSim base(o, Time{});
  fw::BaseLink link(fw::FirmwareConfig{});
  int stale = 0;
  run_with_link(base, link, 1500, [&](int ms, const fw::LinkStatus& st) {
    EXPECT_TRUE(st.link_up) << ms;
    if (ms >= 620 && ms < 900) {  // 100 ms state timeout
      EXPECT_FALSE(st.state_fresh) << ms;
    }
    if (ms < 500 || ms >= 920) {
      EXPECT_TRUE(st.state_fresh) << ms;
    }
    stale += st.state_fresh ? 0 : 1;
  });
  EXPECT_GT(stale, 25);
  EXPECT_EQ(base.counters().frames_suppressed, 20U * fw::StateFrames::kCount);  // 20 samples
  // Not produced at all: the planner sees no counter gap.
  EXPECT_EQ(link.counters().of(fw::MessageKind::kBaseStatePoseXy).lost_by_counter, 0U);
}

TEST(BaseFirmwareSimOutage, PoseInvalidOutageReportsInvalidPose) {
  BaseFirmwareSimOptions o;
  o.outages.push_back({core::from_ms(200), core::from_ms(200), OutageKind::kPoseInvalid});
  BaseFirmwareSim base(o, Time{});
  fw::BaseLink link(fw::FirmwareConfig{});
  run_with_link(base, link, 600, [&](int ms, const fw::LinkStatus& st) {
    EXPECT_TRUE(st.state_fresh) << ms;
    // Samples go out every 20 ms; check clear of the window's edges.
    if (ms >= 250 && ms <= 390) {
      EXPECT_FALSE(link.latest_state().pose_valid) << ms;
    }
    if (ms <= 190 || ms >= 450) {
      EXPECT_TRUE(link.latest_state().pose_valid) << ms;
    }
  });
}

TEST(BaseFirmwareSimOutage, SilentBaseLosesTheLinkAndTheLinkComesBack) {
  BaseFirmwareSimOptions o;
  o.outages.push_back({core::from_ms(1000), core::from_ms(1000), OutageKind::kAll});
  BaseFirmwareSim base(o, Time{});
  fw::BaseLink link(fw::FirmwareConfig{});
  bool lost = false;
  run_with_link(base, link, 3000, [&](int ms, const fw::LinkStatus& st) {
    if (ms >= 1400 && ms < 2000) {
      EXPECT_FALSE(st.link_up) << ms;
    }
    if (ms < 1000 || ms >= 2150) {
      EXPECT_TRUE(st.ok()) << ms;
    }
    lost = lost || !st.link_up;
  });
  EXPECT_TRUE(lost);
  EXPECT_EQ(link.counters().link_lost, 1U);
}

TEST(BaseFirmwareSimOutage, EStopChangeDuringAnEStopOutageIsSentWhenItEnds) {
  BaseFirmwareSimOptions o;
  o.outages.push_back({core::from_ms(100), core::from_ms(200), OutageKind::kEStop});
  BaseFirmwareSim base(o, Time{});
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  int estop_frames_in_outage = 0;
  for (int ms = 0; ms < 300; ms += 5) {
    if (ms == 150) base.set_estop(at_ms(ms), true);
    const std::size_t n = base.poll(at_ms(ms), truth_at(0, 0, 0, 0), out);
    for (std::size_t i = 0; i < n; ++i) {
      if (out[i].id == fw::can_id::kBaseEStop && ms >= 100) ++estop_frames_in_outage;
    }
  }
  EXPECT_EQ(estop_frames_in_outage, 0);
  EXPECT_GT(base.counters().frames_suppressed, 0U);
  const auto d = poll_decoded(base, at_ms(300), truth_at(0, 0, 0, 0));
  const auto* e = find_msg<fw::EStop>(d);
  ASSERT_NE(e, nullptr);
  EXPECT_TRUE(e->active);
}

TEST(BaseFirmwareSimOutage, LossyBusIsSeenByThePlannerAsLostAndBadCrcFrames) {
  BaseFirmwareSimOptions o;
  o.tx_drop_probability = 0.05;
  o.tx_corrupt_probability = 0.05;
  o.link_error_seed = 11;
  BaseFirmwareSim base(o, Time{});
  fw::BaseLink link(fw::FirmwareConfig{});
  run_with_link(base, link, 10000, [](int, const fw::LinkStatus&) {});
  const auto& c = base.counters();
  EXPECT_GT(c.frames_lost_injected, 20U);
  EXPECT_GT(c.frames_corrupted_injected, 20U);
  std::uint64_t bad_crc = 0;
  for (const auto& k : link.counters().kind) bad_crc += k.bad_crc;
  // CRC-8 catches every single-bit error.
  EXPECT_EQ(bad_crc, c.frames_corrupted_injected);
  // Same seed, same errors.
  BaseFirmwareSim again(o, Time{});
  fw::BaseLink link2(fw::FirmwareConfig{});
  run_with_link(again, link2, 10000, [](int, const fw::LinkStatus&) {});
  EXPECT_EQ(again.counters().frames_lost_injected, c.frames_lost_injected);
  EXPECT_EQ(again.counters().frames_corrupted_injected, c.frames_corrupted_injected);
}

// ---------------------------------------------------------------- options
TEST(BaseFirmwareSimOptions, ReadsEveryKeyFromYaml) {
  const std::string yaml = R"(
base_kind: aerial
initial_mode: idle
state_period_ms: 10
heartbeat_period_ms: 50
estop_period_ms: 25
fault_period_ms: 500
battery_period_ms: 2000
command_timeout_ms: 150
planner_heartbeat_timeout_ms: 250
mode_transition_ms: 3000
max_counter_jump: 2
limits: {horizontal_speed_mps: 1.6, vertical_speed_mps: 1.0, yaw_rate_radps: 1.5}
drift: {xy_sigma_m_per_sqrt_s: 0.02, z_sigma_m_per_sqrt_s: 0.001, yaw_rate_radps: 0.0005, seed: 99}
battery: {full_v: 25.2, empty_v: 19.8, initial_pct: 80, drain_pct_per_min: 1.5, current_a: 20, temperature_c: 35, low_pct: 20}
estops:
  - {at_s: 30, duration_s: 5, source: button}
faults:
  - {at_s: 60, duration_s: 10, code: 258, subsystem: 4, severity: critical}
outages:
  - {at_s: 90, duration_s: 2, what: state}
link_errors: {drop_probability: 0.01, corrupt_probability: 0.02, seed: 5}
)";
  BaseFirmwareSimOptions o;
  core::config::load_string(yaml, "base.yaml", [&](core::config::Node& n) { read_config(n, o); });
  EXPECT_EQ(o.kind, fw::BaseKind::kAerial);
  EXPECT_EQ(o.initial_mode, BaseInitialMode::kIdle);
  EXPECT_EQ(o.state_period, core::from_ms(10));
  EXPECT_EQ(o.heartbeat_period, core::from_ms(50));
  EXPECT_EQ(o.estop_period, core::from_ms(25));
  EXPECT_EQ(o.fault_period, core::from_ms(500));
  EXPECT_EQ(o.battery_period, core::from_ms(2000));
  EXPECT_EQ(o.command_timeout, core::from_ms(150));
  EXPECT_EQ(o.planner_heartbeat_timeout, core::from_ms(250));
  EXPECT_EQ(o.mode_transition, core::from_ms(3000));
  EXPECT_EQ(o.max_counter_jump, 2);
  EXPECT_DOUBLE_EQ(o.max_horizontal_speed_mps, 1.6);
  EXPECT_DOUBLE_EQ(o.max_vertical_speed_mps, 1.0);
  EXPECT_DOUBLE_EQ(o.max_yaw_rate_radps, 1.5);
  EXPECT_DOUBLE_EQ(o.drift_xy_sigma_m_per_sqrt_s, 0.02);
  EXPECT_DOUBLE_EQ(o.drift_z_sigma_m_per_sqrt_s, 0.001);
  EXPECT_DOUBLE_EQ(o.yaw_drift_rate_radps, 0.0005);
  EXPECT_EQ(o.drift_seed, 99U);
  EXPECT_DOUBLE_EQ(o.battery_full_v, 25.2);
  EXPECT_DOUBLE_EQ(o.battery_empty_v, 19.8);
  EXPECT_DOUBLE_EQ(o.battery_initial_pct, 80.0);
  EXPECT_DOUBLE_EQ(o.battery_drain_pct_per_min, 1.5);
  EXPECT_DOUBLE_EQ(o.battery_current_a, 20.0);
  EXPECT_DOUBLE_EQ(o.battery_temperature_c, 35.0);
  EXPECT_DOUBLE_EQ(o.low_battery_pct, 20.0);
  ASSERT_EQ(o.estops.size(), 1U);
  EXPECT_EQ(o.estops[0].at, core::from_seconds(30));
  EXPECT_EQ(o.estops[0].duration, core::from_seconds(5));
  EXPECT_EQ(o.estops[0].source, EStopSource::kButton);
  ASSERT_EQ(o.faults.size(), 1U);
  EXPECT_EQ(o.faults[0].code, 258);
  EXPECT_EQ(o.faults[0].subsystem, 4);
  EXPECT_EQ(o.faults[0].severity, fw::FaultSeverity::kCritical);
  ASSERT_EQ(o.outages.size(), 1U);
  EXPECT_EQ(o.outages[0].at, core::from_seconds(90));
  EXPECT_EQ(o.outages[0].duration, core::from_seconds(2));
  EXPECT_EQ(o.outages[0].kind, OutageKind::kState);
  EXPECT_DOUBLE_EQ(o.tx_drop_probability, 0.01);
  EXPECT_DOUBLE_EQ(o.tx_corrupt_probability, 0.02);
  EXPECT_EQ(o.link_error_seed, 5U);
  EXPECT_NO_THROW(BaseFirmwareSim(o, Time{}));
}

TEST(BaseFirmwareSimOptions, BadValuesAreReportedWithTheirKeys) {
  const std::string yaml = R"(
base_kind: wheeled
state_period_ms: 0
battery: {full_v: 20, empty_v: 30}
estops:
  - {duration_s: 1}
faults:
  - {at_s: 1, code: 0}
surprise: 1
)";
  BaseFirmwareSimOptions o;
  try {
    core::config::load_string(yaml, "bad.yaml", [&](core::config::Node& n) { read_config(n, o); });
    FAIL() << "expected ConfigError";
  } catch (const core::config::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("base_kind"), std::string::npos) << what;
    EXPECT_NE(what.find("state_period_ms"), std::string::npos) << what;
    EXPECT_NE(what.find("empty_v"), std::string::npos) << what;
    EXPECT_NE(what.find("at_s"), std::string::npos) << what;
    EXPECT_NE(what.find("code"), std::string::npos) << what;
    EXPECT_NE(what.find("surprise"), std::string::npos) << what;
  }
}

TEST(BaseFirmwareSimOptions, ConstructorRejectsInconsistentOptions) {
  BaseFirmwareSimOptions o;
  o.kind = fw::BaseKind::kUnknown;
  EXPECT_THROW(BaseFirmwareSim(o, Time{}), std::invalid_argument);
  o = {};
  o.command_timeout = core::Duration::zero();
  EXPECT_THROW(BaseFirmwareSim(o, Time{}), std::invalid_argument);
  o = {};
  o.faults.push_back({core::from_ms(1), {}, 0, 0, fw::FaultSeverity::kError});
  EXPECT_THROW(BaseFirmwareSim(o, Time{}), std::invalid_argument);
  o = {};
  o.drift_xy_sigma_m_per_sqrt_s = -1.0;
  EXPECT_THROW(BaseFirmwareSim(o, Time{}), std::invalid_argument);
}

TEST(BaseFirmwareSimOptions, TunnelOptionsDefaultToTheBaseSideOfTheSimConfig) {
  BaseTunnelOptions t;
  EXPECT_EQ(t.bind_port, 47801);
  EXPECT_EQ(t.peer_port, 47800);
  core::config::load_string(
      "{bind_host: 127.0.0.2, bind_port: 0, peer_host: 127.0.0.3, peer_port: 5000}", "t.yaml",
      [&](core::config::Node& n) { read_config(n, t); });
  EXPECT_EQ(t.bind_host, "127.0.0.2");
  EXPECT_EQ(t.bind_port, 0);
  EXPECT_EQ(t.peer_host, "127.0.0.3");
  EXPECT_EQ(t.peer_port, 5000);
}

// ---------------------------------------------------------------- battery
TEST(BaseFirmwareSimBattery, ChargeDrainsAndLowBatteryIsFlagged) {
  BaseFirmwareSimOptions o;
  o.battery_initial_pct = 20.0;
  o.battery_drain_pct_per_min = 6.0;  // 0.1 %/s
  BaseFirmwareSim base(o, Time{});
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  fw::Battery last{};
  bool low = false;
  for (int ms = 0; ms <= 60000; ms += 100) {
    const std::size_t n = base.poll(at_ms(ms), truth_at(0, 0, 0, 0), out);
    for (std::size_t i = 0; i < n; ++i) {
      const fw::Decoded d = fw::decode(out[i]);
      if (const auto* b = std::get_if<fw::Battery>(&d.message)) last = *b;
      if (const auto* hb = std::get_if<fw::BaseHeartbeat>(&d.message)) low = hb->low_battery;
    }
  }
  EXPECT_NEAR(last.charge_pct, 14.0, 0.5);
  EXPECT_NEAR(last.voltage_v, 42.0 + 8.4 * 0.14, 0.05);
  EXPECT_TRUE(low);
}

// ---------------------------------------------------------------- node
TEST(BaseFirmwareNodeBus, StepReceivesAppliesAndSendsOverTheInProcessBus) {
  fw::InProcessCanBus bus;
  BaseFirmwareNode node({}, Time{}, bus.b());
  EXPECT_EQ(node.udp_tunnel(), nullptr);
  fw::BaseLink link(fw::FirmwareConfig{});
  fw::CommandEncoder enc;
  std::array<fw::CanFrame, 32> rx{};
  for (int k = 0; k < 50; ++k) {
    const Time t = at_ms(20 * k);
    ASSERT_EQ(bus.a().send(enc.velocity(kCmd, t)), fw::TxStatus::kOk);
    if (k % 5 == 0) {
      ASSERT_EQ(bus.a().send(enc.heartbeat({fw::PlannerState::kRunning, false, 0}, t)),
                fw::TxStatus::kOk);
    }
    const BaseStepResult r = node.step(t, truth_at(0.01 * k, 0, 0, 0));
    EXPECT_GE(r.accepted, 1U);
    EXPECT_EQ(r.send_failures, 0U);
    const fw::RxResult got = bus.a().receive(rx, core::Duration::zero());
    for (std::size_t i = 0; i < got.count; ++i) {
      EXPECT_EQ(link.on_frame(rx[i]), fw::FrameVerdict::kAccepted);
    }
    (void)link.update(t);
  }
  EXPECT_TRUE(link.status().ok());
  EXPECT_NEAR(link.latest_state().x_m, 0.49, 1e-3);
  EXPECT_NEAR(node.applied_command(at_ms(980)).vx_mps, 0.8, 2e-3);
  EXPECT_EQ(node.counters().frames_received, 60U);
  EXPECT_EQ(node.sim().counters().rejected(), 0U);
}

TEST(BaseFirmwareNodeBus, NullTransportIsRejected) {
  EXPECT_THROW(BaseFirmwareNode({}, Time{}, std::unique_ptr<fw::CanTransport>{}),
               std::invalid_argument);
}

#ifdef STAGE_SIM_HAVE_ALLOC_GUARD
TEST(BaseFirmwareSimNoAllocation, OnFramePollAndStepAllocateNothing) {
  BaseFirmwareSimOptions o;
  o.drift_xy_sigma_m_per_sqrt_s = 0.01;
  o.yaw_drift_rate_radps = 0.001;
  o.estops.push_back({core::from_ms(300), core::from_ms(200), EStopSource::kRemote});
  o.faults.push_back({core::from_ms(400), core::from_ms(200), 9, 1, fw::FaultSeverity::kCritical});
  o.outages.push_back({core::from_ms(700), core::from_ms(100), OutageKind::kAll});
  o.tx_drop_probability = 0.1;
  o.tx_corrupt_probability = 0.1;
  fw::InProcessCanBus bus;
  BaseFirmwareNode node(o, Time{}, bus.b());
  BaseFirmwareSim core_sim(o, Time{});
  fw::CommandEncoder enc;
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> out{};
  std::array<fw::CanFrame, 32> rx{};
  std::size_t sent = 0;
  core::AllocationGuard guard;
  for (int k = 0; k < 100; ++k) {
    const Time t = at_ms(10 * k);
    const fw::CanFrame cmd = enc.velocity(kCmd, t);
    (void)bus.a().send(cmd);
    (void)core_sim.on_frame(t, cmd);
    (void)core_sim.poll(t, truth_at(0, 0, 0, 0), out);
    (void)core_sim.applied_command(t);
    if (k == 20) core_sim.set_estop(t, true);
    if (k == 30) core_sim.set_estop(t, false);
    if (k == 40) (void)core_sim.inject_fault(t, 77, fw::FaultSeverity::kWarning);
    if (k == 50) (void)core_sim.clear_fault(t, 77);
    sent += node.step(t, truth_at(0.01 * k, 0, 0, 0)).sent;
    (void)bus.a().receive(rx, core::Duration::zero());
  }
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_GT(sent, 100U);
}
#endif

}  // namespace
}  // namespace stage::sim
