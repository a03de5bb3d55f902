// The controller thread's per-tick work (DESIGN.md section 3, controller row:
// fixed rate, NMPC on the current segment and state, safety supervision, no
// allocation after start). Pure: tick(now, inputs) takes time and inputs as
// values and returns the command; the thread wrapper (controller_thread.hpp)
// reads the clock and the lock-free boxes.
// Per tick: (re)load the segment when its id changes, project the robot onto
// it, build the horizon reference, shift the warm start by one period, run
// the NMPC, then the supervisor, whose output is the command and the next
// tick's "last applied input".
// Reversal brake (docs/control.md, "Reversals"): a new segment whose first
// stretch points more than 90 degrees away from the way the base is moving
// (faster than kReversalSpeedMps) is not tracked at once. The base first
// brakes along its own velocity at the supervisor's decel_mps2, so it stops
// on the way it was cleared to go, and the NMPC takes over once it is
// slower than kReversalSpeedMps. Tracked at speed, the NMPC turns the body
// round while it brakes and sweeps it sideways through the turn (0.35 m in
// the closed-loop test), past the planner's margin.
// Real-time safety: tick(), record_timing() and the accessors are noexcept,
// allocation-free and real-time safe; the constructor allocates the trackers
// (hundreds of kB) and may throw on a bad config.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>

#include "stage/control/control_config.hpp"
#include "stage/control/nmpc_tracker.hpp"
#include "stage/control/path_reference.hpp"
#include "stage/control/supervisor.hpp"
#include "stage/control/types.hpp"
#include "stage/core/latency_histogram.hpp"

namespace stage::control {

/// The values one tick reads.
struct LoopInputs {
  bool has_state = false;
  RobotState state{};
  const PathSegment* segment = nullptr;  ///< latest segment; nullptr: none yet
  BaseStatus base{};
  bool shutdown = false;  ///< the process is stopping: ramp to rest (Supervisor), no recovery
};

/// What one tick produced.
struct TickOutput {
  VelocityCommand command{};  ///< send this to the base
  SupervisorMode mode = SupervisorMode::kIdle;
  TransitionReason reason = TransitionReason::kNone;
  bool solved = false;        ///< the NMPC ran this tick
  NmpcSolveInfo solve{};
  double cross_track_m = 0.0;
  double progress_m = 0.0;
  bool segment_complete = false;
  /// The segment being tracked (0 before the first); its length and whether
  /// it was refused (empty, too long, non-finite).
  std::uint32_t segment_id = 0;
  double segment_length_m = 0.0;
  bool segment_rejected = false;
};

/// A snapshot of the loop's counters (ControllerLoop::counters()).
struct LoopCounters {
  std::uint64_t ticks = 0;
  std::uint64_t solves = 0;
  std::uint64_t solver_failures = 0;     ///< invalid input or numerical error
  std::uint64_t qp_not_converged = 0;    ///< iteration cap reached (result still used)
  std::uint64_t segments_loaded = 0;
  std::uint64_t segments_rejected = 0;   ///< empty, too long or non-finite
  std::uint64_t bad_states = 0;          ///< non-finite robot state
  std::uint64_t deadline_misses = 0;     ///< finished after scheduled + period
  std::uint64_t overruns = 0;            ///< compute took longer than the period
  std::uint64_t late_starts = 0;         ///< started a whole period or more late
  std::uint64_t reversal_brakes = 0;     ///< new segments braked for before tracking (reversals)
};

class ControllerLoop {
 public:
  /// Below this speed a new segment is tracked at once, whatever its direction.
  static constexpr double kReversalSpeedMps = 0.1;

  explicit ControllerLoop(const ControlConfig& config);
  ~ControllerLoop();
  ControllerLoop(const ControllerLoop&) = delete;
  ControllerLoop& operator=(const ControllerLoop&) = delete;

  /// One control tick at `now`. Real-time safe.
  TickOutput tick(Time now, const LoopInputs& in) noexcept;

  /// Timing of one tick, from the thread wrapper: when it was due, when it
  /// started and when it finished. Updates the deadline counters and the
  /// latency (finished - started) and wake-up (started - scheduled)
  /// histograms. Real-time safe.
  void record_timing(Time scheduled, Time started, Time finished) noexcept;

  /// Any thread: a snapshot of the counters (each exact, read one by one).
  LoopCounters counters() const noexcept;
  const stage::core::LatencyHistogram& latency() const noexcept { return latency_; }
  const stage::core::LatencyHistogram& wakeup_latency() const noexcept { return wakeup_; }
  Supervisor& supervisor() noexcept { return supervisor_; }
  const ControlConfig& config() const noexcept { return config_; }
  Duration period() const noexcept { return period_; }

 private:
  template <class Tracker>
  void solve_with(Tracker& tracker, const RobotState& s, TickOutput& out) noexcept;
  /// Does the loaded path's first 0.3 m point more than 90 degrees away from
  /// the last command's velocity (in the world, at heading s.yaw_rad), and
  /// is that faster than kReversalSpeedMps?
  bool reverses(const RobotState& s) const noexcept;

  ControlConfig config_;
  Duration period_;
  PathReference path_;
  Supervisor supervisor_;
  std::unique_ptr<LeggedTracker> legged_;
  std::unique_ptr<AerialTracker> aerial_;
  std::unique_ptr<LeggedTracker::Reference> legged_ref_;
  std::unique_ptr<AerialTracker::Reference> aerial_ref_;
  bool have_segment_ = false;
  bool segment_valid_ = false;
  bool segment_complete_ = false;
  std::uint32_t segment_id_ = 0;
  bool solved_last_ = false;
  bool braking_ = false;  // reversal brake (see the file comment)
  VelocityCommand requested_{};
  // Single-writer counters (the controller thread), readable from any thread.
  struct AtomicCounters {
    std::atomic<std::uint64_t> ticks{0}, solves{0}, solver_failures{0}, qp_not_converged{0},
        segments_loaded{0}, segments_rejected{0}, bad_states{0}, deadline_misses{0}, overruns{0},
        late_starts{0}, reversal_brakes{0};
  };
  static void bump(std::atomic<std::uint64_t>& c) noexcept {
    c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }
  AtomicCounters counters_;
  stage::core::LatencyHistogram latency_;
  stage::core::LatencyHistogram wakeup_;
};

}  // namespace stage::control
