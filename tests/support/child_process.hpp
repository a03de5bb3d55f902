// Test helper shared by the integration tests: runs a program with
// posix_spawn (the test's environment, or exactly the variables given),
// collects its stdout/stderr through pipes and waits for it with poll() on a
// pidfd and the pipes, always with a timeout (never sleep). A child still
// running at destruction is killed.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
// glibc 2.36 (Debian 12) declares pidfd_open without extern "C" (its
// <sys/pidfd.h> lacks __BEGIN_DECLS; fixed in 2.37): give it C linkage here.
extern "C" {
#include <sys/pidfd.h>
}
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "stage/core/time.hpp"

extern char** environ;

namespace stage::test_support {

class ChildProcess {
 public:
  /// Starts `argv[0]` with `argv` and the test's own environment.
  explicit ChildProcess(const std::vector<std::string>& argv) { spawn(argv, nullptr); }
  /// Starts `argv[0]` with `argv` and exactly the variables in `env`.
  ChildProcess(const std::vector<std::string>& argv, const std::vector<std::string>& env) {
    std::vector<char*> envp;
    for (const auto& e : env) envp.push_back(const_cast<char*>(e.c_str()));
    envp.push_back(nullptr);
    spawn(argv, envp.data());
  }

  ~ChildProcess() {
    if (running()) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
    for (int fd : {out_fd_, err_fd_, pidfd_}) {
      if (fd >= 0) ::close(fd);
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const noexcept { return pid_; }

  /// One poll of at most `timeout_ms` on the pipes and the pidfd; reads what
  /// is there and reaps the child when it has exited.
  void pump(int timeout_ms) {
    std::array<pollfd, 3> fds{{{out_fd_, POLLIN, 0}, {err_fd_, POLLIN, 0}, {pidfd_, POLLIN, 0}}};
    if (::poll(fds.data(), fds.size(), timeout_ms) <= 0) return;
    if ((fds[0].revents & (POLLIN | POLLHUP)) != 0) read_from(out_fd_, out_);
    if ((fds[1].revents & (POLLIN | POLLHUP)) != 0) read_from(err_fd_, err_);
    if ((fds[2].revents & POLLIN) != 0) reap(0);
  }

  /// True while the child has not been reaped.
  bool running() {
    if (pid_ <= 0 || exited_) return false;
    reap(WNOHANG);
    return !exited_;
  }

  /// Waits up to `timeout` for the child to exit and for its pipes to close.
  bool wait(core::Duration timeout) {
    const core::Time deadline = core::MonotonicClock::now() + timeout;
    while ((running() || out_fd_ >= 0 || err_fd_ >= 0) && core::MonotonicClock::now() < deadline) {
      pump(50);
    }
    return !running();
  }

  /// The exit code (128 + signal when killed) once the child exited within
  /// `timeout_ms` and its output was read; nullopt on timeout.
  std::optional<int> wait(int timeout_ms) {
    if (!wait(core::from_ms(timeout_ms))) return std::nullopt;
    return exit_code_;
  }

  /// Waits until stderr contains `needle`, the child exits, or `timeout` passes.
  bool wait_for_stderr(const std::string& needle, core::Duration timeout) {
    const core::Time deadline = core::MonotonicClock::now() + timeout;
    while (err_.find(needle) == std::string::npos && running() &&
           core::MonotonicClock::now() < deadline) {
      pump(50);
    }
    return err_.find(needle) != std::string::npos;
  }

  void signal(int sig) const {
    if (pid_ > 0 && !exited_) ::kill(pid_, sig);
  }
  void send_signal(int sig) const { signal(sig); }

  /// Exit status (0..255), 128 + signal when killed, -1 until it exited.
  int exit_code() const noexcept { return exit_code_; }
  /// CPU time (user + system) the child used, known once it exited.
  core::Duration cpu_time() const noexcept {
    const auto us = [](const timeval& t) { return std::int64_t{t.tv_sec} * 1'000'000 + t.tv_usec; };
    return core::from_us(static_cast<double>(us(usage_.ru_utime) + us(usage_.ru_stime)));
  }
  const std::string& out() const noexcept { return out_; }
  const std::string& err() const noexcept { return err_; }

 private:
  void spawn(const std::vector<std::string>& argv, char** envp) {
    int out[2];
    int err[2];
    if (::pipe2(out, O_CLOEXEC) != 0 || ::pipe2(err, O_CLOEXEC) != 0) {
      throw std::runtime_error("pipe2 failed");
    }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_adddup2(&fa, err[1], 2);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    const int rc = posix_spawn(&pid_, argv[0].c_str(), &fa, nullptr, args.data(),
                               envp != nullptr ? envp : environ);
    posix_spawn_file_actions_destroy(&fa);
    ::close(out[1]);
    ::close(err[1]);
    out_fd_ = out[0];
    err_fd_ = err[0];
    if (rc != 0) throw std::runtime_error("posix_spawn " + argv[0] + " failed");
    pidfd_ = pidfd_open(pid_, 0);
    if (pidfd_ < 0) throw std::runtime_error("pidfd_open failed");
  }
  void read_from(int& fd, std::string& into) {
    if (fd < 0) return;
    char buf[4096];
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n > 0) {
      into.append(buf, static_cast<std::size_t>(n));
    } else {
      ::close(fd);
      fd = -1;
    }
  }
  void reap(int flags) {
    int status = 0;
    if (!exited_ && ::wait4(pid_, &status, flags, &usage_) == pid_) {
      exited_ = true;
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
  }

  pid_t pid_ = -1;
  int out_fd_ = -1;
  int err_fd_ = -1;
  int pidfd_ = -1;
  bool exited_ = false;
  int exit_code_ = -1;
  rusage usage_{};
  std::string out_;
  std::string err_;
};

}  // namespace stage::test_support
