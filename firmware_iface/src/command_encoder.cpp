// Planner-side and base-side frame producers (docs/firmware_protocol.md 3-4).
#include "stage/fw/command_encoder.hpp"

#include <cmath>

namespace stage::fw {
namespace {

double finite_or_zero(double v, EncoderCounters& c) noexcept {
  if (std::isfinite(v)) return v;
  ++c.non_finite;
  return 0.0;
}

}  // namespace

template <class M>
CanFrame CommandEncoder::make(const M& msg, MessageKind kind, core::Time now) noexcept {
  auto& counter = next_counter_[static_cast<std::size_t>(kind)];
  EncodeStats stats{};
  CanFrame frame = encode(msg, counter, &stats);
  counter = static_cast<std::uint8_t>((counter + 1) % kCounterModulo);
  frame.timestamp = now;
  counters_.saturated += stats.saturated;
  counters_.non_finite += stats.non_finite;
  ++counters_.frames;
  return frame;
}

CanFrame CommandEncoder::velocity(const VelocityCommand& cmd, core::Time now) noexcept {
  const VelocityCommand clean{finite_or_zero(cmd.vx_mps, counters_),
                              finite_or_zero(cmd.vy_mps, counters_),
                              finite_or_zero(cmd.vz_mps, counters_),
                              finite_or_zero(cmd.yaw_rate_radps, counters_)};
  return make(clean, MessageKind::kPlannerVelocityCmd, now);
}

CanFrame CommandEncoder::stop(core::Time now) noexcept { return velocity(VelocityCommand{}, now); }

CanFrame CommandEncoder::mode(ModeRequest request, core::Time now) noexcept {
  return make(ModeRequestMsg{request}, MessageKind::kPlannerModeRequest, now);
}

CanFrame CommandEncoder::heartbeat(const PlannerHeartbeat& hb, core::Time now) noexcept {
  return make(hb, MessageKind::kPlannerHeartbeat, now);
}

template <class M>
CanFrame BaseFrameEncoder::make(const M& msg, std::uint8_t counter, core::Time now) noexcept {
  EncodeStats stats{};
  CanFrame frame = encode(msg, counter, &stats);
  frame.timestamp = now;
  counters_.saturated += stats.saturated;
  counters_.non_finite += stats.non_finite;
  ++counters_.frames;
  return frame;
}

std::uint8_t BaseFrameEncoder::next(MessageKind kind) noexcept {
  auto& counter = next_counter_[static_cast<std::size_t>(kind)];
  const std::uint8_t c = counter;
  counter = static_cast<std::uint8_t>((counter + 1) % kCounterModulo);
  return c;
}

CanFrame BaseFrameEncoder::estop(const EStop& msg, core::Time now) noexcept {
  return make(msg, next(MessageKind::kBaseEStop), now);
}

CanFrame BaseFrameEncoder::heartbeat(const BaseHeartbeat& msg, core::Time now) noexcept {
  return make(msg, next(MessageKind::kBaseHeartbeat), now);
}

StateFrames BaseFrameEncoder::state(const StatePoseXy& xy, const StatePoseZYaw& zyaw,
                                    const StateVel& vel, const StateAttitude& attitude,
                                    core::Time now) noexcept {
  const std::uint8_t c = next(MessageKind::kBaseStatePoseXy);
  return StateFrames{make(xy, c, now), make(zyaw, c, now), make(vel, c, now),
                     make(attitude, c, now)};
}

CanFrame BaseFrameEncoder::fault(const FaultReport& msg, core::Time now) noexcept {
  return make(msg, next(MessageKind::kBaseFault), now);
}

CanFrame BaseFrameEncoder::battery(const Battery& msg, core::Time now) noexcept {
  return make(msg, next(MessageKind::kBaseBattery), now);
}

}  // namespace stage::fw
