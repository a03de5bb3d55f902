// Options of the local exploration steps (paper, Algorithm 1; DESIGN.md
// section 2, steps 3-10; docs/local_exploration.md, "Options"): keys under
// `planner.explore`. Defaults marked "authors" are the parameters of the
// authors' public research code (DESIGN.md section 2); the others are ours.
// read_config and validate are not real-time safe (start-up only).
#pragma once

#include <cstddef>
#include <cstdint>

#include "stage/core/config.hpp"
#include "stage/map/gain_rays.hpp"

namespace stage::explore {

/// TunePlanningSpace (`planner.explore.planning_space`).
struct PlanningSpaceOptions {
  /// Extent of the box from the robot in each horizontal direction
  /// (forward, back, left, right) [m]: at least this, ...
  double min_extent_m = 1.0;
  /// ... at most this: half of the authors' 12 m local planning space.
  double max_extent_m = 6.0;
  /// Vertical extent below and above the robot [m], clamped the same way.
  double min_height_m = 1.0;
  double max_height_m = 3.0;
  /// The extent in a direction is this percentile (0..1) of the horizontal
  /// ranges of the returns in its 90 deg sector.
  double visibility_percentile = 0.9;
  /// Returns closer than this to the robot are ignored (its own body) [m].
  double min_return_range_m = 0.5;
  /// Returns used per sweep (more are thinned by a fixed stride).
  std::size_t max_points = 32768;
};

/// SampleNodes (`planner.explore.sampling`).
struct SamplingOptions {
  /// Sample draws per iteration (authors: at most 1500 local samples).
  std::uint32_t max_samples = 1500;
  /// A sample closer than this to a kept node is dropped [m] (authors:
  /// graph density coefficient 0.3, their minimum distance between nodes).
  double min_node_distance_m = 0.3;
  /// Seed of the sampler (lockstep runs repeat exactly for a seed).
  std::uint64_t seed = 1;
};

/// FormConnections (`planner.explore.connections`).
struct ConnectionOptions {
  /// Longest edge [m] (authors: 2 m).
  double max_edge_length_m = 2.0;
  /// Edges tried per node: its nearest nodes of higher id within the length.
  std::uint32_t max_neighbours = 8;
  /// Edges from the robot's node: the first this much of the edge lies in
  /// the lidar's blind zone around the robot (a VLP-16 sees +-15 deg: a
  /// 0.3 m sphere on 0.2 m voxels is fully seen from (0.3 + 0.2) / tan(15
  /// deg) = 1.9 m on) and is
  /// checked along its centre line (known free voxels), the rest with the
  /// robot radius [m].
  double robot_blind_zone_m = 2.0;
};

/// Legged robots, 2.5D (`planner.explore.legged`).
struct LeggedOptions {
  /// A node's ground may differ from the ground under the robot by at most this [m].
  double max_elevation_change_m = 1.0;
  /// Largest ground-height step between two samples one voxel apart along
  /// an edge [m]; at least the map resolution (the ground is quantised to it).
  double max_step_m = 0.3;
};

/// NearestNeighboursLookup and ComputeVolumetricGain (`planner.explore.frontier_nodes`).
struct FrontierNodeOptions {
  /// A node is a frontier node with more than k_nn frontier voxels within radius_m.
  std::uint32_t k_nn = 5;
  double radius_m = 1.5;
  /// Frontier voxels fetched around the planning space per iteration.
  std::size_t max_frontiers = 65536;
  /// ComputeVolumetricGain runs for at most this many frontier nodes per
  /// iteration: the reachable ones with the most frontier voxels within
  /// radius_m (ties: lower node id). Bounds the iteration's latency in a
  /// cavern, where hundreds of nodes qualify (docs/local_exploration.md,
  /// "Gain budget").
  std::uint32_t max_gain_nodes = 64;
  /// A frontier node has gain when its rays count at least this many
  /// unknown voxels (v_u); one with fewer is no candidate: what borders it is
  /// out of the sensor's sight (a shadow behind a rock, a crack), and going
  /// there would show nothing new. 30 voxels of 0.2 m are 0.24 m3
  /// (docs/local_exploration.md, "Gain budget").
  std::uint32_t min_unknown_voxels = 30;
  /// The rays of the gain (`planner.explore.frontier_nodes.gain_rays`).
  map::GainRayOptions gain_rays{};
};

/// Equation 2 and ComputeCandidatePath (`planner.explore.reward`).
struct RewardOptions {
  double w_i = 1.0;   ///< information gain
  double w_u = 0.1;   ///< per unknown voxel
  double w_f = 0.01;  ///< per free voxel
  double w_o = 0.1;   ///< per occupied voxel
  double w_h = 2.0;   ///< per radian of heading deviation
  /// Candidates within +-fov_deg/2 of the heading (authors: 40 deg).
  double fov_deg = 40.0;
  /// When no reachable frontier node is in the field of view: take the best
  /// of all of them (true) or none (false: the local planner is exhausted).
  bool fov_fallback = true;
};

/// SegmentPath (`planner.explore.segment`).
struct SegmentOptions {
  /// Segment length = this fraction of the planning space's visibility ...
  double visibility_fraction = 0.5;
  /// ... clamped to [min_length_m, max_length_m] [m].
  double min_length_m = 1.0;
  double max_length_m = 6.0;
};

struct LocalExploreOptions {
  PlanningSpaceOptions planning_space{};
  SamplingOptions sampling{};
  ConnectionOptions connections{};
  LeggedOptions legged{};
  FrontierNodeOptions frontier_nodes{};
  RewardOptions reward{};
  SegmentOptions segment{};
};

/// Reads every key (names as the fields, one mapping per struct); ranges
/// and cross-field rules as validate().
void read_config(core::config::Node& node, LocalExploreOptions& out);
/// Throws std::invalid_argument when `o` is out of range (configs built in code).
void validate(const LocalExploreOptions& o);

}  // namespace stage::explore
