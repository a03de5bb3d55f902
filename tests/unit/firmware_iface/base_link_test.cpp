// BaseLink supervision (docs/firmware_protocol.md sections 4-5) and the fw_rx
// loop over the in-process bus, with time passed in: heartbeat timeout, e-stop
// latch and reset, state assembly, counter checks, per-kind reject counters,
// no allocation in the loop.
#include <gtest/gtest.h>

#include <atomic>
#include <random>
#include <thread>

#include "stage/fw/base_link.hpp"
#include "stage/fw/command_encoder.hpp"
#include "stage/fw/fw_rx.hpp"
#include "stage/fw/in_process_bus.hpp"

#ifdef STAGE_FW_HAVE_ALLOC_GUARD
#include "stage/core/alloc_guard.hpp"
#endif

namespace stage::fw {
namespace {

using core::from_ms;
using core::Time;

Time at_ms(double ms) { return core::time_from_ns(static_cast<std::int64_t>(ms * 1e6)); }

template <class F>
F stamped(F f, Time t) {
  f.timestamp = t;
  return f;
}

BaseHeartbeat ready_heartbeat() {
  BaseHeartbeat hb{};
  hb.mode = BaseMode::kStanding;
  hb.kind = BaseKind::kLegged;
  hb.ready = true;
  hb.motors_powered = true;
  return hb;
}

class BaseLinkTest : public ::testing::Test {
 protected:
  FirmwareConfig config_{};
  BaseLink link_{config_};
  BaseFrameEncoder base_;

  FrameVerdict heartbeat(double t_ms, BaseHeartbeat hb = ready_heartbeat()) {
    return link_.on_frame(base_.heartbeat(hb, at_ms(t_ms)));
  }
  FrameVerdict estop(double t_ms, bool active) {
    return link_.on_frame(base_.estop(EStop{active, active, false, false}, at_ms(t_ms)));
  }
  void state(double t_ms, double x_m, double spread_ms = 0.0) {
    const StateFrames s = base_.state(StatePoseXy{x_m, -2.0, true}, StatePoseZYaw{0.5, 1.0},
                                      StateVel{0.3, 0.0, 0.0, 0.1}, StateAttitude{0.05, -0.2},
                                      at_ms(t_ms));
    EXPECT_EQ(link_.on_frame(s.pose_xy), FrameVerdict::kAccepted);
    EXPECT_EQ(link_.on_frame(s.pose_zyaw), FrameVerdict::kAccepted);
    EXPECT_EQ(link_.on_frame(s.vel), FrameVerdict::kAccepted);
    EXPECT_EQ(link_.on_frame(stamped(s.attitude, at_ms(t_ms + spread_ms))),
              FrameVerdict::kAccepted);
  }
  /// A healthy link at t_ms: heartbeat, inactive e-stop, state.
  void healthy(double t_ms) {
    EXPECT_EQ(heartbeat(t_ms), FrameVerdict::kAccepted);
    EXPECT_EQ(estop(t_ms, false), FrameVerdict::kAccepted);
    state(t_ms, 1.0);
  }
};

TEST_F(BaseLinkTest, LinkIsDownUntilTheFirstHeartbeat) {
  const LinkStatus& s = link_.update(at_ms(0));
  EXPECT_FALSE(s.link_up);
  EXPECT_FALSE(s.ok());
  healthy(1);
  EXPECT_TRUE(link_.update(at_ms(2)).ok());
}

TEST_F(BaseLinkTest, HeartbeatTimeoutMeansLinkLost) {
  healthy(0);
  for (int i = 1; i <= 5; ++i) {
    heartbeat(100.0 * i);
    EXPECT_EQ(estop(100.0 * i, false), FrameVerdict::kAccepted);
    state(100.0 * i, 1.0);
    EXPECT_TRUE(link_.update(at_ms(100.0 * i + 1)).link_up);
  }
  // Last heartbeat at 500 ms; timeout 300 ms.
  EXPECT_TRUE(link_.update(at_ms(800)).link_up);
  const LinkStatus& lost = link_.update(at_ms(800.001));
  EXPECT_FALSE(lost.link_up);
  EXPECT_FALSE(lost.base_ready);
  EXPECT_FALSE(lost.ok());
  EXPECT_EQ(lost.link_lost_count, 1u);
  EXPECT_EQ(link_.counters().link_lost, 1u);
  // Counted once per transition.
  link_.update(at_ms(900));
  EXPECT_EQ(link_.counters().link_lost, 1u);
  // A heartbeat after the silence re-learns the counter and brings the link up.
  EXPECT_EQ(heartbeat(1000), FrameVerdict::kAccepted);
  EXPECT_TRUE(link_.update(at_ms(1000)).link_up);
}

TEST_F(BaseLinkTest, StaleStateStopsTheLinkBeingOk) {
  healthy(0);
  EXPECT_TRUE(link_.update(at_ms(100)).state_fresh);
  heartbeat(100);
  estop(100, false);
  const LinkStatus& s = link_.update(at_ms(100.5));
  EXPECT_FALSE(s.state_fresh);  // state from t = 0, timeout 100 ms
  EXPECT_TRUE(s.link_up);
  EXPECT_FALSE(s.ok());
}

TEST_F(BaseLinkTest, MissingEStopFramesStopTheLinkBeingOk) {
  healthy(0);
  heartbeat(150);
  state(150, 1.0);
  const LinkStatus& s = link_.update(at_ms(201));
  EXPECT_FALSE(s.estop_fresh);
  EXPECT_FALSE(s.ok());
}

TEST_F(BaseLinkTest, EStopLatchesUntilAnAcceptedReset) {
  healthy(0);
  EXPECT_EQ(estop(10, true), FrameVerdict::kAccepted);
  EXPECT_TRUE(link_.update(at_ms(10)).estop_latched);
  EXPECT_EQ(link_.counters().estop_latched, 1u);
  // Still active: refused.
  EXPECT_EQ(link_.reset_estop(at_ms(11)), EStopResetResult::kStillActive);
  // Released, but the latch holds without a reset.
  EXPECT_EQ(estop(20, false), FrameVerdict::kAccepted);
  const LinkStatus& held = link_.update(at_ms(20));
  EXPECT_FALSE(held.estop_active);
  EXPECT_TRUE(held.estop_latched);
  EXPECT_FALSE(held.ok());
  EXPECT_EQ(link_.reset_estop(at_ms(21)), EStopResetResult::kAccepted);
  EXPECT_FALSE(link_.update(at_ms(21)).estop_latched);
  EXPECT_EQ(link_.reset_estop(at_ms(22)), EStopResetResult::kNotLatched);
  EXPECT_EQ(link_.counters().estop_resets_accepted, 1u);
  EXPECT_EQ(link_.counters().estop_resets_refused, 1u);
}

TEST_F(BaseLinkTest, EStopResetNeedsAFreshInactiveFrame) {
  healthy(0);
  estop(10, true);
  estop(20, false);
  // 200 ms after the last BASE_ESTOP the e-stop state is unknown.
  EXPECT_EQ(link_.reset_estop(at_ms(221)), EStopResetResult::kNoFreshEStopFrame);
  EXPECT_TRUE(link_.update(at_ms(221)).estop_latched);
}

TEST_F(BaseLinkTest, HeartbeatEStopBitLatchesAndBlocksReset) {
  healthy(0);
  BaseHeartbeat hb = ready_heartbeat();
  hb.estop_active = true;
  heartbeat(10, hb);
  EXPECT_TRUE(link_.update(at_ms(10)).estop_latched);
  estop(11, false);
  EXPECT_EQ(link_.reset_estop(at_ms(12)), EStopResetResult::kStillActive);
  heartbeat(20);
  EXPECT_EQ(link_.reset_estop(at_ms(21)), EStopResetResult::kAccepted);
}

TEST_F(BaseLinkTest, EStopResetRequestedFromAnotherThreadRunsInUpdate) {
  healthy(0);
  estop(10, true);
  estop(20, false);
  std::thread other([this] { link_.request_estop_reset_from_any_thread(); });
  other.join();
  EXPECT_FALSE(link_.update(at_ms(21)).estop_latched);
  EXPECT_EQ(link_.counters().estop_resets_accepted, 1u);
}

// E-stop recovery (docs/firmware_protocol.md section 5): the base reports
// the link and the e-stop every 50 ms from `from_ms` to `to_ms`.
void feed(BaseLink& link, BaseFrameEncoder& base, double from_ms, double to_ms, bool estop_active) {
  for (double t = from_ms; t <= to_ms + 1e-9; t += 50.0) {
    BaseHeartbeat hb = ready_heartbeat();
    hb.estop_active = estop_active;
    (void)link.on_frame(base.heartbeat(hb, at_ms(t)));
    (void)link.on_frame(base.estop(EStop{estop_active, estop_active, false, false}, at_ms(t)));
    (void)link.update(at_ms(t));
  }
}

FirmwareConfig with_reset(EStopResetPolicy policy, double hold_ms) {
  FirmwareConfig c{};
  c.estop_reset = policy;
  c.estop_release_hold = stage::core::from_ms(hold_ms);
  return c;
}

TEST(BaseLinkEStopRecovery, OnReleaseTheLatchClearsOnceTheReleaseWasReportedForTheHold) {
  BaseLink link(with_reset(EStopResetPolicy::kOnRelease, 1000));
  BaseFrameEncoder base;
  feed(link, base, 0, 100, false);
  feed(link, base, 150, 400, true);
  EXPECT_TRUE(link.status().estop_latched);
  feed(link, base, 450, 1400, false);  // 950 ms of release: still held
  EXPECT_TRUE(link.status().estop_latched);
  EXPECT_FALSE(link.status().ok());
  feed(link, base, 1450, 1450, false);  // 1000 ms
  EXPECT_FALSE(link.status().estop_latched);
  EXPECT_EQ(link.counters().estop_auto_resets, 1u);
  EXPECT_EQ(link.counters().estop_resets_accepted, 1u);
}

TEST(BaseLinkEStopRecovery, APressDuringTheHoldStartsItAgain) {
  BaseLink link(with_reset(EStopResetPolicy::kOnRelease, 500));
  BaseFrameEncoder base;
  feed(link, base, 0, 100, true);
  feed(link, base, 150, 400, false);  // 250 ms released
  feed(link, base, 450, 450, true);   // pressed again
  feed(link, base, 500, 950, false);  // 450 ms since the second release
  EXPECT_TRUE(link.status().estop_latched);
  feed(link, base, 1000, 1000, false);  // 500 ms
  EXPECT_FALSE(link.status().estop_latched);
  EXPECT_EQ(link.counters().estop_latched, 1u);  // the second press found it still latched
}

TEST(BaseLinkEStopRecovery, ALostLinkDuringTheHoldStartsItAgain) {
  BaseLink link(with_reset(EStopResetPolicy::kOnRelease, 500));
  BaseFrameEncoder base;
  feed(link, base, 0, 100, true);
  feed(link, base, 150, 400, false);
  // 400 ms of silence: the link is down, the e-stop state not fresh.
  EXPECT_FALSE(link.update(at_ms(800)).link_up);
  feed(link, base, 850, 1300, false);  // 450 ms of release since the link came back
  EXPECT_TRUE(link.status().estop_latched);
  feed(link, base, 1350, 1350, false);
  EXPECT_FALSE(link.status().estop_latched);
}

TEST(BaseLinkEStopRecovery, WithTheOperatorPolicyOnlyAResetClearsTheLatch) {
  BaseLink link(with_reset(EStopResetPolicy::kOperator, 500));
  BaseFrameEncoder base;
  feed(link, base, 0, 100, true);
  feed(link, base, 150, 5000, false);  // released for ~5 s
  EXPECT_TRUE(link.status().estop_latched);
  EXPECT_EQ(link.counters().estop_auto_resets, 0u);
  link.request_estop_reset_from_any_thread();
  feed(link, base, 5050, 5050, false);
  EXPECT_FALSE(link.status().estop_latched);
  EXPECT_EQ(link.counters().estop_resets_accepted, 1u);
}

TEST(BaseLinkEStopRecovery, ConfigReadsThePolicyAndTheHold) {
  FirmwareConfig c{};
  stage::core::config::load_string("transport: udp_tunnel\nestop_reset: operator\nestop_release_hold_ms: 250\n",
                                   "firmware.yaml", [&](stage::core::config::Node& n) { read_config(n, c); });
  EXPECT_EQ(c.estop_reset, EStopResetPolicy::kOperator);
  EXPECT_EQ(c.estop_release_hold, stage::core::from_ms(250));
  EXPECT_EQ(FirmwareConfig{}.estop_reset, EStopResetPolicy::kOnRelease);
  FirmwareConfig d{};
  EXPECT_THROW(stage::core::config::load_string("transport: udp_tunnel\nestop_reset: whenever\n", "firmware.yaml",
                                                [&](stage::core::config::Node& n) { read_config(n, d); }),
               stage::core::config::ConfigError);
}

TEST_F(BaseLinkTest, AssemblesOneStateFromThreeFramesOfASample) {
  healthy(0);
  const RobotState& s = link_.latest_state();
  EXPECT_TRUE(s.valid);
  EXPECT_TRUE(s.pose_valid);
  EXPECT_NEAR(s.x_m, 1.0, 1e-9);
  EXPECT_NEAR(s.y_m, -2.0, 1e-9);
  EXPECT_NEAR(s.z_m, 0.5, 1e-9);
  EXPECT_NEAR(s.yaw_rad, 1.0, 1e-4);
  EXPECT_NEAR(s.roll_rad, 0.05, 1e-4);
  EXPECT_NEAR(s.pitch_rad, -0.2, 1e-4);
  EXPECT_NEAR(s.vx_mps, 0.3, 1e-9);
  EXPECT_NEAR(s.yaw_rate_radps, 0.1, 1e-9);
  EXPECT_EQ(s.stamp, at_ms(0));
  // The same value is readable from another thread through the box.
  RobotState seen{};
  std::uint64_t version = 0;
  std::thread reader([&] { ASSERT_TRUE(link_.state_box().read(seen, version)); });
  reader.join();
  EXPECT_EQ(version, 1u);
  EXPECT_NEAR(seen.x_m, 1.0, 1e-9);
  EXPECT_EQ(link_.counters().states_published, 1u);
}

TEST_F(BaseLinkTest, IncompleteSampleIsReplacedNotMixed) {
  healthy(0);
  // Sample 1: only pose XY arrives (x = 5), then sample 2 completely (x = 7).
  const StateFrames s1 = base_.state(StatePoseXy{5.0, 0, true}, StatePoseZYaw{9.0, 0}, StateVel{},
                                     StateAttitude{}, at_ms(20));
  EXPECT_EQ(link_.on_frame(s1.pose_xy), FrameVerdict::kAccepted);
  EXPECT_NEAR(link_.latest_state().x_m, 1.0, 1e-9);
  const StateFrames s2 = base_.state(StatePoseXy{7.0, 0, true}, StatePoseZYaw{3.0, 0}, StateVel{},
                                     StateAttitude{}, at_ms(40));
  EXPECT_EQ(link_.on_frame(s2.pose_zyaw), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.counters().states_incomplete, 1u);
  EXPECT_EQ(link_.on_frame(s2.pose_xy), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.on_frame(s2.vel), FrameVerdict::kAccepted);
  EXPECT_NEAR(link_.latest_state().x_m, 1.0, 1e-9);  // attitude still missing
  EXPECT_EQ(link_.on_frame(s2.attitude), FrameVerdict::kAccepted);
  EXPECT_NEAR(link_.latest_state().x_m, 7.0, 1e-9);
  EXPECT_NEAR(link_.latest_state().z_m, 3.0, 1e-9);
  EXPECT_EQ(link_.latest_state().sequence, frame_counter(s2.vel));
}

TEST_F(BaseLinkTest, SampleIsCompleteOnlyWithItsAttitudeFrame) {
  healthy(0);
  const StateFrames s = base_.state(StatePoseXy{2.0, 0, true}, StatePoseZYaw{0.0, 0.3}, StateVel{},
                                    StateAttitude{-0.1, 0.17453}, at_ms(20));
  // Any order: the attitude frame first, the sample completes with the last part.
  EXPECT_EQ(link_.on_frame(s.attitude), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.on_frame(s.vel), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.on_frame(s.pose_xy), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.counters().states_published, 1u);
  EXPECT_EQ(link_.on_frame(s.pose_zyaw), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.counters().states_published, 2u);
  EXPECT_NEAR(link_.latest_state().roll_rad, -0.1, 1e-4);
  EXPECT_NEAR(link_.latest_state().pitch_rad, 0.17453, 1e-4);
  EXPECT_NEAR(link_.latest_state().yaw_rad, 0.3, 1e-4);
  EXPECT_EQ(link_.counters().of(MessageKind::kBaseStateAttitude).accepted, 2u);
}

TEST_F(BaseLinkTest, RejectedAttitudeFramesAreCountedAndNotAssembled) {
  healthy(0);
  const StateFrames s = base_.state(StatePoseXy{3.0, 0, true}, StatePoseZYaw{}, StateVel{},
                                    StateAttitude{0.2, 0.1}, at_ms(20));
  CanFrame bad_crc = s.attitude;
  bad_crc.data[0] ^= 0x01;
  EXPECT_EQ(link_.on_frame(bad_crc), FrameVerdict::kBadCrc);
  // Pitch beyond pi/2 (raw 20000), correctly sealed: a bad value.
  CanFrame bad_pitch = s.attitude;
  set_raw_bits(bad_pitch.data, 16, 16, 20000);
  seal_frame(bad_pitch, frame_counter(s.attitude));
  EXPECT_EQ(link_.on_frame(bad_pitch), FrameVerdict::kBadValue);
  CanFrame short_frame = s.attitude;
  short_frame.dlc = 6;
  EXPECT_EQ(link_.on_frame(short_frame), FrameVerdict::kBadDlc);
  for (const CanFrame& f : {s.pose_xy, s.pose_zyaw, s.vel}) {
    EXPECT_EQ(link_.on_frame(f), FrameVerdict::kAccepted);
  }
  EXPECT_NEAR(link_.latest_state().x_m, 1.0, 1e-9);  // not published without a valid attitude
  const KindCounters& kc = link_.counters().of(MessageKind::kBaseStateAttitude);
  EXPECT_EQ(kc.bad_crc, 1u);
  EXPECT_EQ(kc.bad_value, 1u);
  EXPECT_EQ(kc.bad_dlc, 1u);
  EXPECT_EQ(kc.rejected(), 3u);
  EXPECT_EQ(link_.on_frame(s.attitude), FrameVerdict::kAccepted);
  EXPECT_NEAR(link_.latest_state().x_m, 3.0, 1e-9);
}

TEST_F(BaseLinkTest, VersionOneBaseIsDetectedAndItsStatesNeverComplete) {
  // A version 1 base: protocol_version bits 0 (reserved), no BASE_STATE_ATTITUDE.
  BaseHeartbeat old = ready_heartbeat();
  old.protocol_version = 0;
  for (int i = 0; i < 5; ++i) {
    const double t = 20.0 * i;
    EXPECT_EQ(heartbeat(t, old), FrameVerdict::kAccepted);
    EXPECT_EQ(estop(t, false), FrameVerdict::kAccepted);
    const StateFrames s = base_.state(StatePoseXy{1.0, 0, true}, StatePoseZYaw{}, StateVel{},
                                      StateAttitude{}, at_ms(t));
    for (const CanFrame& f : {s.pose_xy, s.pose_zyaw, s.vel}) {
      EXPECT_EQ(link_.on_frame(f), FrameVerdict::kAccepted);
    }
    (void)link_.update(at_ms(t + 5.0));  // inside the window: still waiting
  }
  EXPECT_EQ(link_.counters().states_missing_attitude, 4u);  // replaced by the next sample
  const LinkStatus& st = link_.update(at_ms(100.0));  // the last one's window is over
  EXPECT_EQ(link_.counters().states_missing_attitude, 5u);
  EXPECT_EQ(link_.counters().states_incomplete, 5u);
  EXPECT_EQ(link_.counters().states_published, 0u);
  EXPECT_EQ(link_.counters().heartbeats_wrong_version, 5u);
  EXPECT_TRUE(st.link_up);
  EXPECT_TRUE(st.protocol_mismatch);
  EXPECT_EQ(st.base_protocol_version, 0);
  EXPECT_FALSE(st.state_fresh);
  EXPECT_FALSE(st.ok());  // no motion on a base that speaks the old protocol
  // The same base updated to version 2: the mismatch clears with its heartbeat.
  healthy(120);
  const LinkStatus& now = link_.update(at_ms(121));
  EXPECT_FALSE(now.protocol_mismatch);
  EXPECT_EQ(now.base_protocol_version, kProtocolVersion);
  EXPECT_TRUE(now.ok());
}

TEST_F(BaseLinkTest, SampleSpreadBeyondTheWindowIsDropped) {
  healthy(0);
  state(20, 4.0, 15.0);  // window 10 ms
  EXPECT_EQ(link_.counters().states_window_exceeded, 1u);
  EXPECT_NEAR(link_.latest_state().x_m, 1.0, 1e-9);
}

TEST_F(BaseLinkTest, RepeatedCounterIsRejectedAndCounted) {
  const CanFrame hb = base_.heartbeat(ready_heartbeat(), at_ms(0));
  EXPECT_EQ(link_.on_frame(hb), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.on_frame(stamped(hb, at_ms(100))), FrameVerdict::kRepeatedCounter);
  EXPECT_EQ(link_.counters().of(MessageKind::kBaseHeartbeat).repeated_counter, 1u);
  EXPECT_EQ(link_.counters().of(MessageKind::kBaseHeartbeat).accepted, 1u);
  // The rejected frame did not refresh the link.
  EXPECT_FALSE(link_.update(at_ms(301)).link_up);
}

TEST_F(BaseLinkTest, StaleCounterIsRejectedAndGapsAreCounted) {
  std::array<CanFrame, 8> frames{};
  for (std::size_t i = 0; i < frames.size(); ++i) {
    frames[i] = base_.heartbeat(ready_heartbeat(), at_ms(10.0 * static_cast<double>(i)));
  }
  EXPECT_EQ(link_.on_frame(frames[0]), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.on_frame(frames[3]), FrameVerdict::kAccepted);  // jump of 3: two lost
  EXPECT_EQ(link_.counters().of(MessageKind::kBaseHeartbeat).lost_by_counter, 2u);
  EXPECT_EQ(link_.on_frame(stamped(frames[1], at_ms(40))), FrameVerdict::kStaleCounter);  // older
  EXPECT_EQ(link_.on_frame(stamped(frames[7], at_ms(40))), FrameVerdict::kStaleCounter);  // jump of 4
  EXPECT_EQ(link_.counters().of(MessageKind::kBaseHeartbeat).stale_counter, 2u);
  EXPECT_EQ(link_.on_frame(stamped(frames[4], at_ms(40))), FrameVerdict::kAccepted);
}

TEST_F(BaseLinkTest, CountersRelearnAfterASilence) {
  EXPECT_EQ(heartbeat(0), FrameVerdict::kAccepted);
  BaseFrameEncoder rebooted;  // counters restart at 0
  EXPECT_EQ(link_.on_frame(rebooted.heartbeat(ready_heartbeat(), at_ms(10))), FrameVerdict::kRepeatedCounter);
  EXPECT_EQ(link_.on_frame(rebooted.heartbeat(ready_heartbeat(), at_ms(400))), FrameVerdict::kAccepted);
  EXPECT_EQ(link_.counters().of(MessageKind::kBaseHeartbeat).resyncs, 1u);
}

TEST_F(BaseLinkTest, CorruptFramesAreRejectedPerKind) {
  CanFrame bad_crc = base_.heartbeat(ready_heartbeat(), at_ms(0));
  bad_crc.data[0] ^= 0x01;
  EXPECT_EQ(link_.on_frame(bad_crc), FrameVerdict::kBadCrc);
  CanFrame bad_dlc = base_.estop(EStop{true, true, false, false}, at_ms(0));
  bad_dlc.dlc = 4;
  EXPECT_EQ(link_.on_frame(bad_dlc), FrameVerdict::kBadDlc);
  CanFrame unknown = base_.battery(Battery{}, at_ms(0));
  unknown.id = 0x555;
  EXPECT_EQ(link_.on_frame(unknown), FrameVerdict::kUnknownId);
  CanFrame extended = base_.battery(Battery{}, at_ms(0));
  extended.flags = can_flag::kExtended;
  EXPECT_EQ(link_.on_frame(extended), FrameVerdict::kNotDataFrame);
  CommandEncoder planner;
  EXPECT_EQ(link_.on_frame(planner.velocity(VelocityCommand{1, 0, 0, 0}, at_ms(0))),
            FrameVerdict::kWrongDirection);

  const LinkCounters& c = link_.counters();
  EXPECT_EQ(c.of(MessageKind::kBaseHeartbeat).bad_crc, 1u);
  EXPECT_EQ(c.of(MessageKind::kBaseEStop).bad_dlc, 1u);
  EXPECT_EQ(c.of(MessageKind::kPlannerVelocityCmd).wrong_direction, 1u);
  EXPECT_EQ(c.unknown_id, 1u);
  EXPECT_EQ(c.not_data_frame, 1u);
  // None of them had an effect: no link, no e-stop latch.
  const LinkStatus& s = link_.update(at_ms(1));
  EXPECT_FALSE(s.link_up);
  EXPECT_FALSE(s.estop_latched);
}

TEST_F(BaseLinkTest, FaultAndBatteryReachTheLinkStatus) {
  link_.on_frame(base_.fault(FaultReport{77, 3, FaultSeverity::kError, true, 2}, at_ms(0)));
  link_.on_frame(base_.battery(Battery{47.5, 3.0, 64.0, 31.0}, at_ms(0)));
  LinkStatus s{};
  link_.update(at_ms(1));
  ASSERT_TRUE(link_.link_box().read(s));
  EXPECT_EQ(s.last_fault.code, 77);
  EXPECT_EQ(s.last_fault.severity, FaultSeverity::kError);
  EXPECT_NEAR(s.battery.voltage_v, 47.5, 1e-9);
  EXPECT_NEAR(s.battery.charge_pct, 64.0, 1e-9);
  LinkCounters c{};
  ASSERT_TRUE(link_.counters_box().read(c));
  EXPECT_EQ(c.of(MessageKind::kBaseBattery).accepted, 1u);
}

TEST_F(BaseLinkTest, BusOffIsReportedAndCounted) {
  healthy(0);
  link_.on_bus_state(BusState::kBusOff);
  const LinkStatus& s = link_.update(at_ms(1));
  EXPECT_TRUE(s.bus_off);
  EXPECT_FALSE(s.ok());
  link_.on_bus_state(BusState::kActive);
  EXPECT_TRUE(link_.update(at_ms(2)).ok());
  EXPECT_EQ(link_.counters().bus_off_events, 1u);
}

TEST_F(BaseLinkTest, HeartbeatStatusBitsReachTheLinkStatus) {
  BaseHeartbeat hb = ready_heartbeat();
  hb.low_battery = true;
  hb.command_timeout = true;
  heartbeat(0, hb);
  const LinkStatus& s = link_.update(at_ms(1));
  EXPECT_TRUE(s.low_battery);
  EXPECT_TRUE(s.base_command_timeout);
  EXPECT_TRUE(s.motors_powered);
  EXPECT_EQ(s.base_mode, BaseMode::kStanding);
  EXPECT_EQ(s.base_kind, BaseKind::kLegged);
}

TEST(BaseLinkRobustness, RandomAndMutatedFramesAreAllAccountedFor) {
  BaseLink link(FirmwareConfig{});
  BaseFrameEncoder base;
  std::mt19937 rng(20261212);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<int> pick(0, 9);
  constexpr int kFrames = 20000;
  std::uint64_t accepted = 0;
  std::uint64_t fed = 0;
  for (int i = 0; i < kFrames; ++i) {
    const Time t = at_ms(0.5 * i);
    CanFrame f{};
    switch (pick(rng)) {
      case 0:  // pure noise, any id, any dlc up to 15
        f.id = static_cast<std::uint32_t>(byte(rng) | (byte(rng) << 3)) & 0x7FF;
        f.dlc = static_cast<std::uint8_t>(byte(rng) & 0x0F);
        for (auto& b : f.data) b = static_cast<std::uint8_t>(byte(rng));
        break;
      case 1:  // a valid frame with one flipped bit
        f = base.heartbeat(ready_heartbeat());
        f.data[static_cast<std::size_t>(byte(rng) % 8)] ^= static_cast<std::uint8_t>(1u << (byte(rng) % 8));
        break;
      case 2:  // a valid frame replayed (repeated counter)
        f = base.estop(EStop{});
        ++fed;
        if (link.on_frame(stamped(f, t)) == FrameVerdict::kAccepted) ++accepted;
        break;
      case 3:
        f = base.estop(EStop{byte(rng) < 8, false, false, false});
        break;
      case 4: {
        const StateFrames s =
            base.state(StatePoseXy{1.0 * i, 0, true}, StatePoseZYaw{}, StateVel{}, StateAttitude{});
        f = s.all()[static_cast<std::size_t>(i) % StateFrames::kCount];
        break;
      }
      case 5:
        f = base.battery(Battery{48.0, 1.0, 50.0, 20.0});
        f.flags = static_cast<std::uint8_t>(byte(rng) & 0x07);
        break;
      default:
        f = base.heartbeat(ready_heartbeat());
        break;
    }
    f.timestamp = t;
    ++fed;
    if (link.on_frame(f) == FrameVerdict::kAccepted) ++accepted;
    (void)link.update(t);
  }
  const LinkCounters& c = link.counters();
  std::uint64_t accepted_sum = 0;
  std::uint64_t total = c.unknown_id + c.not_data_frame;
  for (const KindCounters& k : c.kind) {
    accepted_sum += k.accepted;
    total += k.accepted + k.rejected();
  }
  EXPECT_EQ(accepted_sum, accepted);
  EXPECT_EQ(total, fed);  // every frame is either accepted or counted as one reject
  EXPECT_GT(c.of(MessageKind::kBaseHeartbeat).bad_crc, 0u);
  EXPECT_GT(c.of(MessageKind::kBaseEStop).repeated_counter, 0u);
  EXPECT_GT(c.unknown_id, 0u);
  EXPECT_GT(accepted, 0u);
}

TEST(BaseLinkConfig, RejectsInvalidOptions) {
  FirmwareConfig c{};
  c.state_assembly_window = from_ms(200);
  EXPECT_THROW(BaseLink{c}, std::invalid_argument);
  c = FirmwareConfig{};
  c.heartbeat_timeout = core::Duration::zero();
  EXPECT_THROW(BaseLink{c}, std::invalid_argument);
  c = FirmwareConfig{};
  c.max_counter_jump = 9;
  EXPECT_THROW(BaseLink{c}, std::invalid_argument);
}

// ------------------------------------------------------------- FwRx
std::atomic<std::int64_t> g_sim_now_ns{0};
Time sim_clock() noexcept { return core::time_from_ns(g_sim_now_ns.load()); }

TEST(FwRx, ProcessesABatchFromTheInProcessBusWithSimulatedTime) {
  InProcessCanBus bus;
  FirmwareConfig cfg{};
  BaseLink link(cfg);
  FwRx rx(bus.b(), link, 32, &sim_clock);
  BaseFrameEncoder base;
  g_sim_now_ns = 0;
  ASSERT_EQ(bus.a().send(base.heartbeat(ready_heartbeat(), at_ms(0))), TxStatus::kOk);
  ASSERT_EQ(bus.a().send(base.estop(EStop{}, at_ms(0))), TxStatus::kOk);
  const StateFrames s =
      base.state(StatePoseXy{3.0, 4.0, true}, StatePoseZYaw{}, StateVel{}, StateAttitude{}, at_ms(0));
  for (const CanFrame& f : s.all()) ASSERT_EQ(bus.a().send(f), TxStatus::kOk);
  g_sim_now_ns = 5'000'000;
  const FwRx::RunResult r = rx.run_once(from_ms(100));
  EXPECT_EQ(r.frames, 6u);
  EXPECT_EQ(r.accepted, 6u);
  EXPECT_TRUE(r.link.ok());
  EXPECT_EQ(r.link.now, at_ms(5));
  RobotState st{};
  ASSERT_TRUE(link.state_box().read(st));
  EXPECT_NEAR(st.x_m, 3.0, 1e-9);
  // Frames stamped at 0 processed at 5 ms (simulated clock).
  EXPECT_EQ(rx.frame_age().count(), 6u);
  EXPECT_NEAR(core::to_ms(rx.frame_age().percentile(50.0)), 5.0, 0.05);
  EXPECT_EQ(rx.processing_time().count(), 1u);
  // Nothing more: times out, the link ages with the simulated clock.
  g_sim_now_ns = 400'000'000;
  const FwRx::RunResult idle = rx.run_once(core::Duration::zero());
  EXPECT_EQ(idle.frames, 0u);
  EXPECT_EQ(idle.status, RxStatus::kTimeout);
  EXPECT_FALSE(idle.link.link_up);
}

TEST(FwRx, ReportsBusOffFromTheTransport) {
  InProcessCanBus bus;
  BaseLink link(FirmwareConfig{});
  FwRx rx(bus.b(), link, 8, &sim_clock);
  bus.set_bus_state(BusState::kBusOff);
  EXPECT_TRUE(rx.run_once(core::Duration::zero()).link.bus_off);
}

TEST(FwRx, ThreadReceivesWhatAnotherThreadSends) {
  InProcessCanBus bus;
  BaseLink link(FirmwareConfig{});
  FwRx rx(bus.b(), link, 32);  // monotonic clock
  // The fw_rx thread blocks in poll until the frames arrive; joined, no sleeps.
  std::thread fw_rx([&] {
    std::size_t accepted = 0;
    for (int i = 0; i < 50 && accepted < StateFrames::kCount; ++i) {
      accepted += rx.run_once(from_ms(1000)).accepted;
    }
  });
  BaseFrameEncoder base;
  const StateFrames s = base.state(StatePoseXy{8.0, 0.0, true}, StatePoseZYaw{}, StateVel{},
                                   StateAttitude{}, core::MonotonicClock::now());
  for (const CanFrame& f : s.all()) ASSERT_EQ(bus.a().send(f), TxStatus::kOk);
  fw_rx.join();
  RobotState st{};
  std::uint64_t version = 0;
  ASSERT_TRUE(link.state_box().read(st, version));
  EXPECT_EQ(version, 1u);
  EXPECT_NEAR(st.x_m, 8.0, 1e-9);
}

#ifdef STAGE_FW_HAVE_ALLOC_GUARD
TEST(FwRx, RunOnceAllocatesNothing) {
  InProcessCanBus bus;
  BaseLink link(FirmwareConfig{});
  FwRx rx(bus.b(), link, 32, &sim_clock);
  BaseFrameEncoder base;
  CommandEncoder planner;
  (void)rx.run_once(core::Duration::zero());  // warm-up
  const core::AllocationGuard guard;
  for (int i = 0; i < 200; ++i) {
    const Time t = at_ms(10.0 * i);
    g_sim_now_ns = t.time_since_epoch().count();
    (void)bus.a().send(base.heartbeat(ready_heartbeat(), t));
    (void)bus.a().send(base.estop(EStop{i == 50, i == 50, false, false}, t));
    const StateFrames s =
        base.state(StatePoseXy{0.01 * i, 0, true}, StatePoseZYaw{}, StateVel{}, StateAttitude{}, t);
    for (const CanFrame& f : s.all()) (void)bus.a().send(f);
    CanFrame bad = base.battery(Battery{}, t);
    bad.data[1] ^= 0xFF;
    (void)bus.a().send(bad);
    (void)bus.b().send(planner.velocity(VelocityCommand{0.1, 0, 0, 0}, t));
    (void)rx.run_once(core::Duration::zero());
    if (i == 60) (void)link.reset_estop(t);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(link.counters().states_published, 200u);
  EXPECT_EQ(link.counters().of(MessageKind::kBaseBattery).bad_crc, 200u);
  EXPECT_EQ(link.counters().estop_resets_accepted, 1u);
}
#endif

}  // namespace
}  // namespace stage::fw
