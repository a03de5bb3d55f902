// Loading and validation of MapConfig (docs/world_model.md, "Configuration").
#include "stage/map/map_config.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "stage/core/config.hpp"

namespace stage::map {

namespace {

std::string check(const MapConfig& c) {
  if (!(c.resolution_m >= 0.1 && c.resolution_m <= 0.4)) return "resolution_m must be in 0.1..0.4";
  if (!(c.prob_hit > 0.5 && c.prob_hit < 1.0)) return "prob_hit must be in (0.5, 1)";
  if (!(c.prob_miss > 0.0 && c.prob_miss < 0.5)) return "prob_miss must be in (0, 0.5)";
  if (!(c.clamp_min > 0.0 && c.clamp_min < c.occupancy_threshold)) return "clamp_min must be in (0, occupancy_threshold)";
  if (!(c.clamp_max < 1.0 && c.clamp_max > c.occupancy_threshold)) return "clamp_max must be in (occupancy_threshold, 1)";
  if (!(c.min_range_m >= 0.0 && c.min_range_m < c.max_hit_range_m)) return "min_range_m must be >= 0 and < max_hit_range_m";
  if (!(c.max_free_range_m > 0.0)) return "max_free_range_m must be > 0";
  const double min_window = 8.0 * c.resolution_m;
  if (c.window_x_m < min_window || c.window_y_m < min_window || c.window_z_m < min_window)
    return "window_*_m must be at least 8 voxels";
  const double cells = (c.window_x_m / c.resolution_m) * (c.window_y_m / c.resolution_m) * (c.window_z_m / c.resolution_m);
  if (cells > 64.0e6) return "window has more than 64 million voxels";
  if (c.recenter_distance_m * 2.0 > std::min(c.window_x_m, c.window_y_m))
    return "recenter_distance_m must be at most half the window";
  if (c.flush_every_scans == 0) return "flush_every_scans must be >= 1";
  const auto conn = static_cast<std::uint32_t>(c.frontier_connectivity);
  if (c.frontier_min_unknown < 1 || c.frontier_min_unknown > conn)
    return "frontier_min_unknown must be in 1..connectivity";
  if (c.max_frontiers < 16) return "max_frontiers must be >= 16";
  if (!(c.gain_radius_m > 0.0 && c.gain_radius_m <= 10.0)) return "gain_radius_m must be in (0, 10]";
  if (!(c.robot_radius_m >= 0.0 && c.robot_radius_m <= 5.0)) return "robot_radius_m must be in [0, 5]";
  if (!(c.ground_max_drop_m > 0.0)) return "ground_max_drop_m must be > 0";
  if (c.max_tree_nodes < 1000) return "max_tree_nodes must be >= 1000";
  if (c.max_memory_mb < 1) return "max_memory_mb must be >= 1";
  if (c.max_points_per_scan < 1) return "max_points_per_scan must be >= 1";
  return {};
}

}  // namespace

void validate(const MapConfig& c) {
  const std::string problem = check(c);
  if (!problem.empty()) throw std::invalid_argument("stage::map::MapConfig: " + problem);
}

void read_config(stage::core::config::Node& node, MapConfig& out) {
  using stage::core::config::Range;
  node.get("resolution_m", out.resolution_m, Range<double>{0.1, 0.4});
  node.get("prob_hit", out.prob_hit, Range<double>{0.5, 0.999});
  node.get("prob_miss", out.prob_miss, Range<double>{0.001, 0.5});
  node.get("clamp_min", out.clamp_min, Range<double>{0.001, 0.5});
  node.get("clamp_max", out.clamp_max, Range<double>{0.5, 0.999});
  node.get("occupancy_threshold", out.occupancy_threshold, Range<double>{0.01, 0.99});
  node.get("min_range_m", out.min_range_m, Range<double>{0.0, 10.0});
  node.get("max_hit_range_m", out.max_hit_range_m, Range<double>{0.5, 200.0});
  node.get("max_free_range_m", out.max_free_range_m, Range<double>{0.5, 200.0});
  node.get("deskew", out.deskew);
  node.get("max_points_per_scan", out.max_points_per_scan, Range<std::size_t>{1, 1u << 22});
  node.get("window_x_m", out.window_x_m, Range<double>{1.0, 200.0});
  node.get("window_y_m", out.window_y_m, Range<double>{1.0, 200.0});
  node.get("window_z_m", out.window_z_m, Range<double>{1.0, 50.0});
  node.get("recenter_distance_m", out.recenter_distance_m, Range<double>{0.0, 100.0});
  node.get("flush_every_scans", out.flush_every_scans, Range<std::uint32_t>{1, 1000});
  node.get("max_dirty_voxels", out.max_dirty_voxels, Range<std::size_t>{0, std::size_t{1} << 28});
  node.get("max_outside_keys", out.max_outside_keys, Range<std::size_t>{0, 1u << 26});
  node.get("frontier_min_unknown", out.frontier_min_unknown, Range<std::uint32_t>{1, 26});
  node.get_enum("frontier_connectivity", out.frontier_connectivity,
                {{"6", Connectivity::k6}, {"26", Connectivity::k26}});
  node.get("max_frontiers", out.max_frontiers, Range<std::size_t>{16, 1u << 26});
  node.get("gain_radius_m", out.gain_radius_m, Range<double>{0.1, 10.0});
  node.get("robot_radius_m", out.robot_radius_m, Range<double>{0.0, 5.0});
  node.get("unknown_traversable", out.unknown_traversable);
  node.get("ground_max_drop_m", out.ground_max_drop_m, Range<double>{0.1, 50.0});
  node.get("max_tree_nodes", out.max_tree_nodes, Range<std::size_t>{1000, std::size_t{1} << 34});
  node.get("max_memory_mb", out.max_memory_mb, Range<std::size_t>{1, 1u << 20});
  const std::string problem = check(out);
  if (!problem.empty()) node.error(problem);
}

}  // namespace stage::map
