// Test and benchmark scans for stage::map: a VLP-16-like sensor (16 rings,
// -15..+15 deg, N azimuths per revolution) ray-cast against analytic worlds
// (a box room, a tunnel = cylinder with a floor) or an OctoMap world
// (OcTree::castRay, e.g. geb079.bt). Shared by tests/unit/map and
// tests/perf/map; test-only code.
#pragma once

#include <octomap/OcTree.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <vector>

#include "stage/map/scan_view.hpp"

namespace stage::map::testing {

/// Distance along a unit ray to the first surface (infinity: no return).
using RayCaster = std::function<double(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir)>;

/// Inside an axis-aligned box: distance to its walls.
inline RayCaster box_room(Eigen::Vector3d lo, Eigen::Vector3d hi) {
  return [lo, hi](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    double t = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i) {
      if (d[i] > 1e-12) t = std::min(t, (hi[i] - o[i]) / d[i]);
      if (d[i] < -1e-12) t = std::min(t, (lo[i] - o[i]) / d[i]);
    }
    return t;
  };
}

/// A tunnel along x: circular cross-section of `radius` centred at
/// (y=0, z=axis_z), cut by a flat floor at z=0.
inline RayCaster tunnel(double radius, double axis_z) {
  return [radius, axis_z](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    double t = std::numeric_limits<double>::infinity();
    if (d.z() < -1e-12) t = -o.z() / d.z();
    const double oy = o.y();
    const double oz = o.z() - axis_z;
    const double a = d.y() * d.y() + d.z() * d.z();
    if (a > 1e-12) {
      const double b = 2.0 * (oy * d.y() + oz * d.z());
      const double c = oy * oy + oz * oz - radius * radius;
      const double disc = b * b - 4.0 * a * c;
      if (disc >= 0.0) {
        const double t_cyl = (-b + std::sqrt(disc)) / (2.0 * a);
        if (t_cyl > 0.0) t = std::min(t, t_cyl);
      }
    }
    return t;
  };
}

/// An OctoMap world: OcTree::castRay to the first occupied voxel.
inline RayCaster octree_world(const octomap::OcTree& world, double max_range_m) {
  return [&world, max_range_m](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    octomap::point3d end;
    const octomap::point3d po(static_cast<float>(o.x()), static_cast<float>(o.y()), static_cast<float>(o.z()));
    const octomap::point3d pd(static_cast<float>(d.x()), static_cast<float>(d.y()), static_cast<float>(d.z()));
    if (!world.castRay(po, pd, end, true, max_range_m)) return std::numeric_limits<double>::infinity();
    return static_cast<double>((end - po).norm());
  };
}

struct SensorModel {
  int rings = 16;
  double min_elevation_deg = -15.0;
  double max_elevation_deg = 15.0;
  int azimuths = 1800;
  double max_return_m = 100.0;         ///< no return beyond (the point is absent)
  std::int64_t sweep_ns = 100'000'000; ///< one revolution (10 Hz)
};

/// One revolution in the sensor frame. `world_pose(fraction)` gives the sensor
/// pose during the sweep (fraction 0..1), so moving sensors produce skewed
/// scans exactly like a spinning lidar. Azimuths with az_begin <= a < az_end
/// [rad] only (partial scans for frontier tests).
inline std::vector<PointXYZT> make_scan(const RayCaster& world,
                                        const std::function<Eigen::Isometry3d(double)>& world_pose,
                                        const SensorModel& m = {}, double az_begin = -std::numbers::pi,
                                        double az_end = std::numbers::pi) {
  std::vector<PointXYZT> out;
  out.reserve(static_cast<std::size_t>(m.rings * m.azimuths));
  for (int a = 0; a < m.azimuths; ++a) {
    const double fraction = static_cast<double>(a) / static_cast<double>(m.azimuths);
    const double az = -std::numbers::pi + 2.0 * std::numbers::pi * fraction;
    if (az < az_begin || az >= az_end) continue;
    const Eigen::Isometry3d T = world_pose(fraction);
    for (int r = 0; r < m.rings; ++r) {
      const double el = (m.min_elevation_deg +
                         (m.max_elevation_deg - m.min_elevation_deg) * r / std::max(1, m.rings - 1)) *
                        std::numbers::pi / 180.0;
      const Eigen::Vector3d ds(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const Eigen::Vector3d dw = T.rotation() * ds;
      const double t = world(T.translation(), dw);
      if (!(t < m.max_return_m)) continue;
      const Eigen::Vector3d ps = ds * t;
      out.push_back(PointXYZT{static_cast<float>(ps.x()), static_cast<float>(ps.y()), static_cast<float>(ps.z()),
                              static_cast<std::uint32_t>(fraction * static_cast<double>(m.sweep_ns))});
    }
  }
  return out;
}

inline Eigen::Isometry3d pose_at(double x, double y, double z, double yaw_rad = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

/// A base driving an arc from the origin: `speed` [m/s] forward, turning at
/// `turn_rate` [rad/s] (non-zero), `t_s` [s] after the start.
inline Eigen::Isometry3d arc_pose(double t_s, double speed, double turn_rate) {
  const double yaw = turn_rate * t_s;
  return pose_at(speed / turn_rate * std::sin(yaw), speed / turn_rate * (1.0 - std::cos(yaw)), 0.0, yaw);
}

}  // namespace stage::map::testing
