// Options of the world model (docs/world_model.md, "Configuration"): the
// global map M_G (OctoMap sensor model), the rolling local window M_L, the
// frontier rule of STAGE step 1 (DetectFrontiers), the volumetric gain of
// step 7 and the collision rule of step 5 (FormConnections).
// read_config is not real-time safe (start-up only).
#pragma once

#include <cstddef>
#include <cstdint>

namespace stage::core::config {
class Node;
}

namespace stage::map {

/// Neighbourhood used by the frontier rule.
enum class Connectivity : std::uint8_t { k6 = 6, k26 = 26 };

struct MapConfig {
  // Global map M_G (OctoMap).
  double resolution_m = 0.2;          ///< voxel edge [m], 0.1..0.4
  double prob_hit = 0.7;              ///< sensor model: P(occupied | endpoint)
  double prob_miss = 0.4;             ///< sensor model: P(occupied | ray passed)
  double clamp_min = 0.1192;          ///< clamping threshold (probability) low
  double clamp_max = 0.971;           ///< clamping threshold (probability) high
  double occupancy_threshold = 0.5;   ///< >= this probability: occupied

  // Scan integration.
  double min_range_m = 0.3;           ///< closer points are dropped (robot body)
  double max_hit_range_m = 60.0;      ///< endpoints beyond are not marked occupied
  double max_free_range_m = 60.0;     ///< free-space clearing stops after this length
  bool deskew = true;                 ///< interpolate the pose over the sweep when two poses are given
  std::size_t max_points_per_scan = 65536;  ///< larger scans are truncated (counted)

  // Local window M_L (dense rolling grid), centred on the robot.
  double window_x_m = 20.0;           ///< window extent [m]
  double window_y_m = 20.0;
  double window_z_m = 6.0;
  double recenter_distance_m = 2.0;   ///< scroll when the sensor is this far from the centre [m]
  std::uint32_t flush_every_scans = 10;  ///< write dirty voxels back to M_G every N scans
  std::size_t max_dirty_voxels = 0;   ///< ... or as soon as this many are dirty (0: no limit; smaller batches trim the write-back spike a little but cost more in total)
  std::size_t max_outside_keys = 1u << 20;  ///< ray voxels outside M_L per scan (updated on M_G directly)

  // Frontiers (STAGE step 1/2).
  std::uint32_t frontier_min_unknown = 1;  ///< k: unknown neighbours that make a free voxel a frontier
  Connectivity frontier_connectivity = Connectivity::k26;
  std::size_t max_frontiers = 1u << 20;    ///< capacity of the global frontier set

  // Planner queries.
  double gain_radius_m = 2.0;         ///< sphere of the volumetric gain [m]
  double robot_radius_m = 0.4;        ///< collision radius for segment checks [m]
  bool unknown_traversable = false;   ///< false for legged robots; may be true for aerial ones
  double ground_max_drop_m = 2.0;     ///< ground search below a point [m]

  // Bounded memory of M_G.
  std::size_t max_tree_nodes = 20'000'000;  ///< OcTree::size() cap
  std::size_t max_memory_mb = 1024;         ///< cap on the estimated tree bytes [MiB]
};

/// Reads every field (same key names as the struct); ranges are checked and
/// cross-field problems reported (e.g. prob_miss must be < 0.5 < prob_hit).
void read_config(stage::core::config::Node& node, MapConfig& out);

/// Throws std::invalid_argument with a clear message when `c` is inconsistent
/// (for configs built in code rather than loaded).
void validate(const MapConfig& c);

}  // namespace stage::map
