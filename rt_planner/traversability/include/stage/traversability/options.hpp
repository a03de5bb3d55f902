// Options of the traversability core (docs/traversability.md "Thresholds",
// docs/configuration.md "traversability"). Plain struct with defaults per
// robot profile and a strict read_config (stage/core/config.hpp). Start-up
// only: nothing here is real-time safe.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>

#include "stage/core/config.hpp"

namespace stage::traversability {

/// Legged: slope, step and roughness limits give flat / rough / step /
/// obstacle. Aerial: obstacle against free (class flat) only.
enum class Profile : std::uint8_t { kLegged, kAerial };

struct TraversabilityOptions {
  Profile profile = Profile::kLegged;

  // The fused grid (docs/traversability.md "The grid").
  double grid_size_m = 12.0;  ///< side of the square robot-centred grid [m]
  double cell_m = 0.1;        ///< cell side [m]

  // Which depth is used (clipped further by the frame's own intrinsics range).
  double min_range_m = 0.4;  ///< nearer depth is unknown [m]
  double max_range_m = 6.0;  ///< farther depth is unknown [m]
  /// A cell is measured in a frame when at least this many pixels land in it.
  std::uint32_t min_points_per_cell = 4;

  // Thresholds (docs/traversability.md "Classes and thresholds").
  double max_slope_deg = 25.0;      ///< steeper: obstacle
  double step_min_m = 0.08;         ///< a height jump to a neighbour above this: step
  double max_step_m = 0.15;         ///< above this: obstacle
  double rough_min_m = 0.015;       ///< roughness (plane residual RMS) above this: rough
  double max_roughness_m = 0.08;    ///< above this: obstacle
  /// Stereo subpixel accuracy of the depth noise model (docs/depth.md,
  /// sigma(z) = z^2 * subpixel / (fx * baseline)): the in-cell height spread
  /// this noise explains is not counted as roughness. 0: no allowance.
  double noise_subpixel = 0.08;

  // Camera mount: the camera body frame (x forward, y left, z up) in the
  // robot base frame (docs/depth.md "Frames and axes").
  double mount_x_m = 0.3;
  double mount_y_m = 0.0;
  double mount_z_m = 0.5;
  double mount_roll_deg = 0.0;
  double mount_pitch_deg = 20.0;  ///< positive: looking down
  double mount_yaw_deg = 0.0;

  /// base_from_camera from the mount fields (roll about x, pitch about y,
  /// yaw about z; R = Rz(yaw) Ry(pitch) Rx(roll)).
  Eigen::Isometry3d base_from_camera() const;
  /// Cells per grid side (grid_size_m / cell_m, rounded).
  std::uint32_t cells_per_side() const;
};

/// The defaults of a robot profile: legged as above; aerial: no rough or step
/// class, obstacle above 0.5 m of height change or 60 deg of slope.
TraversabilityOptions defaults_for(Profile profile);

/// Throws std::invalid_argument when the options are not consistent.
void validate(const TraversabilityOptions& options);

/// Keys: profile (legged | aerial: applied first, the other keys override
/// its defaults), grid_size_m, cell_m, min_range_m, max_range_m,
/// min_points_per_cell, max_slope_deg, step_min_m, max_step_m, rough_min_m,
/// max_roughness_m, noise_subpixel, mount_{x,y,z}_m, mount_{roll,pitch,yaw}_deg.
void read_config(stage::core::config::Node& node, TraversabilityOptions& out);

}  // namespace stage::traversability
