// The per-point filter shared by the sweep conversions (scan_view.cpp,
// deskew.cpp; docs/world_model.md, "Adapter from the Velodyne driver"):
// non-finite and too-close points are dropped and counted, points beyond the
// output are counted as truncated, every other point becomes a ray through
// `place(point, sensor_frame_xyz, ray)`. Private to stage_map.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <span>

#include "stage/map/scan_view.hpp"

namespace stage::map::detail {

template <class Place>
ScanConversion convert_points(const ScanView& scan, double min_range_m, std::span<WorldRay> out,
                              Place&& place) noexcept {
  ScanConversion c;
  const double min_range_sq = min_range_m * min_range_m;
  for (const PointXYZT& p : scan.points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
      ++c.invalid;
      continue;
    }
    const Eigen::Vector3d ps(static_cast<double>(p.x), static_cast<double>(p.y), static_cast<double>(p.z));
    if (ps.squaredNorm() < min_range_sq) {
      ++c.too_close;
      continue;
    }
    if (c.rays >= out.size()) {
      ++c.truncated;
      continue;
    }
    place(p, ps, out[c.rays++]);
  }
  return c;
}

}  // namespace stage::map::detail
