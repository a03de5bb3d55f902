// Options of the local exploration steps (docs/local_exploration.md, "Options").
#include "stage/explore/local_options.hpp"

#include <functional>
#include <stdexcept>
#include <string>

namespace stage::explore {

namespace {

using core::config::Node;
using Report = std::function<void(const std::string& key, const std::string& message)>;

// Every range and cross-field rule, once: read_config reports through the
// config node (file, key path), validate throws.
void check(const LocalExploreOptions& o, const Report& report) {
  const auto range = [&](const char* key, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi)) report(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  };
  const PlanningSpaceOptions& p = o.planning_space;
  range("planning_space.min_extent_m", p.min_extent_m, 0.2, 50.0);
  range("planning_space.max_extent_m", p.max_extent_m, p.min_extent_m, 50.0);
  range("planning_space.min_height_m", p.min_height_m, 0.2, 50.0);
  range("planning_space.max_height_m", p.max_height_m, p.min_height_m, 50.0);
  range("planning_space.visibility_percentile", p.visibility_percentile, 0.0, 1.0);
  range("planning_space.min_return_range_m", p.min_return_range_m, 0.0, 5.0);
  range("planning_space.max_points", static_cast<double>(p.max_points), 16.0, 1 << 20);
  const SamplingOptions& s = o.sampling;
  range("sampling.max_samples", s.max_samples, 1.0, 100000.0);
  range("sampling.min_node_distance_m", s.min_node_distance_m, 0.0, 5.0);
  const ConnectionOptions& c = o.connections;
  range("connections.max_edge_length_m", c.max_edge_length_m, 0.1, 20.0);
  range("connections.max_neighbours", c.max_neighbours, 1.0, 64.0);
  range("connections.robot_blind_zone_m", c.robot_blind_zone_m, 0.0, 5.0);
  range("legged.max_elevation_change_m", o.legged.max_elevation_change_m, 0.0, 10.0);
  range("legged.max_step_m", o.legged.max_step_m, 0.01, 2.0);
  const FrontierNodeOptions& f = o.frontier_nodes;
  range("frontier_nodes.k_nn", f.k_nn, 0.0, 100000.0);
  range("frontier_nodes.radius_m", f.radius_m, 0.05, 20.0);
  range("frontier_nodes.max_frontiers", static_cast<double>(f.max_frontiers), 1.0, 1 << 24);
  range("frontier_nodes.max_gain_nodes", f.max_gain_nodes, 1.0, 20000.0);
  range("frontier_nodes.min_unknown_voxels", f.min_unknown_voxels, 0.0, 1000000.0);
  try {
    map::validate(f.gain_rays);
  } catch (const std::invalid_argument& e) {
    report("frontier_nodes.gain_rays", e.what());
  }
  const RewardOptions& r = o.reward;
  for (const auto& [key, w] : {std::pair{"reward.w_i", r.w_i}, std::pair{"reward.w_u", r.w_u}, std::pair{"reward.w_f", r.w_f},
                               std::pair{"reward.w_o", r.w_o}, std::pair{"reward.w_h", r.w_h}}) {
    range(key, w, 0.0, 1e6);
  }
  range("reward.fov_deg", r.fov_deg, 1.0, 360.0);
  const SegmentOptions& g = o.segment;
  range("segment.visibility_fraction", g.visibility_fraction, 0.01, 10.0);
  range("segment.min_length_m", g.min_length_m, 0.1, 100.0);
  range("segment.max_length_m", g.max_length_m, g.min_length_m, 100.0);
}

}  // namespace

void read_config(Node& node, LocalExploreOptions& out) {
  Node& p = node.child("planning_space");
  p.get("min_extent_m", out.planning_space.min_extent_m);
  p.get("max_extent_m", out.planning_space.max_extent_m);
  p.get("min_height_m", out.planning_space.min_height_m);
  p.get("max_height_m", out.planning_space.max_height_m);
  p.get("visibility_percentile", out.planning_space.visibility_percentile);
  p.get("min_return_range_m", out.planning_space.min_return_range_m);
  p.get("max_points", out.planning_space.max_points);
  Node& s = node.child("sampling");
  s.get("max_samples", out.sampling.max_samples);
  s.get("min_node_distance_m", out.sampling.min_node_distance_m);
  std::int64_t seed = static_cast<std::int64_t>(out.sampling.seed);
  s.get("seed", seed, core::config::Range<std::int64_t>{0, {}});
  out.sampling.seed = static_cast<std::uint64_t>(seed);
  Node& c = node.child("connections");
  c.get("max_edge_length_m", out.connections.max_edge_length_m);
  c.get("max_neighbours", out.connections.max_neighbours);
  c.get("robot_blind_zone_m", out.connections.robot_blind_zone_m);
  Node& l = node.child("legged");
  l.get("max_elevation_change_m", out.legged.max_elevation_change_m);
  l.get("max_step_m", out.legged.max_step_m);
  Node& f = node.child("frontier_nodes");
  f.get("k_nn", out.frontier_nodes.k_nn);
  f.get("radius_m", out.frontier_nodes.radius_m);
  f.get("max_frontiers", out.frontier_nodes.max_frontiers);
  f.get("max_gain_nodes", out.frontier_nodes.max_gain_nodes);
  f.get("min_unknown_voxels", out.frontier_nodes.min_unknown_voxels);
  Node& gr = f.child("gain_rays");
  map::GainRayOptions& g = out.frontier_nodes.gain_rays;
  gr.get("range_m", g.range_m);
  gr.get("horizontal_fov_deg", g.horizontal_fov_deg);
  gr.get("min_elevation_deg", g.min_elevation_deg);
  gr.get("max_elevation_deg", g.max_elevation_deg);
  gr.get("azimuth_rays", g.azimuth_rays);
  gr.get("elevation_rays", g.elevation_rays);
  Node& r = node.child("reward");
  r.get("w_i", out.reward.w_i);
  r.get("w_u", out.reward.w_u);
  r.get("w_f", out.reward.w_f);
  r.get("w_o", out.reward.w_o);
  r.get("w_h", out.reward.w_h);
  r.get("fov_deg", out.reward.fov_deg);
  r.get("fov_fallback", out.reward.fov_fallback);
  Node& sg = node.child("segment");
  sg.get("visibility_fraction", out.segment.visibility_fraction);
  sg.get("min_length_m", out.segment.min_length_m);
  sg.get("max_length_m", out.segment.max_length_m);
  check(out, [&](const std::string& key, const std::string& message) { node.error(key, message); });
}

void validate(const LocalExploreOptions& o) {
  check(o, [](const std::string& key, const std::string& message) {
    throw std::invalid_argument("LocalExploreOptions: " + key + " " + message);
  });
}

}  // namespace stage::explore
