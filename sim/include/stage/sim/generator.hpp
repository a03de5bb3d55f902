// Seeded procedural generator of subterranean worlds (docs/simulator.md
// "Generator"): a centreline graph of passages (plus caverns,
// shafts and rooms) is carved out of solid rock; only a shell of solid
// voxels around the free space is stored, so the tree stays small.
// Deterministic for a seed on every platform (random.hpp). Not real-time
// safe (allocates; run before the simulation starts).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim {

enum class WorldType : std::uint8_t { kCave, kTunnelNetwork, kCorridorDoor };

/// Parses "cave" / "tunnel_network" / "corridor_door"; throws std::invalid_argument.
WorldType parse_world_type(const std::string& name);
const char* to_string(WorldType type) noexcept;

struct GeneratorOptions {
  WorldType type = WorldType::kTunnelNetwork;
  std::uint64_t seed = 1;
  /// Voxel edge [m] (0.05..0.5; 0.1..0.2 intended).
  double resolution_m = 0.2;
  /// Target total centreline length [m] (cave, tunnel_network) or corridor
  /// length (corridor_door). 0 = the type's default (200 m, 200 m, 30 m).
  double length_m = 0.0;
  /// Passage widths [m] (tunnel_network; cave uses 1.25x these).
  double min_width_m = 2.0;
  double max_width_m = 4.0;
  /// Width of narrow passages [m] and the share of passages that are narrow.
  double narrow_width_m = 1.2;
  double narrow_fraction = 0.15;
  /// Clear height of passages [m].
  double height_m = 3.0;
  /// Thickness of the solid shell around free space [m].
  double shell_m = 0.4;
  /// cave: vertical shafts (for aerial robots) and their height [m].
  int shafts = 2;
  double shaft_height_m = 12.0;
  /// cave: horizontal radius of the large cavern [m].
  double cavern_radius_m = 12.0;
  /// corridor_door: corridor width / height, door width / height [m].
  double corridor_width_m = 2.0;
  double door_width_m = 1.0;
  double door_height_m = 2.0;
  /// corridor_door: a second way between the room and the corridor's start
  /// (a side corridor beside the main one, joined to it behind the start),
  /// so that a closed door leaves the robot a way home.
  bool loop_passage = false;
};

/// Reads the options (keys as the field names; `type` as a string).
void read_config(core::config::Node& node, GeneratorOptions& out);

/// One carved passage of the centreline graph (floor z at each end) [m].
struct Passage {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  double width_m = 0.0;
  double height_m = 0.0;
  double floor_a_m = 0.0;
  double floor_b_m = 0.0;
  bool narrow = false;
  bool arched = false;  ///< cave: arched ceiling
};

/// The centreline graph behind a generated world.
struct Layout {
  std::vector<Eigen::Vector2d> nodes;
  std::vector<int> node_degree;
  std::vector<Passage> passages;
  double total_length_m = 0.0;
};

struct GeneratedWorld {
  World world;
  Layout layout;
};

/// Generates the world; throws std::invalid_argument for bad options.
GeneratedWorld generate_world(const GeneratorOptions& options);

}  // namespace stage::sim
