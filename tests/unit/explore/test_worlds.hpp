// Test worlds of the explore tests (test-only): a room over a given floor,
// optionally with a wall across it, ray-marched, and a world model built
// from synthetic VLP-16-like sweeps in it (tests/perf/map/synthetic_scans.hpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <initializer_list>
#include <limits>
#include <numbers>

#include <gtest/gtest.h>

#include "stage/map/world_model.hpp"
#include "synthetic_scans.hpp"

namespace stage::explore::testing {

using map::testing::pose_at;
using map::testing::RayCaster;
using map::testing::SensorModel;

// A room x in [-4, 8], y in [-3, 3], ceiling z = 4, over a floor z = floor(x);
// optionally a full wall at x = wall_x. Ray-marched (test-only).
inline RayCaster room(std::function<double(double)> floor, double wall_x = std::numeric_limits<double>::quiet_NaN()) {
  return [floor, wall_x](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    for (double t = 0.02; t < 20.0; t += 0.02) {
      const Eigen::Vector3d p = o + t * d;
      if (p.z() <= floor(p.x()) || p.z() >= 4.0 || std::abs(p.y()) >= 3.0 || p.x() <= -4.0 || p.x() >= 8.0) return t;
      if (!std::isnan(wall_x) && std::abs(p.x() - wall_x) < 0.1) return t;
    }
    return std::numeric_limits<double>::infinity();
  };
}

inline double flat(double) { return 0.0; }
// Flat to x = 1, then a 20 deg ramp up to x = 5, flat again.
inline double ramp(double x) { return std::clamp(x - 1.0, 0.0, 4.0) * std::tan(20.0 * std::numbers::pi / 180.0); }
// A 0.6 m ledge at x = 2.
inline double ledge(double x) { return x >= 2.0 ? 0.6 : 0.0; }

inline map::MapConfig test_map_config() {
  map::MapConfig c;
  c.resolution_m = 0.2;
  c.max_hit_range_m = 20.0;
  c.max_free_range_m = 20.0;
  c.min_range_m = 0.1;
  c.window_x_m = 16.0;
  c.window_y_m = 16.0;
  c.window_z_m = 8.0;
  c.recenter_distance_m = 8.0;
  c.max_frontiers = 1u << 16;
  c.max_outside_keys = 1u << 16;
  c.robot_radius_m = 0.3;
  return c;
}

// Sweeps from sensors 1 m above the floor at the given x positions (y = 0
// and +-1.5), azimuths in [az_begin, az_end).
inline void scan(map::WorldModel& map, const RayCaster& world, const std::function<double(double)>& floor,
          std::initializer_list<double> xs, double az_begin = -std::numbers::pi, double az_end = std::numbers::pi) {
  SensorModel m;
  m.rings = 40;
  m.min_elevation_deg = -75.0;
  m.max_elevation_deg = 60.0;
  m.azimuths = 240;
  for (const double x : xs) {
    for (const double y : {-1.5, 0.0, 1.5}) {
      const Eigen::Isometry3d T = pose_at(x, y, floor(x) + 1.0);
      const auto points = map::testing::make_scan(world, [&](double) { return T; }, m, az_begin, az_end);
      const map::ScanView view{points, core::time_from_ns(0), core::time_from_ns(100'000'000)};
      ASSERT_TRUE(map.integrate(view, T).ok);
    }
  }
  map.flush();
}

}  // namespace stage::explore::testing
