// Every shipped configuration (config/**/*.yaml, found by glob so that files
// added later are checked too) loads as a valid AppConfig (CONVENTIONS: a test
// loads every shipped config file). Files whose top level has a `scenario:`
// key (stage_sim scenarios, checked by stage_sim's tests) or a `waypoints:`
// key (route files, docs/mission.md) are not planner profiles and are
// skipped here; route files are loaded as routes instead (the route tests in
// tests/unit/explore check the format itself).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "stage/app/app_config.hpp"
#include "stage/explore/route.hpp"

namespace stage::app {
namespace {

enum class FileKind { kProfile, kScenario, kRoute };

FileKind kind_of(const std::filesystem::path& f) {
  try {
    const YAML::Node root = YAML::LoadFile(f.string());
    if (root.IsMap() && root["scenario"]) return FileKind::kScenario;
    if (root.IsMap() && root["waypoints"]) return FileKind::kRoute;
  } catch (const YAML::Exception&) {
    // Not even YAML: load_app_config reports the syntax error.
  }
  return FileKind::kProfile;
}

std::vector<std::filesystem::path> shipped(FileKind kind) {
  std::vector<std::filesystem::path> files;
  for (const auto& e :
       std::filesystem::recursive_directory_iterator(std::string(STAGE_SOURCE_DIR) + "/config")) {
    if (e.is_regular_file() && e.path().extension() == ".yaml" && kind_of(e.path()) == kind) {
      files.push_back(e.path());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(ShippedConfigs, EveryYamlUnderConfigIsValid) {
  const auto files = shipped(FileKind::kProfile);
  ASSERT_GE(files.size(), 4u) << "expected at least spot, aerial, sim/planner and sim/planner_aerial";
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    try {
      const AppConfig c = load_app_config(f.string());
      EXPECT_FALSE(c.robot.name.empty());
      EXPECT_EQ(c.threads.size(), kKnownThreads.size());
    } catch (const core::config::ConfigError& e) {
      ADD_FAILURE() << e.what();
    }
  }
}

TEST(ShippedConfigs, EveryShippedRouteFileLoadsAsARoute) {
  for (const auto& f : shipped(FileKind::kRoute)) {
    SCOPED_TRACE(f.string());
    try {
      const explore::Route r = explore::load_route(f.string());
      EXPECT_FALSE(r.waypoints.empty());
    } catch (const core::config::ConfigError& e) {
      ADD_FAILURE() << e.what();
    }
  }
}

TEST(ShippedConfigs, ScenarioAndRouteFilesAreToldApartFromProfiles) {
  const std::string dir = ::testing::TempDir();
  const std::string scenario = dir + "/kind_scenario.yaml";
  const std::string route = dir + "/kind_route.yaml";
  YAML::Emitter a;
  a << YAML::BeginMap << YAML::Key << "scenario" << YAML::Value << "cave" << YAML::EndMap;
  YAML::Emitter b;
  b << YAML::BeginMap << YAML::Key << "waypoints" << YAML::Value << YAML::BeginSeq << YAML::EndSeq
    << YAML::EndMap;
  {
    std::FILE* f = std::fopen(scenario.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(a.c_str(), f);
    std::fclose(f);
    f = std::fopen(route.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(b.c_str(), f);
    std::fclose(f);
  }
  EXPECT_EQ(kind_of(scenario), FileKind::kScenario);
  EXPECT_EQ(kind_of(route), FileKind::kRoute);
  EXPECT_EQ(kind_of(std::string(STAGE_SOURCE_DIR) + "/config/spot.yaml"), FileKind::kProfile);
}

TEST(ShippedConfigs, SpotIsALeggedRealTimeProfile) {
  const AppConfig c = load_app_config(std::string(STAGE_SOURCE_DIR) + "/config/spot.yaml");
  EXPECT_EQ(c.robot.type, RobotType::kLegged);
  EXPECT_EQ(c.planning_space(), PlanningSpace::k2_5D);
  EXPECT_TRUE(c.process.mlockall);
  const ThreadConfig* controller = c.find_thread("controller");
  ASSERT_NE(controller, nullptr);
  EXPECT_EQ(controller->spec.policy, core::SchedPolicy::kFifo);
  EXPECT_GT(controller->spec.priority, 0);
  // Pinned inside a 4-core NUC.
  for (const auto& t : c.threads) {
    for (const int cpu : t.spec.cpu_affinity) EXPECT_LT(cpu, 4) << t.spec.name;
  }
}

TEST(ShippedConfigs, AerialPlansIn3D) {
  const AppConfig c = load_app_config(std::string(STAGE_SOURCE_DIR) + "/config/aerial.yaml");
  EXPECT_EQ(c.robot.type, RobotType::kAerial);
  EXPECT_EQ(c.planning_space(), PlanningSpace::k3D);
}

TEST(ShippedConfigs, SimProfilesNeedNoRealTimePrivileges) {
  for (const char* name : {"/config/sim/planner.yaml", "/config/sim/planner_aerial.yaml"}) {
    SCOPED_TRACE(name);
    const AppConfig c = load_app_config(std::string(STAGE_SOURCE_DIR) + name);
    EXPECT_FALSE(c.process.mlockall);
    EXPECT_FALSE(c.process.require_rt);
    for (const auto& t : c.threads) {
      EXPECT_EQ(t.spec.policy, core::SchedPolicy::kOther) << t.spec.name;
      EXPECT_TRUE(t.spec.cpu_affinity.empty()) << t.spec.name;
    }
  }
}

TEST(ShippedConfigs, SimAerialIsTheAerialVariantOfTheSimProfile) {
  const AppConfig legged = load_app_config(std::string(STAGE_SOURCE_DIR) + "/config/sim/planner.yaml");
  const AppConfig aerial = load_app_config(std::string(STAGE_SOURCE_DIR) + "/config/sim/planner_aerial.yaml");
  EXPECT_EQ(aerial.robot.type, RobotType::kAerial);
  EXPECT_EQ(aerial.planning_space(), PlanningSpace::k3D);
  ASSERT_TRUE(aerial.control && aerial.map && aerial.lidar && aerial.firmware);
  EXPECT_EQ(aerial.control->robot_type, control::RobotType::kAerial);
  EXPECT_GT(aerial.map->window_z_m, legged.map->window_z_m);
  // Same loopback endpoints, so stage_sim drives either the same way.
  EXPECT_EQ(aerial.firmware->udp_bind_port, legged.firmware->udp_bind_port);
  EXPECT_EQ(aerial.lidar->network.data_port, legged.lidar->network.data_port);
}

}  // namespace
}  // namespace stage::app
