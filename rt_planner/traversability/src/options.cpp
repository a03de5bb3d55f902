// Defaults, validation and loading of TraversabilityOptions
// (docs/configuration.md "traversability", docs/traversability.md).
#include "stage/traversability/options.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace stage::traversability {

namespace {

double rad(double deg) { return deg * std::numbers::pi / 180.0; }

std::string check(const TraversabilityOptions& o) {
  if (!(o.cell_m >= 0.02 && o.cell_m <= 1.0)) return "cell_m must be in 0.02..1";
  if (!(o.grid_size_m >= 8.0 * o.cell_m && o.grid_size_m <= 100.0))
    return "grid_size_m must be at least 8 cells and at most 100 m";
  if (o.cells_per_side() > 2048) return "grid_size_m / cell_m must be at most 2048 cells";
  if (!(o.min_range_m >= 0.0 && o.min_range_m < o.max_range_m)) return "min_range_m must be in [0, max_range_m)";
  if (!(o.max_range_m <= 0.5 * o.grid_size_m + 1e-9))
    return "max_range_m must be at most half of grid_size_m (the frame must fit in the grid)";
  if (o.min_points_per_cell < 1) return "min_points_per_cell must be >= 1";
  if (!(o.max_slope_deg > 0.0 && o.max_slope_deg < 90.0)) return "max_slope_deg must be in (0, 90)";
  if (!(o.step_min_m > 0.0 && o.step_min_m < o.max_step_m)) return "step_min_m must be in (0, max_step_m)";
  if (!(o.rough_min_m > 0.0 && o.rough_min_m < o.max_roughness_m))
    return "rough_min_m must be in (0, max_roughness_m)";
  const double mounts[] = {o.mount_x_m, o.mount_y_m, o.mount_z_m, o.mount_roll_deg, o.mount_pitch_deg,
                           o.mount_yaw_deg};
  for (const double v : mounts) {
    if (!std::isfinite(v)) return "mount_* must be finite";
  }
  return {};
}

}  // namespace

Eigen::Isometry3d TraversabilityOptions::base_from_camera() const {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(mount_x_m, mount_y_m, mount_z_m);
  t.linear() = (Eigen::AngleAxisd(rad(mount_yaw_deg), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(rad(mount_pitch_deg), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rad(mount_roll_deg), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return t;
}

std::uint32_t TraversabilityOptions::cells_per_side() const {
  if (!(cell_m > 0.0) || !std::isfinite(grid_size_m / cell_m)) return 0;
  return static_cast<std::uint32_t>(std::lround(std::min(grid_size_m / cell_m, 1.0e6)));
}

TraversabilityOptions defaults_for(Profile profile) {
  TraversabilityOptions o;
  o.profile = profile;
  if (profile == Profile::kAerial) {
    // Obstacle against free only: anything an aerial robot flying at its
    // clearance could hit; slope and roughness matter only in the extreme.
    o.max_slope_deg = 60.0;
    o.step_min_m = 0.49;
    o.max_step_m = 0.5;
    o.rough_min_m = 0.19;
    o.max_roughness_m = 0.2;
    o.mount_z_m = 0.1;
    o.mount_pitch_deg = 0.0;
  }
  return o;
}

void validate(const TraversabilityOptions& options) {
  const std::string problem = check(options);
  if (!problem.empty()) throw std::invalid_argument("stage::traversability::TraversabilityOptions: " + problem);
}

void read_config(stage::core::config::Node& node, TraversabilityOptions& out) {
  using stage::core::config::Range;
  Profile profile = out.profile;
  node.get_enum("profile", profile, {{"legged", Profile::kLegged}, {"aerial", Profile::kAerial}});
  if (profile != out.profile) out = defaults_for(profile);
  node.get("grid_size_m", out.grid_size_m, Range<double>{1.0, 100.0});
  node.get("cell_m", out.cell_m, Range<double>{0.02, 1.0});
  node.get("min_range_m", out.min_range_m, Range<double>{0.0, 50.0});
  node.get("max_range_m", out.max_range_m, Range<double>{0.1, 50.0});
  node.get("min_points_per_cell", out.min_points_per_cell, Range<std::uint32_t>{1, 10000});
  node.get("max_slope_deg", out.max_slope_deg, Range<double>{1.0, 89.0});
  node.get("step_min_m", out.step_min_m, Range<double>{0.001, 5.0});
  node.get("max_step_m", out.max_step_m, Range<double>{0.001, 5.0});
  node.get("rough_min_m", out.rough_min_m, Range<double>{0.001, 1.0});
  node.get("max_roughness_m", out.max_roughness_m, Range<double>{0.001, 1.0});
  node.get("noise_subpixel", out.noise_subpixel, Range<double>{0.0, 1.0});
  node.get("mount_x_m", out.mount_x_m, Range<double>{-5.0, 5.0});
  node.get("mount_y_m", out.mount_y_m, Range<double>{-5.0, 5.0});
  node.get("mount_z_m", out.mount_z_m, Range<double>{-5.0, 5.0});
  node.get("mount_roll_deg", out.mount_roll_deg, Range<double>{-180.0, 180.0});
  node.get("mount_pitch_deg", out.mount_pitch_deg, Range<double>{-90.0, 90.0});
  node.get("mount_yaw_deg", out.mount_yaw_deg, Range<double>{-180.0, 180.0});
  const std::string problem = check(out);
  if (!problem.empty()) node.error(problem);
}

}  // namespace stage::traversability
