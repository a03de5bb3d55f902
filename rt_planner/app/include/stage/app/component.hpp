// How a component (lidar_rx, depth, fw_rx, controller, planner, telemetry of
// DESIGN.md section 3) joins the process: the app owns the thread table and
// the liveness registry, a component asks the app to start each of its
// threads from its row of the table and reports alive from its loop.
//
// Lifecycle, all on the main thread: Component::start(launcher) (configure:
// open sockets, allocate, spawn threads; may throw) -> the threads run ->
// request_stop() -> join(). A thread body gets a std::stop_token and a
// Heartbeat; it calls heartbeat(now) at least once per `period` of its row
// and returns soon after the stop is requested. An exception out of a body
// is caught by the app: the process reports it, stops in order (the robot is
// brought to rest) and exits 1 (docs/control.md, "Stops").
#pragma once

#include <functional>
#include <stop_token>
#include <string_view>

#include "stage/app/app_config.hpp"
#include "stage/core/liveness.hpp"
#include "stage/core/rt_thread.hpp"
#include "stage/core/time.hpp"

namespace stage::app {

/// The liveness report of one thread. Copyable; real-time safe.
class Heartbeat {
 public:
  Heartbeat() = default;
  Heartbeat(core::LivenessRegistry* registry, core::LivenessRegistry::Slot slot) noexcept
      : registry_(registry), slot_(slot) {}

  /// Reports the thread alive at `now`. Real-time safe, wait-free.
  void operator()(core::Time now) const noexcept {
    if (registry_ != nullptr) registry_->heartbeat(slot_, now);
  }

  /// For loops that take the registry and slot themselves, e.g.
  /// velodyne::LidarRx::run(stop, alive.registry(), alive.slot()).
  core::LivenessRegistry* registry() const noexcept { return registry_; }
  core::LivenessRegistry::Slot slot() const noexcept { return slot_; }

 private:
  core::LivenessRegistry* registry_ = nullptr;
  core::LivenessRegistry::Slot slot_{};
};

/// Body of a component thread: loops until `stop` is requested, calling
/// `alive(now)` at least once per period of its thread-table row.
using ThreadBody = std::function<void(std::stop_token stop, Heartbeat alive)>;

/// Given to Component::start by the app. Not real-time safe.
class ThreadLauncher {
 public:
  virtual ~ThreadLauncher() = default;
  /// Starts the thread-table row `thread_name` running `body`: registers its
  /// liveness slot (first deadline: start-up grace + liveness deadline),
  /// applies the row's scheduling (core::start_thread) and logs what was
  /// applied. Throws std::runtime_error when the name is not a row, the row is
  /// already started, or process.require_rt is set and the RT set-up was
  /// refused.
  virtual core::RtThread spawn(std::string_view thread_name, ThreadBody body) = 0;
  /// The row of a thread (period, deadline, scheduling), e.g. to size the
  /// thread's wait timeouts. Throws std::out_of_range for an unknown name.
  virtual const ThreadConfig& row(std::string_view thread_name) const = 0;
};

class Component {
 public:
  virtual ~Component() = default;
  /// For logs and STATUS, e.g. "velodyne".
  virtual std::string_view name() const noexcept = 0;
  /// Configure and start: open sockets, allocate, spawn every thread. Throws
  /// on failure (the app then stops what was started and exits 1).
  virtual void start(ThreadLauncher& launcher) = 0;
  /// Asks every thread to return (RtThread::request_stop, wake blocking
  /// waits). Thread-safe, does not block.
  virtual void request_stop() noexcept = 0;
  /// Waits until every thread returned. Called after request_stop().
  virtual void join() noexcept = 0;

  /// True for a component that moves the robot (the controller): the app
  /// stops and joins it first, while the sensors and the firmware link still
  /// run, so that it can bring the robot to rest.
  virtual bool drives_actuators() const noexcept { return false; }
  /// Main thread: a thread of the process failed; the process is about to
  /// stop (the controller stops the robot with reason planner_fault).
  virtual void on_process_fault() noexcept {}
  /// Main thread: the operator asked to clear a latched e-stop (SIGUSR1).
  virtual void on_operator_estop_reset() noexcept {}
  /// Main thread, every supervisor period (process.supervisor_period_ms)
  /// while the threads run: non-real-time work on behalf of a real-time
  /// thread, e.g. draining and logging the controller's supervisor events.
  virtual void on_supervise(core::Time /*now*/) noexcept {}
};

}  // namespace stage::app
