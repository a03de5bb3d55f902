// Safety supervisor of the controller (DESIGN.md section 8: "the controller
// owns the last word"). Pure: update(now, inputs) -> {mode, command}.
//  - a stale segment, stale state, lost base link/heartbeat, planner fault,
//    solver failure or a non-finite command ends in a controlled stop: every
//    axis ramps to zero (linear speed at decel_mps2 along its direction, yaw
//    rate at yaw_decel_radps2), then holds zero until the fault clears;
//  - an e-stop gives zero at once and stays latched until estop_reset while
//    the e-stop is no longer asserted;
//  - a shutdown (the process is stopping) is a controlled stop that never
//    recovers: the robot comes to rest before the controller thread exits;
//  - every output is clamped to the configured limits and acceleration, and
//    is always finite;
//  - every mode transition is recorded as {time, from, to, reason} into a
//    fixed lock-free ring that a non-real-time thread drains.
// Real-time safety: update() and the accessors are noexcept, allocation-free
// and real-time safe (controller thread); pop_event_from_non_rt() is for the
// one consumer thread. The constructor validates and may throw.
#pragma once

#include <cstdint>
#include <string_view>

#include "stage/control/control_config.hpp"
#include "stage/control/types.hpp"
#include "stage/core/spsc_queue.hpp"

namespace stage::control {

enum class SupervisorMode : std::uint8_t {
  kIdle,      ///< no active segment: zero command (ramped)
  kTracking,  ///< NMPC commands pass, within limits
  kStopping,  ///< controlled stop after a fault
  kStopped,   ///< stopped after a fault, waiting for it to clear
  kEstop      ///< zero, latched until reset
};

enum class TransitionReason : std::uint8_t {
  kNone,
  kSegmentStarted,
  kSegmentComplete,
  kNoSegment,
  kStaleSegment,
  kStaleState,
  kLinkLost,
  kEstop,
  kEstopReset,
  kPlannerFault,
  kSolverFailure,
  kNonFiniteCommand,
  kStopComplete,
  kRecovered,
  kShutdown
};

std::string_view to_string(SupervisorMode mode) noexcept;
std::string_view to_string(TransitionReason reason) noexcept;

/// What the supervisor checks each tick.
struct SupervisorInputs {
  bool has_state = false;
  Time state_stamp{};          ///< stamp of the latest robot state
  bool has_segment = false;    ///< a segment is loaded
  Time segment_stamp{};        ///< last time the planner issued/confirmed it
  bool segment_complete = false;
  BaseStatus base{};
  bool solver_ok = true;       ///< false when the NMPC failed this tick
  VelocityCommand requested{}; ///< the NMPC's command (used only while tracking)
  bool shutdown = false;       ///< the process is stopping: controlled stop, no recovery
};

struct SupervisorOutput {
  SupervisorMode mode = SupervisorMode::kIdle;
  TransitionReason reason = TransitionReason::kNone;  ///< of the latest transition
  VelocityCommand command{};  ///< the command to send; finite and within limits
  bool limited = false;       ///< the requested command was clamped this tick
};

/// One mode transition.
struct SupervisorEvent {
  Time time{};
  SupervisorMode from = SupervisorMode::kIdle;
  SupervisorMode to = SupervisorMode::kIdle;
  TransitionReason reason = TransitionReason::kNone;
};

class Supervisor {
 public:
  static constexpr std::size_t kEventCapacity = 64;
  using EventQueue =
      stage::core::SpscQueue<SupervisorEvent, kEventCapacity, stage::core::QueuePolicy::kDropOldest>;

  /// Validates the config (throws std::invalid_argument).
  explicit Supervisor(const ControlConfig& config);

  /// One tick at `now`. Real-time safe.
  SupervisorOutput update(Time now, const SupervisorInputs& in) noexcept;

  /// Forgets the last output and returns to idle (not an e-stop reset).
  void reset(Time now) noexcept;

  SupervisorMode mode() const noexcept { return mode_; }
  const VelocityCommand& last_command() const noexcept { return last_; }
  std::uint64_t transitions() const noexcept { return transitions_; }
  /// The last command ramped down over dt_s along its own direction at
  /// decel_mps2 (the yaw rate at yaw_decel_radps2): the controlled stop's
  /// step, also the controller loop's reversal brake. Real-time safe.
  VelocityCommand ramp_down(double dt_s) const noexcept;

  /// The non-RT consumer thread: next recorded transition, false when none.
  [[nodiscard]] bool pop_event_from_non_rt(SupervisorEvent& out) noexcept { return events_.pop(out); }
  /// Events lost because the ring was full (oldest dropped).
  std::uint64_t events_dropped() const noexcept { return events_.stats().dropped; }

 private:
  TransitionReason fault(Time now, const SupervisorInputs& in) const noexcept;
  void transition(Time now, SupervisorMode to, TransitionReason reason) noexcept;
  VelocityCommand limit(const VelocityCommand& requested, double dt_s, bool& limited) const noexcept;

  ControlLimits limits_;
  SupervisorOptions options_;
  Duration period_;
  SupervisorMode mode_ = SupervisorMode::kIdle;
  TransitionReason reason_ = TransitionReason::kNone;
  VelocityCommand last_{};
  bool have_last_time_ = false;
  Time last_time_{};
  std::uint64_t transitions_ = 0;
  EventQueue events_;
};

}  // namespace stage::control
