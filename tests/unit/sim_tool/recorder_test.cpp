// stage_sim's run recorder: the mission states the progress calls name are
// recorded as changes (time, state), also from calls the progress line's
// throttle does not print, and reach report.json as "mission_states" and
// explored_volume.png as background bands.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "plant.hpp"
#include "run_common.hpp"
#include "scenario.hpp"
#include "stage/fw/in_process_bus.hpp"
#include "stage/sim/report.hpp"

namespace stage::sim_tool {
namespace {

const std::string kSimDir = std::string(STAGE_SOURCE_DIR) + "/config/sim";

std::filesystem::path test_dir() {
  const auto dir = std::filesystem::temp_directory_path() / "stage_sim_recorder_test";
  std::filesystem::create_directories(dir);
  return dir;
}

// A 10 m corridor and a one-waypoint route: only the recorder is exercised,
// the plant is never stepped.
Scenario small_scenario() {
  const std::string path = (test_dir() / "recorder_corridor.yaml").string();
  std::ofstream(path) << "scenario:\n"
                         "  name: recorder_corridor\n"
                         "  robot: legged\n"
                         "  planner_config: " << kSimDir << "/planner.yaml\n"
                         "  time_limit_s: 30\n"
                         "world:\n"
                         "  generate: {type: corridor_door, seed: 4, resolution_m: 0.2, length_m: 10}\n"
                         "route:\n"
                         "  goal_tolerance_m: 0.6\n"
                         "  waypoints:\n"
                         "    - {x_m: 3.0, y_m: 0}\n";
  return load_scenario(path);
}

core::Time at(core::Time t0, double s) { return t0 + core::from_seconds(s); }

TEST(RunRecorder, MissionStateChangesFollowTheProgressCallsIntoTheReport) {
  const Scenario sc = small_scenario();
  ASSERT_EQ(sc.progress_period, core::from_seconds(2.0));
  const core::Time t0{std::chrono::seconds(1000)};
  fw::InProcessCanBus bus;
  Plant plant(sc, load_site(sc), 1, t0, bus.b());
  RunOptions o;
  o.report_dir = (test_dir() / "report").string();
  std::filesystem::remove_all(o.report_dir);
  std::ostringstream lines;
  RunRecorder rec(sc, plant, "lockstep", o, t0, lines);

  // A progress line at 0 s and 2.5 s (every 2 s) and the forced last one; the
  // change at 1 s falls between two lines and is recorded all the same.
  rec.progress(at(t0, 0.0), "exploring", 0, 1);
  rec.progress(at(t0, 0.1), "exploring", 0, 1);
  rec.progress(at(t0, 1.0), "repositioning", 0, 1);
  rec.progress(at(t0, 2.5), "repositioning", 0, 1);
  rec.progress(at(t0, 3.0), "complete", 1, 1);
  rec.progress(at(t0, 3.0), "complete", 1, 1, true);
  std::size_t printed = 0;
  {
    std::istringstream in(lines.str());
    for (std::string line; std::getline(in, line);) ++printed;
  }
  EXPECT_EQ(printed, 3U) << lines.str();

  rec.add_sample(at(t0, 3.0), rec.coverage().measure(plant.world().tree()));
  sim::RunReport r = rec.make_report(at(t0, 3.0), RunOutcome::kComplete, "complete");
  ASSERT_EQ(r.mission_states.size(), 3U);
  EXPECT_DOUBLE_EQ(r.mission_states[0].t_s, 0.0);
  EXPECT_EQ(r.mission_states[0].state, "exploring");
  EXPECT_DOUBLE_EQ(r.mission_states[1].t_s, 1.0);
  EXPECT_EQ(r.mission_states[1].state, "repositioning");
  EXPECT_DOUBLE_EQ(r.mission_states[2].t_s, 3.0);
  EXPECT_EQ(r.mission_states[2].state, "complete");

  // report.json: the list as it was recorded, next to the unchanged keys.
  rec.write(r, nullptr, {});
  std::ifstream f(o.report_dir + "/report.json");
  const nlohmann::json j = nlohmann::json::parse(f);
  ASSERT_TRUE(j.at("mission_states").is_array());
  ASSERT_EQ(j.at("mission_states").size(), 3U);
  EXPECT_DOUBLE_EQ(j.at("mission_states")[1].at("t_s").get<double>(), 1.0);
  EXPECT_EQ(j.at("mission_states")[1].at("state"), "repositioning");
  EXPECT_EQ(j.at("mission_state"), "complete");
  EXPECT_TRUE(j.at("series").is_array());

  // explored_volume.png: the bands of the three states.
  const cv::Mat img = cv::imread(o.report_dir + "/explored_volume.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  for (const char* state : {"exploring", "repositioning", "complete"}) {
    const sim::colors::Bgr c = sim::colors::mission_state_colour(state);
    std::size_t n = 0;
    for (int v = 0; v < img.rows; ++v) {
      for (int u = 0; u < img.cols; ++u) {
        const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
        if (p[0] == c.b && p[1] == c.g && p[2] == c.r) ++n;
      }
    }
    // "complete" starts at the end of the data: only its key swatch.
    EXPECT_GT(n, std::string(state) == "complete" ? 50U : 1000U) << state;
  }
}

}  // namespace
}  // namespace stage::sim_tool
