// The explore mission: STAGE local exploration (Algorithm 1 of the paper,
// docs/local_exploration.md "The iteration"), one iteration at a time, with
// time passed in. Each iteration runs the named steps in order:
//   DetectFrontiers / RegisterGlobalFrontiers  (done by the world model on
//       every sweep; here the frontiers of M_L inside the planning space's
//       bounds, WorldModel::frontiers_in_box, into a kd-tree, PointIndex)
//   TunePlanningSpace     PlanningSpaceTuner::tune (the last sweep's returns)
//   SampleNodes, FormConnections, BuildSubGraph   SubGraphBuilder::build
//   UpdateGlobalGraph     GlobalGraph::insert_sub_graph (Algorithm 2: the
//       sub-graph into G_G, collision checks on the overlap only)
//   DijkstraPathsToFrontierNodes   graph::ShortestPaths::run from node 0
//       (before the gain: only the nodes it reaches can be a candidate)
//   NearestNeighboursLookup + ComputeVolumetricGain   mark_frontier_nodes
//       (at most frontier_nodes.max_gain_nodes nodes get a gain)
//   ComputeCandidatePath  choose_candidate (equation 2)
//   SegmentPath           segment_path (length from the visibility)
//   RefinePathSegment     traversability::SegmentEndRefiner on the grid (legged)
//   ExecutePathSegment    the segment the caller writes to the controller
//
// Re-planning cadence (docs/local_exploration.md "Cadence"): a new
// iteration starts when there is no segment yet, when the controller reports
// the current segment complete or within `replan_remaining_m` of its end,
// when a new sweep makes the rest of the segment unsafe
// (WorldModel::segment_free along its remaining waypoints), or every
// `replan_period` when a new sweep came; between iterations the segment is
// re-stamped every `restamp_period` so that the controller's supervisor
// keeps it.
//
// Exhaustion: when an iteration finds no reachable frontier node with gain,
// the state is kLocalExhausted and the robot holds (a one-waypoint segment
// where it stands); a later iteration that finds one goes back to running.
// The global re-positioning planner takes over from there (DESIGN.md
// section 2, planned).
//
// Real-time properties: the constructor allocates everything (graph, paths,
// frontier buffer, kd-tree store, refiner); update() allocates only inside
// nanoflann's kd-tree build (PointIndex::build, docs/graph.md). noexcept.
// Single-threaded (the planner thread or stage_sim lockstep).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <random>
#include <span>
#include <vector>

#include "stage/control/types.hpp"
#include "stage/core/latency_histogram.hpp"
#include "stage/core/time.hpp"
#include "stage/explore/global_graph.hpp"
#include "stage/explore/local_options.hpp"
#include "stage/explore/local_steps.hpp"
#include "stage/explore/planning_space.hpp"
#include "stage/explore/route_mission.hpp"
#include "stage/explore/sub_graph.hpp"
#include "stage/graph/dijkstra.hpp"
#include "stage/graph/graph.hpp"
#include "stage/graph/point_index.hpp"
#include "stage/map/gain_rays.hpp"
#include "stage/map/world_model.hpp"
#include "stage/traversability/grid.hpp"
#include "stage/traversability/refine.hpp"

namespace stage::explore {

/// What the controller reports, as the planner needs it.
struct ControllerView {
  bool valid = false;
  std::uint32_t segment_id = 0;
  double progress_m = 0.0;
  double segment_length_m = 0.0;
  bool segment_complete = false;
  bool holding = false;  ///< e-stop, stopping or stopped: the robot is held
};

/// Cadence and mission options of the explore mission (`planner.explore`
/// besides the steps' own sections).
struct ExploreMissionOptions {
  LocalExploreOptions steps{};
  /// Start a new iteration when this little of the segment is left [m].
  double replan_remaining_m = 1.0;
  /// ... or this long after the last one when a new sweep came [ms].
  core::Duration replan_period = core::from_ms(1000);
  /// The unchanged segment is re-stamped this often [ms].
  core::Duration restamp_period = core::from_ms(200);
  /// Sub-graph storage.
  std::uint32_t max_nodes = 1500;
  std::uint32_t max_edges_per_node = 32;
  /// RefinePathSegment: search radius around the segment's end [m] (0: off).
  double refine_radius_m = 0.8;
  /// Visited candidates (docs/local_exploration.md, "Visited candidates"):
  /// once the robot is within this of the frontier node it was sent to [m]
  /// (horizontally for a legged robot), the place is remembered, and
  /// frontier nodes this close to a remembered place are no candidates:
  /// what still borders them after a visit cannot be seen from there (0: off).
  double visited_radius_m = 1.0;
  /// Places remembered (a ring: the oldest goes first).
  std::uint32_t max_visited = 512;
  /// UpdateGlobalGraph (`planner.explore.global`; docs/local_exploration.md,
  /// "Global graph"): every iteration's sub-graph is stitched into G_G.
  GlobalGraphOptions global{};
  /// The traversability grid's side in cells (the refiner's buffers); set by
  /// the app from the `traversability:` section, not read from the file.
  std::uint32_t terrain_cells_per_side = 120;
};

/// Keys: replan_remaining_m, replan_period_ms, restamp_period_ms, max_nodes,
/// max_edges_per_node, refine_radius_m, visited_radius_m, max_visited, global, and the steps' sections
/// (planning_space, sampling, connections, legged, frontier_nodes, reward,
/// segment: docs/local_exploration.md).
void read_config(core::config::Node& node, ExploreMissionOptions& out);

/// Why the last iteration ran.
enum class ReplanReason : std::uint8_t { kNone, kFirst, kSegmentDone, kUnsafe, kPeriod, kExhaustedRetry };
const char* to_string(ReplanReason r) noexcept;

/// Per-step wall time of the iterations (DESIGN.md section 2's steps).
struct StepLatencies {
  core::LatencyHistogram frontiers;   ///< frontiers_in_box + kd-tree build
  core::LatencyHistogram tune;        ///< TunePlanningSpace
  core::LatencyHistogram sample;      ///< SampleNodes
  core::LatencyHistogram connect;     ///< FormConnections
  core::LatencyHistogram gain;        ///< NearestNeighboursLookup + ComputeVolumetricGain
  core::LatencyHistogram dijkstra;    ///< DijkstraPathsToFrontierNodes
  core::LatencyHistogram candidate;   ///< ComputeCandidatePath + SegmentPath + RefinePathSegment
  core::LatencyHistogram global;      ///< UpdateGlobalGraph (InsertSubGraphs, DetectOverlap, FormConnections on the overlap)
  core::LatencyHistogram iteration;   ///< the whole iteration
};

struct ExploreCounters {
  std::uint64_t iterations = 0;
  std::uint64_t segments_issued = 0;     ///< segments with a new id
  std::uint64_t exhausted_iterations = 0;
  std::uint64_t replans_done = 0, replans_unsafe = 0, replans_period = 0;
  std::uint64_t refined = 0;             ///< segment ends moved by RefinePathSegment
  std::uint64_t no_traversable_end = 0;  ///< RefinePathSegment found no alternative
  std::uint64_t frontiers_dropped = 0;   ///< beyond the frontier buffer
  std::uint64_t nodes_dropped = 0, edges_dropped = 0;
  std::uint64_t gain_over_budget = 0;    ///< frontier nodes left without a gain by the budget
  std::uint64_t visited = 0;             ///< candidates reached and remembered
  std::uint64_t global_collision_checks = 0;  ///< UpdateGlobalGraph's checks, all iterations
  std::uint64_t global_nodes_dropped = 0, global_edges_dropped = 0;  ///< G_G full (counted, never a crash)
};

/// The last iteration, for reports and pictures.
struct IterationView {
  PlanningSpace space{};
  std::uint32_t nodes = 0, edges = 0;
  std::uint32_t frontier_nodes = 0;               ///< nodes passing the k_nn rule
  std::uint32_t gain_nodes = 0;                   ///< of which have gain (reachable, in the budget, unknown in sight)
  std::uint32_t unreachable_frontier_nodes = 0;   ///< not reached from the robot's node
  std::uint32_t over_budget_frontier_nodes = 0;   ///< beyond frontier_nodes.max_gain_nodes
  std::uint32_t no_gain_frontier_nodes = 0;       ///< fewer than frontier_nodes.min_unknown_voxels unknown in sight
  std::uint32_t visited_frontier_nodes = 0;       ///< near a visited candidate (no candidates)
  GlobalUpdate global{};                          ///< what UpdateGlobalGraph did
  std::size_t frontiers = 0;
  Candidate candidate{};
  ReplanReason reason = ReplanReason::kNone;
  std::uint32_t robot_edges = 0;  ///< edges of node 0 (the robot)
  SampleStats sampling{};
  ConnectStats connections{};
};

class LocalExplorer {
 public:
  /// Validates (std::invalid_argument) and allocates.
  LocalExplorer(const ExploreMissionOptions& options, const RobotBody& body);

  /// One planner pass. `sweep_rays`: the world-frame rays of the sweep
  /// integrated since the last call (WorldModel::last_rays()), empty when
  /// none came; their ends (thinned by a fixed stride to
  /// planning_space.max_points) are kept for TunePlanningSpace. True when
  /// `segment` was written (a new segment or a re-stamp).
  bool update(core::Time now, const RobotPose& robot, const ControllerView& controller,
              std::span<const map::WorldRay> sweep_rays, const map::WorldModel& world,
              const traversability::TraversabilityGrid* terrain, control::PathSegment& segment) noexcept;

  /// kIdle before the first iteration, kRunning, kLocalExhausted.
  MissionState state() const noexcept { return state_; }
  const ExploreCounters& counters() const noexcept { return counters_; }
  const StepLatencies& latencies() const noexcept { return latency_; }
  const IterationView& last_iteration() const noexcept { return view_; }
  /// The last sub-graph (valid until the next iteration).
  const graph::Graph& sub_graph() const noexcept { return graph_; }
  std::span<const FrontierNode> frontier_nodes() const noexcept { return {fnodes_.data(), fnode_count_}; }
  /// The current segment (count 0 before the first).
  const control::PathSegment& segment() const noexcept { return segment_; }
  /// The global graph G_G built from every iteration's sub-graph.
  const GlobalGraph& global_graph() const noexcept { return global_; }
  /// The path to the chosen frontier node of the last iteration.
  std::span<const Eigen::Vector3d> chosen_path() const noexcept { return {path_.data(), path_count_}; }
  const ExploreMissionOptions& options() const noexcept { return options_; }

 private:
  ReplanReason due(core::Time now, const RobotPose& robot, const ControllerView& c, bool new_sweep,
                   const map::WorldModel& world) const noexcept;
  void iterate(core::Time now, const RobotPose& robot, std::span<const Eigen::Vector3f> sweep,
               const map::WorldModel& world, const traversability::TraversabilityGrid* terrain,
               ReplanReason reason) noexcept;
  void hold_at(const RobotPose& robot) noexcept;

  ExploreMissionOptions options_;
  RobotBody body_;
  PlanningSpaceTuner tuner_;
  SubGraphBuilder builder_;
  map::GainRays rays_;
  graph::Graph graph_;
  GlobalGraph global_;
  graph::ShortestPaths paths_;
  graph::PointIndex frontier_index_;
  traversability::SegmentEndRefiner refiner_;
  std::mt19937_64 rng_;
  std::vector<Eigen::Vector3f> frontier_buf_;
  std::vector<FrontierNode> fnodes_;
  std::size_t fnode_count_ = 0;
  std::vector<graph::NodeId> path_ids_;
  std::vector<Eigen::Vector3d> path_;
  std::size_t path_count_ = 0;
  std::array<Eigen::Vector3d, control::PathSegment::kMaxWaypoints> seg_pts_{};
  std::vector<Eigen::Vector3f> last_sweep_;  ///< the last sweep's returns (TunePlanningSpace)
  std::size_t last_sweep_count_ = 0;
  control::PathSegment segment_{};
  std::vector<Eigen::Vector3d> visited_;  ///< ring of max_visited places
  std::size_t visited_count_ = 0, visited_next_ = 0;
  Eigen::Vector3d target_{Eigen::Vector3d::Zero()};  ///< the chosen frontier node
  bool have_target_ = false;
  void note_visit(const RobotPose& robot) noexcept;
  bool near_visited(const Eigen::Vector3d& p) const noexcept;
  std::uint32_t next_id_ = 1;
  core::Time last_iteration_{};
  core::Time last_stamp_{};
  bool have_iteration_ = false;
  MissionState state_ = MissionState::kIdle;
  ExploreCounters counters_;
  StepLatencies latency_;
  IterationView view_;
};

}  // namespace stage::explore
