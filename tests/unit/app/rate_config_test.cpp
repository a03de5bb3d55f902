// The rate checks of the robot profile (docs/configuration.md, "Rates and
// deadlines"; stage/app/app_config.hpp read_config): every key that sets how
// often a thread passes its loop against that thread's liveness deadline,
// the controller's tick against the frame periods it sends, the planner's
// poll against the mission's re-stamp period. Each check once passing, once
// failing with a message that names both keys. The base is the simulation
// profile (a complete, valid file) with --set overrides; its thread rows are
// fw_rx [0], lidar_rx [1], controller [2], depth [3], planner [4], telemetry [5].
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "stage/app/app_config.hpp"

namespace stage::app {
namespace {

using ::testing::AllOf;
using ::testing::Contains;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

const std::string kSim = std::string(STAGE_SOURCE_DIR) + "/config/sim/planner.yaml";

std::vector<std::string> problems_of(const std::vector<ConfigOverride>& overrides) {
  try {
    (void)load_app_config(kSim, overrides);
  } catch (const core::config::ConfigError& e) {
    return e.problems();
  }
  return {};
}

TEST(RateConfig, ShippedSimulationProfilePassesEveryRateCheck) {
  EXPECT_THAT(problems_of({}), IsEmpty());
}

// control.rate_hz 40 -> 25 ms ticks; two periods = 50 ms. The command period
// follows the tick so that only the deadline rule is under test.
std::vector<ConfigOverride> controller_at_40_hz_with_deadline(const std::string& deadline_ms) {
  return {{"control.rate_hz", "40"},
          {"firmware.command_period_ms", "25"},
          {"threads[2]", "{name: controller, period_ms: 20, liveness_deadline_ms: " + deadline_ms + "}"},
          {"process.supervisor_period_ms", "20"}};
}

TEST(RateConfig, ControllerRateMustLeaveTwoTicksInsideTheControllerDeadline) {
  EXPECT_THAT(problems_of(controller_at_40_hz_with_deadline("50")), IsEmpty());
  EXPECT_THAT(problems_of(controller_at_40_hz_with_deadline("45")),
              ElementsAre(AllOf(HasSubstr("planner.yaml: control.rate_hz: 40 Hz"),
                                HasSubstr("every 25 ms"),
                                HasSubstr("threads[2].liveness_deadline_ms = 45 ms"),
                                HasSubstr("at least two periods (50 ms)"))));
}

TEST(RateConfig, ControllerDeadlineOfTheDefaultRowIsNamedAsSuch) {
  // No thread rows at all: every thread has the default row (deadline 500 ms).
  const auto p = problems_of({{"threads", "[]"},
                              {"control.rate_hz", "2"},
                              {"control.step_s", "0.5"},
                              {"firmware.command_period_ms", "100"},
                              {"firmware.planner_heartbeat_period_ms", "150"}});
  EXPECT_THAT(p, Contains(AllOf(
                     HasSubstr("control.rate_hz: 2 Hz"),
                     HasSubstr("does not fit the default controller row's liveness_deadline_ms = 500 ms"))));
}

TEST(RateConfig, ControllerTickMustNotBeLongerThanTheCommandPeriod) {
  EXPECT_THAT(problems_of({{"control.rate_hz", "40"}, {"firmware.command_period_ms", "25"}}), IsEmpty());
  EXPECT_THAT(problems_of({{"control.rate_hz", "40"}}),
              ElementsAre(AllOf(HasSubstr("control.rate_hz: 40 Hz (period 25 ms)"),
                                HasSubstr("firmware.command_period_ms = 20 ms"),
                                HasSubstr("velocity command"))));
}

TEST(RateConfig, ControllerTickMustNotBeLongerThanThePlannerHeartbeatPeriod) {
  // 12.5 Hz = 80 ms ticks: commands every 100 ms are fine, heartbeats every 50 ms are not.
  const std::vector<ConfigOverride> base{{"control.rate_hz", "12.5"},
                                         {"firmware.command_period_ms", "100"}};
  auto ok = base;
  ok.push_back({"firmware.planner_heartbeat_period_ms", "80"});
  EXPECT_THAT(problems_of(ok), IsEmpty());
  auto bad = base;
  bad.push_back({"firmware.planner_heartbeat_period_ms", "50"});
  EXPECT_THAT(problems_of(bad),
              ElementsAre(AllOf(HasSubstr("control.rate_hz: 12.5 Hz (period 80 ms)"),
                                HasSubstr("firmware.planner_heartbeat_period_ms = 50 ms"),
                                HasSubstr("planner heartbeat"))));
}

TEST(RateConfig, LidarPollTimeoutMustLeaveTwoPollsInsideTheLidarDeadline) {
  // lidar_rx row: liveness_deadline_ms 500.
  EXPECT_THAT(problems_of({{"lidar.network.poll_timeout_ms", "250"}}), IsEmpty());
  EXPECT_THAT(problems_of({{"lidar.network.poll_timeout_ms", "300"}}),
              ElementsAre(AllOf(HasSubstr("lidar.network.poll_timeout_ms: 300"),
                                HasSubstr("threads[1].liveness_deadline_ms = 500 ms"),
                                HasSubstr("at least two periods (600 ms)"))));
}

TEST(RateConfig, PlannerScanPollMustLeaveTwoPollsInsideThePlannerDeadline) {
  const ConfigOverride row{"threads[4]", "{name: planner, period_ms: 50, liveness_deadline_ms: 150}"};
  EXPECT_THAT(problems_of({row, {"planner.scan_poll_ms", "75"}}), IsEmpty());
  EXPECT_THAT(problems_of({row, {"planner.scan_poll_ms", "100"}}),
              ElementsAre(AllOf(HasSubstr("planner.scan_poll_ms: 100"),
                                HasSubstr("threads[4].liveness_deadline_ms = 150 ms"),
                                HasSubstr("at least two periods (200 ms)"))));
}

TEST(RateConfig, PlannerScanPollMustNotBeLongerThanTheMissionRestampPeriod) {
  const ConfigOverride mission{"planner.mission", "{type: route, route_file: r.yaml, restamp_period_ms: 20}"};
  EXPECT_THAT(problems_of({mission, {"planner.scan_poll_ms", "20"}}), IsEmpty());
  EXPECT_THAT(problems_of({mission, {"planner.scan_poll_ms", "50"}}),
              ElementsAre(AllOf(HasSubstr("planner.scan_poll_ms: 50 (period 50 ms)"),
                                HasSubstr("planner.mission.restamp_period_ms = 20 ms"),
                                HasSubstr("re-stamps"))));
}

TEST(RateConfig, EveryProblemOfOneFileIsReportedAtOnce) {
  // A 5 Hz controller with a 100 ms deadline: every key is in its own range,
  // yet the controller could never report alive in time.
  const auto p = problems_of({{"control.rate_hz", "5"},
                              {"control.step_s", "0.2"},
                              {"threads[2]", "{name: controller, period_ms: 20, liveness_deadline_ms: 100}"}});
  EXPECT_THAT(p, ElementsAre(HasSubstr("threads[2].liveness_deadline_ms = 100 ms"),
                             HasSubstr("firmware.command_period_ms = 20 ms"),
                             HasSubstr("firmware.planner_heartbeat_period_ms = 100 ms")));
}

}  // namespace
}  // namespace stage::app
