// The per-node and per-path steps of local exploration (paper, Algorithm 1
// and equation 2; DESIGN.md section 2, steps 7-10; docs/local_exploration.md):
//  - mark_frontier_nodes: NearestNeighboursLookup of the frontier voxels
//    (graph::PointIndex, a kd-tree) with the k_nn rule, then
//    ComputeVolumetricGain (WorldModel::ray_gain) and the reward of each
//    frontier node;
//  - local_reward: equation 2 in a numerically safe form;
//  - choose_candidate: ComputeCandidatePath over the shortest paths of
//    DijkstraPathsToFrontierNodes (graph::ShortestPaths);
//  - segment_length_m / segment_path: SegmentPath.
// Real-time safety: every function is noexcept and allocation-free; the
// caller owns the buffers (spans).
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <span>

#include "stage/explore/local_options.hpp"
#include "stage/explore/planning_space.hpp"
#include "stage/graph/dijkstra.hpp"
#include "stage/graph/graph.hpp"
#include "stage/graph/point_index.hpp"
#include "stage/map/gain_rays.hpp"
#include "stage/map/world_model.hpp"

namespace stage::explore {

/// A frontier node of the sub-graph with its gain and reward.
struct FrontierNode {
  graph::NodeId node = graph::kNoNode;
  std::uint32_t frontiers = 0;  ///< frontier voxels within frontier_nodes.radius_m
  map::VolumetricGain gain{};   ///< v_u, v_f, v_o along the gain rays
  double reward = 0.0;          ///< equation 2
};

/// Result of mark_frontier_nodes.
struct FrontierNodeCount {
  std::size_t written = 0;      ///< frontier nodes in `out`, with their gain
  std::size_t found = 0;        ///< frontier nodes found (more than written: see below)
  std::size_t unreachable = 0;  ///< not reached by `paths` (no gain computed)
  std::size_t over_budget = 0;  ///< beyond options.max_gain_nodes (no gain computed)
  std::size_t no_gain = 0;      ///< fewer than options.min_unknown_voxels unknown voxels in sight
  std::size_t dropped = 0;      ///< beyond out.size()
};

/// Volumetric gain term of equation 2:
/// W_i log((e^(W_u v_u) + e^(W_f v_f)) / e^(W_o v_o)), evaluated as
/// W_i (max(a, b) + log1p(e^-|a-b|) - W_o v_o) with a = W_u v_u, b = W_f v_f:
/// finite for any counts (the literal form overflows to inf/NaN from
/// W v ~ 710 on).
double volumetric_reward(const map::VolumetricGain& gain, const RewardOptions& w) noexcept;

/// |wrap(atan2(n_y - z_y, n_x - z_x) - z_psi)| in [0, pi] [rad]: how far the
/// node lies from the robot's heading. 0 when the node is at the robot.
double heading_deviation_rad(const Eigen::Vector3d& node, const RobotPose& robot) noexcept;

/// Equation 2: volumetric_reward - W_h heading_deviation_rad.
double local_reward(const map::VolumetricGain& gain, const Eigen::Vector3d& node, const RobotPose& robot,
                    const RewardOptions& w) noexcept;

/// The frontier nodes of `g`: nodes with more than options.k_nn frontier
/// voxels of `frontiers` within options.radius_m (NearestNeighboursLookup).
/// With `paths` (DijkstraPathsToFrontierNodes from the robot's node), nodes
/// it did not reach are skipped: they cannot be a candidate. Of the rest, at
/// most options.max_gain_nodes, those with the most frontier voxels (ties:
/// lower id), get their ComputeVolumetricGain along `rays` (headed from the
/// robot towards the node) and their reward; the others are counted in
/// over_budget. Written in node order (ascending id); node 0, the robot, is
/// included when it qualifies. O(nodes x kd-tree query + max_gain_nodes x
/// rays); no allocation (`out` is the scratch of the selection). A node
/// whose rays count fewer than options.min_unknown_voxels unknown voxels has
/// no gain: it is not written (counted in no_gain).
FrontierNodeCount mark_frontier_nodes(const graph::Graph& g, const graph::PointIndex& frontiers,
                                      const map::WorldModel& world, const map::GainRays& rays, const RobotPose& robot,
                                      const FrontierNodeOptions& options, const RewardOptions& weights,
                                      std::span<FrontierNode> out,
                                      const graph::ShortestPaths* paths = nullptr) noexcept;

/// The chosen candidate of ComputeCandidatePath.
struct Candidate {
  graph::NodeId node = graph::kNoNode;  ///< kNoNode: no reachable frontier node (or none in view without fallback)
  double reward = 0.0;
  double distance_m = 0.0;              ///< along the sub-graph
  bool in_fov = false;                  ///< within reward.fov_deg of the heading
  std::size_t reachable = 0;            ///< reachable frontier nodes (the source excluded)
  std::size_t in_view = 0;              ///< of which within the field of view
};

/// ComputeCandidatePath: the frontier node of best reward among those
/// reached by `paths` (run from the robot's node), the source itself
/// excluded, preferring those within +-fov_deg/2 of the heading (all of
/// them when none is and fov_fallback is set). Ties: the shorter path, then
/// the lower node id. O(frontier nodes).
Candidate choose_candidate(const graph::Graph& g, const graph::ShortestPaths& paths,
                           std::span<const FrontierNode> frontier_nodes, const RobotPose& robot,
                           const RewardOptions& options) noexcept;

/// The positions of the shortest path from the source to `target`
/// (source first) into `out`, with `ids` as scratch; returns the count, 0
/// when unreached or a buffer is too small.
std::size_t path_positions(const graph::Graph& g, const graph::ShortestPaths& paths, graph::NodeId target,
                           std::span<graph::NodeId> ids, std::span<Eigen::Vector3d> out) noexcept;

/// SegmentPath's length: visibility_fraction x the planning space's
/// visibility, clamped to [min_length_m, max_length_m] [m].
double segment_length_m(const PlanningSpace& space, const SegmentOptions& options) noexcept;

/// SegmentPath: the first `length_m` of the polyline `path` (path[0] is the
/// robot's node), as waypoints into `out`: the path's vertices up to that
/// length, the last one cut at exactly length_m along its edge. A shorter
/// path is copied whole. Returns the waypoint count (at most out.size():
/// then the segment ends at the last vertex that fits).
std::size_t segment_path(std::span<const Eigen::Vector3d> path, double length_m,
                         std::span<Eigen::Vector3d> out) noexcept;

}  // namespace stage::explore
