// The real stage_planner binary as a child process: READY=1 and WATCHDOG=1
// pets at half of WATCHDOG_USEC on a notify socket the test binds, orderly
// exit 0 within 1 s on SIGTERM/SIGINT, --check / --version / usage exit codes.
// Intervals are measured between datagram arrivals (poll timeouts), loosely.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "child_process.hpp"
#include "fake_notify_socket.hpp"
#include "stage/core/time.hpp"

namespace stage::app {
namespace {

using ::testing::HasSubstr;
using test_support::ChildProcess;
using test_support::FakeNotifySocket;
using test_support::has_line;

const std::string kBinary = std::string(STAGE_BINARY_DIR) + "/bin/stage_planner";
const std::string kSimConfig = std::string(STAGE_SOURCE_DIR) + "/config/sim/planner.yaml";
const std::string kSpotConfig = std::string(STAGE_SOURCE_DIR) + "/config/spot.yaml";

std::filesystem::path temp_dir() {
  return std::filesystem::temp_directory_path() /
         ("stage_planner_process_test_" + std::to_string(::getpid()));
}

// Removes the temporary configs when the test binary ends.
struct TempDirCleanup {
  ~TempDirCleanup() {
    std::error_code ec;
    std::filesystem::remove_all(temp_dir(), ec);
  }
} temp_dir_cleanup;

std::string write_temp(const std::string& name, const std::string& text) {
  const auto dir = temp_dir();
  std::filesystem::create_directories(dir);
  const auto path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

// Waits for a datagram holding `line`; the others are appended to `seen`.
bool wait_for_line(FakeNotifySocket& sock, const std::string& line, int timeout_ms,
                   std::vector<std::string>* seen = nullptr) {
  const auto deadline = core::MonotonicClock::now() + core::from_ms(timeout_ms);
  for (;;) {
    const auto left = core::to_ms(deadline - core::MonotonicClock::now());
    if (left <= 0) return false;
    const auto m = sock.receive(static_cast<int>(left) + 1);
    if (!m) return false;
    if (seen != nullptr) seen->push_back(*m);
    if (has_line(*m, line)) return true;
  }
}

TEST(StagePlannerProcess, SendsReadyThenPetsAtHalfTheWatchdogThenStopsOnSigterm) {
  FakeNotifySocket sock(test_support::abstract_socket_name("proc_wd"));
  ChildProcess child({kBinary, "--config", kSimConfig},
                     {"NOTIFY_SOCKET=" + sock.name(), "WATCHDOG_USEC=400000"});
  std::vector<std::string> seen;
  ASSERT_TRUE(wait_for_line(sock, "READY=1", 10000, &seen)) << child.err();
  EXPECT_TRUE(has_line(seen.front(), "STATUS=starting")) << seen.front();
  EXPECT_TRUE(has_line(seen.back(), "WATCHDOG=1"));  // the first pet comes with READY

  auto last = core::MonotonicClock::now();
  for (int i = 0; i < 5; ++i) {
    const auto m = sock.receive(2000);
    ASSERT_TRUE(m.has_value()) << "no pet " << i;
    ASSERT_EQ(*m, "WATCHDOG=1");
    const auto now = core::MonotonicClock::now();
    const double interval_ms = core::to_ms(now - last);
    last = now;
    if (i == 0) continue;  // the first interval starts at our READY receipt
    EXPECT_GE(interval_ms, 100.0) << "pet " << i;
    EXPECT_LE(interval_ms, 350.0) << "pet " << i;
  }

  const auto t0 = core::MonotonicClock::now();
  child.signal(SIGTERM);
  const auto code = child.wait(1000);
  const double stop_ms = core::to_ms(core::MonotonicClock::now() - t0);
  ASSERT_TRUE(code.has_value()) << "still running 1 s after SIGTERM";
  EXPECT_EQ(*code, 0) << child.err();
  EXPECT_LT(stop_ms, 1000.0);
  seen.clear();
  EXPECT_TRUE(wait_for_line(sock, "STOPPING=1", 1000, &seen));
  EXPECT_THAT(child.err(), HasSubstr("SIGTERM received"));
  // The supervisor waits with ppoll between pets: a busy loop would burn the
  // whole ~1.2 s of the run. CPU time, not wall time; start-up (the world
  // model and the explore mission's sub-graph and global graph storage, about
  // 100 MB touched) takes 0.25-0.5 s of it.
  EXPECT_LT(core::to_ms(child.cpu_time()), 800.0);
}

TEST(StagePlannerProcess, SigintAlsoStopsCleanly) {
  FakeNotifySocket sock(test_support::abstract_socket_name("proc_int"));
  ChildProcess child({kBinary, "--config", kSimConfig}, {"NOTIFY_SOCKET=" + sock.name()});
  ASSERT_TRUE(wait_for_line(sock, "READY=1", 10000)) << child.err();
  child.signal(SIGINT);
  const auto code = child.wait(1000);
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << child.err();
  EXPECT_THAT(child.err(), HasSubstr("SIGINT received"));
}

TEST(StagePlannerProcess, NoWatchdogUsecMeansNoPets) {
  FakeNotifySocket sock(test_support::abstract_socket_name("proc_nowd"));
  ChildProcess child({kBinary, "--config", kSimConfig}, {"NOTIFY_SOCKET=" + sock.name()});
  std::vector<std::string> seen;
  ASSERT_TRUE(wait_for_line(sock, "READY=1", 10000, &seen)) << child.err();
  EXPECT_FALSE(has_line(seen.back(), "WATCHDOG=1"));
  EXPECT_EQ(sock.receive(600), std::nullopt) << "unexpected datagram without WATCHDOG_USEC";
  child.signal(SIGTERM);
  EXPECT_EQ(child.wait(1000), std::optional<int>(0));
}

TEST(StagePlannerProcess, WatchdogForAnotherPidIsIgnored) {
  FakeNotifySocket sock(test_support::abstract_socket_name("proc_pid"));
  ChildProcess child({kBinary, "--config", kSimConfig},
                     {"NOTIFY_SOCKET=" + sock.name(), "WATCHDOG_USEC=400000", "WATCHDOG_PID=1"});
  std::vector<std::string> seen;
  ASSERT_TRUE(wait_for_line(sock, "READY=1", 10000, &seen)) << child.err();
  EXPECT_FALSE(has_line(seen.back(), "WATCHDOG=1"));
  EXPECT_EQ(sock.receive(600), std::nullopt);
  child.signal(SIGTERM);
  EXPECT_EQ(child.wait(1000), std::optional<int>(0));
}

TEST(StagePlannerProcess, CheckAcceptsTheSpotProfile) {
  ChildProcess child({kBinary, "--config", kSpotConfig, "--check"}, {});
  EXPECT_EQ(child.wait(10000), std::optional<int>(0)) << child.err();
  EXPECT_THAT(child.out(), HasSubstr("valid"));
}

TEST(StagePlannerProcess, CheckExitsTwoAndNamesAnUnknownKey) {
  const auto path = write_temp("unknown_key.yaml", "robot:\n  name: x\n  radiuss: 0.5\n");
  ChildProcess child({kBinary, "--config", path, "--check"}, {});
  EXPECT_EQ(child.wait(10000), std::optional<int>(2));
  EXPECT_THAT(child.err(), HasSubstr("robot.radiuss"));
  EXPECT_THAT(child.err(), HasSubstr(path));
}

TEST(StagePlannerProcess, CheckExitsTwoAndNamesAnOutOfRangeKeyAndEveryProblem) {
  const auto path = write_temp("out_of_range.yaml",
                               "threads:\n  - {name: controller, policy: fifo, priority: 120}\n"
                               "robot: {radius_m: 50}\n");
  ChildProcess child({kBinary, "--config", path, "--check"}, {});
  EXPECT_EQ(child.wait(10000), std::optional<int>(2));
  EXPECT_THAT(child.err(), HasSubstr("threads[0].priority"));
  EXPECT_THAT(child.err(), HasSubstr("robot.radius_m"));
  EXPECT_THAT(child.err(), HasSubstr("2 problem(s)"));
}

TEST(StagePlannerProcess, CheckExitsTwoWhenTheControllerRateDoesNotFitItsDeadline) {
  // Every key is within its range, but a 200 ms tick cannot report alive
  // inside a 100 ms deadline (docs/configuration.md, "Rates and deadlines").
  const auto path = write_temp("slow_controller.yaml",
                               "threads:\n  - {name: controller, period_ms: 20, liveness_deadline_ms: 100}\n"
                               "firmware: {transport: udp_tunnel}\n"
                               "control: {rate_hz: 5, step_s: 0.2}\n");
  ChildProcess child({kBinary, "--config", path, "--check"}, {});
  EXPECT_EQ(child.wait(10000), std::optional<int>(2));
  EXPECT_THAT(child.err(), HasSubstr(path + ": control.rate_hz: 5 Hz (controller passes its loop every "
                                            "200 ms) does not fit threads[0].liveness_deadline_ms = 100 ms"));
}

TEST(StagePlannerProcess, RunWithInvalidConfigExitsTwoWithoutReady) {
  FakeNotifySocket sock(test_support::abstract_socket_name("proc_bad"));
  const auto path = write_temp("syntax.yaml", "robot:\n  name: [x\n");
  ChildProcess child({kBinary, "--config", path}, {"NOTIFY_SOCKET=" + sock.name()});
  EXPECT_EQ(child.wait(10000), std::optional<int>(2));
  EXPECT_THAT(child.err(), HasSubstr("syntax"));
  EXPECT_EQ(sock.receive(0), std::nullopt);
}

TEST(StagePlannerProcess, MissingConfigFileExitsTwo) {
  ChildProcess child({kBinary, "--config", "/nonexistent/stage.yaml", "--check"}, {});
  EXPECT_EQ(child.wait(10000), std::optional<int>(2));
  EXPECT_THAT(child.err(), HasSubstr("cannot open"));
}

TEST(StagePlannerProcess, UsageErrorsExitTwo) {
  ChildProcess none({kBinary}, {});
  EXPECT_EQ(none.wait(10000), std::optional<int>(2));
  EXPECT_THAT(none.err(), HasSubstr("--config FILE is required"));
  ChildProcess bad({kBinary, "--bogus"}, {});
  EXPECT_EQ(bad.wait(10000), std::optional<int>(2));
}

TEST(StagePlannerProcess, CpuAffinityVariablePinsTheMainThread) {
  FakeNotifySocket sock(test_support::abstract_socket_name("proc_cpu"));
  ChildProcess child({kBinary, "--config", kSimConfig},
                     {"NOTIFY_SOCKET=" + sock.name(), "STAGE_CPU_AFFINITY=0"});
  ASSERT_TRUE(wait_for_line(sock, "READY=1", 10000)) << child.err();
  child.signal(SIGTERM);
  EXPECT_EQ(child.wait(1000), std::optional<int>(0));
  EXPECT_THAT(child.err(), HasSubstr("main thread pinned to CPUs 0"));
}

TEST(StagePlannerProcess, BadCpuAffinityVariableIsAConfigurationError) {
  ChildProcess child({kBinary, "--config", kSimConfig, "--check"}, {"STAGE_CPU_AFFINITY=0-x"});
  EXPECT_EQ(child.wait(10000), std::optional<int>(2));
  EXPECT_THAT(child.err(), HasSubstr("STAGE_CPU_AFFINITY"));
}

TEST(StagePlannerProcess, VersionPrintsTheProjectVersion) {
  ChildProcess child({kBinary, "--version"}, {});
  EXPECT_EQ(child.wait(10000), std::optional<int>(0));
  EXPECT_EQ(child.out(), std::string("stage_planner ") + STAGE_PROJECT_VERSION + "\n");
}

TEST(StagePlannerProcess, HelpPrintsUsage) {
  ChildProcess child({kBinary, "--help"}, {});
  EXPECT_EQ(child.wait(10000), std::optional<int>(0));
  EXPECT_THAT(child.out(), HasSubstr("--check"));
}

}  // namespace
}  // namespace stage::app
