// The steps of global re-positioning and uncertainty-aware re-planning
// (paper, Algorithm 2 and equation 3; DESIGN.md section 2, "Global graph and
// re-positioning", steps 4-10; docs/global_planning.md), as named functions
// that the explore mission (stage/explore/local_explorer.hpp) calls:
//
//  - GlobalCandidates: the global frontier candidates C (global nodes that
//    were frontier nodes with gain in some sub-graph, with their reward),
//    registered every iteration and retired once seen, reached or
//    unreachable;
//  - evaluate_global_pathways: EvaluateGlobalPathways, equation 3 over the
//    shortest paths of DijkstraPathsToFrontierNodes on G_G;
//  - evaluate_segment_traversability: EvaluateSegmentTraversability, the ray
//    casting of a path segment in the current map (occupied or unknown: the
//    scene changed);
//  - oriented_sampling_space: O_ss from the robot towards a segment's end;
//  - find_alternative_segment: FindAlternativeSegment in the graph sampled
//    in O_ss;
//  - RouteFollower: SegmentPath along a global pathway, with the robot's
//    progress on it.
//
// Real-time safety: constructors allocate; every function and member after
// that is noexcept and allocation-free (the caller owns the buffers).
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/explore/planning_space.hpp"
#include "stage/graph/dijkstra.hpp"
#include "stage/graph/graph.hpp"
#include "stage/map/world_model.hpp"

namespace stage::explore {

/// Return home (`planner.explore.repositioning.return_home`): when the
/// mission's time budget or the base's battery says so, the robot goes home
/// before the site is explored.
struct ReturnHomeOptions {
  /// Mission time budget [s] from the first plan (0: none). The robot turns
  /// home when elapsed + (distance home on G_G) / speed_mps x margin
  /// reaches it.
  double time_budget_s = 0.0;
  /// Battery reserve [%] (0: off): the robot turns home when the base's
  /// charge falls to it (BASE_BATTERY over the firmware link).
  double battery_reserve_pct = 0.0;
  /// The speed the time budget assumes on the way home [m/s].
  double speed_mps = 0.4;
  /// Factor on the time home (detours, re-planning).
  double margin = 1.3;
  /// How often the budget is checked (a Dijkstra on G_G) [ms].
  core::Duration check_period = core::from_ms(5000);
};

/// Options of re-positioning and re-planning (`planner.explore.repositioning`;
/// docs/global_planning.md, "Options").
struct RepositioningOptions {
  /// Off: local exploration holds when it is exhausted (no global planner).
  bool enabled = true;
  /// W_d of equation 3 [1/m].
  double w_distance = 0.1;
  /// Global frontier candidates kept (a full set drops new ones, counted).
  std::uint32_t max_candidates = 4096;
  /// A frontier cluster of M_G becomes a candidate from this many voxels on
  /// (smaller leftovers are not worth a trip).
  std::uint32_t min_cluster_voxels = 20;
  /// A pathway's end counts as reached within this [m] (horizontal, legged).
  double goal_tolerance_m = 1.0;
  /// Home counts as reached within this [m] (horizontal, legged).
  double home_tolerance_m = 0.5;
  /// The robot and home attach to global nodes within this [m].
  double attach_radius_m = 3.0;
  /// RemovePathWay / UpdateGraph: the G_G edges through the cube of this
  /// half side around the blockage are re-checked, and removed when
  /// occupied space now cuts them [m].
  double blocked_zone_m = 1.5;
  /// O_ss: width and height margin of the oriented box [m], and its reach
  /// behind the robot and beyond the segment's end [m].
  double oss_width_m = 4.0;
  double oss_margin_m = 1.0;
  /// O_ss: sample draws (SampleNodes in O_ss).
  std::uint32_t oss_samples = 400;
  /// FindAlternativeSegment: a node of O_ss within this of the segment's end
  /// ends the alternative [m].
  double alternative_tolerance_m = 1.0;
  /// No progress along a pathway for this long: handled as a blocked
  /// segment [ms].
  core::Duration stall_timeout = core::from_ms(30000);
  ReturnHomeOptions return_home{};
};

void validate(const RepositioningOptions& o);
void read_config(core::config::Node& node, RepositioningOptions& out);

/// The global frontier candidates C (paper, "Global Re-Positioning
/// Planning": C is a subset of the frontiers F), kept on the global nodes of
/// G_G: a global node with its last reward (equation 2's volumetric term,
/// without the heading term, which depends on where the robot was).
class GlobalCandidates {
 public:
  GlobalCandidates(std::uint32_t max_global_nodes, std::uint32_t max_candidates);

  /// Registers (or updates the reward of) candidate g; false when the set is
  /// full or g is out of range (counted in dropped()). `from_cluster`: the
  /// G_G node nearest a frontier cluster of M_G beyond every sub-graph (kept
  /// until reached; a frontier node's candidate when false).
  bool add(graph::NodeId g, double reward, bool from_cluster = false) noexcept;
  bool from_cluster(graph::NodeId g) const noexcept { return contains(g) && cluster_[g] != 0; }
  /// Counts a plan that did not reach candidate g; the count in a row
  /// (reset by add()). 0 when g is no candidate.
  std::uint32_t note_unreached(graph::NodeId g) noexcept;
  /// Removes g if it is a candidate; true when it was one.
  bool retire(graph::NodeId g) noexcept;
  bool contains(graph::NodeId g) const noexcept;
  /// The reward of candidate g; 0 when g is none.
  double reward(graph::NodeId g) const noexcept;
  std::span<const graph::NodeId> ids() const noexcept { return {ids_.data(), count_}; }
  std::size_t size() const noexcept { return count_; }
  void clear() noexcept;

  std::uint64_t added() const noexcept { return added_; }
  std::uint64_t retired() const noexcept { return retired_; }
  std::uint64_t dropped() const noexcept { return dropped_; }

 private:
  std::vector<std::int32_t> slot_;  // per global node: index in ids_, or -1
  std::vector<double> reward_;      // per global node
  std::vector<std::uint8_t> cluster_;  // per global node: from a frontier cluster
  std::vector<std::uint32_t> misses_;  // per global node: plans in a row that did not reach it
  std::vector<graph::NodeId> ids_;
  std::size_t count_ = 0;
  std::uint64_t added_ = 0, retired_ = 0, dropped_ = 0;
};

/// One pathway of EvaluateGlobalPathways.
struct ScoredPathway {
  graph::NodeId target = graph::kNoNode;
  double score = 0.0;       ///< equation 3: reward_sum - W_d x distance_m
  double reward_sum = 0.0;  ///< sum of the candidate rewards of the path's nodes (the target included)
  double distance_m = 0.0;  ///< along G_G
};

/// EvaluateGlobalPathways (equation 3): every candidate reached by `paths`
/// (DijkstraPathsToFrontierNodes on G_G from the robot's node) other than
/// the source, scored lambda_R = sum over the path's nodes of their
/// candidate reward - w_distance x path length, into `out`, best first
/// (ties: the shorter path, then the lower id). Returns the count written
/// (at most out.size()); `unreached` gets the candidates not reached.
/// O(candidates x path length + k log k).
std::size_t evaluate_global_pathways(const graph::ShortestPaths& paths, const GlobalCandidates& candidates,
                                     double w_distance, std::span<ScoredPathway> out,
                                     std::size_t* unreached = nullptr) noexcept;

/// The result of EvaluateSegmentTraversability.
struct SegmentCheck {
  bool traversable = true;
  Eigen::Vector3d blocked_at{Eigen::Vector3d::Zero()};  ///< the first blocked point along the segment
  double distance_m = 0.0;  ///< from the robot to blocked_at [m] (straight line)
  std::uint32_t leg = 0;    ///< the blocked leg (0: robot -> segment[0])
};

/// EvaluateSegmentTraversability: the robot sphere swept from `robot`
/// through the points of `segment` in the current map. A leg with an end
/// within `blind_zone_m` of the robot is checked for occupied voxels only
/// (WorldModel::segment_clear from one robot radius out: the lidar cannot
/// see the ground around the body), every other leg with
/// WorldModel::segment_free (occupied or unknown blocks: the scene changed
/// since the pathway was mapped). A blocked leg is walked in steps of one
/// voxel to find the first blocked point. O(segment length / resolution)
/// sphere checks (memoised per map revision).
///
/// Legged (`legged` set): the body follows the ground, as SampleNodes puts
/// the nodes. Every voxel step along the segment is put clearance_m above
/// the mapped ground under it (searched from one step above the previous
/// ground), a step of more than max_step_m blocks (a rockfall's pile), and
/// so does ground that is not mapped, outside the blind zone, for more than
/// max_unknown_ground_m in a row (a gap between the lidar's rings on the
/// floor passes; a pit does not); the sphere is
/// swept between those points. A floor mapped a voxel higher since the
/// pathway was built does not block a legged robot.
struct LeggedCheck {
  /// The sphere's centre above the ground [m]: high enough that what the
  /// legs step over (up to max_step_m) does not touch it (legged_check()).
  double clearance_m = 0.0;
  double max_step_m = 0.25;  ///< legged.max_step_m
  double max_unknown_ground_m = 1.0;  ///< unmapped ground passes for this long in a row
};
/// The legged check of a map: the sphere's centre at
/// max(SubGraphBuilder::legged_clearance_m, max_step_m + robot radius + half
/// a voxel) above the ground, so a floor voxel mapped a step high (range
/// noise on a floor that lies on a voxel face) does not block the body.
LeggedCheck legged_check(const map::WorldModel& world, double max_step_m) noexcept;
SegmentCheck evaluate_segment_traversability(const map::WorldModel& world, const Eigen::Vector3d& robot,
                                             std::span<const Eigen::Vector3d> segment, double blind_zone_m,
                                             const LeggedCheck* legged = nullptr) noexcept;

/// OrientedSamplingSpace O_ss: a box from `robot` towards `segment_end`
/// (its yaw), reaching oss_margin_m behind the robot and beyond the end,
/// oss_width_m wide, with the heights of the current planning space `space`
/// grown to hold the end.
PlanningSpace oriented_sampling_space(const Eigen::Vector3d& robot, const Eigen::Vector3d& segment_end,
                                      const PlanningSpace& space, const RepositioningOptions& o) noexcept;

/// FindAlternativeSegment: in the graph `g` sampled in O_ss (node 0 the
/// robot, `paths` run from it), the reached node nearest `segment_end`
/// within tolerance_m (ties: the shorter path, then the lower id); kNoNode
/// when none (the segment has no traversable alternative).
graph::NodeId find_alternative_segment(const graph::Graph& g, const graph::ShortestPaths& paths,
                                       const Eigen::Vector3d& segment_end, double tolerance_m) noexcept;

/// A global pathway being executed: its points (the robot's position when it
/// was planned first, then the G_G nodes), the leg the robot is on, and
/// SegmentPath along it.
class RouteFollower {
 public:
  explicit RouteFollower(std::size_t max_points);

  /// Starts a pathway (copied; truncated to the capacity).
  void set(std::span<const Eigen::Vector3d> points) noexcept;
  void clear() noexcept { count_ = 0; leg_ = 0; }
  bool empty() const noexcept { return count_ == 0; }
  std::span<const Eigen::Vector3d> points() const noexcept { return {points_.data(), count_}; }
  const Eigen::Vector3d& goal() const noexcept { return points_[count_ - 1]; }

  /// Moves the robot's leg forward (never back) to the leg, within the next
  /// `look_ahead` legs, nearest to `robot` (horizontal distances when
  /// `planar`). Returns the remaining length from the robot's projection to
  /// the goal [m].
  double advance(const Eigen::Vector3d& robot, bool planar, std::size_t look_ahead = 8) noexcept;
  /// SegmentPath: from `robot`, the route's points after its projection on
  /// the current leg, up to `length_m`, into `out` (out[0] = robot). Returns
  /// the count.
  std::size_t segment(const Eigen::Vector3d& robot, double length_m, std::span<Eigen::Vector3d> out) const noexcept;
  /// Replaces the route from the robot's leg onward by `points` and then the
  /// rest of the route after `rejoin_index` (FindAlternativeSegment: a detour
  /// that rejoins the route). False when it does not fit.
  bool splice(std::span<const Eigen::Vector3d> detour, std::size_t rejoin_index) noexcept;
  /// The index of the first route point at or beyond `along_m` from the
  /// robot's projection.
  std::size_t index_at(const Eigen::Vector3d& robot, double along_m) const noexcept;
  std::size_t leg() const noexcept { return leg_; }

 private:
  std::vector<Eigen::Vector3d> points_;
  std::vector<Eigen::Vector3d> scratch_;
  std::size_t count_ = 0;
  std::size_t leg_ = 0;  ///< the robot is on points_[leg_] -> points_[leg_ + 1]
};

}  // namespace stage::explore
