// Codec of the base firmware CAN protocol (docs/firmware_protocol.md sections
// 2-3). The tables below mirror firmware_iface/stage_base.dbc line by line.
#include "stage/fw/codec.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <numbers>

namespace stage::fw {
namespace {

constexpr SignalSpec kCounter{"counter", kCounterStartBit, kCounterLength, false, 1.0, 0.0, 0.0, 15.0, ""};
constexpr SignalSpec kCrc{"crc", 56, 8, false, 1.0, 0.0, 0.0, 255.0, ""};

constexpr std::array kEStopSignals{
    SignalSpec{"active", 0, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"source_button", 1, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"source_remote", 2, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"source_base", 3, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    kCounter, kCrc};

constexpr std::array kBaseHeartbeatSignals{
    SignalSpec{"mode", 0, 4, false, 1.0, 0.0, 0.0, 15.0, ""},
    SignalSpec{"base_kind", 4, 2, false, 1.0, 0.0, 0.0, 2.0, ""},
    SignalSpec{"ready", 8, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"fault_present", 9, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"estop_active", 10, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"motors_powered", 11, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"low_battery", 12, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"command_timeout", 13, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"protocol_version", 16, 8, false, 1.0, 0.0, 0.0, 255.0, ""},
    kCounter, kCrc};

// Velocity layout shared by PLANNER_VELOCITY_CMD and BASE_STATE_VEL.
constexpr SignalSpec kVx{"vx", 0, 13, true, 0.002, 0.0, -8.192, 8.19, "m/s"};
constexpr SignalSpec kVy{"vy", 13, 13, true, 0.002, 0.0, -8.192, 8.19, "m/s"};
constexpr SignalSpec kVz{"vz", 26, 13, true, 0.002, 0.0, -8.192, 8.19, "m/s"};
constexpr SignalSpec kYawRate{"yaw_rate", 39, 13, true, 0.001, 0.0, -4.096, 4.095, "rad/s"};
constexpr std::array kVelocitySignals{kVx, kVy, kVz, kYawRate, kCounter, kCrc};

constexpr std::array kModeRequestSignals{
    SignalSpec{"mode", 0, 8, false, 1.0, 0.0, 0.0, 7.0, ""}, kCounter, kCrc};

constexpr std::array kPlannerHeartbeatSignals{
    SignalSpec{"state", 0, 4, false, 1.0, 0.0, 0.0, 3.0, ""},
    SignalSpec{"stop_request", 4, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"uptime", 8, 16, false, 1.0, 0.0, 0.0, 65535.0, "s"},
    kCounter, kCrc};

constexpr std::array kPoseXySignals{
    SignalSpec{"x", 0, 24, true, 0.001, 0.0, -8388.608, 8388.607, "m"},
    SignalSpec{"y", 24, 24, true, 0.001, 0.0, -8388.608, 8388.607, "m"},
    SignalSpec{"pose_valid", 48, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    kCounter, kCrc};

constexpr std::array kPoseZYawSignals{
    SignalSpec{"z", 0, 24, true, 0.001, 0.0, -8388.608, 8388.607, "m"},
    SignalSpec{"yaw", 24, 16, true, 0.0001, 0.0, -3.1416, 3.1416, "rad"},
    kCounter, kCrc};

// Roll wraps like yaw; pitch of Z-Y-X Euler angles lies in [-pi/2, pi/2].
constexpr double kAngleStepRad = 0.0001;
constexpr double kRollLimitRad = 3.1416;
constexpr double kPitchLimitRad = 1.5708;
constexpr std::array kAttitudeSignals{
    SignalSpec{"roll", 0, 16, true, kAngleStepRad, 0.0, -kRollLimitRad, kRollLimitRad, "rad"},
    SignalSpec{"pitch", 16, 16, true, kAngleStepRad, 0.0, -kPitchLimitRad, kPitchLimitRad, "rad"},
    kCounter, kCrc};

constexpr std::array kFaultSignals{
    SignalSpec{"code", 0, 16, false, 1.0, 0.0, 0.0, 65535.0, ""},
    SignalSpec{"subsystem", 16, 8, false, 1.0, 0.0, 0.0, 255.0, ""},
    SignalSpec{"severity", 24, 2, false, 1.0, 0.0, 0.0, 3.0, ""},
    SignalSpec{"active", 26, 1, false, 1.0, 0.0, 0.0, 1.0, ""},
    SignalSpec{"active_count", 32, 8, false, 1.0, 0.0, 0.0, 255.0, ""},
    kCounter, kCrc};

constexpr std::array kBatterySignals{
    SignalSpec{"voltage", 0, 16, false, 0.01, 0.0, 0.0, 655.35, "V"},
    SignalSpec{"current", 16, 16, true, 0.01, 0.0, -327.68, 327.67, "A"},
    SignalSpec{"charge", 32, 8, false, 0.5, 0.0, 0.0, 100.0, "%"},
    SignalSpec{"temperature", 40, 8, true, 1.0, 0.0, -128.0, 127.0, "degC"},
    kCounter, kCrc};

constexpr std::array<MessageSpec, kMessageKindCount> kMessages{{
    {MessageKind::kBaseEStop, can_id::kBaseEStop, "BASE_ESTOP", 8, Direction::kBaseToPlanner, 50,
     kEStopSignals},
    {MessageKind::kBaseHeartbeat, can_id::kBaseHeartbeat, "BASE_HEARTBEAT", 8,
     Direction::kBaseToPlanner, 100, kBaseHeartbeatSignals},
    {MessageKind::kPlannerVelocityCmd, can_id::kPlannerVelocityCmd, "PLANNER_VELOCITY_CMD", 8,
     Direction::kPlannerToBase, 20, kVelocitySignals},
    {MessageKind::kPlannerModeRequest, can_id::kPlannerModeRequest, "PLANNER_MODE_REQUEST", 8,
     Direction::kPlannerToBase, 0, kModeRequestSignals},
    {MessageKind::kPlannerHeartbeat, can_id::kPlannerHeartbeat, "PLANNER_HEARTBEAT", 8,
     Direction::kPlannerToBase, 100, kPlannerHeartbeatSignals},
    {MessageKind::kBaseStatePoseXy, can_id::kBaseStatePoseXy, "BASE_STATE_POSE_XY", 8,
     Direction::kBaseToPlanner, 20, kPoseXySignals},
    {MessageKind::kBaseStatePoseZYaw, can_id::kBaseStatePoseZYaw, "BASE_STATE_POSE_ZYAW", 8,
     Direction::kBaseToPlanner, 20, kPoseZYawSignals},
    {MessageKind::kBaseStateVel, can_id::kBaseStateVel, "BASE_STATE_VEL", 8,
     Direction::kBaseToPlanner, 20, kVelocitySignals},
    {MessageKind::kBaseStateAttitude, can_id::kBaseStateAttitude, "BASE_STATE_ATTITUDE", 8,
     Direction::kBaseToPlanner, 20, kAttitudeSignals},
    {MessageKind::kBaseFault, can_id::kBaseFault, "BASE_FAULT", 8, Direction::kBaseToPlanner, 1000,
     kFaultSignals},
    {MessageKind::kBaseBattery, can_id::kBaseBattery, "BASE_BATTERY", 8, Direction::kBaseToPlanner,
     1000, kBatterySignals},
}};

static_assert(std::variant_size_v<Message> == kMessageKindCount);

bool is_defined(BaseMode m) noexcept {
  switch (m) {
    case BaseMode::kUnknown:
    case BaseMode::kSitting:
    case BaseMode::kStanding:
    case BaseMode::kWalking:
    case BaseMode::kDisarmed:
    case BaseMode::kArmed:
    case BaseMode::kTakingOff:
    case BaseMode::kFlying:
    case BaseMode::kLanding:
    case BaseMode::kFault:
      return true;
  }
  return false;
}

// Signal access by index into the message's table (order fixed above).
struct Writer {
  CanFrame frame{};
  const MessageSpec& spec;
  EncodeStats* stats;
  void set(std::size_t i, double v) noexcept { set_physical(frame, spec.signals[i], v, stats); }
  void set(std::size_t i, bool b) noexcept { set(i, b ? 1.0 : 0.0); }
  CanFrame finish(std::uint8_t counter) noexcept {
    seal_frame(frame, counter);
    return frame;
  }
};

Writer writer(MessageKind kind, EncodeStats* stats) noexcept {
  const MessageSpec& spec = message_spec(kind);
  Writer w{CanFrame{}, spec, stats};
  w.frame.id = spec.id;
  w.frame.dlc = spec.dlc;
  return w;
}

double wrap_pi(double a) noexcept {
  if (!std::isfinite(a)) return a;
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  a = std::remainder(a, kTwoPi);  // in [-pi, pi]
  return a;
}

struct Reader {
  const CanFrame& frame;
  const MessageSpec& spec;
  double phys(std::size_t i) const noexcept { return get_physical(frame, spec.signals[i]); }
  bool flag(std::size_t i) const noexcept { return get_raw(frame, spec.signals[i]) != 0; }
  std::int64_t raw(std::size_t i) const noexcept { return get_raw(frame, spec.signals[i]); }
};

}  // namespace

std::span<const MessageSpec> protocol_messages() noexcept { return kMessages; }

const MessageSpec* find_message(std::uint32_t id) noexcept {
  for (const auto& m : kMessages) {
    if (m.id == id) return &m;
  }
  return nullptr;
}

const MessageSpec& message_spec(MessageKind kind) noexcept {
  return kMessages[static_cast<std::size_t>(kind)];
}

const SignalSpec* find_signal(const MessageSpec& msg, std::string_view name) noexcept {
  for (const auto& s : msg.signals) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

std::uint64_t get_raw_bits(const std::array<std::uint8_t, 8>& data, std::uint8_t start_bit,
                           std::uint8_t length) noexcept {
  std::uint64_t word = 0;
  for (std::size_t i = 0; i < 8; ++i) word |= std::uint64_t{data[i]} << (8 * i);
  if (length == 0 || start_bit >= 64) return 0;
  const std::uint64_t mask = length >= 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << length) - 1);
  return (word >> start_bit) & mask;
}

void set_raw_bits(std::array<std::uint8_t, 8>& data, std::uint8_t start_bit, std::uint8_t length,
                  std::uint64_t raw) noexcept {
  if (length == 0 || start_bit >= 64) return;
  std::uint64_t word = 0;
  for (std::size_t i = 0; i < 8; ++i) word |= std::uint64_t{data[i]} << (8 * i);
  const std::uint64_t mask = length >= 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << length) - 1);
  word = (word & ~(mask << start_bit)) | ((raw & mask) << start_bit);
  for (std::size_t i = 0; i < 8; ++i) data[i] = static_cast<std::uint8_t>(word >> (8 * i));
}

std::int64_t get_raw(const CanFrame& frame, const SignalSpec& sig) noexcept {
  const std::uint64_t bits = get_raw_bits(frame.data, sig.start_bit, sig.length);
  if (sig.is_signed && sig.length < 64 && ((bits >> (sig.length - 1)) & 1u) != 0) {
    return static_cast<std::int64_t>(bits) - (std::int64_t{1} << sig.length);
  }
  return static_cast<std::int64_t>(bits);
}

double get_physical(const CanFrame& frame, const SignalSpec& sig) noexcept {
  return static_cast<double>(get_raw(frame, sig)) * sig.factor + sig.offset;
}

bool set_physical(CanFrame& frame, const SignalSpec& sig, double value,
                  EncodeStats* stats) noexcept {
  bool exact = true;
  if (!std::isfinite(value)) {
    value = std::clamp(0.0, sig.min, sig.max);
    exact = false;
    if (stats != nullptr) ++stats->non_finite;
  } else if (value < sig.min || value > sig.max) {
    value = std::clamp(value, sig.min, sig.max);
    exact = false;
    if (stats != nullptr) ++stats->saturated;
  }
  // Raw limits of the field and of the physical range (the tighter wins).
  const std::int64_t field_min = sig.is_signed ? -(std::int64_t{1} << (sig.length - 1)) : 0;
  const std::int64_t field_max = sig.is_signed ? (std::int64_t{1} << (sig.length - 1)) - 1
                                               : (std::int64_t{1} << sig.length) - 1;
  // The protocol's ranges are whole multiples of the factor (checked by the DBC test).
  const std::int64_t range_min = std::llround((sig.min - sig.offset) / sig.factor);
  const std::int64_t range_max = std::llround((sig.max - sig.offset) / sig.factor);
  const std::int64_t lo = std::max(field_min, range_min);
  const std::int64_t hi = std::min(field_max, range_max);
  std::int64_t raw = std::llround((value - sig.offset) / sig.factor);
  raw = std::clamp(raw, lo, hi);
  set_raw_bits(frame.data, sig.start_bit, sig.length, static_cast<std::uint64_t>(raw));
  return exact;
}

std::uint8_t crc8_sae_j1850(std::span<const std::uint8_t> bytes) noexcept {
  std::uint8_t crc = 0xFF;
  for (const std::uint8_t b : bytes) {
    crc ^= b;
    for (int i = 0; i < 8; ++i) {
      crc = (crc & 0x80u) != 0 ? static_cast<std::uint8_t>((crc << 1) ^ 0x1Du)
                               : static_cast<std::uint8_t>(crc << 1);
    }
  }
  return static_cast<std::uint8_t>(crc ^ 0xFFu);
}

std::uint8_t frame_crc(const CanFrame& frame) noexcept {
  std::array<std::uint8_t, 9> bytes{};
  bytes[0] = static_cast<std::uint8_t>(frame.id & 0xFFu);
  bytes[1] = static_cast<std::uint8_t>((frame.id >> 8) & 0x07u);
  for (std::size_t i = 0; i < kCrcByte; ++i) bytes[2 + i] = frame.data[i];
  return crc8_sae_j1850(bytes);
}

void seal_frame(CanFrame& frame, std::uint8_t counter) noexcept {
  set_raw_bits(frame.data, kCounterStartBit, kCounterLength, counter % kCounterModulo);
  frame.data[kCrcByte] = frame_crc(frame);
}

std::uint8_t frame_counter(const CanFrame& frame) noexcept {
  return static_cast<std::uint8_t>(get_raw_bits(frame.data, kCounterStartBit, kCounterLength));
}

// Signal indices below follow the tables at the top of this file.
CanFrame encode(const EStop& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kBaseEStop, stats);
  w.set(0, msg.active);
  w.set(1, msg.source_button);
  w.set(2, msg.source_remote);
  w.set(3, msg.source_base);
  return w.finish(counter);
}

CanFrame encode(const BaseHeartbeat& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kBaseHeartbeat, stats);
  w.set(0, static_cast<double>(msg.mode));
  w.set(1, static_cast<double>(msg.kind));
  w.set(2, msg.ready);
  w.set(3, msg.fault_present);
  w.set(4, msg.estop_active);
  w.set(5, msg.motors_powered);
  w.set(6, msg.low_battery);
  w.set(7, msg.command_timeout);
  w.set(8, static_cast<double>(msg.protocol_version));
  return w.finish(counter);
}

namespace {
template <class V>
CanFrame encode_velocity(MessageKind kind, const V& msg, std::uint8_t counter,
                         EncodeStats* stats) noexcept {
  Writer w = writer(kind, stats);
  w.set(0, msg.vx_mps);
  w.set(1, msg.vy_mps);
  w.set(2, msg.vz_mps);
  w.set(3, msg.yaw_rate_radps);
  return w.finish(counter);
}
}  // namespace

CanFrame encode(const VelocityCommand& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  return encode_velocity(MessageKind::kPlannerVelocityCmd, msg, counter, stats);
}

CanFrame encode(const ModeRequestMsg& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kPlannerModeRequest, stats);
  w.set(0, static_cast<double>(msg.mode));
  return w.finish(counter);
}

CanFrame encode(const PlannerHeartbeat& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kPlannerHeartbeat, stats);
  w.set(0, static_cast<double>(msg.state));
  w.set(1, msg.stop_request);
  w.set(2, static_cast<double>(msg.uptime_s));
  return w.finish(counter);
}

CanFrame encode(const StatePoseXy& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kBaseStatePoseXy, stats);
  w.set(0, msg.x_m);
  w.set(1, msg.y_m);
  w.set(2, msg.pose_valid);
  return w.finish(counter);
}

CanFrame encode(const StatePoseZYaw& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kBaseStatePoseZYaw, stats);
  w.set(0, msg.z_m);
  w.set(1, wrap_pi(msg.yaw_rad));
  return w.finish(counter);
}

CanFrame encode(const StateVel& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  return encode_velocity(MessageKind::kBaseStateVel, msg, counter, stats);
}

CanFrame encode(const StateAttitude& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kBaseStateAttitude, stats);
  w.set(0, wrap_pi(msg.roll_rad));
  w.set(1, msg.pitch_rad);
  return w.finish(counter);
}

CanFrame encode(const FaultReport& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kBaseFault, stats);
  w.set(0, static_cast<double>(msg.code));
  w.set(1, static_cast<double>(msg.subsystem));
  w.set(2, static_cast<double>(msg.severity));
  w.set(3, msg.active);
  w.set(4, static_cast<double>(msg.active_count));
  return w.finish(counter);
}

CanFrame encode(const Battery& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  Writer w = writer(MessageKind::kBaseBattery, stats);
  w.set(0, msg.voltage_v);
  w.set(1, msg.current_a);
  w.set(2, msg.charge_pct);
  w.set(3, msg.temperature_c);
  return w.finish(counter);
}

CanFrame encode(const Message& msg, std::uint8_t counter, EncodeStats* stats) noexcept {
  return std::visit([&](const auto& m) noexcept { return encode(m, counter, stats); }, msg);
}

std::string_view to_string(DecodeStatus status) noexcept {
  switch (status) {
    case DecodeStatus::kOk: return "ok";
    case DecodeStatus::kNotDataFrame: return "not a standard data frame";
    case DecodeStatus::kUnknownId: return "unknown id";
    case DecodeStatus::kBadDlc: return "bad dlc";
    case DecodeStatus::kBadCrc: return "bad crc";
    case DecodeStatus::kBadValue: return "undefined enumeration value";
  }
  return "?";
}

Decoded decode(const CanFrame& frame) noexcept {
  Decoded out{};
  if ((frame.flags & (can_flag::kExtended | can_flag::kRemote | can_flag::kError)) != 0 ||
      frame.id > kStandardIdMask) {
    out.status = DecodeStatus::kNotDataFrame;
    return out;
  }
  const MessageSpec* spec = find_message(frame.id);
  if (spec == nullptr) {
    out.status = DecodeStatus::kUnknownId;
    return out;
  }
  out.kind = spec->kind;
  if (frame.dlc != spec->dlc) {
    out.status = DecodeStatus::kBadDlc;
    return out;
  }
  if (frame.data[kCrcByte] != frame_crc(frame)) {
    out.status = DecodeStatus::kBadCrc;
    return out;
  }
  out.counter = frame_counter(frame);
  const Reader r{frame, *spec};
  out.status = DecodeStatus::kOk;
  switch (spec->kind) {
    case MessageKind::kBaseEStop:
      out.message = EStop{r.flag(0), r.flag(1), r.flag(2), r.flag(3)};
      break;
    case MessageKind::kBaseHeartbeat: {
      BaseHeartbeat hb{};
      hb.mode = static_cast<BaseMode>(r.raw(0));
      const std::int64_t kind = r.raw(1);
      if (!is_defined(hb.mode) || kind > 2) {
        out.status = DecodeStatus::kBadValue;
        break;
      }
      hb.kind = static_cast<BaseKind>(kind);
      hb.ready = r.flag(2);
      hb.fault_present = r.flag(3);
      hb.estop_active = r.flag(4);
      hb.motors_powered = r.flag(5);
      hb.low_battery = r.flag(6);
      hb.command_timeout = r.flag(7);
      hb.protocol_version = static_cast<std::uint8_t>(r.raw(8));
      out.message = hb;
      break;
    }
    case MessageKind::kPlannerVelocityCmd:
      out.message = VelocityCommand{r.phys(0), r.phys(1), r.phys(2), r.phys(3)};
      break;
    case MessageKind::kPlannerModeRequest: {
      const std::int64_t mode = r.raw(0);
      if (mode > static_cast<std::int64_t>(ModeRequest::kDisarm)) {
        out.status = DecodeStatus::kBadValue;
        break;
      }
      out.message = ModeRequestMsg{static_cast<ModeRequest>(mode)};
      break;
    }
    case MessageKind::kPlannerHeartbeat: {
      const std::int64_t state = r.raw(0);
      if (state > static_cast<std::int64_t>(PlannerState::kFault)) {
        out.status = DecodeStatus::kBadValue;
        break;
      }
      out.message = PlannerHeartbeat{static_cast<PlannerState>(state), r.flag(1),
                                     static_cast<std::uint16_t>(r.raw(2))};
      break;
    }
    case MessageKind::kBaseStatePoseXy:
      out.message = StatePoseXy{r.phys(0), r.phys(1), r.flag(2)};
      break;
    case MessageKind::kBaseStatePoseZYaw:
      out.message = StatePoseZYaw{r.phys(0), r.phys(1)};
      break;
    case MessageKind::kBaseStateVel:
      out.message = StateVel{r.phys(0), r.phys(1), r.phys(2), r.phys(3)};
      break;
    case MessageKind::kBaseStateAttitude: {
      // The 16-bit fields hold more than the ranges: a raw value beyond
      // them is not an angle this protocol sends.
      // Compared as raw steps (the limits are whole steps; see set_physical).
      const std::int64_t roll = r.raw(0);
      const std::int64_t pitch = r.raw(1);
      if (std::llabs(roll) > std::llround(kRollLimitRad / kAngleStepRad) ||
          std::llabs(pitch) > std::llround(kPitchLimitRad / kAngleStepRad)) {
        out.status = DecodeStatus::kBadValue;
        break;
      }
      out.message = StateAttitude{r.phys(0), r.phys(1)};
      break;
    }
    case MessageKind::kBaseFault:
      out.message = FaultReport{static_cast<std::uint16_t>(r.raw(0)),
                                static_cast<std::uint8_t>(r.raw(1)),
                                static_cast<FaultSeverity>(r.raw(2)), r.flag(3),
                                static_cast<std::uint8_t>(r.raw(4))};
      break;
    case MessageKind::kBaseBattery: {
      const double charge = r.phys(2);
      if (charge > 100.0) {
        out.status = DecodeStatus::kBadValue;
        break;
      }
      out.message = Battery{r.phys(0), r.phys(1), charge, r.phys(3)};
      break;
    }
  }
  return out;
}

}  // namespace stage::fw
