// Run report of stage_sim (docs/sim_report.md; docs/simulator.md "Report
// directory"): report.json (plain structs filled by the simulator,
// written atomically), map_topdown.png (ground truth, explored map, global
// graph, the explore mission's last local sub-graph, frontier nodes and
// chosen path, the re-planned route, home, trajectory, frontiers, removed
// edges) and explored_volume.png (explored volume against time over the
// mission states). Keys, units and the pictures' legend: docs/sim_report.md.
//
// Nothing here is real-time safe: file I/O, allocation, image drawing. Call
// it from the simulator's report path, never from a planner/controller loop.
#pragma once

#include <octomap/OcTree.h>

#include <nlohmann/json.hpp>

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "stage/core/latency_histogram.hpp"
#include "stage/sim/map_accuracy.hpp"
#include "stage/sim/robot.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim {

/// One collision of the robot with the ground truth.
struct CollisionEntry {
  double t_s = 0.0;  ///< sim time [s]
  double x = 0.0;    ///< robot position [m], world frame
  double y = 0.0;
  double z = 0.0;
  std::string kind;  ///< e.g. "body", "step"
};

/// A scene-change event and the planner's reaction.
struct EventEntry {
  double t_s = 0.0;                  ///< when the change fired [s]
  std::string name;                  ///< scenario event name, e.g. "close_door"
  std::string action;                ///< e.g. "close", "open", "rockfall"
  std::string detail;                ///< free text (region, condition)
  std::optional<double> reaction_s;  ///< change -> planner reaction [s]; empty: no reaction seen
};

/// A change of the mission state: from t_s on, the mission is in `state`
/// (until the next entry, the last one until the end of the run).
struct MissionStateEntry {
  double t_s = 0.0;   ///< sim time of the change [s]
  std::string state;  ///< e.g. "exploring", "repositioning", "complete"
};

/// One row of the time series (about every 1 s of sim time).
struct SeriesRow {
  double t_s = 0.0;                 ///< sim time [s]
  double explored_volume_m3 = 0.0;  ///< [m^3]
  double coverage = 0.0;            ///< [0, 1]
  double distance_m = 0.0;          ///< travelled so far [m]
};

struct RunReport {
  std::string scenario;
  std::string mode;           ///< "hil" or "lockstep"
  /// How the run ended: complete, timeout, collision, local_exhausted,
  /// aborted, error (stage_sim's RunOutcome).
  std::string outcome;
  /// The planner's own final mission state (the explore mission: idle,
  /// running, local_exhausted; the route mission: running, complete,
  /// aborted), next to the outcome.
  std::string mission_state;
  std::uint64_t seed = 0;
  double sim_time_s = 0.0;           ///< [s]
  double coverage = 0.0;             ///< [0, 1]
  double explored_volume_m3 = 0.0;   ///< [m^3]
  double reachable_volume_m3 = 0.0;  ///< [m^3]
  double distance_m = 0.0;           ///< [m]
  double planner_cpu_s = 0.0;        ///< planner thread CPU time [s]
  struct Latency {
    double p50 = 0.0;  ///< [ms]
    double p99 = 0.0;  ///< [ms]
    double max = 0.0;  ///< [ms]
  } planner_latency_ms;
  std::vector<CollisionEntry> collisions;
  std::vector<EventEntry> events;
  std::vector<SeriesRow> series;
  /// The mission state's changes in time order, the first one at the run's
  /// first progress line (report.json "mission_states"; older reports
  /// without the key read back empty).
  std::vector<MissionStateEntry> mission_states;
  /// The final map against the ground truth (docs/sim_report.md "Map
  /// accuracy"); empty when the run has no map (key "map_accuracy" left out).
  std::optional<MapAccuracy> map_accuracy;
  /// Further top-level keys (counters, config echo): a JSON object merged
  /// into the top level. A key that repeats a standard one is an error.
  nlohmann::json extra = nlohmann::json::object();
};

/// A robot model's collision record as a report entry (kind "body", "step"
/// or "drop"; t_s is the record's sim time in seconds).
CollisionEntry to_collision_entry(const CollisionRecord& record);
/// p50 / p99 / max [ms] of a latency histogram summary.
RunReport::Latency to_latency_ms(const core::LatencyHistogram::Summary& summary);

/// The report as JSON (the keys of docs/sim_report.md, plus "collision_count"
/// and `extra`). Non-finite numbers become null. Throws std::invalid_argument
/// when `extra` is not an object (or null) or repeats a standard key.
nlohmann::json to_json(const RunReport& report);
/// Parses to_json's output. Throws std::runtime_error naming the missing or
/// mistyped key; null numbers read back as NaN; unknown keys go to `extra`.
RunReport from_json(const nlohmann::json& j);

/// Writes report.json atomically (a temporary file in the same directory,
/// then rename). Throws std::runtime_error naming the path when it cannot be
/// written, std::invalid_argument for a bad `extra` (see to_json).
void write_report_json(const RunReport& report, const std::string& path);
/// Reads a report written by write_report_json. Throws std::runtime_error
/// naming the path (and the key) for a missing, malformed or mistyped file.
RunReport read_report_json(const std::string& path);

/// A traversability grid to draw on the top-down picture
/// (docs/traversability.md "Classes": TerrainClass values, the class
/// palette). classes: cells_per_side^2 values, row 0 = the northern edge
/// (largest y), column 0 = the western edge (min_x_m), as
/// traversability::grid_class_image gives them.
struct TerrainLayer {
  std::vector<std::uint8_t> classes;
  int cells_per_side = 0;
  double min_x_m = 0.0;  ///< world x of the western edge [m]
  double min_y_m = 0.0;  ///< world y of the southern edge [m]
  double cell_m = 0.1;
};

/// Inputs of the top-down map picture. Points are world-frame [m].
struct TopDownInputs {
  const World* truth = nullptr;               ///< ground truth (nullable: not drawn)
  const octomap::OcTree* explored = nullptr;  ///< the planner's M_G (nullable)
  std::vector<Eigen::Vector3d> trajectory;    ///< robot positions, in time order
  std::vector<Eigen::Vector3d> route_waypoints;
  std::vector<Eigen::Vector3d> frontiers;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> graph_edges;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> removed_edges;
  std::vector<Eigen::Vector3d> collisions;
  /// The explore mission's last local sub-graph (docs/local_exploration.md):
  /// its node positions and its edges, each undirected edge once. Drawn over
  /// the explored map, under the trajectory; empty: not drawn, no legend row.
  std::vector<Eigen::Vector3d> subgraph_nodes;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> subgraph_edges;
  /// Positions of the sub-graph's frontier nodes (highlighted over the
  /// sub-graph nodes, under the chosen path); empty: not drawn, no legend row.
  std::vector<Eigen::Vector3d> frontier_nodes;
  /// The path through the sub-graph to the chosen frontier node, in order
  /// (robot first); a thick polyline. Empty: not drawn, no legend row.
  std::vector<Eigen::Vector3d> chosen_path;
  /// The explore mission's global pathway being executed (re-positioning,
  /// re-planning, returning home), in order; a wide band under the chosen
  /// path and the trajectory. Empty: not drawn, no legend row.
  std::vector<Eigen::Vector3d> replanned_route;
  /// Where the explore mission started (its return-home goal); a marker.
  /// Empty: not drawn, no legend row.
  std::optional<Eigen::Vector3d> home;
  /// z slice [m] of the ground truth and the explored map that is drawn.
  /// Default: a slice that follows the trajectory: at each place from
  /// kSliceLowM to kSliceHighM above the z of the nearest trajectory point
  /// (on kSliceCellM cells; legged: the walls above the local floor, never
  /// the floor, also on ramps and in multi-level sites). Without a
  /// trajectory: the same above the world's start pose, else the bounds'
  /// centre +-0.5 m.
  std::optional<std::pair<double, double>> z_range_m;
  double px_per_m = 10.0;  ///< scale; lowered so that no image side exceeds kMaxImageSidePx
  /// The traversability grid at the end of the run, drawn half-transparent
  /// under the walls (unknown cells are not drawn).
  std::optional<TerrainLayer> terrain;
};

/// Largest side of the top-down picture [px].
inline constexpr int kMaxImageSidePx = 4096;
/// Up to this larger side [px] of the top-down picture as laid out at scale
/// 1, text, legend, margins and line widths have their base size; beyond,
/// they grow in proportion (TopDownLayout::ui_scale), so that the legend's
/// capitals stay about 1.5 % of the larger side (about 10 px at scale 1).
inline constexpr int kUiReferencePx = 640;
/// Text size of the pictures at scale 1 (OpenCV's Hershey simplex font).
inline constexpr double kBaseFontScale = 0.45;
/// Factor of line widths, marker sizes and the margins for a text factor
/// `ui_scale`: max(1, ui_scale / 2) (a map line as wide as the text strokes
/// would hide the map; white space needs no more).
inline constexpr double line_scale_for(double ui_scale) noexcept {
  return ui_scale > 2.0 ? 0.5 * ui_scale : 1.0;
}
/// Default slice above the trajectory [m] and the cell size it follows on [m].
inline constexpr double kSliceLowM = 0.25;
inline constexpr double kSliceHighM = 1.25;
inline constexpr double kSliceCellM = 2.0;

/// Where the top-down picture puts the world: pixel (u, v) of a point (x, y)
/// is u = map_x0_px + (x - min_x_m) * px_per_m, v = map_y0_px + (max_y_m - y)
/// * px_per_m (x to the right, y up). The legend sits right of the map area.
struct TopDownLayout {
  double min_x_m = 0.0;
  double max_x_m = 0.0;
  double min_y_m = 0.0;
  double max_y_m = 0.0;
  double px_per_m = 10.0;  ///< after the size clamp
  int map_x0_px = 0;
  int map_y0_px = 0;
  int map_width_px = 0;
  int map_height_px = 0;
  int width_px = 0;  ///< whole image
  int height_px = 0;
  double z_min_m = 0.0;  ///< the slice drawn (follows_trajectory: its envelope)
  double z_max_m = 0.0;
  bool follows_trajectory = false;  ///< the default slice relative to the trajectory
  /// Size factor of the text, the legend's rows and swatches and the scale
  /// bar: 1 for pictures up to kUiReferencePx at scale 1, else their larger
  /// side then / kUiReferencePx (at most what lets the legend fit in
  /// kMaxImageSidePx). Line widths, markers and margins grow by line_scale().
  double ui_scale = 1.0;
  /// Text size of the legend and the scale bar (kBaseFontScale x ui_scale).
  double font_scale() const noexcept { return kBaseFontScale * ui_scale; }
  double line_scale() const noexcept { return line_scale_for(ui_scale); }
  /// Pixel of a world point (x, y), rounded.
  std::pair<int, int> to_pixel(double x_m, double y_m) const noexcept;
};

/// The layout write_map_topdown_png uses for these inputs.
TopDownLayout topdown_layout(const TopDownInputs& in);

/// Colours of the pictures (BGR, as OpenCV stores them).
namespace colors {
struct Bgr {
  std::uint8_t b, g, r;
};
inline constexpr Bgr kBackground{255, 255, 255};       ///< unknown / not drawn
inline constexpr Bgr kTruthWall{70, 70, 70};           ///< ground-truth occupied (dark grey)
inline constexpr Bgr kExploredFree{250, 230, 200};     ///< explored free (light blue)
inline constexpr Bgr kExploredOccupied{170, 110, 40};  ///< explored occupied (darker blue)
inline constexpr Bgr kGraphEdge{80, 170, 80};          ///< global graph edges (green, 1 px)
inline constexpr Bgr kSubGraphEdge{130, 175, 205};     ///< local sub-graph edges (tan, 1 px)
inline constexpr Bgr kSubGraphNode{30, 80, 130};       ///< local sub-graph nodes (brown dots)
inline constexpr Bgr kFrontierNode{0, 190, 0};         ///< frontier nodes (green discs, black ring)
inline constexpr Bgr kChosenPath{0, 70, 255};          ///< path to the chosen node (orange-red, 4 px)
inline constexpr Bgr kRemovedEdge{0, 0, 180};          ///< removed G_G edges (dark red, 3 px)
inline constexpr Bgr kReplannedRoute{160, 160, 0};     ///< re-planned route (teal, 7 px band)
inline constexpr Bgr kHome{0, 215, 255};               ///< home (gold triangle, black outline)
inline constexpr Bgr kTrajectory{200, 0, 200};         ///< trajectory (magenta, 2 px)
inline constexpr Bgr kWaypoint{0, 140, 255};           ///< route waypoints (orange circles)
inline constexpr Bgr kFrontier{0, 200, 230};           ///< frontiers (yellow dots)
inline constexpr Bgr kCollision{0, 0, 0};              ///< collisions (black crosses)
inline constexpr Bgr kVolumeCurve{180, 80, 0};         ///< explored volume (blue)
inline constexpr Bgr kCoverageCurve{0, 150, 0};        ///< covered reachable volume (green)
inline constexpr Bgr kReachableLine{0, 0, 200};        ///< reachable volume (red, dashed)
/// Background band of a mission state on explored_volume.png (light, so the
/// curves and the grid stay visible): idle, running, exploring,
/// repositioning, replanning, returning_home, complete, stopped,
/// local_exhausted each have their own; any other name (hil's final line
/// carries the run's outcome, e.g. "timeout") is kOtherState.
Bgr mission_state_colour(std::string_view state) noexcept;
inline constexpr Bgr kOtherState{215, 215, 215};       ///< unknown mission state (grey)
}  // namespace colors

/// Draws and writes map_topdown.png (PNG via OpenCV, atomically). Ground
/// truth occupied voxels in the z slice in dark grey, explored free space
/// light blue, explored occupied darker blue, graph edges thin green,
/// removed G_G edges dark red, the local sub-graph (thin tan edges, brown
/// node dots), frontiers yellow dots, frontier nodes green discs, the
/// re-planned route a wide teal band, the chosen path orange-red (thick),
/// trajectory magenta polyline, home a gold triangle, route waypoints
/// orange circles, collisions black crosses (in this drawing order, after
/// the map layers), a legend and a scale bar (sized by the layout's
/// ui_scale). Throws std::runtime_error naming the path when writing fails.
void write_map_topdown_png(const TopDownInputs& in, const std::string& path);

/// Writes a class image (TerrainClass values, width x height, row-major) as a
/// colour PNG in the class palette with a legend, scaled up to at least
/// 424 px wide. Throws std::runtime_error naming the path when writing fails
/// or the sizes do not match.
void write_class_image_png(const std::vector<std::uint8_t>& classes, int width, int height,
                           const std::string& path);

/// Size of explored_volume.png [px].
inline constexpr int kVolumePlotWidthPx = 900;
inline constexpr int kVolumePlotHeightPx = 540;

/// Draws and writes explored_volume.png: explored volume [m^3] against sim
/// time [s] with axes and tick labels, the covered reachable volume
/// (coverage x reachable, right axis in % of the reachable volume), a dashed
/// line at the reachable volume and the final coverage in the title. The
/// mission states (time order) are background bands, each from its change
/// to the next one (the last to the end of the series), one colour per state
/// (colors::mission_state_colour) with a key of the states seen. An empty
/// series still gives a valid picture (axes, "no samples"). Throws
/// std::runtime_error naming the path when writing fails.
void write_explored_volume_png(const std::vector<SeriesRow>& series, const std::string& path,
                               double reachable_volume_m3,
                               const std::vector<MissionStateEntry>& mission_states = {});

}  // namespace stage::sim
