// Route building for stage_sim (see route_builder.hpp).
#include "route_builder.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <stdexcept>

namespace stage::sim_tool {

double Route::length_m() const {
  double l = 0.0;
  for (std::size_t i = 1; i < waypoints_m.size(); ++i) {
    l += (waypoints_m[i] - waypoints_m[i - 1]).norm();
  }
  return l;
}

namespace {

struct Edge {
  std::size_t passage;
  std::size_t to;
};

std::size_t nearest_node(const std::vector<Eigen::Vector2d>& nodes, const Eigen::Vector2d& p) {
  std::size_t best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const double d = (nodes[i] - p).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = i;
    }
  }
  return best;
}

/// Appends points every `spacing` from a (exclusive) to b (inclusive) with
/// floor heights interpolated, lifted by `lift`; stops at `budget` metres.
/// Returns the length appended.
double append_leg(std::vector<Eigen::Vector3d>& out, const Eigen::Vector2d& a, double za,
                  const Eigen::Vector2d& b, double zb, double spacing, double lift,
                  double budget) {
  const double len = (b - a).norm();
  if (len < 1e-6) return 0.0;
  const double use = std::min(len, budget);
  const int n = std::max(1, static_cast<int>(std::ceil(use / spacing)));
  for (int i = 1; i <= n; ++i) {
    const double s = use * i / n / len;
    const Eigen::Vector2d p = a + s * (b - a);
    out.emplace_back(p.x(), p.y(), za + s * (zb - za) + lift);
  }
  return use;
}

}  // namespace

Route build_route(const RouteSpec& spec, RobotKind robot, const sim::StartPose& start,
                  const sim::Layout* layout) {
  Route route;
  const double lift = robot == RobotKind::kAerial ? spec.auto_height_m : 0.0;
  if (!spec.automatic) {
    route.waypoints_m = spec.waypoints_m;
    return route;
  }
  if (layout == nullptr || layout->passages.empty() || layout->nodes.empty()) {
    throw std::runtime_error(
        "route.auto needs a generated world (world.generate); give route.waypoints for a file world");
  }
  const auto& nodes = layout->nodes;
  const auto& passages = layout->passages;
  // Graph: passage ends snapped to the nearest junction.
  std::vector<std::vector<Edge>> adj(nodes.size());
  std::vector<std::pair<std::size_t, std::size_t>> ends(passages.size());
  for (std::size_t i = 0; i < passages.size(); ++i) {
    const std::size_t na = nearest_node(nodes, passages[i].a);
    const std::size_t nb = nearest_node(nodes, passages[i].b);
    ends[i] = {na, nb};
    if (na == nb) continue;
    adj[na].push_back({i, nb});
    adj[nb].push_back({i, na});
  }
  auto floor_at = [&](std::size_t passage, std::size_t node) {
    const auto& p = passages[passage];
    return ends[passage].first == node ? p.floor_a_m : p.floor_b_m;
  };
  // First leg: from the start along the passage closest to it, towards the
  // end the robot faces.
  const Eigen::Vector2d s2 = start.position_m.head<2>();
  std::size_t first = 0;
  double best = std::numeric_limits<double>::infinity();
  double best_t = 0.0;
  for (std::size_t i = 0; i < passages.size(); ++i) {
    const Eigen::Vector2d ab = passages[i].b - passages[i].a;
    const double l2 = ab.squaredNorm();
    if (l2 < 1e-9 || ends[i].first == ends[i].second) continue;
    const double t = std::clamp((s2 - passages[i].a).dot(ab) / l2, 0.0, 1.0);
    const double d = (passages[i].a + t * ab - s2).norm();
    if (d < best) {
      best = d;
      first = i;
      best_t = t;
    }
  }
  const auto& p0 = passages[first];
  const Eigen::Vector2d heading(std::cos(start.yaw_rad), std::sin(start.yaw_rad));
  const bool towards_b = (p0.b - p0.a).dot(heading) >= 0.0;
  const std::size_t next = towards_b ? ends[first].second : ends[first].first;
  const double z0 = start.position_m.z();
  route.waypoints_m.emplace_back(s2.x(), s2.y(), z0 + lift);
  double budget = spec.auto_length_m;
  const double z_next = towards_b ? p0.floor_b_m : p0.floor_a_m;
  const Eigen::Vector2d from = p0.a + best_t * (p0.b - p0.a);
  budget -= append_leg(route.waypoints_m, s2, z0, nodes[next], z_next, spec.auto_spacing_m, lift,
                       budget + (s2 - from).norm());
  std::vector<bool> used(passages.size(), false);
  used[first] = true;
  // Depth-first tour with explicit stack of (node, floor z at node).
  struct Frame {
    std::size_t node;
    double z;
    std::size_t next_edge = 0;
  };
  std::vector<Frame> stack{{next, z_next, 0}};
  while (!stack.empty() && budget > 1e-6) {
    Frame& f = stack.back();
    bool descended = false;
    while (f.next_edge < adj[f.node].size()) {
      const Edge e = adj[f.node][f.next_edge++];
      if (used[e.passage]) continue;
      used[e.passage] = true;
      const double zt = floor_at(e.passage, e.to);
      budget -= append_leg(route.waypoints_m, nodes[f.node], f.z, nodes[e.to], zt,
                           spec.auto_spacing_m, lift, budget);
      stack.push_back({e.to, zt, 0});
      descended = true;
      break;
    }
    if (descended) continue;
    // Dead end or all passages driven: go back to the previous junction.
    const Frame done = stack.back();
    stack.pop_back();
    if (stack.empty()) break;
    const Frame& prev = stack.back();
    budget -= append_leg(route.waypoints_m, nodes[done.node], done.z, nodes[prev.node], prev.z,
                         spec.auto_spacing_m, lift, budget);
  }
  if (route.waypoints_m.size() < 2) {
    throw std::runtime_error("route.auto: the layout gives no route from the start");
  }
  return route;
}

void write_route_file(const Route& route, const std::string& path) {
  std::ofstream f(path, std::ios::trunc);
  if (!f) throw std::runtime_error(path + ": cannot write the route file");
  f << "# Route written by stage_sim (docs/mission.md)\n";
  f << std::setprecision(9);
  f << "waypoints:\n";
  for (const auto& w : route.waypoints_m) {
    f << "  - {x_m: " << w.x() << ", y_m: " << w.y() << ", z_m: " << w.z() << "}\n";
  }
  f.close();
  if (!f) throw std::runtime_error(path + ": writing the route file failed");
}

}  // namespace stage::sim_tool
