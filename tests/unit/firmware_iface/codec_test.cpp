// Codec of the base firmware protocol (docs/firmware_protocol.md sections
// 2-3): CRC, round trips of every message, boundary values, rejected frames,
// encoders' rolling counters.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <string_view>
#include <utility>

#include "stage/fw/codec.hpp"
#include "stage/fw/command_encoder.hpp"

namespace stage::fw {
namespace {

template <class T>
T decode_as(const CanFrame& f) {
  const Decoded d = decode(f);
  EXPECT_EQ(d.status, DecodeStatus::kOk) << to_string(d.status);
  const T* m = std::get_if<T>(&d.message);
  EXPECT_NE(m, nullptr);
  return m != nullptr ? *m : T{};
}

TEST(Crc8SaeJ1850, MatchesTheStandardCheckValue) {
  constexpr std::string_view kCheck = "123456789";
  std::array<std::uint8_t, 9> bytes{};
  for (std::size_t i = 0; i < kCheck.size(); ++i) bytes[i] = static_cast<std::uint8_t>(kCheck[i]);
  EXPECT_EQ(crc8_sae_j1850(bytes), 0x4B);
  EXPECT_EQ(crc8_sae_j1850({}), 0x00);  // init 0xFF xor-out 0xFF over nothing
}

TEST(Crc8SaeJ1850, CoversTheIdentifier) {
  CanFrame a = encode(EStop{}, 3);
  CanFrame b = a;
  b.id = can_id::kBaseHeartbeat;  // same payload, other ID
  EXPECT_NE(frame_crc(a), frame_crc(b));
}

TEST(BitFields, LittleEndianFieldsCrossByteBoundaries) {
  std::array<std::uint8_t, 8> data{};
  set_raw_bits(data, 13, 13, 0x1ABC);
  EXPECT_EQ(get_raw_bits(data, 13, 13), 0x1ABCu);
  // bits 13..25: byte1 bits 5..7, byte2, byte3 bits 0..1
  EXPECT_EQ(data[0], 0x00);
  EXPECT_EQ(data[1], static_cast<std::uint8_t>((0x1ABC & 0x7) << 5));
  EXPECT_EQ(data[2], static_cast<std::uint8_t>((0x1ABC >> 3) & 0xFF));
  EXPECT_EQ(data[3], static_cast<std::uint8_t>((0x1ABC >> 11) & 0x3));
  set_raw_bits(data, 13, 13, 0);
  EXPECT_EQ(data, (std::array<std::uint8_t, 8>{}));
}

TEST(CodecRoundTrip, EStop) {
  const EStop in{true, false, true, true};
  const EStop out = decode_as<EStop>(encode(in, 5));
  EXPECT_EQ(out.active, in.active);
  EXPECT_EQ(out.source_button, in.source_button);
  EXPECT_EQ(out.source_remote, in.source_remote);
  EXPECT_EQ(out.source_base, in.source_base);
}

TEST(CodecRoundTrip, BaseHeartbeatEveryModeAndBit) {
  for (const BaseMode mode : {BaseMode::kUnknown, BaseMode::kSitting, BaseMode::kStanding,
                              BaseMode::kWalking, BaseMode::kDisarmed, BaseMode::kArmed,
                              BaseMode::kTakingOff, BaseMode::kFlying, BaseMode::kLanding,
                              BaseMode::kFault}) {
    BaseHeartbeat in{};
    in.mode = mode;
    in.kind = BaseKind::kAerial;
    in.ready = true;
    in.estop_active = true;
    in.low_battery = true;
    const BaseHeartbeat out = decode_as<BaseHeartbeat>(encode(in, 0));
    EXPECT_EQ(out.mode, mode);
    EXPECT_EQ(out.kind, BaseKind::kAerial);
    EXPECT_TRUE(out.ready);
    EXPECT_FALSE(out.fault_present);
    EXPECT_TRUE(out.estop_active);
    EXPECT_FALSE(out.motors_powered);
    EXPECT_TRUE(out.low_battery);
    EXPECT_FALSE(out.command_timeout);
  }
}

TEST(CodecRoundTrip, VelocityCommandWithinOneStep) {
  const VelocityCommand in{1.234, -0.567, 0.25, -1.5};
  const auto out = decode_as<VelocityCommand>(encode(in, 9));
  EXPECT_NEAR(out.vx_mps, in.vx_mps, 0.001);
  EXPECT_NEAR(out.vy_mps, in.vy_mps, 0.001);
  EXPECT_NEAR(out.vz_mps, in.vz_mps, 0.001);
  EXPECT_NEAR(out.yaw_rate_radps, in.yaw_rate_radps, 0.0005);
}

TEST(CodecRoundTrip, ModeRequestEveryValue) {
  for (int m = 0; m <= 7; ++m) {
    const auto mode = static_cast<ModeRequest>(m);
    EXPECT_EQ(decode_as<ModeRequestMsg>(encode(ModeRequestMsg{mode}, 1)).mode, mode);
  }
}

TEST(CodecRoundTrip, PlannerHeartbeat) {
  const PlannerHeartbeat in{PlannerState::kDegraded, true, 65535};
  const auto out = decode_as<PlannerHeartbeat>(encode(in, 15));
  EXPECT_EQ(out.state, PlannerState::kDegraded);
  EXPECT_TRUE(out.stop_request);
  EXPECT_EQ(out.uptime_s, 65535);
}

TEST(CodecRoundTrip, StatePoseXyMillimetres) {
  const StatePoseXy in{1234.567, -987.654, true};
  const auto out = decode_as<StatePoseXy>(encode(in, 2));
  EXPECT_NEAR(out.x_m, 1234.567, 1e-9);
  EXPECT_NEAR(out.y_m, -987.654, 1e-9);
  EXPECT_TRUE(out.pose_valid);
}

TEST(CodecRoundTrip, StatePoseZYawWrapsYaw) {
  const auto out = decode_as<StatePoseZYaw>(encode(StatePoseZYaw{-12.345, 3.0}, 2));
  EXPECT_NEAR(out.z_m, -12.345, 1e-9);
  EXPECT_NEAR(out.yaw_rad, 3.0, 0.5e-4);
  // 3 pi/2 is -pi/2 after wrapping, not a saturated +3.2767.
  const auto wrapped = decode_as<StatePoseZYaw>(encode(StatePoseZYaw{0.0, 1.5 * std::numbers::pi}, 2));
  EXPECT_NEAR(wrapped.yaw_rad, -0.5 * std::numbers::pi, 0.5e-4);
  const auto pi = decode_as<StatePoseZYaw>(encode(StatePoseZYaw{0.0, std::numbers::pi}, 2));
  EXPECT_NEAR(std::abs(pi.yaw_rad), std::numbers::pi, 0.5e-4);
}

TEST(CodecRoundTrip, StateVel) {
  const StateVel in{-2.0, 0.004, -0.002, 0.001};
  const auto out = decode_as<StateVel>(encode(in, 7));
  EXPECT_NEAR(out.vx_mps, -2.0, 1e-9);
  EXPECT_NEAR(out.vy_mps, 0.004, 1e-9);
  EXPECT_NEAR(out.vz_mps, -0.002, 1e-9);
  EXPECT_NEAR(out.yaw_rate_radps, 0.001, 1e-9);
}

TEST(CodecRoundTrip, StateAttitudeWithinOneStep) {
  for (const double roll : {-3.1416, -1.0, -0.00005, 0.0, 0.1234, 3.1416}) {
    for (const double pitch : {-1.5708, -0.5, 0.0, 0.17453, 1.5708}) {
      const StateAttitude out = decode_as<StateAttitude>(encode(StateAttitude{roll, pitch}, 7));
      // +/-3.1416 lie beyond +/-pi: wrapped, either sign is the same angle.
      EXPECT_NEAR(std::remainder(out.roll_rad - roll, 2.0 * std::numbers::pi), 0.0, 0.5e-4 + 1e-9);
      EXPECT_NEAR(out.pitch_rad, pitch, 0.5e-4 + 1e-9);
    }
  }
}

TEST(CodecBoundaries, AttitudeRollWrapsPitchSaturatesNonFiniteIsZero) {
  EncodeStats stats{};
  // Roll wraps like yaw: 3 pi / 2 is -pi / 2, not saturated.
  StateAttitude out = decode_as<StateAttitude>(
      encode(StateAttitude{1.5 * std::numbers::pi, 0.0}, 0, &stats));
  EXPECT_NEAR(out.roll_rad, -0.5 * std::numbers::pi, 1e-4);
  EXPECT_EQ(stats.saturated, 0u);
  // Pitch of Z-Y-X angles lies in [-pi/2, pi/2]: beyond it saturates (counted).
  out = decode_as<StateAttitude>(encode(StateAttitude{0.0, 2.0}, 1, &stats));
  EXPECT_NEAR(out.pitch_rad, 1.5708, 1e-9);
  out = decode_as<StateAttitude>(encode(StateAttitude{0.0, -2.0}, 2, &stats));
  EXPECT_NEAR(out.pitch_rad, -1.5708, 1e-9);
  EXPECT_EQ(stats.saturated, 2u);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  out = decode_as<StateAttitude>(
      encode(StateAttitude{nan, std::numeric_limits<double>::infinity()}, 3, &stats));
  EXPECT_EQ(out.roll_rad, 0.0);
  EXPECT_EQ(out.pitch_rad, 0.0);
  EXPECT_EQ(stats.non_finite, 2u);
}

TEST(CodecRejects, AttitudeBeyondItsRange) {
  // The 16-bit fields hold +/-3.2767 rad; a raw value beyond the signal's
  // range is not an angle this protocol sends: kBadValue.
  const MessageSpec& spec = message_spec(MessageKind::kBaseStateAttitude);
  const SignalSpec* roll = find_signal(spec, "roll");
  const SignalSpec* pitch = find_signal(spec, "pitch");
  ASSERT_NE(roll, nullptr);
  ASSERT_NE(pitch, nullptr);
  for (const auto& [sig, raw] : {std::pair{roll, std::int64_t{31417}}, std::pair{roll, std::int64_t{-31417}},
                                 std::pair{pitch, std::int64_t{15709}}, std::pair{pitch, std::int64_t{-32768}}}) {
    CanFrame f = encode(StateAttitude{}, 4);
    set_raw_bits(f.data, sig->start_bit, sig->length, static_cast<std::uint64_t>(raw));
    seal_frame(f, 4);
    EXPECT_EQ(decode(f).status, DecodeStatus::kBadValue) << sig->name << " " << raw;
  }
  // The limits themselves are valid.
  CanFrame f = encode(StateAttitude{-3.1416, 1.5708}, 5);
  EXPECT_EQ(decode(f).status, DecodeStatus::kOk);
}

TEST(CodecRoundTrip, HeartbeatCarriesTheProtocolVersion) {
  BaseHeartbeat hb{};
  EXPECT_EQ(hb.protocol_version, kProtocolVersion);
  EXPECT_EQ(decode_as<BaseHeartbeat>(encode(hb, 0)).protocol_version, kProtocolVersion);
  // A version 1 base leaves the reserved bits 0: decoded as version 0, not rejected.
  hb.protocol_version = 0;
  EXPECT_EQ(decode_as<BaseHeartbeat>(encode(hb, 1)).protocol_version, 0);
  hb.protocol_version = 255;
  EXPECT_EQ(decode_as<BaseHeartbeat>(encode(hb, 2)).protocol_version, 255);
}

TEST(CodecRoundTrip, FaultReport) {
  const FaultReport in{0xBEEF, 42, FaultSeverity::kCritical, true, 3};
  const auto out = decode_as<FaultReport>(encode(in, 4));
  EXPECT_EQ(out.code, 0xBEEF);
  EXPECT_EQ(out.subsystem, 42);
  EXPECT_EQ(out.severity, FaultSeverity::kCritical);
  EXPECT_TRUE(out.active);
  EXPECT_EQ(out.active_count, 3);
}

TEST(CodecRoundTrip, Battery) {
  const Battery in{48.37, -12.5, 87.5, -20.0};
  const auto out = decode_as<Battery>(encode(in, 11));
  EXPECT_NEAR(out.voltage_v, 48.37, 1e-9);
  EXPECT_NEAR(out.current_a, -12.5, 1e-9);
  EXPECT_NEAR(out.charge_pct, 87.5, 1e-9);
  EXPECT_NEAR(out.temperature_c, -20.0, 1e-9);
}

TEST(CodecRoundTrip, VariantEncodeMatchesTypedEncode) {
  const Message m = Battery{12.0, 1.0, 50.0, 25.0};
  EXPECT_EQ(encode(m, 6).data, encode(std::get<Battery>(m), 6).data);
}

TEST(CodecBoundaries, VelocityExtremesAreExact) {
  const auto max = decode_as<VelocityCommand>(encode(VelocityCommand{8.19, 8.19, 8.19, 4.095}, 0));
  EXPECT_NEAR(max.vx_mps, 8.19, 1e-9);
  EXPECT_NEAR(max.yaw_rate_radps, 4.095, 1e-9);
  const auto min = decode_as<VelocityCommand>(encode(VelocityCommand{-8.192, -8.192, -8.192, -4.096}, 0));
  EXPECT_NEAR(min.vx_mps, -8.192, 1e-9);
  EXPECT_NEAR(min.vz_mps, -8.192, 1e-9);
  EXPECT_NEAR(min.yaw_rate_radps, -4.096, 1e-9);
}

TEST(CodecBoundaries, OutOfRangeSaturatesAndIsCounted) {
  EncodeStats stats{};
  const auto out =
      decode_as<VelocityCommand>(encode(VelocityCommand{100.0, -100.0, 0.0, 9.0}, 0, &stats));
  EXPECT_NEAR(out.vx_mps, 8.19, 1e-9);
  EXPECT_NEAR(out.vy_mps, -8.192, 1e-9);
  EXPECT_NEAR(out.yaw_rate_radps, 4.095, 1e-9);
  EXPECT_EQ(stats.saturated, 3u);
  EXPECT_EQ(stats.non_finite, 0u);
}

TEST(CodecBoundaries, PoseRangeCoversEightKilometres) {
  EncodeStats stats{};
  const auto edge = decode_as<StatePoseXy>(encode(StatePoseXy{8388.607, -8388.608, false}, 0, &stats));
  EXPECT_NEAR(edge.x_m, 8388.607, 1e-9);
  EXPECT_NEAR(edge.y_m, -8388.608, 1e-9);
  EXPECT_EQ(stats.saturated, 0u);
  const auto beyond = decode_as<StatePoseXy>(encode(StatePoseXy{1e6, -1e6, false}, 0, &stats));
  EXPECT_NEAR(beyond.x_m, 8388.607, 1e-9);
  EXPECT_NEAR(beyond.y_m, -8388.608, 1e-9);
  EXPECT_EQ(stats.saturated, 2u);
}

TEST(CodecBoundaries, RoundsToNearestStepIncludingNegatives) {
  // 0.0029 m/s is 1.45 steps of 0.002 -> 1 step; 0.0031 is 1.55 -> 2 steps.
  EXPECT_NEAR(decode_as<VelocityCommand>(encode(VelocityCommand{0.0029, 0, 0, 0}, 0)).vx_mps, 0.002, 1e-12);
  EXPECT_NEAR(decode_as<VelocityCommand>(encode(VelocityCommand{0.0031, 0, 0, 0}, 0)).vx_mps, 0.004, 1e-12);
  EXPECT_NEAR(decode_as<VelocityCommand>(encode(VelocityCommand{-0.0031, 0, 0, 0}, 0)).vx_mps, -0.004, 1e-12);
  EXPECT_NEAR(decode_as<VelocityCommand>(encode(VelocityCommand{-0.0009, 0, 0, 0}, 0)).vx_mps, 0.0, 1e-12);
  EXPECT_NEAR(decode_as<Battery>(encode(Battery{12.004, 0, 0, 0}, 0)).voltage_v, 12.0, 1e-9);
  EXPECT_NEAR(decode_as<Battery>(encode(Battery{12.006, 0, 0, 0}, 0)).voltage_v, 12.01, 1e-9);
}

TEST(CodecBoundaries, NonFiniteBecomesZeroAndIsCounted) {
  EncodeStats stats{};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const auto out = decode_as<VelocityCommand>(encode(VelocityCommand{nan, inf, -inf, 1.0}, 0, &stats));
  EXPECT_EQ(out.vx_mps, 0.0);
  EXPECT_EQ(out.vy_mps, 0.0);
  EXPECT_EQ(out.vz_mps, 0.0);
  EXPECT_NEAR(out.yaw_rate_radps, 1.0, 1e-9);
  EXPECT_EQ(stats.non_finite, 3u);
  // A battery voltage cannot be 0 below its range: the nearest in-range value.
  const auto bat = decode_as<Battery>(encode(Battery{nan, 0, 0, 0}, 0));
  EXPECT_EQ(bat.voltage_v, 0.0);
}

TEST(CodecFrames, EveryFrameIsDlc8WithCounterAndCrc) {
  for (const MessageSpec& spec : protocol_messages()) {
    Message m;
    switch (spec.kind) {
      case MessageKind::kBaseEStop: m = EStop{}; break;
      case MessageKind::kBaseHeartbeat: m = BaseHeartbeat{}; break;
      case MessageKind::kPlannerVelocityCmd: m = VelocityCommand{}; break;
      case MessageKind::kPlannerModeRequest: m = ModeRequestMsg{}; break;
      case MessageKind::kPlannerHeartbeat: m = PlannerHeartbeat{}; break;
      case MessageKind::kBaseStatePoseXy: m = StatePoseXy{}; break;
      case MessageKind::kBaseStatePoseZYaw: m = StatePoseZYaw{}; break;
      case MessageKind::kBaseStateVel: m = StateVel{}; break;
      case MessageKind::kBaseStateAttitude: m = StateAttitude{}; break;
      case MessageKind::kBaseFault: m = FaultReport{}; break;
      case MessageKind::kBaseBattery: m = Battery{}; break;
    }
    for (std::uint8_t c = 0; c < 20; ++c) {
      const CanFrame f = encode(m, c);
      EXPECT_EQ(f.id, spec.id) << spec.name;
      EXPECT_EQ(f.dlc, 8) << spec.name;
      EXPECT_EQ(frame_counter(f), c % 16) << spec.name;
      EXPECT_EQ(f.data[7], frame_crc(f)) << spec.name;
      const Decoded d = decode(f);
      EXPECT_EQ(d.status, DecodeStatus::kOk) << spec.name;
      EXPECT_EQ(d.kind, spec.kind) << spec.name;
      EXPECT_EQ(d.message.index(), static_cast<std::size_t>(spec.kind)) << spec.name;
      EXPECT_EQ(d.counter, c % 16) << spec.name;
    }
  }
}

TEST(CodecFrames, IdsArePrioritisedEStopFirst) {
  std::uint32_t lowest = 0xFFFF;
  for (const MessageSpec& spec : protocol_messages()) lowest = std::min(lowest, spec.id);
  EXPECT_EQ(lowest, can_id::kBaseEStop);
  EXPECT_LT(can_id::kBaseHeartbeat, can_id::kPlannerVelocityCmd);
  EXPECT_LT(can_id::kPlannerVelocityCmd, can_id::kBaseStatePoseXy);
}

TEST(CodecRejects, WrongDlc) {
  CanFrame f = encode(EStop{true, true, false, false}, 1);
  f.dlc = 7;
  const Decoded d = decode(f);
  EXPECT_EQ(d.status, DecodeStatus::kBadDlc);
  EXPECT_EQ(d.kind, MessageKind::kBaseEStop);
}

TEST(CodecRejects, EveryFlippedPayloadBitFailsTheCrc) {
  const CanFrame good = encode(StatePoseXy{10.0, 20.0, true}, 3);
  for (int bit = 0; bit < 64; ++bit) {
    CanFrame f = good;
    f.data[static_cast<std::size_t>(bit / 8)] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    EXPECT_EQ(decode(f).status, DecodeStatus::kBadCrc) << "bit " << bit;
  }
}

TEST(CodecRejects, UnknownIdAndNonDataFrames) {
  CanFrame f = encode(EStop{}, 0);
  f.id = 0x7FF;
  EXPECT_EQ(decode(f).status, DecodeStatus::kUnknownId);
  f = encode(EStop{}, 0);
  f.flags = can_flag::kExtended;
  EXPECT_EQ(decode(f).status, DecodeStatus::kNotDataFrame);
  f = encode(EStop{}, 0);
  f.flags = can_flag::kRemote;
  EXPECT_EQ(decode(f).status, DecodeStatus::kNotDataFrame);
}

TEST(CodecRejects, UndefinedEnumerationValues) {
  CanFrame f = encode(BaseHeartbeat{}, 0);
  set_raw_bits(f.data, 0, 4, 9);  // mode 9 is undefined
  seal_frame(f, 0);
  EXPECT_EQ(decode(f).status, DecodeStatus::kBadValue);
  f = encode(ModeRequestMsg{}, 0);
  set_raw_bits(f.data, 0, 8, 200);
  seal_frame(f, 0);
  EXPECT_EQ(decode(f).status, DecodeStatus::kBadValue);
  f = encode(Battery{}, 0);
  set_raw_bits(f.data, 32, 8, 201);  // 100.5 %
  seal_frame(f, 0);
  EXPECT_EQ(decode(f).status, DecodeStatus::kBadValue);
}

TEST(CommandEncoder, CountersRollPerMessageId) {
  CommandEncoder enc;
  for (int i = 0; i < 40; ++i) {
    EXPECT_EQ(frame_counter(enc.velocity(VelocityCommand{})), i % 16);
    if (i % 4 == 0) {
      EXPECT_EQ(frame_counter(enc.heartbeat(PlannerHeartbeat{})), (i / 4) % 16);
    }
  }
  EXPECT_EQ(frame_counter(enc.mode(ModeRequest::kStand)), 0);
  EXPECT_EQ(enc.counters().frames, 51u);
}

TEST(CommandEncoder, SanitisesNonFiniteAndSaturatedCommands) {
  CommandEncoder enc;
  const core::Time t = core::time_from_ns(123);
  const CanFrame f = enc.velocity(
      VelocityCommand{std::numeric_limits<double>::quiet_NaN(), 20.0, 0.0, -0.5}, t);
  EXPECT_EQ(f.timestamp, t);
  const auto out = decode_as<VelocityCommand>(f);
  EXPECT_EQ(out.vx_mps, 0.0);
  EXPECT_NEAR(out.vy_mps, 8.19, 1e-9);
  EXPECT_NEAR(out.yaw_rate_radps, -0.5, 1e-9);
  EXPECT_EQ(enc.counters().non_finite, 1u);
  EXPECT_EQ(enc.counters().saturated, 1u);
  const auto stop = decode_as<VelocityCommand>(enc.stop());
  EXPECT_EQ(stop.vx_mps, 0.0);
  EXPECT_EQ(stop.yaw_rate_radps, 0.0);
}

TEST(BaseFrameEncoder, StateFramesShareOneCounterPerSample) {
  BaseFrameEncoder enc;
  for (int i = 0; i < 20; ++i) {
    const StateFrames s = enc.state(StatePoseXy{}, StatePoseZYaw{}, StateVel{}, StateAttitude{});
    for (const CanFrame& f : s.all()) EXPECT_EQ(frame_counter(f), i % 16);
    EXPECT_EQ(s.pose_xy.id, can_id::kBaseStatePoseXy);
    EXPECT_EQ(s.pose_zyaw.id, can_id::kBaseStatePoseZYaw);
    EXPECT_EQ(s.vel.id, can_id::kBaseStateVel);
    EXPECT_EQ(s.attitude.id, can_id::kBaseStateAttitude);
  }
}

}  // namespace
}  // namespace stage::fw
