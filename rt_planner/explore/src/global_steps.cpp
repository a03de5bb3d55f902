// The steps of global re-positioning: see stage/explore/global_steps.hpp.
#include "stage/explore/global_steps.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>

namespace stage::explore {

namespace {

using Report = std::function<void(const std::string& key, const std::string& message)>;

void check(const RepositioningOptions& o, const Report& report) {
  const auto range = [&](const char* key, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi)) report(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  };
  range("w_distance", o.w_distance, 0.0, 1e6);
  range("max_candidates", o.max_candidates, 1.0, 1 << 20);
  range("min_cluster_voxels", o.min_cluster_voxels, 1.0, 1e6);
  range("goal_tolerance_m", o.goal_tolerance_m, 0.05, 20.0);
  range("home_tolerance_m", o.home_tolerance_m, 0.05, 20.0);
  range("attach_radius_m", o.attach_radius_m, 0.1, 50.0);
  range("blocked_zone_m", o.blocked_zone_m, 0.1, 20.0);
  range("oss_width_m", o.oss_width_m, 0.5, 50.0);
  range("oss_margin_m", o.oss_margin_m, 0.0, 20.0);
  range("oss_samples", o.oss_samples, 1.0, 100000.0);
  range("alternative_tolerance_m", o.alternative_tolerance_m, 0.05, 20.0);
  range("stall_timeout_ms", core::to_ms(o.stall_timeout), 1000.0, 3.6e6);
  const ReturnHomeOptions& h = o.return_home;
  range("return_home.time_budget_s", h.time_budget_s, 0.0, 1e6);
  range("return_home.battery_reserve_pct", h.battery_reserve_pct, 0.0, 100.0);
  range("return_home.speed_mps", h.speed_mps, 0.01, 20.0);
  range("return_home.margin", h.margin, 1.0, 10.0);
  range("return_home.check_period_ms", core::to_ms(h.check_period), 100.0, 600000.0);
}

double horizontal_or_3d(const Eigen::Vector3d& d, bool planar) noexcept {
  return planar ? d.head<2>().norm() : d.norm();
}

// Distance from p to the segment a-b and the parameter of its projection.
std::pair<double, double> distance_to_leg(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, bool planar) noexcept {
  Eigen::Vector3d ab = b - a;
  Eigen::Vector3d ap = p - a;
  if (planar) {
    ab.z() = 0.0;
    ap.z() = 0.0;
  }
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp(ap.dot(ab) / len2, 0.0, 1.0) : 0.0;
  return {(ap - t * ab).norm(), t};
}

}  // namespace

void validate(const RepositioningOptions& o) {
  check(o, [](const std::string& key, const std::string& message) {
    throw std::invalid_argument("RepositioningOptions: " + key + " " + message);
  });
}

void read_config(core::config::Node& node, RepositioningOptions& out) {
  node.get("enabled", out.enabled);
  node.get("w_distance", out.w_distance);
  node.get("max_candidates", out.max_candidates);
  node.get("min_cluster_voxels", out.min_cluster_voxels);
  node.get("goal_tolerance_m", out.goal_tolerance_m);
  node.get("home_tolerance_m", out.home_tolerance_m);
  node.get("attach_radius_m", out.attach_radius_m);
  node.get("blocked_zone_m", out.blocked_zone_m);
  node.get("oss_width_m", out.oss_width_m);
  node.get("oss_margin_m", out.oss_margin_m);
  node.get("oss_samples", out.oss_samples);
  node.get("alternative_tolerance_m", out.alternative_tolerance_m);
  node.get_ms("stall_timeout_ms", out.stall_timeout, {1000.0, 3.6e6});
  if (node.has("return_home")) {
    core::config::Node& h = node.child("return_home");
    h.get("time_budget_s", out.return_home.time_budget_s);
    h.get("battery_reserve_pct", out.return_home.battery_reserve_pct);
    h.get("speed_mps", out.return_home.speed_mps);
    h.get("margin", out.return_home.margin);
    h.get_ms("check_period_ms", out.return_home.check_period, {100.0, 600000.0});
  }
  check(out, [&](const std::string& key, const std::string& message) { node.error(key, message); });
}

// ---------------------------------------------------------------- GlobalCandidates

GlobalCandidates::GlobalCandidates(std::uint32_t max_global_nodes, std::uint32_t max_candidates)
    : slot_(max_global_nodes, -1), reward_(max_global_nodes, 0.0), cluster_(max_global_nodes, 0),
      misses_(max_global_nodes, 0),
      ids_(max_candidates) {}

std::uint32_t GlobalCandidates::note_unreached(graph::NodeId g) noexcept {
  if (!contains(g)) return 0;
  return ++misses_[g];
}

bool GlobalCandidates::add(graph::NodeId g, double reward, bool from_cluster) noexcept {
  if (g >= slot_.size() || !std::isfinite(reward)) {
    ++dropped_;
    return false;
  }
  if (slot_[g] < 0) {
    if (count_ >= ids_.size()) {
      ++dropped_;
      return false;
    }
    slot_[g] = static_cast<std::int32_t>(count_);
    ids_[count_++] = g;
    ++added_;
    cluster_[g] = from_cluster ? 1 : 0;
  } else if (!from_cluster) {
    cluster_[g] = 0;  // a frontier node's own gain replaces the cluster's
  }
  reward_[g] = reward;
  misses_[g] = 0;
  return true;
}

bool GlobalCandidates::retire(graph::NodeId g) noexcept {
  if (!contains(g)) return false;
  const auto i = static_cast<std::size_t>(slot_[g]);
  const graph::NodeId last = ids_[count_ - 1];
  ids_[i] = last;
  slot_[last] = static_cast<std::int32_t>(i);
  slot_[g] = -1;
  reward_[g] = 0.0;
  --count_;
  ++retired_;
  return true;
}

bool GlobalCandidates::contains(graph::NodeId g) const noexcept { return g < slot_.size() && slot_[g] >= 0; }

double GlobalCandidates::reward(graph::NodeId g) const noexcept { return contains(g) ? reward_[g] : 0.0; }

void GlobalCandidates::clear() noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    slot_[ids_[i]] = -1;
    reward_[ids_[i]] = 0.0;
  }
  count_ = 0;
}

// ---------------------------------------------------------------- EvaluateGlobalPathways

std::size_t evaluate_global_pathways(const graph::ShortestPaths& paths, const GlobalCandidates& candidates,
                                     double w_distance, std::span<ScoredPathway> out,
                                     std::size_t* unreached) noexcept {
  std::size_t n = 0;
  std::size_t missed = 0;
  if (!paths.ok()) {
    if (unreached != nullptr) *unreached = candidates.size();
    return 0;
  }
  for (const graph::NodeId c : candidates.ids()) {
    if (!paths.reached(c)) {
      ++missed;
      continue;
    }
    if (c == paths.source() || n >= out.size()) continue;
    // Equation 3: the rewards of the pathway's nodes (the candidates it
    // passes and the target), less W_d times its length.
    double sum = 0.0;
    for (graph::NodeId p = c; p != graph::kNoNode; p = paths.previous(p)) sum += candidates.reward(p);
    const double d = paths.distance(c);
    out[n++] = {c, sum - w_distance * d, sum, d};
  }
  std::sort(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(n), [](const ScoredPathway& a, const ScoredPathway& b) {
    if (a.score != b.score) return a.score > b.score;
    if (a.distance_m != b.distance_m) return a.distance_m < b.distance_m;
    return a.target < b.target;
  });
  if (unreached != nullptr) *unreached = missed;
  return n;
}

// ---------------------------------------------------------------- EvaluateSegmentTraversability

LeggedCheck legged_check(const map::WorldModel& world, double max_step_m) noexcept {
  const map::MapConfig& c = world.config();
  LeggedCheck l;
  l.max_step_m = max_step_m;
  l.clearance_m = std::max(c.robot_radius_m + c.resolution_m, max_step_m + c.robot_radius_m + 0.5 * c.resolution_m);
  return l;
}

SegmentCheck evaluate_segment_traversability(const map::WorldModel& world, const Eigen::Vector3d& robot,
                                             std::span<const Eigen::Vector3d> segment, double blind_zone_m,
                                             const LeggedCheck* legged) noexcept {
  SegmentCheck r;
  const double res = world.config().resolution_m;
  const double skip = world.config().robot_radius_m;
  const auto in_blind = [&](const Eigen::Vector3d& p) {
    return legged != nullptr ? (p - robot).head<2>().norm() <= blind_zone_m : (p - robot).norm() <= blind_zone_m;
  };
  const auto sweep_ok = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    if (!in_blind(a) && !in_blind(b)) return world.segment_free(a, b);
    // From one robot radius out of the robot's own position only.
    return world.segment_clear(a, b, std::max(0.0, skip - (a - robot).norm()));
  };
  const auto blocked = [&](const Eigen::Vector3d& at, std::size_t leg) {
    r.traversable = false;
    r.blocked_at = at;
    r.distance_m = (at - robot).norm();
    r.leg = static_cast<std::uint32_t>(leg);
    return r;
  };
  Eigen::Vector3d from = robot;  // the polyline
  Eigen::Vector3d body = robot;  // where the body was at the last step
  double ground = legged != nullptr ? robot.z() - legged->clearance_m : 0.0;
  double unknown_run = 0.0;  // unmapped ground in a row [m]
  for (std::size_t i = 0; i < segment.size(); ++i) {
    const Eigen::Vector3d& to = segment[i];
    const double len = legged != nullptr ? (to - from).head<2>().norm() : (to - from).norm();
    if (len < 1e-9) continue;
    const auto steps = static_cast<std::size_t>(std::ceil(len / res));
    // Fast path: the whole leg at once (aerial), then voxel steps for the
    // first blocked point; legged: voxel steps on the ground.
    if (legged == nullptr && sweep_ok(from, to)) {
      from = to;
      body = to;
      continue;
    }
    for (std::size_t k = 1; k <= steps; ++k) {
      const Eigen::Vector3d p = from + (to - from) * (static_cast<double>(k) / static_cast<double>(steps));
      Eigen::Vector3d next = p;
      if (legged != nullptr) {
        const auto g = world.ground_height(Eigen::Vector3d(p.x(), p.y(), ground + legged->clearance_m + legged->max_step_m));
        if (!g) {
          // Ground not mapped: the lidar's blind zone passes (the robot
          // stands on it), and so does a short gap; a longer one means the
          // scene changed.
          unknown_run += res;
          if (!in_blind(p) && unknown_run > legged->max_unknown_ground_m) {
            return blocked(Eigen::Vector3d(p.x(), p.y(), ground + legged->clearance_m), i);
          }
        } else if (std::abs(*g - ground) > legged->max_step_m) {
          return blocked(Eigen::Vector3d(p.x(), p.y(), *g + legged->clearance_m), i);
        } else {
          ground = *g;
          unknown_run = 0.0;
        }
        next = Eigen::Vector3d(p.x(), p.y(), ground + legged->clearance_m);
      }
      if (!sweep_ok(body, next)) return blocked(next, i);
      body = next;
    }
    from = to;
  }
  return r;
}

// ---------------------------------------------------------------- O_ss

PlanningSpace oriented_sampling_space(const Eigen::Vector3d& robot, const Eigen::Vector3d& segment_end,
                                      const PlanningSpace& space, const RepositioningOptions& o) noexcept {
  PlanningSpace s;
  s.origin = robot;
  const Eigen::Vector3d d = segment_end - robot;
  const double reach = d.head<2>().norm();
  s.yaw_rad = reach > 1e-6 ? std::atan2(d.y(), d.x()) : space.yaw_rad;
  const double lo_z = std::min(space.min_local.z(), d.z() - o.oss_margin_m);
  const double hi_z = std::max(space.max_local.z(), d.z() + o.oss_margin_m);
  s.min_local = Eigen::Vector3d(-o.oss_margin_m, -0.5 * o.oss_width_m, std::min(lo_z, 0.0));
  s.max_local = Eigen::Vector3d(reach + o.oss_margin_m, 0.5 * o.oss_width_m, std::max(hi_z, 0.0));
  return s;
}

graph::NodeId find_alternative_segment(const graph::Graph& g, const graph::ShortestPaths& paths,
                                       const Eigen::Vector3d& segment_end, double tolerance_m) noexcept {
  graph::NodeId best = graph::kNoNode;
  double best_d = std::numeric_limits<double>::infinity();
  double best_path = std::numeric_limits<double>::infinity();
  if (!paths.ok()) return best;
  for (graph::NodeId n = 1; n < g.node_count(); ++n) {
    if (!paths.reached(n)) continue;
    const double d = (g.position(n) - segment_end).norm();
    if (d > tolerance_m) continue;
    const double p = paths.distance(n);
    if (d < best_d || (d == best_d && p < best_path)) {
      best = n;
      best_d = d;
      best_path = p;
    }
  }
  return best;
}

// ---------------------------------------------------------------- RouteFollower

RouteFollower::RouteFollower(std::size_t max_points) : points_(max_points), scratch_(max_points) {}

void RouteFollower::set(std::span<const Eigen::Vector3d> points) noexcept {
  count_ = std::min(points.size(), points_.size());
  std::copy_n(points.begin(), count_, points_.begin());
  leg_ = 0;
}

double RouteFollower::advance(const Eigen::Vector3d& robot, bool planar, std::size_t look_ahead) noexcept {
  if (count_ == 0) return 0.0;
  if (count_ == 1) return horizontal_or_3d(points_[0] - robot, planar);
  double best = std::numeric_limits<double>::infinity();
  std::size_t best_leg = leg_;
  double best_t = 0.0;
  const std::size_t last = std::min(count_ - 1, leg_ + look_ahead + 1);
  for (std::size_t i = leg_; i < last; ++i) {
    const auto [d, t] = distance_to_leg(robot, points_[i], points_[i + 1], planar);
    if (d < best - 1e-9) {
      best = d;
      best_leg = i;
      best_t = t;
    }
  }
  leg_ = best_leg;
  double remaining = (1.0 - best_t) * (points_[leg_ + 1] - points_[leg_]).norm();
  for (std::size_t i = leg_ + 1; i + 1 < count_; ++i) remaining += (points_[i + 1] - points_[i]).norm();
  return remaining;
}

std::size_t RouteFollower::segment(const Eigen::Vector3d& robot, double length_m,
                                   std::span<Eigen::Vector3d> out) const noexcept {
  if (out.empty() || count_ == 0) return 0;
  std::size_t n = 0;
  out[n++] = robot;
  double along = 0.0;
  Eigen::Vector3d prev = robot;
  for (std::size_t i = std::min(leg_ + 1, count_ - 1); i < count_ && n < out.size(); ++i) {
    const double step = (points_[i] - prev).norm();
    if (along + step >= length_m) {
      const double t = step > 0.0 ? (length_m - along) / step : 0.0;
      out[n++] = prev + t * (points_[i] - prev);
      return n;
    }
    along += step;
    out[n++] = points_[i];
    prev = points_[i];
  }
  return n;
}

std::size_t RouteFollower::index_at(const Eigen::Vector3d& robot, double along_m) const noexcept {
  double along = 0.0;
  Eigen::Vector3d prev = robot;
  for (std::size_t i = std::min(leg_ + 1, count_ - 1); i < count_; ++i) {
    along += (points_[i] - prev).norm();
    if (along >= along_m) return i;
    prev = points_[i];
  }
  return count_ == 0 ? 0 : count_ - 1;
}

bool RouteFollower::splice(std::span<const Eigen::Vector3d> detour, std::size_t rejoin_index) noexcept {
  if (count_ == 0 || rejoin_index >= count_) return false;
  const std::size_t rest = count_ - rejoin_index;
  if (detour.size() + rest > points_.size()) return false;
  std::size_t n = 0;
  for (const Eigen::Vector3d& p : detour) scratch_[n++] = p;
  for (std::size_t i = rejoin_index; i < count_; ++i) scratch_[n++] = points_[i];
  std::copy_n(scratch_.begin(), n, points_.begin());
  count_ = n;
  leg_ = 0;
  return true;
}

}  // namespace stage::explore
