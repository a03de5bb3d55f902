// Safety supervisor: see supervisor.hpp (DESIGN.md section 8).
#include "stage/control/supervisor.hpp"

#include <algorithm>
#include <cmath>

namespace stage::control {
namespace {

bool finite(const VelocityCommand& c) noexcept {
  return std::isfinite(c.vx_mps) && std::isfinite(c.vy_mps) && std::isfinite(c.vz_mps) &&
         std::isfinite(c.yaw_rate_radps);
}

double clamp_abs(double v, double limit) noexcept { return std::clamp(v, -limit, limit); }

// Moves `v` towards `target` by at most `step`.
double slew(double v, double target, double step) noexcept {
  return std::clamp(target, v - step, v + step);
}

}  // namespace

std::string_view to_string(SupervisorMode mode) noexcept {
  switch (mode) {
    case SupervisorMode::kIdle: return "idle";
    case SupervisorMode::kTracking: return "tracking";
    case SupervisorMode::kStopping: return "stopping";
    case SupervisorMode::kStopped: return "stopped";
    case SupervisorMode::kEstop: return "estop";
  }
  return "unknown";
}

std::string_view to_string(TransitionReason reason) noexcept {
  switch (reason) {
    case TransitionReason::kNone: return "none";
    case TransitionReason::kSegmentStarted: return "segment_started";
    case TransitionReason::kSegmentComplete: return "segment_complete";
    case TransitionReason::kNoSegment: return "no_segment";
    case TransitionReason::kStaleSegment: return "stale_segment";
    case TransitionReason::kStaleState: return "stale_state";
    case TransitionReason::kLinkLost: return "link_lost";
    case TransitionReason::kEstop: return "estop";
    case TransitionReason::kEstopReset: return "estop_reset";
    case TransitionReason::kPlannerFault: return "planner_fault";
    case TransitionReason::kSolverFailure: return "solver_failure";
    case TransitionReason::kNonFiniteCommand: return "non_finite_command";
    case TransitionReason::kStopComplete: return "stop_complete";
    case TransitionReason::kRecovered: return "recovered";
    case TransitionReason::kShutdown: return "shutdown";
  }
  return "unknown";
}

Supervisor::Supervisor(const ControlConfig& config)
    : limits_(config.limits), options_(config.supervisor), period_(config.period()) {
  validate(config);
}

void Supervisor::reset(Time now) noexcept {
  if (mode_ != SupervisorMode::kIdle) transition(now, SupervisorMode::kIdle, TransitionReason::kNone);
  last_ = VelocityCommand{};
  have_last_time_ = false;
}

void Supervisor::transition(Time now, SupervisorMode to, TransitionReason reason) noexcept {
  events_.push_drop_oldest(SupervisorEvent{now, mode_, to, reason});
  mode_ = to;
  reason_ = reason;
  ++transitions_;
}

TransitionReason Supervisor::fault(Time now, const SupervisorInputs& in) const noexcept {
  if (in.shutdown) return TransitionReason::kShutdown;
  const BaseStatus& b = in.base;
  if (!b.link_ok || now - b.heartbeat_stamp > options_.heartbeat_timeout)
    return TransitionReason::kLinkLost;
  if (!in.has_state || now - in.state_stamp > options_.state_timeout)
    return TransitionReason::kStaleState;
  if (b.planner_fault) return TransitionReason::kPlannerFault;
  const bool active = in.has_segment && !in.segment_complete;
  if (active && now - in.segment_stamp > options_.segment_timeout)
    return TransitionReason::kStaleSegment;
  if (active) {
    if (!in.solver_ok) return TransitionReason::kSolverFailure;
    if (!finite(in.requested)) return TransitionReason::kNonFiniteCommand;
  }
  return TransitionReason::kNone;
}

VelocityCommand Supervisor::ramp_down(double dt_s) const noexcept {
  VelocityCommand c = last_;
  const double v = std::sqrt(c.vx_mps * c.vx_mps + c.vy_mps * c.vy_mps + c.vz_mps * c.vz_mps);
  const double v_new = std::max(0.0, v - options_.decel_mps2 * dt_s);
  const double scale = v > 0.0 ? v_new / v : 0.0;
  c.vx_mps *= scale;
  c.vy_mps *= scale;
  c.vz_mps *= scale;
  const double w = std::abs(c.yaw_rate_radps);
  const double w_new = std::max(0.0, w - options_.yaw_decel_radps2 * dt_s);
  c.yaw_rate_radps = w > 0.0 ? std::copysign(w_new, c.yaw_rate_radps) : 0.0;
  return c;
}

VelocityCommand Supervisor::limit(const VelocityCommand& requested, double dt_s,
                                  bool& limited) const noexcept {
  VelocityCommand r = requested;  // a non-finite axis holds its last value
  if (!std::isfinite(r.vx_mps)) r.vx_mps = last_.vx_mps;
  if (!std::isfinite(r.vy_mps)) r.vy_mps = last_.vy_mps;
  if (!std::isfinite(r.vz_mps)) r.vz_mps = last_.vz_mps;
  if (!std::isfinite(r.yaw_rate_radps)) r.yaw_rate_radps = last_.yaw_rate_radps;
  const double dv = limits_.a_max_mps2 * dt_s;
  const double dw = limits_.yaw_acc_max_radps2 * dt_s;
  VelocityCommand c;
  c.vx_mps = slew(last_.vx_mps, clamp_abs(r.vx_mps, limits_.v_max_mps), dv);
  c.vy_mps = slew(last_.vy_mps, clamp_abs(r.vy_mps, limits_.v_max_mps), dv);
  c.vz_mps = slew(last_.vz_mps, clamp_abs(r.vz_mps, limits_.vz_max_mps), dv);
  c.yaw_rate_radps = slew(last_.yaw_rate_radps, clamp_abs(r.yaw_rate_radps, limits_.yaw_rate_max_radps), dw);
  limited = c.vx_mps != r.vx_mps || c.vy_mps != r.vy_mps || c.vz_mps != r.vz_mps ||
            c.yaw_rate_radps != r.yaw_rate_radps;
  return c;
}

SupervisorOutput Supervisor::update(Time now, const SupervisorInputs& in) noexcept {
  // Elapsed time since the last tick, sane even for a first or late tick.
  double dt_s = stage::core::to_seconds(period_);
  if (have_last_time_) {
    dt_s = std::clamp(stage::core::to_seconds(now - last_time_), 0.0, 4.0 * dt_s);
  }
  have_last_time_ = true;
  last_time_ = now;

  SupervisorOutput out;
  if (in.base.estop && mode_ != SupervisorMode::kEstop) {
    transition(now, SupervisorMode::kEstop, TransitionReason::kEstop);
  }
  if (mode_ == SupervisorMode::kEstop) {
    // Reset: hold zero in kStopped for this tick; recovery is judged next tick.
    if (in.base.estop_reset && !in.base.estop)
      transition(now, SupervisorMode::kStopped, TransitionReason::kEstopReset);
    last_ = VelocityCommand{};
    out.mode = mode_;
    out.reason = reason_;
    return out;
  }

  const TransitionReason f = fault(now, in);
  const bool active = in.has_segment && !in.segment_complete;
  if (f != TransitionReason::kNone) {
    if (mode_ == SupervisorMode::kTracking || mode_ == SupervisorMode::kIdle)
      transition(now, SupervisorMode::kStopping, f);
  } else if (mode_ == SupervisorMode::kStopped) {
    transition(now, active ? SupervisorMode::kTracking : SupervisorMode::kIdle,
               TransitionReason::kRecovered);
  } else if (mode_ == SupervisorMode::kIdle && active) {
    transition(now, SupervisorMode::kTracking, TransitionReason::kSegmentStarted);
  } else if (mode_ == SupervisorMode::kTracking && !active) {
    transition(now, SupervisorMode::kIdle,
               in.has_segment ? TransitionReason::kSegmentComplete : TransitionReason::kNoSegment);
  }

  if (mode_ == SupervisorMode::kTracking) {
    last_ = limit(in.requested, dt_s, out.limited);
  } else {
    last_ = ramp_down(dt_s);
    const bool still = last_.vx_mps == 0.0 && last_.vy_mps == 0.0 && last_.vz_mps == 0.0 &&
                       last_.yaw_rate_radps == 0.0;
    if (mode_ == SupervisorMode::kStopping && still)
      transition(now, SupervisorMode::kStopped, TransitionReason::kStopComplete);
  }
  if (!finite(last_)) last_ = VelocityCommand{};  // defensive: never emit NaN
  out.mode = mode_;
  out.reason = reason_;
  out.command = last_;
  return out;
}

}  // namespace stage::control
