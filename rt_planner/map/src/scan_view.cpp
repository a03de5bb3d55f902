// Scan to world conversion with deskew (docs/world_model.md, "Adapter from the Velodyne driver").
#include "stage/map/scan_view.hpp"

#include <algorithm>
#include <cmath>

#include "scan_points.hpp"

namespace stage::map {

Eigen::Isometry3d interpolate_pose(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b,
                                   double fraction) noexcept {
  const double f = std::clamp(fraction, 0.0, 1.0);
  const Eigen::Quaterniond qa(a.rotation());
  const Eigen::Quaterniond qb(b.rotation());
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = qa.slerp(f, qb).toRotationMatrix();
  out.translation() = (1.0 - f) * a.translation() + f * b.translation();
  return out;
}

ScanConversion scan_to_world(const ScanView& scan, const Eigen::Isometry3d& T_world_sensor_start,
                             const Eigen::Isometry3d& T_world_sensor_end, bool deskew,
                             double min_range_m, std::span<WorldRay> out) noexcept {
  const double sweep_ns = static_cast<double>((scan.end - scan.start).count());
  const bool interpolate = deskew && sweep_ns > 0.0 && !T_world_sensor_start.isApprox(T_world_sensor_end, 0.0);
  // Rotations are precomputed once; slerp per point only when deskewing.
  const Eigen::Quaterniond q0(T_world_sensor_start.rotation());
  const Eigen::Quaterniond q1(T_world_sensor_end.rotation());
  const Eigen::Vector3d t0 = T_world_sensor_start.translation();
  const Eigen::Vector3d t1 = T_world_sensor_end.translation();
  const Eigen::Matrix3d r0 = T_world_sensor_start.rotation();
  const Eigen::Vector3f origin0 = t0.cast<float>();
  return detail::convert_points(scan, min_range_m, out, [&](const PointXYZT& p, const Eigen::Vector3d& ps, WorldRay& r) {
    if (interpolate) {
      const double f = std::clamp(static_cast<double>(p.offset_ns) / sweep_ns, 0.0, 1.0);
      const Eigen::Quaterniond q = q0.slerp(f, q1);
      const Eigen::Vector3d t = (1.0 - f) * t0 + f * t1;
      r.origin = t.cast<float>();
      r.end = (q * ps + t).cast<float>();
    } else {
      r.origin = origin0;
      r.end = (r0 * ps + t0).cast<float>();
    }
  });
}

}  // namespace stage::map
