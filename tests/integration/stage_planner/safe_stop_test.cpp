// Safe stops of the real stage_planner binary against the base firmware
// simulator (stage::sim BaseFirmwareNode on the UDP CAN tunnel, planner
// 127.0.0.1:47800, base :47801), the robot driven along a straight route
// (docs/control.md "Stops", docs/firmware_protocol.md section 5 "E-stop
// recovery"):
//  - SIGTERM: the controller ramps the robot to rest within the supervisor's
//    stop profile, then sends a zero command and the stopping heartbeat, and
//    the process exits 0 only after that;
//  - e-stop, policy on_release: the robot is held while the e-stop is active
//    and for estop_release_hold_ms after the base reports the release, then
//    the mission goes on by itself;
//  - e-stop, policy operator: the release alone does not move the robot; the
//    operator's reset (SIGUSR1) does.
// The base's body integrates the command the simulated firmware applies.
// Every wait is on a condition with a timeout (frames, the child's output),
// never a sleep; time bounds are only lower bounds (nothing moves too early).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <csignal>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "child_process.hpp"
#include "../../support/sim_base.hpp"

namespace {

using stage::app::test_support::ChildProcess;
using ::testing::HasSubstr;
namespace core = stage::core;

const std::string kPlanner = std::string(STAGE_BINARY_DIR) + "/bin/stage_planner";
const std::string kSimConfig = std::string(STAGE_SOURCE_DIR) + "/config/sim/planner.yaml";
// config/sim/planner.yaml leaves the stop profile at its defaults.
constexpr double kDecelMps2 = 1.0;
constexpr double kControlPeriodS = 0.02;

std::string temp_path(const std::string& name) {
  std::string dir = ::testing::TempDir();
  if (dir.empty() || dir.back() != '/') dir += '/';
  return dir + name;
}

using stage::test_support::SimBase;
using stage::test_support::stop_ramp;

// The base's steps while the planner runs.
bool run_until(SimBase& base, ChildProcess& planner, const std::function<bool()>& done,
               core::Duration timeout) {
  return base.run_until(
      [&] {
        planner.pump(0);
        return done();
      },
      [&] { return planner.running(); }, timeout);
}

// stage_planner on the sim profile following a 30 m straight route.
std::unique_ptr<ChildProcess> start_planner(const std::string& tag, const std::vector<std::string>& sets) {
  const std::string route = temp_path(tag + "_route.yaml");
  {
    std::ofstream f(route);
    f << "waypoints:\n  - {x_m: 10.0, y_m: 0.0, z_m: 0.0}\n  - {x_m: 30.0, y_m: 0.0, z_m: 0.0}\n";
  }
  std::vector<std::string> argv{kPlanner, "--config", kSimConfig, "--route", route,
                                "--set", "planner.checkpoint_path=" + temp_path(tag + "_map.ckpt"),
                                "--set", "planner.resume_from_checkpoint=false"};
  for (const std::string& s : sets) {
    argv.push_back("--set");
    argv.push_back(s);
  }
  return std::make_unique<ChildProcess>(argv);
}

// Runs until the robot cruises (the controller tracks the route).
void drive_to_cruise(SimBase& base, ChildProcess& planner) {
  ASSERT_TRUE(run_until(base, planner, [&] { return base.commanded_speed() > 0.6; }, core::from_seconds(30)))
      << "the robot never reached cruise speed\n" << planner.err();
}

// Runs until the base has received `n` more zero commands in a row.
bool zero_commands(SimBase& base, ChildProcess& planner, std::size_t n, core::Duration timeout) {
  std::size_t zeros = 0;
  std::size_t seen = base.commands.size();
  return run_until(
      base, planner,
      [&] {
        for (; seen < base.commands.size(); ++seen) zeros = base.commands[seen].speed_mps == 0.0 ? zeros + 1 : 0;
        return zeros >= n;
      },
      timeout);
}

TEST(StagePlannerSafeStop, SigtermRampsTheRobotToRestThenSendsTheFinalFramesAndExits) {
  SimBase base;
  auto planner = start_planner("safe_stop_sigterm", {});
  drive_to_cruise(base, *planner);
  const std::size_t first = base.commands.size();
  const double v0 = base.commanded_speed();
  planner->signal(SIGTERM);
  run_until(base, *planner, [] { return false; }, core::from_seconds(15));
  ASSERT_FALSE(planner->running()) << planner->err();
  for (int i = 0; i < 5; ++i) base.step();  // frames sent just before the exit
  ASSERT_TRUE(planner->wait(core::from_seconds(5)));
  const std::string& log = planner->err();
  EXPECT_EQ(planner->exit_code(), 0) << log;

  ASSERT_GT(base.commands.size(), first) << log;
  // A ramp, not a jump: many commands between cruise and rest, none faster
  // than the previous one, no step larger than the stop profile allows for a
  // tick (the supervisor clamps a late tick's step to four periods).
  const auto ramp = stop_ramp(base.commands, first, v0);
  EXPECT_GE(ramp.ramp_commands, 10U) << "the speed fell from " << v0 << " m/s without a ramp\n" << log;
  EXPECT_TRUE(ramp.monotonic) << log;
  EXPECT_LE(ramp.max_drop_mps, 4 * kDecelMps2 * kControlPeriodS + 0.01) << log;
  // The robot was at rest before the process exited: the last command is
  // zero and the last heartbeat asks for a stop.
  EXPECT_TRUE(ramp.ends_at_zero) << log;
  EXPECT_TRUE(base.firmware().planner_stop_requested()) << log;
  EXPECT_EQ(base.applied_speed(), 0.0);
  EXPECT_THAT(log, HasSubstr("controller: robot at rest")) << log;
}

TEST(StagePlannerSafeStop, EstopHoldsTheRobotAndTheMissionGoesOnAfterTheBaseReportsTheReleaseForTheHoldTime) {
  SimBase base;
  auto planner = start_planner("safe_stop_estop", {"firmware.estop_release_hold_ms=500"});
  drive_to_cruise(base, *planner);
  base.firmware().set_estop(core::MonotonicClock::now(), true);
  ASSERT_TRUE(zero_commands(base, *planner, 25, core::from_seconds(5))) << planner->err();
  ASSERT_TRUE(planner->wait_for_stderr("controller: supervisor tracking -> estop (estop)", core::from_seconds(5)))
      << planner->err();

  const core::Time released = core::MonotonicClock::now();
  base.firmware().set_estop(released, false);
  const std::size_t from = base.commands.size();
  ASSERT_TRUE(run_until(base, *planner, [&] { return base.commanded_speed() > 0.2; }, core::from_seconds(10)))
      << "the robot did not move again after the release\n" << planner->err();
  // Nothing moved before the base had reported the release for the hold time.
  for (std::size_t i = from; i < base.commands.size(); ++i) {
    if (base.commands[i].speed_mps > 0.0) {
      EXPECT_GE(core::to_seconds(base.commands[i].t - released), 0.5) << "moved before the release hold ended";
      break;
    }
  }
  ASSERT_TRUE(planner->wait_for_stderr("(recovered)", core::from_seconds(5))) << planner->err();
  const std::string& log = planner->err();
  EXPECT_THAT(log, HasSubstr("controller: supervisor estop -> stopped (estop_reset)")) << log;
  EXPECT_THAT(log, HasSubstr("-> tracking (recovered)")) << log;
  EXPECT_EQ(log.find("-> aborted"), std::string::npos) << log;
  planner->signal(SIGTERM);
  run_until(base, *planner, [] { return false; }, core::from_seconds(15));
  EXPECT_EQ(planner->wait(5000).value_or(-1), 0) << planner->err();
}

TEST(StagePlannerSafeStop, WithTheOperatorPolicyOnlyTheOperatorsResetMovesTheRobotAgain) {
  SimBase base;
  auto planner = start_planner("safe_stop_operator", {"firmware.estop_reset=operator"});
  drive_to_cruise(base, *planner);
  base.firmware().set_estop(core::MonotonicClock::now(), true);
  ASSERT_TRUE(zero_commands(base, *planner, 25, core::from_seconds(5))) << planner->err();
  base.firmware().set_estop(core::MonotonicClock::now(), false);
  // Two seconds of commands after the release (well past any hold): all zero.
  ASSERT_TRUE(zero_commands(base, *planner, 100, core::from_seconds(10))) << planner->err();
  EXPECT_EQ(base.commanded_speed(), 0.0);

  planner->signal(SIGUSR1);
  ASSERT_TRUE(run_until(base, *planner, [&] { return base.commanded_speed() > 0.2; }, core::from_seconds(10)))
      << "the operator's reset did not move the robot again\n" << planner->err();
  const std::string& log = planner->err();
  EXPECT_THAT(log, HasSubstr("SIGUSR1 received: operator e-stop reset requested")) << log;
  EXPECT_THAT(log, HasSubstr("(estop_reset)")) << log;
  planner->signal(SIGTERM);
  run_until(base, *planner, [] { return false; }, core::from_seconds(15));
  EXPECT_EQ(planner->wait(5000).value_or(-1), 0) << planner->err();
}

}  // namespace
