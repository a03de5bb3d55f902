// The explore mission: see stage/explore/local_explorer.hpp.
#include "stage/explore/local_explorer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace stage::explore {

using core::config::Node;
using core::config::Range;

const char* to_string(ReplanReason r) noexcept {
  switch (r) {
    case ReplanReason::kNone: return "none";
    case ReplanReason::kFirst: return "first";
    case ReplanReason::kSegmentDone: return "segment_done";
    case ReplanReason::kUnsafe: return "unsafe";
    case ReplanReason::kPeriod: return "period";
    case ReplanReason::kExhaustedRetry: return "exhausted_retry";
  }
  return "?";
}

void read_config(Node& node, ExploreMissionOptions& out) {
  node.get("replan_remaining_m", out.replan_remaining_m, Range<double>{0.0, 20.0});
  node.get_ms("replan_period_ms", out.replan_period, {50.0, 60000.0});
  node.get_ms("restamp_period_ms", out.restamp_period, {10.0, 1000.0});
  node.get("max_nodes", out.max_nodes, Range<std::uint32_t>{16U, 20000U});
  node.get("max_edges_per_node", out.max_edges_per_node, Range<std::uint32_t>{2U, 64U});
  node.get("refine_radius_m", out.refine_radius_m, Range<double>{0.0, 5.0});
  node.get("visited_radius_m", out.visited_radius_m, Range<double>{0.0, 10.0});
  node.get("max_visited", out.max_visited, Range<std::uint32_t>{1U, 100000U});
  if (node.has("global")) read_config(node.child("global"), out.global);
  read_config(node, out.steps);
}

namespace {

using Clock = std::chrono::steady_clock;

core::Duration since(Clock::time_point t0) noexcept {
  return std::chrono::duration_cast<core::Duration>(Clock::now() - t0);
}

graph::GraphCapacity capacity_of(const ExploreMissionOptions& o) {
  graph::GraphCapacity c;
  c.max_nodes = o.max_nodes;
  c.max_edges_per_node = o.max_edges_per_node;
  return c;
}

}  // namespace

LocalExplorer::LocalExplorer(const ExploreMissionOptions& options, const RobotBody& body)
    : options_(options),
      body_(body),
      tuner_(options.steps.planning_space),
      builder_(options.steps, options.max_nodes),
      rays_(options.steps.frontier_nodes.gain_rays),
      graph_(capacity_of(options)),
      global_(options.global, options.max_nodes),
      paths_(options.max_nodes),
      frontier_index_(options.steps.frontier_nodes.max_frontiers),
      refiner_(options.terrain_cells_per_side),
      rng_(options.steps.sampling.seed),
      frontier_buf_(options.steps.frontier_nodes.max_frontiers),
      fnodes_(options.max_nodes),
      path_ids_(options.max_nodes),
      path_(options.max_nodes),
      last_sweep_(options.steps.planning_space.max_points),
      visited_(options.max_visited) {
  validate(options.steps);
  if (!(options.replan_remaining_m >= 0.0) || options.replan_period <= core::Duration::zero() ||
      options.restamp_period <= core::Duration::zero()) {
    throw std::invalid_argument("explore: replan_remaining_m, replan_period, restamp_period must be positive");
  }
}

void LocalExplorer::note_visit(const RobotPose& robot) noexcept {
  if (!have_target_ || options_.visited_radius_m <= 0.0 || visited_.empty()) return;
  const Eigen::Vector3d d = target_ - robot.position;
  // A legged base's position is its ground contact, its nodes ride above it.
  const double dist = body_.type == control::RobotType::kLegged ? d.head<2>().norm() : d.norm();
  if (dist > options_.visited_radius_m) return;
  visited_[visited_next_] = target_;
  visited_next_ = (visited_next_ + 1) % visited_.size();
  visited_count_ = std::min(visited_count_ + 1, visited_.size());
  have_target_ = false;
  ++counters_.visited;
}

bool LocalExplorer::near_visited(const Eigen::Vector3d& p) const noexcept {
  const double r2 = options_.visited_radius_m * options_.visited_radius_m;
  for (std::size_t i = 0; i < visited_count_; ++i) {
    const Eigen::Vector3d d = visited_[i] - p;
    const double d2 = body_.type == control::RobotType::kLegged ? d.head<2>().squaredNorm() : d.squaredNorm();
    if (d2 <= r2) return true;
  }
  return false;
}

void LocalExplorer::hold_at(const RobotPose& robot) noexcept {
  segment_.id = next_id_++;
  segment_.count = 1;
  segment_.waypoints[0] = {robot.position.x(), robot.position.y(), robot.position.z(), robot.yaw_rad, true};
  ++counters_.segments_issued;
}

ReplanReason LocalExplorer::due(core::Time now, const RobotPose& robot, const ControllerView& c, bool new_sweep,
                                const map::WorldModel& world) const noexcept {
  if (!have_iteration_) return ReplanReason::kFirst;
  if (state_ == MissionState::kLocalExhausted) {
    return new_sweep && now - last_iteration_ >= options_.replan_period ? ReplanReason::kExhaustedRetry
                                                                        : ReplanReason::kNone;
  }
  if (c.valid && c.segment_id == segment_.id && !c.holding &&
      (c.segment_complete || c.segment_length_m - c.progress_m <= options_.replan_remaining_m)) {
    return ReplanReason::kSegmentDone;
  }
  if (new_sweep && segment_.count >= 2) {
    // The rest of the segment against the newest map: from the robot to the
    // waypoints not yet passed (those ahead of the controller's progress).
    // Legs with an end inside the lidar's blind zone around the robot are
    // checked for occupied voxels only (segment_clear: the map cannot show
    // the unknown around the body yet; FormConnections checked the centre
    // line when the segment was made); the others with the full rule.
    const double blind = options_.steps.connections.robot_blind_zone_m;
    double along = 0.0;
    const double progress = c.valid && c.segment_id == segment_.id ? c.progress_m : 0.0;
    bool have_from = false;
    bool from_blind = false;
    Eigen::Vector3d from = robot.position;
    for (std::uint32_t i = 1; i < segment_.count; ++i) {
      const auto& a = segment_.waypoints[i - 1];
      const auto& b = segment_.waypoints[i];
      along += std::hypot(b.x_m - a.x_m, b.y_m - a.y_m, b.z_m - a.z_m);
      if (along <= progress) continue;
      const Eigen::Vector3d to(b.x_m, b.y_m, b.z_m);
      const bool to_blind = (to - robot.position).norm() <= blind;
      const Eigen::Vector3d& leg_from = have_from ? from : to;
      const bool ok = (to_blind || (have_from && from_blind)) ? world.segment_clear(leg_from, to)
                                                              : world.segment_free(leg_from, to);
      if (!ok) return ReplanReason::kUnsafe;
      from = to;
      from_blind = to_blind;
      have_from = true;
    }
  }
  if (new_sweep && now - last_iteration_ >= options_.replan_period) return ReplanReason::kPeriod;
  return ReplanReason::kNone;
}

bool LocalExplorer::update(core::Time now, const RobotPose& robot, const ControllerView& controller,
                           std::span<const map::WorldRay> sweep_rays, const map::WorldModel& world,
                           const traversability::TraversabilityGrid* terrain,
                           control::PathSegment& segment) noexcept {
  const bool new_sweep = !sweep_rays.empty();
  note_visit(robot);
  if (new_sweep) {
    const std::size_t stride = sweep_rays.size() / last_sweep_.size() + 1;
    last_sweep_count_ = 0;
    for (std::size_t i = 0; i < sweep_rays.size() && last_sweep_count_ < last_sweep_.size(); i += stride) {
      last_sweep_[last_sweep_count_++] = sweep_rays[i].end;
    }
  }
  if (last_sweep_count_ == 0) return false;  // nothing seen yet: no planning space
  const ReplanReason why = due(now, robot, controller, new_sweep, world);
  if (why != ReplanReason::kNone) {
    switch (why) {
      case ReplanReason::kSegmentDone: ++counters_.replans_done; break;
      case ReplanReason::kUnsafe: ++counters_.replans_unsafe; break;
      case ReplanReason::kPeriod: ++counters_.replans_period; break;
      default: break;
    }
    iterate(now, robot, {last_sweep_.data(), last_sweep_count_}, world, terrain, why);
    segment_.stamp = now;
    last_stamp_ = now;
    segment = segment_;
    return true;
  }
  if (segment_.count > 0 && now - last_stamp_ >= options_.restamp_period) {
    segment_.stamp = now;
    last_stamp_ = now;
    segment = segment_;
    return true;
  }
  return false;
}

void LocalExplorer::iterate(core::Time now, const RobotPose& robot, std::span<const Eigen::Vector3f> sweep,
                            const map::WorldModel& world, const traversability::TraversabilityGrid* terrain,
                            ReplanReason reason) noexcept {
  const auto t_start = Clock::now();
  ++counters_.iterations;
  have_iteration_ = true;
  last_iteration_ = now;
  view_ = IterationView{};
  view_.reason = reason;

  // TunePlanningSpace (P_vP_s) from where the last sweep sees free space.
  auto t = Clock::now();
  const PlanningSpace space = tuner_.tune(robot, sweep);
  latency_.tune.record(since(t));
  view_.space = space;

  // DetectFrontiers / RegisterGlobalFrontiers ran with the sweep (the world
  // model's incremental set); here: the frontiers of M_L within reach of the
  // planning space, into the kd-tree of NearestNeighboursLookup.
  t = Clock::now();
  auto [lo, hi] = space.world_bounds();
  const double r = options_.steps.frontier_nodes.radius_m;
  lo -= Eigen::Vector3d::Constant(r);
  hi += Eigen::Vector3d::Constant(r);
  const std::size_t found = world.frontiers_in_box(lo, hi, frontier_buf_);
  const std::size_t n_front = std::min(found, frontier_buf_.size());
  counters_.frontiers_dropped += found - n_front;
  frontier_index_.build({frontier_buf_.data(), n_front});
  latency_.frontiers.record(since(t));
  view_.frontiers = n_front;

  // SampleNodes + FormConnections = BuildSubGraph S_G^i.
  t = Clock::now();
  const std::uint64_t nodes_dropped0 = graph_.counters().nodes_dropped;
  const std::uint64_t edges_dropped0 = graph_.counters().edges_dropped;
  view_.sampling = builder_.sample_nodes(space, world, body_, rng_, graph_);
  latency_.sample.record(since(t));
  t = Clock::now();
  view_.connections = builder_.form_connections(graph_, world, body_);
  view_.robot_edges = graph_.node_count() > 0 ? static_cast<std::uint32_t>(graph_.neighbours(0).size()) : 0U;
  latency_.connect.record(since(t));
  counters_.nodes_dropped += graph_.counters().nodes_dropped - nodes_dropped0;
  counters_.edges_dropped += graph_.counters().edges_dropped - edges_dropped0;
  view_.nodes = graph_.node_count();
  view_.edges = graph_.edge_count();

  // UpdateGlobalGraph: S_G^i into G_G, collision checks on the overlap with
  // the previous sub-graph only (Algorithm 2).
  t = Clock::now();
  view_.global = global_.insert_sub_graph(graph_, space, [&world](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return world.segment_free(a, b);
  });
  counters_.global_collision_checks += view_.global.collision_checks;
  counters_.global_nodes_dropped += view_.global.nodes_dropped;
  counters_.global_edges_dropped += view_.global.edges_dropped;
  latency_.global.record(since(t));

  // DijkstraPathsToFrontierNodes from the robot's node (0), first: only the
  // frontier nodes it reaches can be a candidate, and only they get a gain.
  t = Clock::now();
  paths_.run(graph_, 0);
  latency_.dijkstra.record(since(t));

  // Frontier nodes (k_nn rule) and their volumetric gain and reward, within
  // the gain budget.
  t = Clock::now();
  const FrontierNodeCount fc = mark_frontier_nodes(graph_, frontier_index_, world, rays_, robot,
                                                   options_.steps.frontier_nodes, options_.steps.reward, fnodes_,
                                                   &paths_);
  // Visited candidates: frontier nodes near a place the robot was sent to
  // and reached are no candidates (order kept).
  std::size_t kept = 0;
  std::uint32_t near_visited_count = 0;
  for (std::size_t i = 0; i < fc.written; ++i) {
    if (visited_count_ > 0 && near_visited(graph_.position(fnodes_[i].node))) {
      ++near_visited_count;
      continue;
    }
    fnodes_[kept++] = fnodes_[i];
  }
  fnode_count_ = kept;
  view_.visited_frontier_nodes = near_visited_count;
  latency_.gain.record(since(t));
  view_.frontier_nodes = static_cast<std::uint32_t>(fc.found);
  view_.gain_nodes = static_cast<std::uint32_t>(fc.written);
  view_.unreachable_frontier_nodes = static_cast<std::uint32_t>(fc.unreachable);
  view_.over_budget_frontier_nodes = static_cast<std::uint32_t>(fc.over_budget);
  view_.no_gain_frontier_nodes = static_cast<std::uint32_t>(fc.no_gain);
  counters_.gain_over_budget += fc.over_budget;

  // ComputeCandidatePath, SegmentPath, RefinePathSegment.
  t = Clock::now();
  const Candidate cand = choose_candidate(graph_, paths_, {fnodes_.data(), fnode_count_}, robot,
                                          options_.steps.reward);
  view_.candidate = cand;
  path_count_ = 0;
  if (cand.node == graph::kNoNode) {
    // No reachable frontier node with gain: local exploration is exhausted;
    // the robot holds where it is.
    if (state_ != MissionState::kLocalExhausted || segment_.count == 0) hold_at(robot);
    state_ = MissionState::kLocalExhausted;
    have_target_ = false;
    ++counters_.exhausted_iterations;
  } else {
    state_ = MissionState::kRunning;
    target_ = graph_.position(cand.node);
    have_target_ = true;
    path_count_ = path_positions(graph_, paths_, cand.node, path_ids_, path_);
    const double len = segment_length_m(space, options_.steps.segment);
    std::size_t n = segment_path({path_.data(), path_count_}, len, seg_pts_);
    if (n >= 2 && terrain != nullptr && options_.refine_radius_m > 0.0 &&
        terrain->cells_per_side() == options_.terrain_cells_per_side && body_.type == control::RobotType::kLegged) {
      const Eigen::Vector3d& end = seg_pts_[n - 1];
      const traversability::RefineResult rr = refiner_.refine(
          *terrain, end.head<2>(), options_.refine_radius_m, Eigen::Vector2d(robot.position.head<2>()));
      if (!rr.found) {
        ++counters_.no_traversable_end;
      } else if (rr.moved) {
        // The end point moves in x, y; the collision check of the shifted
        // last leg keeps it only when the map agrees.
        const Eigen::Vector3d moved(rr.end_m.x(), rr.end_m.y(), end.z());
        if (world.segment_free(seg_pts_[n - 2], moved)) {
          seg_pts_[n - 1] = moved;
          ++counters_.refined;
        }
      }
    }
    if (n >= 1) {
      segment_.id = next_id_++;
      segment_.count = static_cast<std::uint32_t>(n);
      for (std::size_t i = 0; i < n; ++i) {
        segment_.waypoints[i] = {seg_pts_[i].x(), seg_pts_[i].y(), seg_pts_[i].z(), 0.0, false};
      }
      ++counters_.segments_issued;
    } else {
      hold_at(robot);
    }
  }
  latency_.candidate.record(since(t));
  latency_.iteration.record(since(t_start));
}

}  // namespace stage::explore
