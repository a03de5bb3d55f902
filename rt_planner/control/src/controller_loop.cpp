// Controller loop tick: see controller_loop.hpp.
#include "stage/control/controller_loop.hpp"

#include <algorithm>
#include <cmath>

namespace stage::control {

ControllerLoop::ControllerLoop(const ControlConfig& config)
    : config_(config), period_(config.period()), path_(config.path), supervisor_(config) {
  validate(config);
  if (config.robot_type == RobotType::kLegged) {
    legged_ = std::make_unique<LeggedTracker>(config);
    legged_ref_ = std::make_unique<LeggedTracker::Reference>();
  } else {
    aerial_ = std::make_unique<AerialTracker>(config);
    aerial_ref_ = std::make_unique<AerialTracker::Reference>();
  }
}

ControllerLoop::~ControllerLoop() = default;

template <class Tracker>
void ControllerLoop::solve_with(Tracker& tracker, const RobotState& s, TickOutput& out) noexcept {
  using State = typename Tracker::State;
  using Input = typename Tracker::Input;
  constexpr int kNu = Tracker::NU;
  State x0;
  if constexpr (Tracker::NX == 3) {
    x0 << s.x_m, s.y_m, s.yaw_rad;
  } else {
    x0 << s.x_m, s.y_m, s.z_m, s.yaw_rad;
  }
  const VelocityCommand& last = supervisor_.last_command();
  Input u_prev;
  if constexpr (kNu == 3) {
    u_prev << last.vx_mps, last.vy_mps, last.yaw_rate_radps;
  } else {
    u_prev << last.vx_mps, last.vy_mps, last.vz_mps, last.yaw_rate_radps;
  }
  auto& ref = [&]() -> typename Tracker::Reference& {
    if constexpr (Tracker::NX == 3) return *legged_ref_;
    else return *aerial_ref_;
  }();
  if (!tracker.build_reference(path_, x0, ref, out.cross_track_m, std::hypot(last.vx_mps, last.vy_mps))) return;
  out.progress_m = path_.progress_m();
  const Eigen::Vector3d p(s.x_m, s.y_m, s.z_m);
  const double tol = config_.path.goal_tolerance_m;
  if (path_.length_m() - out.progress_m <= tol && path_.distance_to_end(p) <= tol) {
    segment_complete_ = true;
    return;
  }
  if (solved_last_) {
    tracker.shift(stage::core::to_seconds(period_) / config_.step_s);
  } else {
    tracker.reset();
  }
  out.solve = tracker.solve(x0, u_prev, ref);
  out.solved = true;
  bump(counters_.solves);
  if (out.solve.status == NmpcStatus::kInvalidInput || out.solve.status == NmpcStatus::kNumericalError) {
    bump(counters_.solver_failures);
    return;
  }
  if (out.solve.status == NmpcStatus::kQpNotConverged) bump(counters_.qp_not_converged);
  const Input& u0 = tracker.inputs()[0];
  VelocityCommand& c = requested_;
  c.vx_mps = u0(0);
  c.vy_mps = u0(1);
  c.vz_mps = kNu == 4 ? u0(2) : 0.0;
  c.yaw_rate_radps = u0(kNu - 1);
}

bool ControllerLoop::reverses(const RobotState& s) const noexcept {
  const VelocityCommand& v = supervisor_.last_command();
  const double c = std::cos(s.yaw_rad), sn = std::sin(s.yaw_rad);
  const Eigen::Vector3d world(c * v.vx_mps - sn * v.vy_mps, sn * v.vx_mps + c * v.vy_mps,
                              config_.robot_type == RobotType::kLegged ? 0.0 : v.vz_mps);
  if (!world.allFinite() || world.norm() <= kReversalSpeedMps) return false;
  // The path's first stretch (a segment starts where the robot was when the
  // planner made it).
  Eigen::Vector3d d = path_.point_at(std::min(path_.length_m(), 0.3)) - path_.point_at(0.0);
  if (config_.robot_type == RobotType::kLegged) d.z() = 0.0;
  return d.norm() > 1e-6 && d.dot(world) < 0.0;
}

TickOutput ControllerLoop::tick(Time now, const LoopInputs& in) noexcept {
  bump(counters_.ticks);
  TickOutput out;
  // Segment: load when the planner sends a new one (id change).
  if (in.segment != nullptr && (!have_segment_ || in.segment->id != segment_id_)) {
    have_segment_ = true;
    segment_id_ = in.segment->id;
    segment_complete_ = false;
    segment_valid_ = path_.set_path(*in.segment, config_.robot_type == RobotType::kLegged);
    if (segment_valid_) bump(counters_.segments_loaded);
    else bump(counters_.segments_rejected);
    braking_ = false;
    const RobotState& s = in.state;
    if (segment_valid_ && in.has_state && supervisor_.mode() == SupervisorMode::kTracking && reverses(s)) {
      braking_ = true;
      bump(counters_.reversal_brakes);
    }
  }
  const RobotState& s = in.state;
  const bool state_ok = in.has_state && std::isfinite(s.x_m) && std::isfinite(s.y_m) &&
                        std::isfinite(s.z_m) && std::isfinite(s.yaw_rad);
  if (braking_) {
    const VelocityCommand& v = supervisor_.last_command();
    braking_ = std::sqrt(v.vx_mps * v.vx_mps + v.vy_mps * v.vy_mps + v.vz_mps * v.vz_mps) > kReversalSpeedMps;
  }
  if (in.has_state && !state_ok) bump(counters_.bad_states);

  SupervisorInputs si;
  si.has_state = state_ok;
  si.state_stamp = s.stamp;
  si.has_segment = have_segment_ && segment_valid_;
  si.segment_stamp = in.segment != nullptr ? in.segment->stamp : Time{};
  si.base = in.base;
  si.shutdown = in.shutdown;

  requested_ = VelocityCommand{};
  bool solved = false;
  if (braking_ && si.has_segment && state_ok && !in.shutdown) {
    // Along its own velocity (the controlled stop's ramp), then the NMPC from near rest.
    requested_ = supervisor_.ramp_down(stage::core::to_seconds(period_));
  } else if (si.has_segment && state_ok && !segment_complete_ && !in.shutdown &&
             supervisor_.mode() != SupervisorMode::kEstop) {
    if (legged_) solve_with(*legged_, s, out);
    else solve_with(*aerial_, s, out);
    solved = out.solved;
  }
  solved_last_ = solved && (out.solve.status == NmpcStatus::kOk ||
                            out.solve.status == NmpcStatus::kQpNotConverged);
  si.solver_ok = !solved || solved_last_;
  si.segment_complete = segment_complete_;
  si.requested = requested_;
  const SupervisorOutput so = supervisor_.update(now, si);
  out.command = so.command;
  out.mode = so.mode;
  out.reason = so.reason;
  out.segment_complete = segment_complete_;
  out.segment_id = have_segment_ ? segment_id_ : 0;
  out.segment_rejected = have_segment_ && !segment_valid_;
  if (have_segment_ && segment_valid_) {
    out.segment_length_m = path_.length_m();
    out.progress_m = path_.progress_m();
  }
  return out;
}

LoopCounters ControllerLoop::counters() const noexcept {
  constexpr auto r = std::memory_order_relaxed;
  LoopCounters c;
  c.ticks = counters_.ticks.load(r);
  c.solves = counters_.solves.load(r);
  c.solver_failures = counters_.solver_failures.load(r);
  c.qp_not_converged = counters_.qp_not_converged.load(r);
  c.segments_loaded = counters_.segments_loaded.load(r);
  c.segments_rejected = counters_.segments_rejected.load(r);
  c.bad_states = counters_.bad_states.load(r);
  c.deadline_misses = counters_.deadline_misses.load(r);
  c.overruns = counters_.overruns.load(r);
  c.late_starts = counters_.late_starts.load(r);
  c.reversal_brakes = counters_.reversal_brakes.load(r);
  return c;
}

void ControllerLoop::record_timing(Time scheduled, Time started, Time finished) noexcept {
  const Duration compute = finished - started;
  const Duration wake = started - scheduled;
  latency_.record(compute);
  wakeup_.record(wake);
  if (compute > period_) bump(counters_.overruns);
  if (wake >= period_) bump(counters_.late_starts);
  if (finished - scheduled > period_) bump(counters_.deadline_misses);
}

}  // namespace stage::control
