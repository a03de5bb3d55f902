// Synthetic depth frames of height-field scenes for the traversability tests
// and benchmark (docs/traversability.md "Tests"): every pixel's ray (camera
// body frame (1, -(u - cx)/fx, -(v - cy)/fy), so the ray parameter is the
// depth along the optical axis) is marched in 2 cm steps until it passes
// below the height field, then bisected to 0.1 mm. Optional noise: the D455
// model of the depth simulator (docs/depth.md, sim/include/stage/sim/
// depth_sim.hpp: sigma(z) = z^2 * subpixel / (fx * baseline), Gaussian per
// pixel, seeded), emulated here so that the tests need no OctoMap world.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "stage/depth/frame.hpp"

namespace stage::traversability::testing {

using HeightField = std::function<double(double x, double y)>;

struct NoiseModel {
  double subpixel = 0.0;  ///< 0: noise-free (the simulator's default is 0.08)
  double baseline_m = depth::DepthIntrinsics::kD455BaselineM;
  std::uint64_t seed = 1;
};

/// The camera body pose of a robot at (x, y, yaw) on ground height z with
/// the given mount (base_from_camera).
inline Eigen::Isometry3d camera_pose(const Eigen::Isometry3d& base_from_camera, double x, double y,
                                     double yaw_rad, double z = 0.0) {
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() = Eigen::Vector3d(x, y, z);
  base.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return base * base_from_camera;
}

inline std::vector<std::uint16_t> render(const depth::DepthIntrinsics& k, const Eigen::Isometry3d& pose,
                                         const HeightField& h, const NoiseModel& noise = {}) {
  std::vector<std::uint16_t> out(k.pixel_count(), 0);
  std::mt19937_64 rng(noise.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double sigma_per_z2 = noise.subpixel / (k.fx * noise.baseline_m);
  const Eigen::Vector3d c = pose.translation();
  const double step = 0.02;
  for (std::uint32_t v = 0; v < k.height; ++v) {
    for (std::uint32_t u = 0; u < k.width; ++u) {
      const Eigen::Vector3d dir = pose.linear() * Eigen::Vector3d(1.0, -(u - k.cx) / k.fx, -(v - k.cy) / k.fy);
      auto below = [&](double t) {
        const Eigen::Vector3d p = c + t * dir;
        return p.z() <= h(p.x(), p.y());
      };
      double hit = 0.0;
      for (double t = step; t <= k.max_range_m + step; t += step) {
        if (!below(t)) continue;
        double lo = t - step;
        double hi = t;
        for (int i = 0; i < 10; ++i) {
          const double mid = 0.5 * (lo + hi);
          (below(mid) ? hi : lo) = mid;
        }
        hit = hi;
        break;
      }
      double z = hit;
      if (z > 0.0 && sigma_per_z2 > 0.0) z += gauss(rng) * sigma_per_z2 * z * z;
      if (z < k.min_range_m || z > k.max_range_m) continue;
      out[static_cast<std::size_t>(v) * k.width + u] = static_cast<std::uint16_t>(std::lround(z / k.depth_unit_m));
    }
  }
  return out;
}

inline double deg(double d) { return d * std::numbers::pi / 180.0; }

// Scenes: ground z = 0 at the robot, features ahead along +x.
inline HeightField flat() {
  return [](double, double) { return 0.0; };
}
/// A ramp rising along +x from x = x0 at slope_deg.
inline HeightField ramp(double slope_deg, double x0 = 1.2) {
  const double g = std::tan(deg(slope_deg));
  return [g, x0](double x, double) { return x > x0 ? (x - x0) * g : 0.0; };
}
/// A step of height s at x = x0.
inline HeightField step(double s, double x0 = 2.0) {
  return [s, x0](double x, double) { return x > x0 ? s : 0.0; };
}
/// A wall 2 m high between x0 and x0 + 0.2.
inline HeightField wall(double x0 = 2.5) {
  return [x0](double x, double) { return (x >= x0 && x <= x0 + 0.2) ? 2.0 : 0.0; };
}
/// Gravel: square patches ("stones", `patch_m` wide) of random height
/// uniform in [0, amplitude] (seeded) for x > x0.
inline HeightField gravel(double amplitude, std::uint64_t seed, double patch_m = 0.07, double x0 = 1.0) {
  const int nx = static_cast<int>(std::ceil(6.0 / patch_m));
  const int ny = static_cast<int>(std::ceil(8.0 / patch_m));
  auto table = std::make_shared<std::vector<double>>(static_cast<std::size_t>(nx * ny));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, amplitude);
  for (double& t : *table) t = uni(rng);
  return [table, x0, nx, ny, patch_m](double x, double y) {
    if (x <= x0) return 0.0;
    const int i = static_cast<int>(std::floor((x - x0) / patch_m));
    const int j = static_cast<int>(std::floor((y + 4.0) / patch_m));
    if (i < 0 || j < 0 || i >= nx || j >= ny) return 0.0;
    return (*table)[static_cast<std::size_t>(j * nx + i)];
  };
}

}  // namespace stage::traversability::testing
