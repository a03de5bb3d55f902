// stage_planner's lifecycle and supervisor loop: see stage/app/app.hpp.
#include "stage/app/app.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/eventfd.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

#include "stage/app/command_line.hpp"

namespace stage::app {
namespace {

std::string errno_text(const char* what) {
  return std::string(what) + ": " + std::strerror(errno);
}

std::string ms_text(core::Duration d) {
  return std::to_string(static_cast<long long>(d.count() / 1'000'000));
}

timespec relative_timespec(core::Duration d) {
  if (d < core::Duration::zero()) d = core::Duration::zero();
  const auto ns = d.count();
  return timespec{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
}

}  // namespace

int make_stop_signal_fd() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGUSR1);
  if (pthread_sigmask(SIG_BLOCK, &set, nullptr) != 0) {
    throw std::runtime_error("cannot block SIGTERM/SIGINT/SIGUSR1");
  }
  const int fd = signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK);
  if (fd < 0) throw std::runtime_error(errno_text("signalfd"));
  return fd;
}

App::App(AppConfig config, const Logger& log, Notifier notifier,
         std::optional<core::Duration> watchdog_timeout)
    : config_(std::move(config)),
      log_(log),
      notifier_(std::move(notifier)),
      watchdog_timeout_(config_.process.watchdog ? watchdog_timeout : std::nullopt) {
  stop_event_fd_ = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (stop_event_fd_ < 0) throw std::runtime_error(errno_text("eventfd"));
}

App::~App() {
  stop_components();
  if (stop_event_fd_ >= 0) ::close(stop_event_fd_);
}

void App::add_component(std::unique_ptr<Component> component) {
  if (component) components_.push_back(std::move(component));
}

void App::request_stop() noexcept {
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(stop_event_fd_, &one, sizeof one);
}

void App::report_thread_failure(std::string_view thread_name, std::string_view what) noexcept {
  try {
    std::lock_guard<std::mutex> lock(failures_mutex_);
    failures_.push_back("thread " + std::string(thread_name) + " failed: " + std::string(what));
  } catch (...) {
    // Out of memory while reporting: the flag below still stops the process.
  }
  thread_failed_.store(true, std::memory_order_release);
  request_stop();
}

bool App::handle_thread_failures() {
  if (!thread_failed_.load(std::memory_order_acquire)) return false;
  std::vector<std::string> lines;
  {
    std::lock_guard<std::mutex> lock(failures_mutex_);
    lines.assign(failures_.begin() + static_cast<std::ptrdiff_t>(failures_reported_), failures_.end());
    failures_reported_ = failures_.size();
  }
  if (lines.empty() && failures_reported_ == 0) lines.emplace_back("a thread failed (no memory to say why)");
  for (const std::string& line : lines) {
    log_.error(line);
    SupervisorActions a;
    a.status = "failed: " + line;
    notify(a);
  }
  for (std::size_t i = 0; i < started_components_; ++i) components_[i]->on_process_fault();
  return true;
}

const ThreadConfig& App::row(std::string_view thread_name) const {
  const ThreadConfig* r = config_.find_thread(thread_name);
  if (r == nullptr) throw std::out_of_range("no thread '" + std::string(thread_name) + "' in the table");
  return *r;
}

core::RtThread App::spawn(std::string_view thread_name, ThreadBody body) {
  const ThreadConfig* r = config_.find_thread(thread_name);
  if (r == nullptr) {
    throw std::runtime_error("thread '" + std::string(thread_name) + "' is not in the thread table");
  }
  if (std::find(started_threads_.begin(), started_threads_.end(), thread_name) !=
      started_threads_.end()) {
    throw std::runtime_error("thread '" + std::string(thread_name) + "' is already started");
  }
  // The first report is due one liveness deadline after the start-up grace.
  const auto slot = liveness_.register_thread(
      thread_name, r->spec.liveness_deadline, start_time_ + config_.process.startup_grace);
  core::LivenessRegistry* registry = &liveness_;
  core::RtThread thread = core::start_thread(
      r->spec, [this, registry, slot, name = std::string(thread_name),
                body = std::move(body)](std::stop_token stop) noexcept {
        // Every thread's entry: an exception out of the body stops the
        // process in order instead of calling std::terminate (app.hpp, 5).
        if (observer_ != nullptr) observer_->on_thread_start(name);
        bool failed = true;
        try {
          body(stop, Heartbeat(registry, slot));
          failed = false;
        } catch (const std::exception& e) {
          if (observer_ != nullptr) observer_->on_thread_exit(name);
          report_thread_failure(name, e.what());
        } catch (...) {
          if (observer_ != nullptr) observer_->on_thread_exit(name);
          report_thread_failure(name, "unknown exception");
        }
        if (failed) return;
        if (observer_ != nullptr) observer_->on_thread_exit(name);
        // A body that returns on its own is a stall: it stays supervised.
        if (stop.stop_requested()) registry->retire(slot);
      });
  started_threads_.emplace_back(thread_name);
  const core::ThreadStartReport& report = thread.report();
  if (report.all_applied()) {
    log_.info("thread " + report.message);
  } else {
    log_.warn("thread " + report.message);
    if (config_.process.require_rt) {
      thread.request_stop();
      thread.join();
      liveness_.retire(slot);
      throw std::runtime_error("scheduling of thread '" + std::string(thread_name) +
                               "' was refused and process.require_rt is true");
    }
  }
  return thread;
}

void App::notify(const SupervisorActions& a) {
  if (!a.status.empty()) {
    const bool bad = a.status.starts_with("degraded") || a.status.starts_with("failed");
    log_.log(bad ? LogLevel::kWarn : LogLevel::kInfo, "status: " + a.status);
  }
  if (a.ready) log_.info("ready (READY=1)");
  if (a.watchdog) log_.debug("watchdog pet (WATCHDOG=1)");
  if (a.empty()) return;
  if (!notifier_.send(a.message()) && !notify_failed_logged_) {
    notify_failed_logged_ = true;  // once: a dead socket must not flood the log
    log_.warn(notifier_.last_error());
  }
}

void App::stop_components() {
  // First the components that move the robot: each one brings it to rest
  // while the sensors and the firmware link still run (app.hpp, 4).
  for (std::size_t i = 0; i < started_components_; ++i) {
    if (components_[i]->drives_actuators()) components_[i]->request_stop();
  }
  for (std::size_t i = 0; i < started_components_; ++i) {
    if (components_[i]->drives_actuators()) components_[i]->join();
  }
  // Then every other thread is asked to stop, and the components are joined
  // in start order: a consumer (planner) joins after its producers (lidar,
  // firmware) have flushed, and can take what they handed over last.
  for (std::size_t i = started_components_; i-- > 0;) {
    if (!components_[i]->drives_actuators()) components_[i]->request_stop();
  }
  for (std::size_t i = 0; i < started_components_; ++i) {
    if (!components_[i]->drives_actuators()) components_[i]->join();
  }
  started_components_ = 0;
}

int App::run(int stop_signal_fd) {
  start_time_ = core::MonotonicClock::now();
  log_.info("starting: robot " + config_.robot.name + " (" + std::string(to_string(config_.robot.type)) +
            ", " + std::string(to_string(config_.planning_space())) + " planning)");
  if (watchdog_timeout_) {
    log_.info("systemd watchdog " + ms_text(*watchdog_timeout_) + " ms: WATCHDOG=1 every " +
              ms_text(*watchdog_timeout_ / 2) + " ms while every thread is alive");
  } else {
    log_.info(config_.process.watchdog ? "no systemd watchdog requested (WATCHDOG_USEC unset)"
                                       : "systemd watchdog disabled by process.watchdog");
  }

  SupervisorOptions sup_options;
  sup_options.watchdog_timeout = watchdog_timeout_;
  sup_options.check_period = config_.process.supervisor_period;
  Supervisor supervisor(sup_options);
  notify(supervisor.start(start_time_));

  auto fail = [&](const std::string& why) {
    log_.error(why);
    SupervisorActions a;
    a.status = "failed: " + why;
    notify(a);
    stop_components();
    return kExitRuntime;
  };

  if (config_.process.mlockall) {
    const core::MemoryLockResult lock = core::lock_memory();
    if (lock.locked) {
      log_.info("memory locked (mlockall MCL_CURRENT|MCL_FUTURE)");
    } else {
      log_.warn("memory not locked: " + lock.message);
      if (config_.process.require_rt) return fail("mlockall refused and process.require_rt is true");
    }
  }

  for (auto& c : components_) {
    try {
      c->start(*this);
    } catch (const std::exception& e) {
      ++started_components_;  // it may have spawned threads before throwing
      return fail("component " + std::string(c->name()) + " failed to start: " + e.what());
    }
    ++started_components_;
  }

  std::string idle;
  for (const auto& t : config_.threads) {
    if (std::find(started_threads_.begin(), started_threads_.end(), t.spec.name) ==
        started_threads_.end()) {
      idle += (idle.empty() ? "" : ", ") + t.spec.name;
    }
  }
  if (!idle.empty()) log_.info("no component of this build runs thread(s) " + idle + ": not started");

  sup_options.thread_count = liveness_.size();
  supervisor = Supervisor(sup_options);
  supervisor.start(start_time_);

  int code = kExitOk;
  pollfd fds[2] = {{stop_event_fd_, POLLIN, 0}, {stop_signal_fd, POLLIN, 0}};
  const nfds_t nfds = stop_signal_fd >= 0 ? 2 : 1;
  core::LivenessRegistry::Report report;
  for (;;) {
    const core::Time now = core::MonotonicClock::now();
    liveness_.check(now, report);
    const SupervisorActions a = supervisor.update(now, report.late());
    notify(a);
    for (std::size_t i = 0; i < started_components_; ++i) components_[i]->on_supervise(now);
    if (a.failed) {
      code = kExitRuntime;
      break;
    }
    const timespec timeout = relative_timespec(supervisor.next_wakeup(now) - core::MonotonicClock::now());
    const int n = ::ppoll(fds, nfds, &timeout, nullptr);
    if (n < 0) {
      if (errno == EINTR) continue;
      log_.error(errno_text("ppoll"));
      code = kExitRuntime;
      break;
    }
    if (n == 0) continue;
    if (nfds == 2 && (fds[1].revents & POLLIN) != 0) {
      signalfd_siginfo info{};
      const ssize_t got = ::read(stop_signal_fd, &info, sizeof info);
      if (got == static_cast<ssize_t>(sizeof info) && info.ssi_signo == SIGUSR1) {
        log_.info("SIGUSR1 received: operator e-stop reset requested");
        for (std::size_t i = 0; i < started_components_; ++i) components_[i]->on_operator_estop_reset();
        continue;
      }
      const char* name = got == static_cast<ssize_t>(sizeof info) && info.ssi_signo == SIGINT
                             ? "SIGINT"
                             : "SIGTERM";
      log_.info(std::string(name) + " received: stopping");
      break;
    }
    if ((fds[0].revents & POLLIN) != 0) {
      std::uint64_t v = 0;
      [[maybe_unused]] const ssize_t got = ::read(stop_event_fd_, &v, sizeof v);
      if (handle_thread_failures()) {
        code = kExitRuntime;
      } else {
        log_.info("stop requested: stopping");
      }
      break;
    }
  }

  const core::Time stop_time = core::MonotonicClock::now();
  if (code == kExitOk) {
    notify(supervisor.stop(stop_time));
  } else {
    // STOPPING=1 without a new STATUS (it says why): systemd stops watching
    // the watchdog while the controller brings the robot to rest.
    SupervisorActions stopping;
    stopping.stopping = true;
    notify(stopping);
  }
  stop_components();
  // A thread that failed while stopping (e.g. the planner's last checkpoint).
  if (handle_thread_failures()) code = kExitRuntime;
  log_.info("stopped after " + ms_text(core::MonotonicClock::now() - stop_time) + " ms, exit code " +
            std::to_string(code));
  return code;
}

}  // namespace stage::app
