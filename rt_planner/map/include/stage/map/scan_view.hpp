// The map's own scan input (docs/world_model.md, "Adapter from the Velodyne
// driver"): a span of sensor-frame points with a per-point time offset from
// the sweep start, and the sweep's start/end times. Independent of the
// Velodyne driver's pooled Scan struct: an adapter only has to expose its
// point array as std::span<const PointXYZT> (or copy into one) and the two
// stamps.
#pragma once

#include <Eigen/Geometry>

#include <cstdint>
#include <span>

#include "stage/core/time.hpp"

namespace stage::map {

/// One lidar return in the sensor frame.
struct PointXYZT {
  float x = 0.0f;           ///< [m] sensor frame
  float y = 0.0f;           ///< [m]
  float z = 0.0f;           ///< [m]
  std::uint32_t offset_ns = 0;  ///< [ns] time since the sweep start
};

/// A non-owning view of one sweep (one VLP-16 revolution).
struct ScanView {
  std::span<const PointXYZT> points{};
  stage::core::Time start{};  ///< stamp of the first firing
  stage::core::Time end{};    ///< stamp of the last firing
};

/// Sensor-to-world pose interpolated at `fraction` in [0, 1] between `a` and
/// `b` (translation linear, rotation slerp). Real-time safe.
Eigen::Isometry3d interpolate_pose(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b,
                                   double fraction) noexcept;

}  // namespace stage::map

namespace stage::map {

/// One measurement in the world frame: the sensor position at the firing
/// time and the return's position.
struct WorldRay {
  Eigen::Vector3f origin{Eigen::Vector3f::Zero()};  ///< [m] world
  Eigen::Vector3f end{Eigen::Vector3f::Zero()};     ///< [m] world
};

/// Counters of scan_to_world.
struct ScanConversion {
  std::size_t rays = 0;            ///< rays written to `out`
  std::size_t invalid = 0;         ///< NaN/inf coordinates (dropped)
  std::size_t too_close = 0;       ///< closer than min_range_m (dropped)
  std::size_t truncated = 0;       ///< did not fit in `out` (dropped)
};

/// Transforms a sweep to world rays. With `deskew` and two poses, every point
/// uses the pose interpolated at offset_ns / (end - start); otherwise every
/// point uses `T_world_sensor_start`. Real-time safe (no allocation).
ScanConversion scan_to_world(const ScanView& scan, const Eigen::Isometry3d& T_world_sensor_start,
                             const Eigen::Isometry3d& T_world_sensor_end, bool deskew,
                             double min_range_m, std::span<WorldRay> out) noexcept;

}  // namespace stage::map
