// The planner's mission configuration and the command-line overrides
// (stage/app/app_config.hpp load_app_config with ConfigOverride,
// planner_options.hpp MissionOptions): --set edits the YAML tree before the
// strict validation, planner.mission is read and cross-checked against the
// controller, a relative route_file is resolved against the config's folder.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "stage/app/app_config.hpp"

namespace stage::app {
namespace {

using ::testing::HasSubstr;

const std::string kSim = std::string(STAGE_SOURCE_DIR) + "/config/sim/planner.yaml";

std::string error_of(const std::vector<ConfigOverride>& overrides, const std::string& path = kSim) {
  try {
    (void)load_app_config(path, overrides);
  } catch (const core::config::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

TEST(ConfigOverrides, SetReplacesAndAddsNestedKeysBeforeValidation) {
  const AppConfig c = load_app_config(kSim, {{"planner.checkpoint_path", "/tmp/x/map.ckpt"},
                                             {"planner.resume_from_checkpoint", "false"},
                                             {"robot.radius_m", "0.4"},
                                             {"logging.level", "debug"}});
  ASSERT_TRUE(c.planner.has_value());
  EXPECT_EQ(c.planner->checkpoint_path, "/tmp/x/map.ckpt");
  EXPECT_FALSE(c.planner->resume_from_checkpoint);
  EXPECT_DOUBLE_EQ(c.robot.radius_m, 0.4);
  EXPECT_EQ(c.logging.level, LogLevel::kDebug);
  // The file itself is unchanged: without overrides the defaults come back.
  EXPECT_TRUE(load_app_config(kSim).planner->resume_from_checkpoint);
}

TEST(ConfigOverrides, ListElementIsAddressedByIndex) {
  // Row 4 of the sim profile's thread table is the planner.
  const AppConfig c = load_app_config(kSim, {{"threads[4].period_ms", "250"}});
  const ThreadConfig* planner = c.find_thread("planner");
  ASSERT_NE(planner, nullptr);
  EXPECT_EQ(planner->period, core::from_ms(250));
}

TEST(ConfigOverrides, ValuesAreValidatedLikeTheFileAndErrorsNameTheKey) {
  EXPECT_THAT(error_of({{"planner.checkpoint_pth", "/tmp/x"}}),
              HasSubstr("planner.yaml: planner.checkpoint_pth: unknown key"));
  EXPECT_THAT(error_of({{"robot.radius_m", "big"}}), HasSubstr("planner.yaml: robot.radius_m"));
  EXPECT_THAT(error_of({{"robot.radius_m", "50"}}), HasSubstr("robot.radius_m: value 50 is out of range"));
}

TEST(ConfigOverrides, PathsThatCannotBeAppliedAreReportedWithTheKey) {
  EXPECT_THAT(error_of({{"robot.name.first", "x"}}),
              HasSubstr("planner.yaml: --set robot.name.first: 'robot.name' is not a mapping"));
  EXPECT_THAT(error_of({{"threads[40].period_ms", "1"}}),
              HasSubstr("--set threads[40].period_ms: index 40 is past the end of 'threads'"));
  EXPECT_THAT(error_of({{"robot[0]", "1"}}), HasSubstr("--set robot[0]: 'robot' is not a list"));
  EXPECT_THAT(error_of({{"robot..name", "1"}}), HasSubstr("--set robot..name: malformed key"));
  EXPECT_THAT(error_of({{"robot.name", "[unclosed"}}), HasSubstr("--set robot.name: value '[unclosed' is not valid YAML"));
}

TEST(ConfigOverrides, LiteralValueIsAPlainStringEvenWithYamlCharacters) {
  const AppConfig c = load_app_config(kSim, {{"planner.checkpoint_path", "/tmp/a: b #c", true}});
  EXPECT_EQ(c.planner->checkpoint_path, "/tmp/a: b #c");
}

TEST(MissionConfig, RouteMissionIsReadPlanarForLeggedAndTheRouteFileResolvedNextToTheConfig) {
  const AppConfig c = load_app_config(
      kSim, {{"planner.mission",
              "{type: route, route_file: routes/r.yaml, goal_tolerance_m: 0.4, window_waypoints: 10, "
              "restamp_period_ms: 250, stall_timeout_s: 20, pass_radius_m: 1.5}"}});
  ASSERT_TRUE(c.planner && c.planner->mission);
  const MissionOptions& m = *c.planner->mission;
  EXPECT_EQ(m.type, MissionType::kRoute);
  EXPECT_EQ(m.route_file, std::string(STAGE_SOURCE_DIR) + "/config/sim/routes/r.yaml");
  EXPECT_DOUBLE_EQ(m.options.goal_tolerance_m, 0.4);
  EXPECT_DOUBLE_EQ(m.options.pass_radius_m, 1.5);
  EXPECT_EQ(m.options.window_waypoints, 10u);
  EXPECT_EQ(m.options.restamp_period, core::from_ms(250));
  EXPECT_EQ(m.options.stall_timeout, core::from_seconds(20));
  EXPECT_TRUE(m.options.planar);
  // An absolute route file stays as given.
  const AppConfig abs = load_app_config(kSim, {{"planner.mission.type", "route"},
                                               {"planner.mission.route_file", "/srv/r.yaml", true}});
  EXPECT_EQ(abs.planner->mission->route_file, "/srv/r.yaml");
  // The shipped simulation profile explores by default.
  const AppConfig shipped = load_app_config(kSim);
  ASSERT_TRUE(shipped.planner->mission.has_value());
  EXPECT_EQ(shipped.planner->mission->type, MissionType::kExplore);
}

TEST(MissionConfig, MissionNeedsATypeAndMayLeaveTheRouteFileToTheCommandLine) {
  EXPECT_THAT(error_of({{"planner.mission", "{goal_tolerance_m: 0.5}"}}), HasSubstr("planner.mission.type: is required"));
  // A profile may tune the mission and leave the route to --route.
  const AppConfig c = load_app_config(kSim, {{"planner.mission", "{type: route, goal_tolerance_m: 0.5}"}});
  ASSERT_TRUE(c.planner && c.planner->mission);
  EXPECT_TRUE(c.planner->mission->route_file.empty());
  EXPECT_DOUBLE_EQ(c.planner->mission->options.goal_tolerance_m, 0.5);
  EXPECT_THAT(error_of({{"planner.mission", "{type: survey, route_file: r.yaml}"}}),
              HasSubstr("planner.mission.type: 'survey' is not one of: route, explore"));
  // The explore mission finds its own way: a route file is a mistake there.
  EXPECT_THAT(error_of({{"planner.mission", "{type: explore, route_file: r.yaml}"}}),
              HasSubstr("mission.route_file is for type route"));
  const AppConfig x = load_app_config(kSim, {{"planner.mission", "{type: explore}"},
                                             {"planner.explore", "{replan_period_ms: 500, sampling: {seed: 7}, "
                                                                 "visited_radius_m: 1.5, global: {max_nodes: 5000}}"}});
  ASSERT_TRUE(x.planner && x.planner->mission);
  EXPECT_EQ(x.planner->mission->type, MissionType::kExplore);
  EXPECT_EQ(x.planner->explore.replan_period, core::from_ms(500));
  EXPECT_EQ(x.planner->explore.steps.sampling.seed, 7U);
  EXPECT_EQ(x.planner->explore.visited_radius_m, 1.5);
  EXPECT_EQ(x.planner->explore.global.max_nodes, 5000U);
  EXPECT_THAT(error_of({{"planner.explore", "{global: {nodes: 3}}"}}), HasSubstr("planner.explore.global.nodes: unknown key"));
  EXPECT_EQ(x.planner->explore.terrain_cells_per_side, x.traversability.cells_per_side());
  EXPECT_THAT(error_of({{"planner.explore", "{sampling: {draws: 3}}"}}), HasSubstr("planner.explore.sampling.draws: unknown key"));
  EXPECT_THAT(error_of({{"planner.mission", "{type: route, route_file: r.yaml, speed: 3}"}}),
              HasSubstr("planner.mission.speed: unknown key"));
}

TEST(MissionConfig, ReStampPeriodMustStayWellUnderTheStaleSegmentTimeout) {
  EXPECT_THAT(error_of({{"planner.mission", "{type: route, route_file: r.yaml, restamp_period_ms: 800}"},
                        {"control.supervisor", "{segment_timeout_ms: 1200}"}}),
              HasSubstr("mission.restamp_period_ms 800 must be at most half of control.supervisor.segment_timeout_ms"));
}

TEST(MissionConfig, GoalToleranceBelowTheControllersIsRejected) {
  EXPECT_THAT(error_of({{"planner.mission", "{type: route, route_file: r.yaml, goal_tolerance_m: 0.05}"}}),
              HasSubstr("mission.goal_tolerance_m must be at least control.path.goal_tolerance_m"));
}

TEST(MissionConfig, AerialRobotChecksRoutesIn3D) {
  const AppConfig c = load_app_config(std::string(STAGE_SOURCE_DIR) + "/config/sim/planner_aerial.yaml",
                                      {{"planner.mission", "{type: route, route_file: /r.yaml}"}});
  ASSERT_TRUE(c.planner && c.planner->mission);
  EXPECT_FALSE(c.planner->mission->options.planar);
  EXPECT_EQ(c.robot.type, RobotType::kAerial);
}

}  // namespace
}  // namespace stage::app
