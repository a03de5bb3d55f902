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
// Exhaustion and the global planner (Algorithm 2, docs/global_planning.md):
// when an iteration finds no reachable frontier node with gain, local
// exploration is exhausted and RunGlobalRepositioningPlanner takes over:
//   DijkstraPathsToFrontierNodes on G_G from the robot's global node,
//   EvaluateGlobalPathways (equation 3) over the global frontier
//   candidates (every iteration's frontier nodes with gain, registered on
//   G_G; a candidate that turns out seen, visited or unreachable is
//   retired), and the best pathway is executed segment by segment
//   (repositioning); with no candidate left, or when the time budget or the
//   battery says so, PlanReturnToHome (returning_home). Every segment of a
//   pathway goes through EvaluateSegmentTraversability in the current map;
//   a blocked one gets OrientedSamplingSpace + SampleNodes +
//   FindAlternativeSegment, and without an alternative RemovePathWay /
//   UpdateGraph (every G_G edge through the blocked zone) and RePlan
//   (replanning). Local exploration resumes at a pathway's end, or on the way
//   when an iteration finds a frontier node with gain. Home within
//   home_tolerance_m ends the mission (complete); no route home stops it
//   (stopped, home_unreachable). Each decision is a GlobalEvent.
// With repositioning.enabled false, an exhausted iteration holds the robot
// where it stands (local_exhausted) until a later iteration finds a
// frontier node with gain.
//
// Real-time properties: the constructor allocates everything (graph, paths,
// frontier buffer, kd-tree store, refiner); update() allocates only inside
// nanoflann's kd-tree build (PointIndex::build, docs/graph.md). noexcept.
// Single-threaded (the planner thread or stage_sim lockstep).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <random>
#include <span>
#include <vector>

#include "stage/control/types.hpp"
#include "stage/core/latency_histogram.hpp"
#include "stage/core/time.hpp"
#include "stage/explore/global_graph.hpp"
#include "stage/explore/global_steps.hpp"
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
  /// RunGlobalRepositioningPlanner, re-planning and return home
  /// (`planner.explore.repositioning`; docs/global_planning.md).
  RepositioningOptions repositioning{};
  /// The traversability grid's side in cells (the refiner's buffers); set by
  /// the app from the `traversability:` section, not read from the file.
  std::uint32_t terrain_cells_per_side = 120;
};

/// Keys: replan_remaining_m, replan_period_ms, restamp_period_ms, max_nodes,
/// max_edges_per_node, refine_radius_m, visited_radius_m, max_visited, global, repositioning, and the steps' sections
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
  core::LatencyHistogram global_plan; ///< RunGlobalRepositioningPlanner: Dijkstra on G_G + EvaluateGlobalPathways
  core::LatencyHistogram segment_check;  ///< EvaluateSegmentTraversability (+ O_ss and FindAlternativeSegment when blocked)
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
  std::uint64_t global_collision_checks = 0;  ///< UpdateGlobalGraph's checks (overlap and merged edges)
  std::uint64_t global_merged_rejected = 0;   ///< sub-graph edges left out of G_G: a merged end moved them into an obstacle
  std::uint64_t global_nodes_dropped = 0, global_edges_dropped = 0;  ///< G_G full (counted, never a crash)
  std::uint64_t global_plans = 0;          ///< RunGlobalRepositioningPlanner runs
  std::uint64_t candidates_retired = 0;    ///< global candidates seen, visited or unreachable
  std::uint64_t cluster_candidates = 0;    ///< candidates registered from frontier clusters of M_G
  std::uint64_t segments_blocked = 0;      ///< EvaluateSegmentTraversability said untraversable
  std::uint64_t alternatives_found = 0;    ///< FindAlternativeSegment found a detour
  std::uint64_t pathways_removed = 0;      ///< RemovePathWay + UpdateGraph
  std::uint64_t global_edges_removed = 0;  ///< G_G edges removed by them
  std::uint64_t attach_failed = 0;         ///< no global node to plan from near the robot
};

/// A decision of the global planner (docs/global_planning.md, "Events").
enum class GlobalEventKind : std::uint8_t {
  kRepositioning,    ///< a pathway to a global frontier candidate
  kReturnHome,       ///< a pathway home (detail: why)
  kBlocked,          ///< EvaluateSegmentTraversability: the segment is untraversable
  kAlternative,      ///< FindAlternativeSegment found a detour
  kPathwayRemoved,   ///< RemovePathWay + UpdateGraph (edges removed)
  kReplanned,        ///< RePlan: a new pathway after a removal
  kArrived,          ///< a pathway's end reached: local exploration resumes
  kLocalGain,        ///< local exploration found gain on the way: it resumes
  kStalled,          ///< no progress along a pathway
  kHomeReached,      ///< mission complete
  kHomeUnreachable,  ///< no route home: stopped
};
const char* to_string(GlobalEventKind k) noexcept;

struct GlobalEvent {
  core::Time time{};
  GlobalEventKind kind = GlobalEventKind::kRepositioning;
  Eigen::Vector3d robot{Eigen::Vector3d::Zero()};  ///< the robot's position
  Eigen::Vector3d at{Eigen::Vector3d::Zero()};     ///< the blockage, or the pathway's goal
  double distance_m = 0.0;      ///< to the blockage (kBlocked), or the pathway's length
  std::uint32_t edges_removed = 0;
  const char* detail = "";      ///< a static string (why; what)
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

  /// The base's battery charge [%] (BASE_BATTERY; NaN: unknown), for the
  /// return-home reserve.
  void set_battery_pct(double pct) noexcept { battery_pct_ = pct; }

  /// kIdle before the first iteration, then the explore mission's states
  /// (MissionState).
  MissionState state() const noexcept { return state_; }
  StopReason stop_reason() const noexcept { return stop_reason_; }
  /// Events so far (a sequence number; the ring keeps the last kMaxEvents).
  std::uint64_t event_count() const noexcept { return event_count_; }
  /// Event number `seq` (seq < event_count(), and not older than kMaxEvents).
  const GlobalEvent& event(std::uint64_t seq) const noexcept { return events_[seq % events_.size()]; }
  static constexpr std::size_t kMaxEvents = 1024;
  /// The pathway being executed (repositioning, replanning, returning home).
  std::span<const Eigen::Vector3d> route() const noexcept { return route_.points(); }
  /// The G_G edges removed by RemovePathWay (the last kMaxRemovedEdges).
  std::span<const std::pair<Eigen::Vector3d, Eigen::Vector3d>> removed_edges() const noexcept {
    return {removed_.data(), removed_count_};
  }
  static constexpr std::size_t kMaxRemovedEdges = 4096;
  const GlobalCandidates& candidates() const noexcept { return candidates_; }
  /// Where the mission started (home); valid after the first update()
  /// (has_home()).
  const Eigen::Vector3d& home() const noexcept { return home_; }
  bool has_home() const noexcept { return have_home_; }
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
  // Algorithm 2 (local_explorer.cpp, "The global planner").
  void register_candidates() noexcept;
  void register_frontier_clusters(const map::WorldModel& world) noexcept;
  /// EvaluateGlobalPathways over the candidates (after Dijkstra on G_G):
  /// the best valid one, or kNoNode.
  graph::NodeId best_candidate(const RobotPose& robot, const map::WorldModel& world) noexcept;
  static constexpr std::uint32_t kMaxUnreachedPlans = 3;
  static constexpr std::size_t kMaxClusters = 256;
  bool candidate_valid(graph::NodeId c, const RobotPose& robot, const map::WorldModel& world) const noexcept;
  graph::NodeId attach(const Eigen::Vector3d& p, const map::WorldModel& world) const noexcept;
  enum class GlobalPlan : std::uint8_t { kPlanned, kNoAttach, kAtHomeNotStarted, kNoRoute };
  /// RunGlobalRepositioningPlanner (explore) or PlanReturnToHome: a new
  /// route_ on success.
  GlobalPlan plan_global(core::Time now, const RobotPose& robot, const map::WorldModel& world, bool explore,
                         const char* why) noexcept;
  /// plan_global; without a plan the robot holds (and retries) or, with no
  /// route home, the mission stops. True when a route was planned.
  bool replan_or_stop(core::Time now, const RobotPose& robot, const map::WorldModel& world, bool explore,
                      const char* why) noexcept;
  void remember_visit(const Eigen::Vector3d& p) noexcept;
  void keep_removed(std::size_t written) noexcept;  ///< removed_scratch_ into the ring
  void give_up_target() noexcept;
  void enter_replanning(const RobotPose& robot) noexcept;
  /// The robot stays replanning until it is this far from where it re-planned [m].
  static constexpr double kReplanningDistanceM = 1.0;
  /// The robot has left home once farther than this from it [m]; before, an
  /// exhausted iteration at home holds instead of completing.
  static constexpr double kLeftHomeDistanceM = 2.0;
  void follow_route(core::Time now, const RobotPose& robot, const PlanningSpace& space,
                    const map::WorldModel& world, const traversability::TraversabilityGrid* terrain) noexcept;
  bool home_due(core::Time now, const RobotPose& robot, const map::WorldModel& world, const char*& why) noexcept;
  std::size_t refine_end(std::size_t n, const RobotPose& robot, const map::WorldModel& world,
                         const traversability::TraversabilityGrid* terrain) noexcept;
  void issue(std::size_t n) noexcept;
  void stop(const RobotPose& robot, StopReason why) noexcept;
  void emit(core::Time now, GlobalEventKind kind, const RobotPose& robot, const Eigen::Vector3d& at,
            double distance_m, std::uint32_t edges_removed = 0, const char* detail = "") noexcept;
  bool planar() const noexcept { return body_.type == control::RobotType::kLegged; }
  /// Is the G_G edge a-b free of occupied voxels within the robot sphere
  /// (unknown ones pass)? A legged robot's edge also passes at the body
  /// height of legged_check, above what the legs step over. UpdateGraph
  /// keeps such edges, and InsertSubGraphs takes a merged edge on it.
  bool edge_uncut(const map::WorldModel& world, const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept;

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
  StopReason stop_reason_ = StopReason::kNone;
  // The global planner.
  SubGraphBuilder oss_builder_;  ///< SampleNodes in O_ss (repositioning.oss_samples draws)
  graph::Graph oss_graph_;       ///< the graph sampled in O_ss
  graph::ShortestPaths oss_paths_;
  GlobalCandidates candidates_;
  graph::ShortestPaths global_paths_;
  std::vector<ScoredPathway> scored_;
  std::vector<graph::NodeId> gpath_ids_;
  std::vector<Eigen::Vector3d> gpath_;
  RouteFollower route_;
  graph::NodeId route_target_ = graph::kNoNode;
  bool route_home_ = false;
  double route_best_remaining_ = 0.0;
  core::Time route_progress_time_{};
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> removed_;
  std::size_t removed_count_ = 0, removed_next_ = 0;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> removed_scratch_;
  std::vector<map::FrontierCluster> clusters_;
  Eigen::Vector3d home_{Eigen::Vector3d::Zero()};
  bool have_home_ = false;
  bool left_home_ = false;
  Eigen::Vector3d replan_at_{Eigen::Vector3d::Zero()};
  Eigen::Vector3d robot_node_{Eigen::Vector3d::Zero()};  ///< this iteration's node 0
  double robot_node_ground_ = 0.0;                       ///< the robot's z when node 0 was placed
  mutable std::array<Eigen::Vector3d, control::PathSegment::kMaxWaypoints> check_pts_{};
  Eigen::Vector3d home_node_{Eigen::Vector3d::Zero()};   ///< the first iteration's node 0
  bool have_home_node_ = false;
  core::Time mission_start_{};
  core::Time last_budget_check_{};
  double battery_pct_ = std::numeric_limits<double>::quiet_NaN();
  std::vector<GlobalEvent> events_;
  std::uint64_t event_count_ = 0;
  ExploreCounters counters_;
  StepLatencies latency_;
  IterationView view_;
};

}  // namespace stage::explore
