// SampleNodes, FormConnections and BuildSubGraph (paper, Algorithm 1;
// DESIGN.md section 2, steps 4-6; docs/local_exploration.md): the local
// sub-graph S_G^i in the planning space P_vP_s.
//
// SampleNodes: node 0 is the robot's own position; then up to
// sampling.max_samples draws, uniform in the planning space, from a seeded
// std::mt19937_64 (values derived from its raw 64-bit draws, so a seed gives
// the same graph on every standard library). A draw becomes a node when
//  - aerial (3D): the collision sphere (map robot_radius_m) at the point
//    touches no occupied and no unknown voxel (WorldModel::segment_free);
//  - legged (2.5D): the draw's x, y is dropped onto the ground under it
//    (WorldModel::ground_height, searched down from the planning space's
//    top), the ground is within legged.max_elevation_change_m of the ground
//    under the robot, and the body above it is free: the node sits at
//    ground + clearance (clearance = map robot_radius_m + one voxel, so the
//    sphere clears the floor) and the sphere swept from there up to
//    ground + robot height touches nothing occupied or unknown;
// and no node is closer than sampling.min_node_distance_m. Unknown space
// never holds a node.
//
// FormConnections: for each node, its connections.max_neighbours nearest
// nodes of higher id within connections.max_edge_length_m are tried,
// nearest first; an edge is added when WorldModel::segment_free holds (the
// robot's radius, unknown not traversable unless the map config says so)
// and, legged, the ground under the edge exists every voxel and never steps
// by more than legged.max_step_m. Cost = length [m]. The robot stands in its
// own body volume, which the sweep often leaves unknown (the lidar's blind
// cone around it): an edge from node 0 is checked from one robot radius
// plus one voxel along it onwards.
//
// Overflow: a full graph or adjacency row is counted by the Graph
// (GraphCounters) and in the stats here; never a crash.
//
// Real-time safety: the constructor allocates (spatial hash, candidates);
// sample_nodes, form_connections and build are noexcept and allocate nothing.
// Cost: O(max_samples) map queries for sampling, O(nodes x max_neighbours)
// collision checks for the connections.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "stage/control/types.hpp"
#include "stage/explore/local_options.hpp"
#include "stage/explore/planning_space.hpp"
#include "stage/explore/spatial_hash.hpp"
#include "stage/graph/graph.hpp"
#include "stage/map/world_model.hpp"

namespace stage::explore {

/// The robot's kind and body for the sampling rules.
struct RobotBody {
  control::RobotType type = control::RobotType::kLegged;
  double height_m = 0.7;  ///< body height above the ground contact [m] (legged)
};

struct SampleStats {
  std::uint32_t draws = 0;
  std::uint32_t nodes = 0;              ///< added, node 0 included
  std::uint32_t rejected_blocked = 0;   ///< occupied or unknown under the body
  std::uint32_t rejected_ground = 0;    ///< legged: no ground, or beyond the elevation change
  std::uint32_t rejected_close = 0;     ///< within min_node_distance_m of a node
  std::uint32_t dropped_full = 0;       ///< graph full
};

struct ConnectStats {
  std::uint32_t tried = 0;              ///< pairs checked
  std::uint32_t edges = 0;              ///< added
  std::uint32_t rejected_collision = 0;
  std::uint32_t rejected_step = 0;      ///< legged: a step or a hole in the ground
  std::uint32_t dropped_full = 0;       ///< an adjacency row was full
};

class SubGraphBuilder {
 public:
  /// Validates (std::invalid_argument) and allocates for max_nodes nodes.
  SubGraphBuilder(const LocalExploreOptions& options, std::uint32_t max_nodes);

  /// SampleNodes into `out` (cleared first). `rng` carries the stream
  /// between iterations; seed it with options.sampling.seed.
  SampleStats sample_nodes(const PlanningSpace& space, const map::WorldModel& world, const RobotBody& body,
                           std::mt19937_64& rng, graph::Graph& out) noexcept;
  /// FormConnections between the nodes of `g` (edges are added to it).
  ConnectStats form_connections(graph::Graph& g, const map::WorldModel& world, const RobotBody& body) noexcept;
  /// BuildSubGraph: sample_nodes, then form_connections.
  std::pair<SampleStats, ConnectStats> build(const PlanningSpace& space, const map::WorldModel& world,
                                             const RobotBody& body, std::mt19937_64& rng, graph::Graph& out) noexcept;

  /// Legged: the height of a node above its ground [m] (see file comment).
  static double legged_clearance_m(const map::WorldModel& world) noexcept;

 private:
  /// blind_m: over the first blind_m (horizontal) unknown ground passes.
  bool ground_steps_ok(const map::WorldModel& world, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                       double blind_m = 0.0) const noexcept;

  LocalExploreOptions options_;
  std::uint32_t max_nodes_;
  SpatialHash hash_;
  std::vector<Eigen::Vector3d> positions_;   // copy of the graph's node positions (hash queries)
  struct Candidate {
    double distance;
    graph::NodeId id;
  };
  std::vector<Candidate> candidates_;
};

}  // namespace stage::explore
