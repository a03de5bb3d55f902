// stage_sim lockstep: the planner's components (driver, world model, route
// mission, NMPC + supervisor, firmware link) against the simulated site on a
// simulated clock. A short corridor_door run: the route is completed through
// the real controller, the map built from the simulated packets explores the
// corridor, the door closes behind the robot and the map shows it; two runs
// with the same seed give the same report (timing figures aside); the map
// has nothing free behind the walls.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "modes.hpp"
#include "scenario.hpp"

namespace stage::sim_tool {
namespace {

const std::string kSimDir = std::string(STAGE_SOURCE_DIR) + "/config/sim";

std::string scenario_file() {
  const auto dir = std::filesystem::temp_directory_path() / "stage_sim_lockstep_test";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "short_corridor.yaml").string();
  // A 10 m corridor (door at x = 10..10.4), a room behind it; the door
  // closes once the robot is in the room and 3 m from the door, then the
  // robot comes back to look at it.
  std::ofstream(path) << "scenario:\n"
                         "  name: short_corridor\n"
                         "  robot: legged\n"
                         "  planner_config: " << kSimDir << "/planner.yaml\n"
                         "  time_limit_s: 60\n"
                         "world:\n"
                         "  generate: {type: corridor_door, seed: 4, resolution_m: 0.2, length_m: 10}\n"
                         "route:\n"
                         "  goal_tolerance_m: 0.6\n"
                         "  waypoints:\n"
                         "    - {x_m: 1.5, y_m: 0}\n"
                         "    - {x_m: 9.0, y_m: 0}\n"
                         "    - {x_m: 11.5, y_m: 0}\n"
                         "    - {x_m: 14.0, y_m: 0}\n"
                         "    - {x_m: 11.6, y_m: 0}\n"
                         "lidar: {rpm: 600, range_noise_sigma_m: 0.01, dropout_probability: 0.01}\n"
                         "scene:\n"
                         "  events:\n"
                         "    - {name: door_closes, action: close_region, region: door,\n"
                         "       after_robot_in_min_m: [10.8, -4, -1], after_robot_in_max_m: [20, 4, 3],\n"
                         "       when_hidden: true, hidden_distance_m: 3.0}\n";
  return path;
}

RunResult run(std::uint64_t seed) {
  const Scenario sc = load_scenario(scenario_file());
  RunOptions o;
  o.seed = seed;
  o.time_limit = sc.time_limit;
  o.quiet = true;
  std::ostringstream sink;
  return run_lockstep(sc, o, sink);
}

TEST(Lockstep, ShortCorridorRunCompletesTheRouteAndMapsTheClosedDoor) {
  const RunResult r = run(7);
  EXPECT_EQ(r.outcome, RunOutcome::kComplete) << r.report.mission_state;
  EXPECT_TRUE(r.report.collisions.empty());
  EXPECT_GT(r.report.distance_m, 14.0);
  EXPECT_GT(r.report.explored_volume_m3, 20.0);
  EXPECT_GT(r.report.coverage, 0.2);
  EXPECT_LE(r.report.coverage, 1.0);
  EXPECT_GT(r.report.reachable_volume_m3, r.report.explored_volume_m3 * 0.5);
  ASSERT_EQ(r.report.events.size(), 1U);
  EXPECT_EQ(r.report.events[0].name, "door_closes");
  ASSERT_TRUE(r.report.events[0].reaction_s.has_value()) << "the map never showed the closed door";
  EXPECT_GE(*r.report.events[0].reaction_s, 0.0);
  ASSERT_GE(r.report.series.size(), 5U);
  for (std::size_t i = 1; i < r.report.series.size(); ++i) {
    EXPECT_GE(r.report.series[i].explored_volume_m3, r.report.series[i - 1].explored_volume_m3);
  }
  EXPECT_GT(r.report.extra["planner"]["scans_integrated"].get<std::uint64_t>(), 50U);
  EXPECT_EQ(r.report.extra["lidar"]["decode_errors"].get<std::uint64_t>(), 0U);
  EXPECT_EQ(r.report.extra["base"]["frames_rejected"].get<std::uint64_t>(), 0U);
  // Map accuracy (docs/sim_report.md "Map accuracy"): nothing free behind
  // a wall (no ray can have crossed one), and of the free voxels only the
  // door's corridor face (stale after the door closed) and grazing-ray
  // corners are solid.
  ASSERT_TRUE(r.report.map_accuracy.has_value());
  const sim::MapAccuracy& acc = *r.report.map_accuracy;
  EXPECT_GT(acc.free_voxels, 1000U);
  EXPECT_EQ(acc.unreachable_free_voxels, 0U);
  EXPECT_LT(acc.false_free_share(), 0.01);
  EXPECT_LT(acc.surface_free_share(), 0.02);
  EXPECT_GT(acc.surface_occupied_share(), 0.5);
}

TEST(Lockstep, RunsWithTheSameSeedAreIdentical) {
  const RunResult a = run(11);
  const RunResult b = run(11);
  EXPECT_EQ(a.outcome, b.outcome);
  EXPECT_EQ(a.report.sim_time_s, b.report.sim_time_s);
  EXPECT_EQ(a.report.distance_m, b.report.distance_m);
  EXPECT_EQ(a.report.explored_volume_m3, b.report.explored_volume_m3);
  EXPECT_EQ(a.report.coverage, b.report.coverage);
  ASSERT_EQ(a.report.series.size(), b.report.series.size());
  for (std::size_t i = 0; i < a.report.series.size(); ++i) {
    EXPECT_EQ(a.report.series[i].t_s, b.report.series[i].t_s);
    EXPECT_EQ(a.report.series[i].explored_volume_m3, b.report.series[i].explored_volume_m3);
    EXPECT_EQ(a.report.series[i].distance_m, b.report.series[i].distance_m);
  }
  ASSERT_EQ(a.report.events.size(), b.report.events.size());
  for (std::size_t i = 0; i < a.report.events.size(); ++i) {
    EXPECT_EQ(a.report.events[i].t_s, b.report.events[i].t_s);
    EXPECT_EQ(a.report.events[i].reaction_s, b.report.events[i].reaction_s);
  }
  EXPECT_EQ(a.report.extra.dump(), b.report.extra.dump());
  ASSERT_TRUE(a.report.map_accuracy && b.report.map_accuracy);
  EXPECT_EQ(a.report.map_accuracy->false_free_voxels, b.report.map_accuracy->false_free_voxels);
  EXPECT_EQ(a.report.map_accuracy->surface_free_voxels, b.report.map_accuracy->surface_free_voxels);
}

}  // namespace
}  // namespace stage::sim_tool

namespace stage::sim_tool {
namespace {

// The explore mission (STAGE local exploration) driving the whole planner
// core in lockstep: a scenario with no route in a generated tunnel network;
// the robot leaves its start on its own, the explored volume rises, nothing
// is hit, and the same seed gives the same run.
std::string explore_scenario(const char* robot) {
  const auto dir = std::filesystem::temp_directory_path() / "stage_sim_lockstep_test";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / (std::string("explore_") + robot + ".yaml")).string();
  const bool aerial = std::string(robot) == "aerial";
  std::ofstream(path) << "scenario:\n"
                         "  name: explore_tunnel\n"
                         "  robot: " << robot << "\n"
                         "  planner_config: " << kSimDir << (aerial ? "/planner_aerial.yaml\n" : "/planner.yaml\n") <<
                         "  time_limit_s: 25\n"
                         "world:\n"
                         "  generate: {type: tunnel_network, seed: 2, resolution_m: 0.2, length_m: 120}\n"
                         "lidar: {rpm: 600, range_noise_sigma_m: 0.01, dropout_probability: 0.01}\n";
  return path;
}

RunResult run_explore(const char* robot, std::uint64_t seed) {
  const Scenario sc = load_scenario(explore_scenario(robot));
  EXPECT_TRUE(sc.explore);
  RunOptions o;
  o.seed = seed;
  o.time_limit = sc.time_limit;
  o.quiet = true;
  std::ostringstream sink;
  return run_lockstep(sc, o, sink);
}

// The explore mission's states (docs/global_planning.md, "Mission states").
bool explore_state(const std::string& s) {
  for (const char* k : {"exploring", "repositioning", "replanning", "returning_home", "complete", "stopped",
                        "local_exhausted"}) {
    if (s == k) return true;
  }
  return false;
}

void expect_explored(const RunResult& r) {
  EXPECT_TRUE(r.outcome == RunOutcome::kTimeout || r.outcome == RunOutcome::kExhausted ||
              r.outcome == RunOutcome::kComplete || r.outcome == RunOutcome::kStopped)
      << to_string(r.outcome);
  EXPECT_TRUE(r.report.collisions.empty());
  EXPECT_GT(r.report.distance_m, 5.0);  // it left its start on its own
  // report.json: the outcome, and beside it the planner's own state.
  EXPECT_EQ(r.report.outcome, std::string(to_string(r.outcome)));
  EXPECT_TRUE(explore_state(r.report.mission_state)) << r.report.mission_state;
  if (r.outcome == RunOutcome::kComplete || r.outcome == RunOutcome::kStopped) {
    EXPECT_EQ(r.report.mission_state, std::string(to_string(r.outcome)));
  }
  const auto& x = r.report.extra["explore"];
  EXPECT_GT(x["iterations"].get<std::uint64_t>(), 10U);
  EXPECT_GT(x["segments_issued"].get<std::uint64_t>(), 5U);
  ASSERT_GE(r.report.series.size(), 10U);
  EXPECT_GT(r.report.series.back().explored_volume_m3, 1.15 * r.report.series[2].explored_volume_m3);
  EXPECT_EQ(r.report.extra["planner"]["mission_type"], "explore");
}

TEST(LockstepExplore, LeggedRobotExploresAGeneratedTunnelOnItsOwn) { expect_explored(run_explore("legged", 3)); }

TEST(LockstepExplore, AerialRobotExploresAGeneratedTunnelOnItsOwn) { expect_explored(run_explore("aerial", 3)); }

TEST(LockstepExplore, TheSameSeedGivesTheSameRun) {
  const RunResult a = run_explore("legged", 5);
  const RunResult b = run_explore("legged", 5);
  EXPECT_EQ(a.report.distance_m, b.report.distance_m);
  EXPECT_EQ(a.report.explored_volume_m3, b.report.explored_volume_m3);
  EXPECT_EQ(a.report.extra["explore"]["iterations"], b.report.extra["explore"]["iterations"]);
  EXPECT_EQ(a.report.extra["explore"]["segments_issued"], b.report.extra["explore"]["segments_issued"]);
}

// Uncertainty-aware re-planning (docs/global_planning.md): a 12 m
// corridor_door with the loop passage; the door closes while the robot is in
// the room and out of sight of it. On its way back through the door the
// robot finds the segment blocked at least 1 m before the door, no detour,
// removes the pathway's edges from G_G, re-plans, explores on by the loop
// and comes home; nothing is hit.
TEST(LockstepGlobal, TheClosedDoorIsFoundBeforeItAndTheRobotComesHomeByTheLoop) {
  const auto dir = std::filesystem::temp_directory_path() / "stage_sim_lockstep_test";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "door_loop.yaml").string();
  std::ofstream(path) << "scenario:\n"
                         "  name: door_loop\n"
                         "  robot: legged\n"
                         "  planner_config: " << kSimDir << "/planner.yaml\n"
                         "  time_limit_s: 400\n"
                         "world:\n"
                         "  generate: {type: corridor_door, seed: 2, resolution_m: 0.2, length_m: 12, door_width_m: 1.8,"
                         " loop_passage: true}\n"
                         "lidar: {rpm: 600, range_noise_sigma_m: 0.01, dropout_probability: 0.01}\n"
                         "robot_model: {radius_m: 0.3, body_height_m: 0.6, step_height_m: 0.25}\n"
                         "base: {initial_mode: autonomous}\n"
                         "scene:\n"
                         "  events:\n"
                         "    - {name: door_closes, action: close_region, region: door, when_hidden: true,\n"
                         "       after_robot_in_min_m: [13.0, -3.7, -1.0], after_robot_in_max_m: [21.0, 3.7, 3.0],\n"
                         "       hidden_distance_m: 4.0}\n";
  const Scenario sc = load_scenario(path);
  RunOptions o;
  o.seed = 1;
  o.time_limit = sc.time_limit;
  o.quiet = true;
  std::ostringstream sink;
  const RunResult r = run_lockstep(sc, o, sink);
  EXPECT_TRUE(r.report.collisions.empty());
  ASSERT_EQ(r.report.events.size(), 1U);  // the door closed
  const double closed_at = r.report.events[0].t_s;
  const auto& x = r.report.extra["explore"];
  // The door's slab is at x = 12 .. 12.4 m, |y| < 1 m (the side corridor
  // enters the room at y < -1.6 m).
  bool removed_at_door = false;
  for (const auto& e : x["events"]) {
    if (e["kind"] != "pathway_removed" || e["t_s"].get<double>() < closed_at) continue;
    const double bx = e["at"][0].get<double>();
    const double by = e["at"][1].get<double>();
    if (bx > 11.0 && bx < 13.4 && std::abs(by) < 1.2) {
      removed_at_door = true;
      EXPECT_GE(e["distance_m"].get<double>(), 1.0) << e.dump();
      EXPECT_GT(e["edges_removed"].get<int>(), 0);
    }
  }
  EXPECT_TRUE(removed_at_door) << x["events"].dump();
  EXPECT_GT(x["pathways_removed"].get<int>(), 0);
  EXPECT_GT(x["global_plans"].get<int>(), 1);
  // Explored and home again by the loop.
  EXPECT_EQ(r.outcome, RunOutcome::kComplete) << to_string(r.outcome);
  EXPECT_EQ(r.report.mission_state, "complete");
  EXPECT_GT(r.report.coverage, 0.9);
}

}  // namespace
}  // namespace stage::sim_tool
