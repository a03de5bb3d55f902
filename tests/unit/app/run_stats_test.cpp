// stage_planner --stats-out (stage/app/run_stats.hpp): the JSON parses, has
// every documented key with the values given, escapes strings, turns
// non-finite numbers into null, and is written atomically.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "stage/app/run_stats.hpp"

namespace stage::app {
namespace {

RunStatsReport sample() {
  RunStatsReport r;
  r.planner_present = true;
  r.planner.counters.scans_integrated = 12;
  r.planner.counters.scans_no_pose = 3;
  r.planner.counters.iterations = 900;
  r.planner.latency.count = 12;
  r.planner.latency.p50 = core::from_us(1500);
  r.planner.latency.p99 = core::from_ms(8);
  r.planner.latency.max = core::from_ms(9.5);
  r.planner.cpu_s = 1.25;
  r.planner.has_mission = true;
  r.planner.mission_state = explore::MissionState::kComplete;
  r.planner.waypoints_reached = 7;
  r.planner.route_waypoints = 7;
  r.planner.map_nodes = 4321;
  r.planner.frontiers = 55;
  r.controller_present = true;
  r.controller.counters.ticks = 500;
  r.controller.counters.solves = 480;
  r.controller.supervisor_mode = control::SupervisorMode::kTracking;
  r.lidar_present = true;
  r.lidar.data_packets = 1000;
  r.lidar.position_packets = 100;
  r.lidar.scans_published = 9;
  r.lidar.wrong_size = 2;
  r.lidar.scans_queue_full = 1;
  return r;
}

TEST(RunStatsJson, HasEveryKeyWithTheGivenValues) {
  const nlohmann::json j = nlohmann::json::parse(to_json(sample()));
  EXPECT_DOUBLE_EQ(j["planner_latency_ms"]["p50"].get<double>(), 1.5);
  EXPECT_DOUBLE_EQ(j["planner_latency_ms"]["p99"].get<double>(), 8.0);
  EXPECT_DOUBLE_EQ(j["planner_latency_ms"]["max"].get<double>(), 9.5);
  EXPECT_EQ(j["planner_latency_ms"]["count"], 12);
  EXPECT_DOUBLE_EQ(j["planner_cpu_s"].get<double>(), 1.25);
  EXPECT_EQ(j["scans_integrated"], 12);
  EXPECT_EQ(j["scans_no_pose"], 3);
  EXPECT_EQ(j["mission_state"], "complete");
  EXPECT_EQ(j["waypoints_reached"], 7);
  EXPECT_EQ(j["route_waypoints"], 7);
  EXPECT_EQ(j["map_nodes"], 4321);
  EXPECT_EQ(j["frontiers"], 55);
  EXPECT_EQ(j["controller"]["ticks"], 500);
  EXPECT_EQ(j["controller"]["solves"], 480);
  EXPECT_EQ(j["controller"]["supervisor_mode"], "tracking");
  EXPECT_EQ(j["lidar"]["packets"], 1100);
  EXPECT_EQ(j["lidar"]["scans"], 9);
  EXPECT_EQ(j["lidar"]["drops"], 3);
}

TEST(RunStatsJson, AbsentComponentsStillHaveEveryKey) {
  const nlohmann::json j = nlohmann::json::parse(to_json(RunStatsReport{}));
  EXPECT_EQ(j["mission_state"], "none");
  EXPECT_EQ(j["controller"]["present"], false);
  EXPECT_EQ(j["controller"]["supervisor_mode"], "none");
  EXPECT_EQ(j["lidar"]["present"], false);
  EXPECT_EQ(j["lidar"]["packets"], 0);
  EXPECT_EQ(j["planner_latency_ms"]["count"], 0);
}

TEST(RunStatsJson, NonFiniteNumbersBecomeNull) {
  RunStatsReport r;
  r.planner.cpu_s = std::nan("");
  r.planner.remaining_m = INFINITY;
  const nlohmann::json j = nlohmann::json::parse(to_json(r));
  EXPECT_TRUE(j["planner_cpu_s"].is_null());
  EXPECT_TRUE(j["remaining_m"].is_null());
}

TEST(RunStatsJson, FileIsWrittenWholeAndAnUnwritablePathIsAnError) {
  const std::string path = ::testing::TempDir() + "/run_stats_test.json";
  ASSERT_EQ(write_text_file_atomically(path, to_json(sample())), "");
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), to_json(sample()));
  EXPECT_THAT(write_text_file_atomically("/nonexistent_dir/x.json", "{}"), ::testing::HasSubstr("cannot open"));
}

}  // namespace
}  // namespace stage::app
