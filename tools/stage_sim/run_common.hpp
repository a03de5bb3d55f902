// What both stage_sim modes record during a run (docs/simulator.md "Run
// report"): the explored-volume series, scene-change events with the time
// the planner's map showed them (reaction), the progress line, and the
// report directory (report.json, map_topdown.png, explored_volume.png).
#pragma once

#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "plant.hpp"
#include "stage/traversability/grid.hpp"
#include "scenario.hpp"
#include "stage/map/world_model.hpp"
#include "stage/sim/coverage.hpp"
#include "stage/sim/map_accuracy.hpp"
#include "stage/sim/report.hpp"

namespace stage::explore {
class LocalExplorer;
}  // namespace stage::explore

namespace stage::sim_tool {

/// How a run ended (report.json "mission_state").
/// kComplete: the route's goal reached, or an explore mission home again.
/// kExhausted: an explore run whose local exploration stayed exhausted
/// (no reachable frontier node with gain, re-positioning off or nothing to
/// plan from) for 10 s. kStopped: the explore mission stopped on its own
/// (home unreachable: report.json's explore.stop_reason).
enum class RunOutcome : std::uint8_t { kRunning, kComplete, kTimeout, kCollision, kAborted, kError, kExhausted, kStopped };
std::string_view to_string(RunOutcome o) noexcept;

struct RunOptions {
  std::string report_dir;          ///< empty: no report
  std::uint64_t seed = 1;
  core::Duration time_limit{};     ///< from the scenario unless overridden
  std::string pcap_path;           ///< hil: also record the packets sent
  std::string planner_binary;      ///< hil: stage_planner to start
  bool quiet = false;              ///< no progress lines
  /// lockstep: at these simulated times [s] (ascending) the planner's map
  /// around the robot is saved to the report directory as
  /// map_at_<S>s.ckpt with map_at_<S>s.json (the robot's pose, the
  /// scenario, the planner profile): the recorded checkpoints the explore
  /// benchmark runs on (docs/simulator.md, "Map checkpoints").
  std::vector<double> save_map_at_s;
};

class RunRecorder {
 public:
  RunRecorder(const Scenario& scenario, Plant& plant, std::string mode, const RunOptions& options,
              core::Time start, std::ostream& progress_out);

  double sim_time_s(core::Time now) const noexcept;
  /// Collects newly fired scene changes.
  void poll_events(core::Time now);
  /// Checks the pending events against the planner's map: `occupancy(p)`
  /// answers what the map holds at p.
  void observe_map(core::Time now, const std::function<map::Occupancy(const Eigen::Vector3d&)>& occupancy);
  /// The same check in two halves (hil: another thread reads the map):
  /// the points to look up, then what the map held there, in that order.
  std::vector<Eigen::Vector3d> probe_points() const;
  void observe_answers(core::Time now, const std::vector<map::Occupancy>& answers);
  /// A series row from a coverage measurement (also kept as the latest).
  void add_sample(core::Time now, const sim::CoverageSample& sample);
  bool series_due(core::Time now) const noexcept { return now >= next_series_; }
  /// Prints the progress line when due: sim time, explored volume,
  /// coverage, distance, mission state. Every call (due or not) records a
  /// change of `mission` (report.json mission_states, the bands of
  /// explored_volume.png).
  void progress(core::Time now, std::string_view mission, std::size_t waypoints_reached,
                std::size_t waypoints_total, bool force = false);

  sim::CoverageCounter& coverage() noexcept { return coverage_; }
  const sim::CoverageSample& latest() const noexcept { return latest_; }

  /// The report's common part; the caller adds planner figures and extras.
  /// `mission_state`: the planner's own final state (report.json
  /// `mission_state`, beside `outcome`).
  sim::RunReport make_report(core::Time now, RunOutcome outcome, std::string mission_state) const;
  /// Compares `explored` (the final map; nullable) with the ground truth
  /// into report.map_accuracy (docs/sim_report.md "Map accuracy"), then
  /// writes report.json and both pictures (with the traversability grid
  /// `terrain` and the explore mission's last local plan, see
  /// add_local_plan, on map_topdown.png when given) into options.report_dir.
  void write(sim::RunReport& report, const octomap::OcTree* explored,
             const std::vector<Eigen::Vector3d>& frontiers,
             const sim::TerrainLayer* terrain = nullptr,
             const explore::LocalExplorer* explorer = nullptr) const;

 private:
  // One per scene change (and one per re-open), from the start: the map is
  // probed on a lattice over the changed box (sweeps are deskewed point by
  // point, so a face lands where it is: no margin); the last probe before
  // the change fired is the baseline.
  struct Watch {
    std::size_t event = 0;
    bool reopened = false;
    std::string name;
    std::string action;
    sim::Box box;               ///< the probed box
    bool fired = false;
    core::Time fired_at{};
    std::size_t voxels = 0;
    std::vector<map::Occupancy> baseline;  ///< the last probe before firing
    std::optional<core::Time> observed{};
    int last_changed = -1;      ///< probe points changed at the last check
  };
  const Scenario& scenario_;
  Plant& plant_;
  std::string mode_;
  RunOptions options_;
  core::Time start_;
  std::ostream& out_;
  sim::CoverageCounter coverage_;
  sim::MapAccuracyCounter accuracy_;  // the reachable space at the start
  sim::CoverageSample latest_{};
  std::vector<sim::SeriesRow> series_;
  std::vector<sim::MissionStateEntry> mission_states_;  // one per change, from the first call
  std::vector<Watch> watches_;
  std::size_t fired_seen_ = 0;
  core::Time next_series_{};
  core::Time next_progress_{};
};

/// The centroids of the map's frontier clusters (the picture draws these,
/// not every frontier voxel).
std::vector<Eigen::Vector3d> frontier_centroids(const map::WorldModel& world);

/// What the traversability grid shows of each scene change
/// (docs/simulator.md "Depth and terrain"): after an event fired (and until
/// it is re-opened), every grid update counts the obstacle cells inside the
/// event's box (x, y); the first
/// time any is seen and the largest count go to report.json
/// (`terrain_events`).
class TerrainEventWatch {
 public:
  explicit TerrainEventWatch(const sim::SceneTimeline& scene) : scene_(scene) {}
  void update(core::Time now, const traversability::TraversabilityGrid& grid);
  /// [{name, fired_t_s, obstacle_cells_max, obstacle_seen_after_s (null: never)}]
  nlohmann::json to_json(const RunRecorder& rec) const;

 private:
  struct Entry {
    std::size_t event = 0;
    core::Time fired{};
    std::uint32_t max_cells = 0;
    std::optional<core::Time> first{};
  };
  const sim::SceneTimeline& scene_;
  std::vector<Entry> entries_;
};

/// The explore mission's last iteration as layers of map_topdown.png
/// (docs/simulator.md "Report directory"): the sub-graph's nodes and edges
/// (each undirected edge once), its frontier nodes and the path to the
/// chosen one, into `in`'s subgraph_nodes, subgraph_edges, frontier_nodes
/// and chosen_path; the global graph G_G, the G_G edges the re-planner
/// removed, the pathway in execution and home into graph_edges,
/// removed_edges, replanned_route and home.
void add_local_plan(const explore::LocalExplorer& explorer, sim::TopDownInputs& in);

/// The traversability grid as a layer of map_topdown.png.
sim::TerrainLayer terrain_layer(const traversability::TraversabilityGrid& grid);
/// The same from stage_planner's terrain_grid.pgm and the window's lower-left
/// world cell (its run statistics' `terrain_grid`). Throws std::runtime_error.
sim::TerrainLayer terrain_layer_from_pgm(const std::string& path, std::int32_t origin_ix,
                                         std::int32_t origin_iy, double cell_m);

/// Folder creation for the report (mkdir -p); throws std::runtime_error.
void make_dirs(const std::string& dir);

}  // namespace stage::sim_tool
