// stage_planner --stats-out FILE: the run's statistics as one JSON object,
// written at stop (after every thread joined) for harnesses such as
// stage_sim's hil mode and for profiling reports (docs/mission.md lists
// every key), written with nlohmann-json.
// Not real-time safe: main thread, at stop.
#pragma once

#include <cstdint>
#include <string>

#include "stage/app/controller_component.hpp"
#include "stage/app/depth_component.hpp"
#include "stage/app/planner_component.hpp"
#include "stage/velodyne/lidar_rx.hpp"

namespace stage::app {

/// Every section is present in the JSON even when its component did not run
/// (`present: false`, counters 0, mission_state "none").
struct RunStatsReport {
  bool planner_present = false;
  PlannerComponent::RunStats planner{};
  bool controller_present = false;
  ControllerComponent::RunStats controller{};
  bool lidar_present = false;
  velodyne::LidarRxStats lidar{};
  bool depth_present = false;
  DepthComponent::RunStats depth{};
  int exit_code = 0;
};

/// The JSON text (one object, keys documented in docs/mission.md), ending
/// in a newline.
std::string to_json(const RunStatsReport& report);

/// Writes `text` to `path` through a temporary file and rename(), so a
/// reader never sees half a file. Returns "" or the error.
std::string write_text_file_atomically(const std::string& path, const std::string& text);

}  // namespace stage::app
