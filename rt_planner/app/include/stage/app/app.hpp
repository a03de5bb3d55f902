// stage_planner's lifecycle (DESIGN.md section 3, "main: config, start-up,
// liveness of every thread -> sd_notify WATCHDOG=1"):
//  1. lock memory when process.mlockall is set (reported; fatal only with
//     process.require_rt);
//  2. start every registered Component (each spawns its threads from the
//     thread table through the ThreadLauncher interface, with liveness slots);
//  3. supervise on the main thread: Supervisor decides READY=1, STATUS=,
//     WATCHDOG=1 (only while every thread is alive) from
//     LivenessRegistry::check; the loop waits with ppoll on the stop signal fd
//     and an eventfd, with a timeout to the next check or pet (no busy loop);
//  4. on SIGTERM/SIGINT or request_stop(): STOPPING=1, stop and join the
//     components that drive actuators first (the controller brings the robot
//     to rest while the sensors and the firmware link still run), then every
//     other component; return the exit code;
//  5. an exception out of any thread body is caught where the thread starts:
//     the thread's name and the exception are logged and sent as STATUS=,
//     every component is told (Component::on_process_fault: the controller
//     stops the robot), the process stops as in 4 and exits 1, so that
//     systemd restarts it (Restart=on-failure);
//  6. SIGUSR1: the operator's e-stop reset (Component::on_operator_estop_reset).
// Not real-time safe: App runs on the main thread only.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "stage/app/app_config.hpp"
#include "stage/app/component.hpp"
#include "stage/app/log.hpp"
#include "stage/app/sd_notify.hpp"
#include "stage/app/supervisor.hpp"
#include "stage/core/liveness.hpp"

namespace stage::app {

/// Blocks SIGTERM, SIGINT and SIGUSR1 in the calling thread (threads created
/// later inherit the mask) and returns a signalfd that reads them. Call in
/// main() before any thread exists. Throws std::runtime_error on failure.
int make_stop_signal_fd();

/// Called on every component thread itself, right before its body runs and
/// right after it returned or threw (e.g. the tests' allocation counter on
/// the assembled threads). Both must be real-time safe.
class ThreadObserver {
 public:
  virtual ~ThreadObserver() = default;
  virtual void on_thread_start(std::string_view thread_name) noexcept = 0;
  virtual void on_thread_exit(std::string_view thread_name) noexcept = 0;
};

class App final : private ThreadLauncher {
 public:
  /// `watchdog_timeout`: systemd's WATCHDOG_USEC (watchdog_from_environment());
  /// ignored when config.process.watchdog is false.
  App(AppConfig config, const Logger& log, Notifier notifier,
      std::optional<core::Duration> watchdog_timeout);
  ~App() override;
  App(const App&) = delete;
  App& operator=(const App&) = delete;

  /// Before run(): the component is started in the order added.
  void add_component(std::unique_ptr<Component> component);

  /// Before run(): an observer of every thread's start and end (not owned).
  void set_thread_observer(ThreadObserver* observer) noexcept { observer_ = observer; }

  /// The whole lifecycle; returns kExitOk after an orderly stop, kExitRuntime
  /// when the start failed or a thread never came up. `stop_signal_fd`: from
  /// make_stop_signal_fd(), or -1 (stop only through request_stop()).
  int run(int stop_signal_fd = -1);

  /// Ends run() soon. Thread-safe and async-signal-safe (an eventfd write).
  void request_stop() noexcept;

  /// Any thread (thread entries): records that `thread_name` failed with
  /// `what` and wakes run(), which stops the process with exit code 1.
  void report_thread_failure(std::string_view thread_name, std::string_view what) noexcept;

  const AppConfig& config() const noexcept { return config_; }
  const core::LivenessRegistry& liveness() const noexcept { return liveness_; }

 private:
  core::RtThread spawn(std::string_view thread_name, ThreadBody body) override;
  const ThreadConfig& row(std::string_view thread_name) const override;

  void notify(const SupervisorActions& actions);
  void stop_components();
  /// Logs and reports the recorded thread failures; true when there was one.
  bool handle_thread_failures();

  AppConfig config_;
  const Logger& log_;
  Notifier notifier_;
  std::optional<core::Duration> watchdog_timeout_;
  core::LivenessRegistry liveness_;
  std::vector<std::unique_ptr<Component>> components_;
  std::size_t started_components_ = 0;
  std::vector<std::string> started_threads_;
  core::Time start_time_{};
  int stop_event_fd_ = -1;
  bool notify_failed_logged_ = false;
  ThreadObserver* observer_ = nullptr;
  std::atomic<bool> thread_failed_{false};
  std::mutex failures_mutex_;
  std::vector<std::string> failures_;  ///< "thread NAME: WHAT", guarded by failures_mutex_
  std::size_t failures_reported_ = 0;  ///< main thread
};

}  // namespace stage::app
