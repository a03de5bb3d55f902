// stage_sim scenarios: every shipped scenario loads with its planner profile;
// bad files are refused with the file and key named.
#include <gtest/gtest.h>

#include <string_view>

#include <filesystem>
#include <fstream>

#include "scenario.hpp"
#include "stage/core/config.hpp"

namespace stage::sim_tool {
namespace {

const std::string kSimDir = std::string(STAGE_SOURCE_DIR) + "/config/sim";

std::string write_temp(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / "stage_sim_scenario_test";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

TEST(Scenario, EveryShippedScenarioLoads) {
  std::size_t loaded = 0;
  for (const char* name : {"cave.yaml", "corridor_door.yaml", "geb079.yaml",
                           "tunnel_network_large.yaml", "cave_explore.yaml", "geb079_explore.yaml",
                           "corridor_door_explore.yaml", "tunnel_network_large_explore.yaml"}) {
    SCOPED_TRACE(name);
    const Scenario s = load_scenario(kSimDir + "/" + name);
    EXPECT_FALSE(s.name.empty());
    EXPECT_TRUE(s.planner.lidar && s.planner.map && s.planner.control && s.planner.firmware);
    // The *_explore scenarios name no route: the explore mission.
    const bool explore = std::string_view(name).find("_explore") != std::string_view::npos;
    EXPECT_EQ(s.explore, explore);
    if (!explore) {
      EXPECT_TRUE(s.route.automatic || s.route.waypoints_m.size() >= 2);
    }
    ++loaded;
  }
  EXPECT_EQ(loaded, 8U);
  EXPECT_EQ(load_scenario(kSimDir + "/cave.yaml").robot, RobotKind::kAerial);
  EXPECT_EQ(load_scenario(kSimDir + "/geb079.yaml").generate, false);
}

TEST(Scenario, UnknownKeysAndBadValuesAreReportedWithTheirPath) {
  const std::string path = write_temp("bad.yaml",
                                      "scenario:\n"
                                      "  name: bad\n"
                                      "  planner_config: " + kSimDir + "/planner.yaml\n"
                                      "  time_limit_s: -3\n"
                                      "  colour: blue\n"
                                      "world:\n"
                                      "  generate: {type: corridor_door}\n"
                                      "route:\n"
                                      "  waypoints: [{x_m: 1, y_m: 0}, {x_m: 2, y_m: 0}]\n");
  try {
    (void)load_scenario(path);
    FAIL() << "accepted";
  } catch (const core::config::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("scenario.time_limit_s"), std::string::npos) << what;
    EXPECT_NE(what.find("scenario.colour"), std::string::npos) << what;
  }
}

TEST(Scenario, RobotKindMustMatchThePlannerProfile) {
  const std::string path = write_temp("mismatch.yaml",
                                      "scenario:\n"
                                      "  name: mismatch\n"
                                      "  robot: aerial\n"
                                      "  planner_config: " + kSimDir + "/planner.yaml\n"
                                      "world:\n"
                                      "  generate: {type: cave}\n"
                                      "route:\n"
                                      "  auto: {length_m: 20}\n");
  EXPECT_THROW((void)load_scenario(path), core::config::ConfigError);
}

TEST(Scenario, ExactlyOneWorldSourceAndOneRouteKind) {
  const std::string path = write_temp("two.yaml",
                                      "scenario: {name: two, planner_config: " + kSimDir +
                                          "/planner.yaml}\n"
                                          "world: {generate: {type: cave}, file: x.bt}\n"
                                          "route: {auto: {length_m: 20}, waypoints: [{x_m: 1, y_m: 2}]}\n");
  try {
    (void)load_scenario(path);
    FAIL() << "accepted";
  } catch (const core::config::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("world"), std::string::npos) << what;
    EXPECT_NE(what.find("route"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace stage::sim_tool
