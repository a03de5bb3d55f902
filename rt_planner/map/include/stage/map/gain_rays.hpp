// The fixed ray set of ComputeVolumetricGain along rays (paper, Algorithm 1,
// step ComputeVolumetricGain; DESIGN.md section 2, step 7;
// docs/local_exploration.md, "ComputeVolumetricGain"): unit directions in
// the sensor's field of view, relative to the node's heading, and the range
// the voxels are counted to. WorldModel::ray_gain walks them.
// The constructor allocates (configure time); directions() is real-time safe.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <span>
#include <vector>

namespace stage::map {

/// Field of view and density of the gain rays. Defaults: a VLP-16's
/// 360 deg x +-15 deg, counted to 6 m.
struct GainRayOptions {
  double range_m = 6.0;                ///< voxels are counted up to this distance [m] (0.2..60)
  double horizontal_fov_deg = 360.0;   ///< centred on the heading (1..360)
  double min_elevation_deg = -15.0;    ///< lowest ray (-90..90)
  double max_elevation_deg = 15.0;     ///< highest ray (>= min_elevation_deg)
  std::uint32_t azimuth_rays = 36;     ///< rays across the horizontal field of view (1..3600)
  std::uint32_t elevation_rays = 5;    ///< rays across the vertical field of view (1..180)
};

/// Throws std::invalid_argument when the options are out of range.
void validate(const GainRayOptions& o);

class GainRays {
 public:
  /// Validates and precomputes azimuth_rays x elevation_rays unit directions
  /// in the heading frame (x forward, z up). Allocates.
  explicit GainRays(const GainRayOptions& options);

  std::span<const Eigen::Vector3d> directions() const noexcept { return directions_; }
  double range_m() const noexcept { return options_.range_m; }
  const GainRayOptions& options() const noexcept { return options_; }

 private:
  GainRayOptions options_;
  std::vector<Eigen::Vector3d> directions_;
};

}  // namespace stage::map
