// Seeded synthetic sub-graphs S_G^i for the global graph's tests and
// benchmark (docs/local_exploration.md, "Global graph"): nodes drawn uniform
// in a planning space, joined to their nearest neighbours, and a tunnel-like
// path of planning spaces that advance along it so consecutive ones overlap.
// Shared by tests/unit/explore and tests/perf/explore; test-only code.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <utility>
#include <vector>

#include "stage/explore/planning_space.hpp"
#include "stage/graph/graph.hpp"

namespace stage::explore::testing {

/// Uniform in [0, 1) from the top 53 bits of one raw draw (portable).
inline double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11U) * (1.0 / 9007199254740992.0); }

/// A box of `size` (x forward, y left, z up) centred on `origin`, turned by yaw.
inline PlanningSpace box_space(const Eigen::Vector3d& origin, double yaw_rad, const Eigen::Vector3d& size) {
  PlanningSpace s;
  s.origin = origin;
  s.yaw_rad = yaw_rad;
  s.min_local = -0.5 * size;
  s.max_local = 0.5 * size;
  return s;
}

/// `draws` points uniform in `space` (seeded), a draw within min_distance_m
/// of a kept one dropped; each node joined to its `k` nearest nodes within
/// max_edge_m for which edge_free(a, b) holds (an edge found from both ends
/// once). O(n^2): test sizes only.
template <class EdgeFree>
void random_sub_graph(const PlanningSpace& space, std::uint64_t seed, std::uint32_t draws, double min_distance_m,
                      std::uint32_t k, double max_edge_m, EdgeFree&& edge_free, graph::Graph& out) {
  out.clear();
  std::mt19937_64 rng(seed);
  std::vector<Eigen::Vector3d> p;
  for (std::uint32_t i = 0; i < draws; ++i) {
    Eigen::Vector3d l;
    for (int a = 0; a < 3; ++a) l[a] = space.min_local[a] + uniform01(rng) * (space.max_local[a] - space.min_local[a]);
    const Eigen::Vector3d w = space.to_world(l);
    const bool close = std::any_of(p.begin(), p.end(), [&](const Eigen::Vector3d& q) {
      return (q - w).squaredNorm() < min_distance_m * min_distance_m;
    });
    if (close) continue;
    if (out.add_node(w) == graph::kNoNode) break;
    p.push_back(w);
  }
  std::vector<std::pair<double, graph::NodeId>> near;
  for (graph::NodeId i = 0; i < p.size(); ++i) {
    near.clear();
    for (graph::NodeId j = 0; j < p.size(); ++j) {
      const double d = (p[i] - p[j]).norm();
      if (j != i && d <= max_edge_m) near.emplace_back(d, j);
    }
    const std::size_t n = std::min<std::size_t>(k, near.size());
    std::partial_sort(near.begin(), near.begin() + static_cast<std::ptrdiff_t>(n), near.end());
    for (std::size_t c = 0; c < n; ++c) {
      const graph::NodeId j = near[c].second;
      if (!out.has_edge(i, j) && edge_free(p[i], p[j])) out.add_edge(i, j, static_cast<float>(near[c].first));
    }
  }
}

/// A long tunnel-like path: along x, winding in y with an amplitude of 6 m
/// and a period of kTunnelPeriodM, flat. The pillars below repeat with it.
inline constexpr double kTunnelPeriodM = 60.0;
inline Eigen::Vector3d tunnel_point(double s) {
  return {s, 6.0 * std::sin(2.0 * std::numbers::pi * s / kTunnelPeriodM), 0.0};
}
inline double tunnel_yaw(double s) {
  const double k = 2.0 * std::numbers::pi / kTunnelPeriodM;
  return std::atan2(6.0 * k * std::cos(k * s), 1.0);
}

/// The i-th planning space along the tunnel: a 12 m x 12 m x 2 m box, every
/// `step_m` along the path (3 m: consecutive boxes overlap by 9 m).
inline PlanningSpace tunnel_space(std::uint32_t i, double step_m = 3.0) {
  const double s = step_m * i;
  return box_space(tunnel_point(s), tunnel_yaw(s), {12.0, 12.0, 2.0});
}

/// Vertical pillars of radius 0.3 m beside the tunnel's centre line, one
/// every 5 m along it (12 a period), alternately 2 m to the left and to the
/// right: a
/// cheap deterministic collision check (an edge is blocked when its
/// horizontal projection passes within the radius of a pillar's axis).
struct Pillars {
  double spacing_m = 5.0;
  double offset_m = 2.0;
  double radius_m = 0.3;

  Eigen::Vector2d centre(long j) const {
    const double s = spacing_m * (static_cast<double>(j) + 0.5);
    const Eigen::Vector3d c = tunnel_point(s);
    const double side = (j % 2 == 0) ? offset_m : -offset_m;
    return {c.x(), c.y() + side};
  }
  bool operator()(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept {
    const Eigen::Vector2d a2 = a.head<2>();
    const Eigen::Vector2d d = b.head<2>() - a2;
    // Pillars whose x is within reach of the segment (the path runs along x).
    const long first = static_cast<long>(std::floor((std::min(a.x(), b.x()) - radius_m) / spacing_m)) - 1;
    const long last = static_cast<long>(std::floor((std::max(a.x(), b.x()) + radius_m) / spacing_m)) + 1;
    for (long j = first; j <= last; ++j) {
      const Eigen::Vector2d c = centre(j);
      const double len2 = d.squaredNorm();
      const double t = len2 > 0.0 ? std::clamp((c - a2).dot(d) / len2, 0.0, 1.0) : 0.0;
      if ((a2 + t * d - c).squaredNorm() < radius_m * radius_m) return false;
    }
    return true;
  }
};

}  // namespace stage::explore::testing
