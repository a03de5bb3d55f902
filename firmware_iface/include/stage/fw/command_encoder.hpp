// Frame producers with rolling counters (docs/firmware_protocol.md sections
// 3-4): CommandEncoder is the planner side (velocity command, mode request,
// planner heartbeat); BaseFrameEncoder is the base side (used by the base
// firmware simulator and by tests). Each message ID has its own 4-bit counter
// that advances by one per frame; the four STATE_* frames of one sample share
// one counter value. All methods are real-time safe (noexcept, no allocation);
// one instance belongs to one thread.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "stage/fw/can_frame.hpp"
#include "stage/fw/codec.hpp"
#include "stage/fw/messages.hpp"

namespace stage::fw {

/// What the encoder had to sanitise, since construction.
struct EncoderCounters {
  std::uint64_t frames = 0;      ///< frames produced
  std::uint64_t saturated = 0;   ///< values clamped to a signal's range
  std::uint64_t non_finite = 0;  ///< NaN/inf values replaced (velocity: by 0)
};

/// Planner -> base frames. Called from the controller thread.
class CommandEncoder {
 public:
  /// PLANNER_VELOCITY_CMD. Out-of-range values saturate, NaN/inf become 0.
  CanFrame velocity(const VelocityCommand& cmd, core::Time now = {}) noexcept;
  /// A zero velocity command (controlled stop).
  CanFrame stop(core::Time now = {}) noexcept;
  /// PLANNER_MODE_REQUEST.
  CanFrame mode(ModeRequest request, core::Time now = {}) noexcept;
  /// PLANNER_HEARTBEAT.
  CanFrame heartbeat(const PlannerHeartbeat& hb, core::Time now = {}) noexcept;

  const EncoderCounters& counters() const noexcept { return counters_; }

 private:
  template <class M>
  CanFrame make(const M& msg, MessageKind kind, core::Time now) noexcept;

  std::array<std::uint8_t, kMessageKindCount> next_counter_{};
  EncoderCounters counters_{};
};

/// The four frames of one state sample (section 4), in send order.
struct StateFrames {
  static constexpr std::size_t kCount = 4;
  CanFrame pose_xy;
  CanFrame pose_zyaw;
  CanFrame vel;
  CanFrame attitude;  ///< BASE_STATE_ATTITUDE (protocol version 2)
  /// All four, in send order.
  [[nodiscard]] std::array<CanFrame, kCount> all() const noexcept {
    return {pose_xy, pose_zyaw, vel, attitude};
  }
};

/// Base -> planner frames (simulator, tests). Called from one thread.
class BaseFrameEncoder {
 public:
  CanFrame estop(const EStop& msg, core::Time now = {}) noexcept;
  CanFrame heartbeat(const BaseHeartbeat& msg, core::Time now = {}) noexcept;
  /// One state sample: four frames sharing the next state counter.
  StateFrames state(const StatePoseXy& xy, const StatePoseZYaw& zyaw, const StateVel& vel,
                    const StateAttitude& attitude, core::Time now = {}) noexcept;
  CanFrame fault(const FaultReport& msg, core::Time now = {}) noexcept;
  CanFrame battery(const Battery& msg, core::Time now = {}) noexcept;

  const EncoderCounters& counters() const noexcept { return counters_; }

 private:
  template <class M>
  CanFrame make(const M& msg, std::uint8_t counter, core::Time now) noexcept;
  std::uint8_t next(MessageKind kind) noexcept;

  std::array<std::uint8_t, kMessageKindCount> next_counter_{};
  EncoderCounters counters_{};
};

}  // namespace stage::fw
