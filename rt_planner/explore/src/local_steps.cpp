// NearestNeighboursLookup + ComputeVolumetricGain, equation 2,
// ComputeCandidatePath and SegmentPath (docs/local_exploration.md).
#include "stage/explore/local_steps.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace stage::explore {

double volumetric_reward(const map::VolumetricGain& gain, const RewardOptions& w) noexcept {
  const double a = w.w_u * static_cast<double>(gain.unknown);
  const double b = w.w_f * static_cast<double>(gain.free);
  const double o = w.w_o * static_cast<double>(gain.occupied);
  // log(e^a + e^b) = max(a, b) + log1p(e^-|a - b|): never overflows.
  return w.w_i * (std::max(a, b) + std::log1p(std::exp(-std::abs(a - b))) - o);
}

double heading_deviation_rad(const Eigen::Vector3d& node, const RobotPose& robot) noexcept {
  const double bearing = std::atan2(node.y() - robot.position.y(), node.x() - robot.position.x());
  // wrap to (-pi, pi]
  const double d = std::remainder(bearing - robot.yaw_rad, 2.0 * std::numbers::pi);
  return std::abs(d);
}

double local_reward(const map::VolumetricGain& gain, const Eigen::Vector3d& node, const RobotPose& robot,
                    const RewardOptions& w) noexcept {
  return volumetric_reward(gain, w) - w.w_h * heading_deviation_rad(node, robot);
}

FrontierNodeCount mark_frontier_nodes(const graph::Graph& g, const graph::PointIndex& frontiers,
                                      const map::WorldModel& world, const map::GainRays& rays, const RobotPose& robot,
                                      const FrontierNodeOptions& options, const RewardOptions& weights,
                                      std::span<FrontierNode> out, const graph::ShortestPaths* paths) noexcept {
  FrontierNodeCount c;
  if (frontiers.size() == 0) return c;
  // NearestNeighboursLookup: every node, into `out` in id order.
  std::size_t n_out = 0;
  for (graph::NodeId n = 0; n < g.node_count(); ++n) {
    const std::size_t near = frontiers.count_within(g.position(n), options.radius_m);
    if (near <= options.k_nn) continue;
    ++c.found;
    if (paths != nullptr && !paths->reached(n)) {
      ++c.unreachable;
      continue;
    }
    if (n_out >= out.size()) {
      ++c.dropped;
      continue;
    }
    out[n_out++] = {n, static_cast<std::uint32_t>(near), {}, 0.0};
  }
  // The gain budget: the nodes with the most frontier voxels, back in id order.
  const std::size_t budget = options.max_gain_nodes;
  if (n_out > budget) {
    const auto more = [](const FrontierNode& a, const FrontierNode& b) {
      return a.frontiers != b.frontiers ? a.frontiers > b.frontiers : a.node < b.node;
    };
    std::nth_element(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(budget),
                     out.begin() + static_cast<std::ptrdiff_t>(n_out), more);
    std::sort(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(budget),
              [](const FrontierNode& a, const FrontierNode& b) { return a.node < b.node; });
    c.over_budget = n_out - budget;
    n_out = budget;
  }
  // ComputeVolumetricGain and equation 2; nodes without gain (fewer than
  // min_unknown_voxels unknown voxels in sight) are dropped, order kept.
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n_out; ++i) {
    FrontierNode f = out[i];
    const Eigen::Vector3d& p = g.position(f.node);
    const Eigen::Vector3d d = p - robot.position;
    const double yaw = d.head<2>().squaredNorm() > 1e-12 ? std::atan2(d.y(), d.x()) : robot.yaw_rad;
    f.gain = world.ray_gain(p, yaw, rays);
    if (f.gain.unknown < options.min_unknown_voxels) {
      ++c.no_gain;
      continue;
    }
    f.reward = local_reward(f.gain, p, robot, weights);
    out[kept++] = f;
  }
  c.written = kept;
  return c;
}

Candidate choose_candidate(const graph::Graph& g, const graph::ShortestPaths& paths,
                           std::span<const FrontierNode> frontier_nodes, const RobotPose& robot,
                           const RewardOptions& options) noexcept {
  Candidate best;
  Candidate best_any;
  const double half_fov = 0.5 * options.fov_deg * std::numbers::pi / 180.0;
  const auto better = [](const Candidate& c, double reward, double distance, graph::NodeId n) {
    if (c.node == graph::kNoNode) return true;
    if (reward != c.reward) return reward > c.reward;
    if (distance != c.distance_m) return distance < c.distance_m;
    return n < c.node;
  };
  std::size_t reachable = 0;
  std::size_t in_view = 0;
  for (const FrontierNode& f : frontier_nodes) {
    if (f.node >= g.node_count() || !paths.reached(f.node) || paths.previous(f.node) == graph::kNoNode) continue;
    if (!std::isfinite(f.reward)) continue;
    ++reachable;
    const double distance = paths.distance(f.node);
    const bool view = heading_deviation_rad(g.position(f.node), robot) <= half_fov;
    if (view) {
      ++in_view;
      if (better(best, f.reward, distance, f.node)) best = {f.node, f.reward, distance, true, 0, 0};
    }
    if (better(best_any, f.reward, distance, f.node)) best_any = {f.node, f.reward, distance, view, 0, 0};
  }
  Candidate out = best.node != graph::kNoNode ? best : (options.fov_fallback ? best_any : Candidate{});
  out.reachable = reachable;
  out.in_view = in_view;
  return out;
}

std::size_t path_positions(const graph::Graph& g, const graph::ShortestPaths& paths, graph::NodeId target,
                           std::span<graph::NodeId> ids, std::span<Eigen::Vector3d> out) noexcept {
  const std::size_t n = paths.path_to(target, ids);
  if (n == 0 || n > out.size()) return 0;
  for (std::size_t i = 0; i < n; ++i) out[i] = g.position(ids[i]);
  return n;
}

double segment_length_m(const PlanningSpace& space, const SegmentOptions& options) noexcept {
  const double v = space.visibility_m();
  const double l = std::isfinite(v) ? options.visibility_fraction * v : options.min_length_m;
  return std::clamp(l, options.min_length_m, options.max_length_m);
}

std::size_t segment_path(std::span<const Eigen::Vector3d> path, double length_m,
                         std::span<Eigen::Vector3d> out) noexcept {
  if (path.empty() || out.empty()) return 0;
  out[0] = path[0];
  std::size_t written = 1;
  double travelled = 0.0;
  for (std::size_t i = 1; i < path.size() && written < out.size(); ++i) {
    const double edge = (path[i] - path[i - 1]).norm();
    if (travelled + edge >= length_m) {
      const double t = edge > 0.0 ? std::clamp((length_m - travelled) / edge, 0.0, 1.0) : 1.0;
      out[written++] = path[i - 1] + t * (path[i] - path[i - 1]);
      return written;
    }
    travelled += edge;
    out[written++] = path[i];
  }
  return written;
}

}  // namespace stage::explore
