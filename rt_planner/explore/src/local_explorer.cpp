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

const char* to_string(GlobalEventKind k) noexcept {
  switch (k) {
    case GlobalEventKind::kRepositioning: return "repositioning";
    case GlobalEventKind::kReturnHome: return "return_home";
    case GlobalEventKind::kBlocked: return "blocked";
    case GlobalEventKind::kAlternative: return "alternative";
    case GlobalEventKind::kPathwayRemoved: return "pathway_removed";
    case GlobalEventKind::kReplanned: return "replanned";
    case GlobalEventKind::kArrived: return "arrived";
    case GlobalEventKind::kLocalGain: return "local_gain";
    case GlobalEventKind::kStalled: return "stalled";
    case GlobalEventKind::kHomeReached: return "home_reached";
    case GlobalEventKind::kHomeUnreachable: return "home_unreachable";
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
  if (node.has("repositioning")) read_config(node.child("repositioning"), out.repositioning);
  read_config(node, out.steps);
}

namespace {

using Clock = std::chrono::steady_clock;

core::Duration since(Clock::time_point t0) noexcept {
  return std::chrono::duration_cast<core::Duration>(Clock::now() - t0);
}

// SampleNodes in O_ss: the local steps with repositioning.oss_samples draws.
LocalExploreOptions oss_options(const ExploreMissionOptions& o) {
  LocalExploreOptions s = o.steps;
  s.sampling.max_samples = o.repositioning.oss_samples;
  return s;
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
      visited_(options.max_visited),
      oss_builder_(oss_options(options), options.max_nodes),
      oss_graph_(capacity_of(options)),
      oss_paths_(options.max_nodes),
      candidates_(options.global.max_nodes, options.repositioning.max_candidates),
      global_paths_(options.global.max_nodes),
      scored_(options.repositioning.max_candidates),
      gpath_ids_(options.global.max_nodes),
      gpath_(options.global.max_nodes + 2),
      route_(options.global.max_nodes + 2),
      removed_(kMaxRemovedEdges),
      removed_scratch_(256),
      clusters_(kMaxClusters),
      events_(kMaxEvents) {
  validate(options.steps);
  validate(options.repositioning);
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
  remember_visit(target_);
  have_target_ = false;
}

void LocalExplorer::remember_visit(const Eigen::Vector3d& p) noexcept {
  if (options_.visited_radius_m <= 0.0 || visited_.empty()) return;
  visited_[visited_next_] = p;
  visited_next_ = (visited_next_ + 1) % visited_.size();
  visited_count_ = std::min(visited_count_ + 1, visited_.size());
  ++counters_.visited;
}

void LocalExplorer::give_up_target() noexcept {
  // The pathway's candidate could not be reached: it is retired, and its
  // place remembered like a visited one, so that a frontier cluster next to
  // it (re-derived in every plan) does not send the robot there again.
  if (candidates_.retire(route_target_)) ++counters_.candidates_retired;
  if (!route_.empty()) remember_visit(route_.goal());
}

void LocalExplorer::keep_removed(std::size_t written) noexcept {
  for (std::size_t i = 0; i < written; ++i) {
    removed_[removed_next_] = removed_scratch_[i];
    removed_next_ = (removed_next_ + 1) % removed_.size();
    removed_count_ = std::min(removed_count_ + 1, removed_.size());
  }
}

void LocalExplorer::enter_replanning(const RobotPose& robot) noexcept {
  state_ = MissionState::kReplanning;
  replan_at_ = robot.position;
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
  if (state_ == MissionState::kComplete || state_ == MissionState::kStopped) return ReplanReason::kNone;
  if (state_ == MissionState::kLocalExhausted) {
    return new_sweep && now - last_iteration_ >= options_.replan_period ? ReplanReason::kExhaustedRetry
                                                                        : ReplanReason::kNone;
  }
  if (c.valid && c.segment_id == segment_.id && !c.holding &&
      (c.segment_complete || c.segment_length_m - c.progress_m <= options_.replan_remaining_m)) {
    return ReplanReason::kSegmentDone;
  }
  const bool on_route = state_ == MissionState::kRepositioning || state_ == MissionState::kReplanning ||
                        state_ == MissionState::kReturningHome;
  if (new_sweep && segment_.count >= 2 && on_route) {
    // A pathway's segment: EvaluateSegmentTraversability on what is left of
    // it (the iteration then finds the blockage, an alternative or a new
    // pathway).
    const double progress = c.valid && c.segment_id == segment_.id ? c.progress_m : 0.0;
    double along = 0.0;
    std::size_t first = segment_.count;
    for (std::uint32_t i = 1; i < segment_.count; ++i) {
      const auto& a = segment_.waypoints[i - 1];
      const auto& b = segment_.waypoints[i];
      along += std::hypot(b.x_m - a.x_m, b.y_m - a.y_m, b.z_m - a.z_m);
      if (along > progress) {
        first = i;
        break;
      }
    }
    std::size_t n = 0;
    for (std::size_t i = first; i < segment_.count && n < check_pts_.size(); ++i) {
      check_pts_[n++] = Eigen::Vector3d(segment_.waypoints[i].x_m, segment_.waypoints[i].y_m, segment_.waypoints[i].z_m);
    }
    const LeggedCheck legged = legged_check(world, options_.steps.legged.max_step_m);
    const Eigen::Vector3d body(robot.position.x(), robot.position.y(),
                               planar() ? robot_node_.z() - robot_node_ground_ + robot.position.z() : robot.position.z());
    if (n > 0 && !evaluate_segment_traversability(world, body, {check_pts_.data(), n},
                                                  options_.steps.connections.robot_blind_zone_m,
                                                  planar() ? &legged : nullptr)
                      .traversable) {
      return ReplanReason::kUnsafe;
    }
  } else if (new_sweep && segment_.count >= 2) {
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
  if (!have_home_ && robot.position.allFinite()) {
    home_ = robot.position;  // PlanReturnToHome's goal: where the mission started
    have_home_ = true;
    mission_start_ = now;
    last_budget_check_ = now;
  }
  note_visit(robot);
  if (have_home_ && !left_home_ && (robot.position - home_).norm() > kLeftHomeDistanceM) left_home_ = true;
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
  // Where the robot's body is for the collision checks of a pathway: the
  // sub-graph's node 0 (legged: above the ground under it).
  robot_node_ = graph_.node_count() > 0 ? graph_.position(0) : robot.position;
  robot_node_ground_ = robot.position.z();
  if (!have_home_node_) {
    home_node_ = robot_node_;  // home as the collision checks see it
    have_home_node_ = true;
  }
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
  view_.global = global_.insert_sub_graph(
      graph_, space, [&world](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return world.segment_free(a, b); },
      [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return edge_uncut(world, a, b); });
  counters_.global_collision_checks += view_.global.collision_checks + view_.global.merged_checks;
  counters_.global_merged_rejected += view_.global.merged_rejected;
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

  // RegisterGlobalFrontiers on G_G: this iteration's frontier nodes with
  // gain become (or refresh) global frontier candidates.
  register_candidates();

  // ComputeCandidatePath, SegmentPath, RefinePathSegment.
  t = Clock::now();
  const Candidate cand = choose_candidate(graph_, paths_, {fnodes_.data(), fnode_count_}, robot,
                                          options_.steps.reward);
  view_.candidate = cand;
  if (options_.repositioning.enabled) {
    const bool local = cand.node != graph::kNoNode;
    const char* why = nullptr;
    const bool on_route = state_ == MissionState::kRepositioning || state_ == MissionState::kReplanning ||
                          state_ == MissionState::kReturningHome;
    if (!(on_route && route_home_) && home_due(now, robot, world, why)) {
      // The time budget or the battery: PlanReturnToHome now.
      if (replan_or_stop(now, robot, world, false, why)) follow_route(now, robot, space, world, terrain);
      latency_.candidate.record(since(t));
      latency_.iteration.record(since(t_start));
      return;
    }
    // A pathway is followed to its end, where local exploration resumes;
    // on the way, local exploration resumes only near that end (within the
    // planning space's visibility: the candidate is then in view).
    const bool near_end = on_route && !route_.empty() && state_ == MissionState::kRepositioning &&
                          (route_.goal() - robot.position).norm() <= space.visibility_m();
    if (on_route && !(local && near_end)) {
      follow_route(now, robot, space, world, terrain);
      latency_.candidate.record(since(t));
      latency_.iteration.record(since(t_start));
      return;
    }
    if (on_route) {
      // Local exploration found gain near the pathway's end: it resumes here.
      emit(now, GlobalEventKind::kLocalGain, robot, graph_.position(cand.node), cand.distance_m);
      if (candidates_.retire(route_target_)) ++counters_.candidates_retired;
      route_.clear();
    }
    if (!local) {
      // Local exploration is exhausted: RunGlobalRepositioningPlanner.
      ++counters_.exhausted_iterations;
      have_target_ = false;
      path_count_ = 0;
      if (replan_or_stop(now, robot, world, true, "explored")) follow_route(now, robot, space, world, terrain);
      latency_.candidate.record(since(t));
      latency_.iteration.record(since(t_start));
      return;
    }
  }
  path_count_ = 0;
  if (cand.node == graph::kNoNode) {
    // No reachable frontier node with gain: local exploration is exhausted;
    // the robot holds where it is.
    if (state_ != MissionState::kLocalExhausted || segment_.count == 0) hold_at(robot);
    state_ = MissionState::kLocalExhausted;
    have_target_ = false;
    ++counters_.exhausted_iterations;
  } else {
    state_ = options_.repositioning.enabled ? MissionState::kExploring : MissionState::kRunning;
    target_ = graph_.position(cand.node);
    have_target_ = true;
    path_count_ = path_positions(graph_, paths_, cand.node, path_ids_, path_);
    const double len = segment_length_m(space, options_.steps.segment);
    std::size_t n = segment_path({path_.data(), path_count_}, len, seg_pts_);
    n = refine_end(n, robot, world, terrain);
    if (n >= 1) {
      issue(n);
    } else {
      hold_at(robot);
    }
  }
  latency_.candidate.record(since(t));
  latency_.iteration.record(since(t_start));
}

std::size_t LocalExplorer::refine_end(std::size_t n, const RobotPose& robot, const map::WorldModel& world,
                                      const traversability::TraversabilityGrid* terrain) noexcept {
  // RefinePathSegment: the segment's end to the most traversable cell of
  // the grid around it (legged).
  if (n >= 2 && terrain != nullptr && options_.refine_radius_m > 0.0 &&
      terrain->cells_per_side() == options_.terrain_cells_per_side && body_.type == control::RobotType::kLegged) {
    const Eigen::Vector3d& end = seg_pts_[n - 1];
    const traversability::RefineResult rr = refiner_.refine(*terrain, end.head<2>(), options_.refine_radius_m,
                                                            Eigen::Vector2d(robot.position.head<2>()));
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
  return n;
}

void LocalExplorer::issue(std::size_t n) noexcept {
  // ExecutePathSegment: seg_pts_[0, n) as the controller's segment.
  segment_.id = next_id_++;
  segment_.count = static_cast<std::uint32_t>(n);
  for (std::size_t i = 0; i < n; ++i) {
    segment_.waypoints[i] = {seg_pts_[i].x(), seg_pts_[i].y(), seg_pts_[i].z(), 0.0, false};
  }
  ++counters_.segments_issued;
}

// ---------------------------------------------------------------- The global planner

void LocalExplorer::emit(core::Time now, GlobalEventKind kind, const RobotPose& robot, const Eigen::Vector3d& at,
                         double distance_m, std::uint32_t edges_removed, const char* detail) noexcept {
  GlobalEvent& e = events_[event_count_ % events_.size()];
  e.time = now;
  e.kind = kind;
  e.robot = robot.position;
  e.at = at;
  e.distance_m = distance_m;
  e.edges_removed = edges_removed;
  e.detail = detail;
  ++event_count_;
}

void LocalExplorer::stop(const RobotPose& robot, StopReason why) noexcept {
  state_ = MissionState::kStopped;
  stop_reason_ = why;
  route_.clear();
  hold_at(robot);
}

void LocalExplorer::register_candidates() noexcept {
  const auto ids = global_.last_sub_graph_ids();
  for (std::size_t i = 0; i < fnode_count_; ++i) {
    const graph::NodeId k = fnodes_[i].node;
    if (k == 0 || k >= ids.size() || ids[k] == graph::kNoNode) continue;  // node 0: where the robot stands
    // The volumetric term of equation 2: the heading term depends on where
    // the robot was when the node was seen.
    (void)candidates_.add(ids[k], volumetric_reward(fnodes_[i].gain, options_.steps.reward));
  }
}

bool LocalExplorer::candidate_valid(graph::NodeId c, const RobotPose& robot,
                                    const map::WorldModel& world) const noexcept {
  // A candidate is still worth a pathway when it is not near a visited
  // place and its gain rays still see min_unknown_voxels unknown voxels in
  // the current map (the frontier node rule of ComputeVolumetricGain).
  const Eigen::Vector3d& p = global_.graph().position(c);
  if (visited_count_ > 0 && near_visited(p)) return false;
  // A cluster's candidate: the cluster was found in this plan; its node is
  // only the way there.
  if (candidates_.from_cluster(c)) return true;
  const Eigen::Vector3d d = p - robot.position;
  const double yaw = d.head<2>().norm() > 1e-6 ? std::atan2(d.y(), d.x()) : robot.yaw_rad;
  return world.ray_gain(p, yaw, rays_).unknown >= options_.steps.frontier_nodes.min_unknown_voxels;
}

void LocalExplorer::register_frontier_clusters(const map::WorldModel& world) noexcept {
  // The frontiers of M_G beyond every sub-graph (the far end of a corridor
  // the lidar saw down): each cluster of more than k_nn voxels becomes a
  // candidate on the G_G node nearest to it that the robot reaches
  // (global_paths_), with the volumetric reward of
  // what that node's gain rays see towards it. Reaching that node brings
  // the cluster into the next planning space.
  const graph::Graph& gg = global_.graph();
  // The clusters of the current map replace those of the last plan.
  const auto ids = candidates_.ids();
  for (std::size_t i = ids.size(); i-- > 0;) {
    if (candidates_.from_cluster(ids[i])) (void)candidates_.retire(ids[i]);
  }
  const std::size_t n = world.frontier_clusters(clusters_);
  const FrontierNodeOptions& f = options_.steps.frontier_nodes;
  static constexpr std::array<double, 5> kRadii = {3.0, 10.0, 30.0, 100.0, 1e6};
  for (std::size_t i = 0; i < n; ++i) {
    if (clusters_[i].size <= f.k_nn || clusters_[i].size < options_.repositioning.min_cluster_voxels) continue;
    const Eigen::Vector3d& c = clusters_[i].centroid;
    graph::NodeId best = graph::kNoNode;
    for (const double r : kRadii) {
      double best_d = std::numeric_limits<double>::infinity();
      global_.for_each_node_within(c, r, [&](graph::NodeId k) {
        if (gg.neighbours(k).empty() || !global_paths_.reached(k)) return;
        const double d = (gg.position(k) - c).squaredNorm();
        if (d < best_d || (d == best_d && k < best)) {
          best_d = d;
          best = k;
        }
      });
      if (best != graph::kNoNode) break;
    }
    if (best == graph::kNoNode || candidates_.contains(best)) continue;
    const Eigen::Vector3d& p = gg.position(best);
    if (visited_count_ > 0 && near_visited(p)) continue;
    // Equation 2's volumetric term of what the node sees towards the cluster.
    const Eigen::Vector3d d = c - p;
    const double yaw = d.head<2>().norm() > 1e-6 ? std::atan2(d.y(), d.x()) : 0.0;
    const map::VolumetricGain gain = world.ray_gain(p, yaw, rays_);
    if (candidates_.add(best, volumetric_reward(gain, options_.steps.reward), true)) ++counters_.cluster_candidates;
  }
}

graph::NodeId LocalExplorer::attach(const Eigen::Vector3d& p, const map::WorldModel& world) const noexcept {
  // The nearest global node with edges that the robot sphere reaches from p
  // (occupied voxels block; from one robot radius out).
  const graph::Graph& g = global_.graph();
  graph::NodeId best = graph::kNoNode;
  double best_d = std::numeric_limits<double>::infinity();
  const double skip = world.config().robot_radius_m;
  global_.for_each_node_within(p, options_.repositioning.attach_radius_m, [&](graph::NodeId n) {
    if (g.neighbours(n).empty()) return;
    const double d = (g.position(n) - p).norm();
    if (d < best_d || (d == best_d && n < best)) {
      if (d > skip && !world.segment_clear(p, g.position(n), skip)) return;
      best = n;
      best_d = d;
    }
  });
  return best;
}

bool LocalExplorer::home_due(core::Time now, const RobotPose& robot, const map::WorldModel& world,
                             const char*& why) noexcept {
  const ReturnHomeOptions& h = options_.repositioning.return_home;
  if (h.battery_reserve_pct > 0.0 && std::isfinite(battery_pct_) && battery_pct_ <= h.battery_reserve_pct) {
    why = "battery";
    return true;
  }
  if (h.time_budget_s <= 0.0 || now - last_budget_check_ < h.check_period) return false;
  last_budget_check_ = now;
  const graph::NodeId from = attach(robot_node_, world);
  const graph::NodeId home = attach(home_node_, world);
  double home_m = (home_ - robot.position).norm();
  if (from != graph::kNoNode && home != graph::kNoNode) {
    global_paths_.run(global_.graph(), from);
    if (global_paths_.reached(home)) home_m = global_paths_.distance(home);
  }
  const double elapsed = core::to_seconds(now - mission_start_);
  if (elapsed + home_m / h.speed_mps * h.margin < h.time_budget_s) return false;
  why = "time_budget";
  return true;
}

LocalExplorer::GlobalPlan LocalExplorer::plan_global(core::Time now, const RobotPose& robot,
                                                     const map::WorldModel& world, bool explore,
                                                     const char* why) noexcept {
  const auto t0 = Clock::now();
  ++counters_.global_plans;
  route_.clear();
  const graph::Graph& gg = global_.graph();
  const graph::NodeId from = attach(robot_node_, world);
  if (from == graph::kNoNode) {
    // G_G has no node with edges near the robot yet (the first iterations):
    // nothing to plan from here; the caller holds and tries again.
    ++counters_.attach_failed;
    latency_.global_plan.record(since(t0));
    return GlobalPlan::kNoAttach;
  }
  // DijkstraPathsToFrontierNodes on G_G (to every candidate and to home).
  global_paths_.run(gg, from);
  graph::NodeId target = explore ? best_candidate(robot, world) : graph::kNoNode;
  bool home = false;
  if (target == graph::kNoNode) {
    // PlanReturnToHome.
    home = true;
    const Eigen::Vector3d d = home_ - robot.position;
    if ((planar() ? d.head<2>().norm() : d.norm()) <= options_.repositioning.home_tolerance_m && !left_home_) {
      // Nothing to explore yet and still at home: not a mission's end.
      latency_.global_plan.record(since(t0));
      return GlobalPlan::kAtHomeNotStarted;
    }
    target = attach(home_node_, world);
    if (target == graph::kNoNode || !global_paths_.reached(target)) {
      // No route home on G_G: explore what is left (it may be the way
      // home: a passage G_G does not hold yet) before giving up.
      target = explore ? graph::kNoNode : best_candidate(robot, world);
      home = false;
      if (target == graph::kNoNode) {
        latency_.global_plan.record(since(t0));
        return GlobalPlan::kNoRoute;
      }
      why = "no_route_home";
    }
  }
  const std::size_t m = global_paths_.path_to(target, gpath_ids_);
  std::size_t n = 0;
  gpath_[n++] = robot_node_;
  for (std::size_t i = 0; i < m; ++i) gpath_[n++] = gg.position(gpath_ids_[i]);
  // Home itself last (legged: at the height of the nodes above its ground).
  if (home) gpath_[n++] = home_node_;
  route_.set({gpath_.data(), n});
  route_target_ = target;
  route_home_ = home;
  route_best_remaining_ = std::numeric_limits<double>::infinity();
  route_progress_time_ = now;
  const bool replanning = state_ == MissionState::kReplanning;
  state_ = replanning ? MissionState::kReplanning : (home ? MissionState::kReturningHome : MissionState::kRepositioning);
  const double length = global_paths_.distance(target);
  emit(now, home ? GlobalEventKind::kReturnHome : GlobalEventKind::kRepositioning, robot, route_.goal(), length, 0,
       why);
  latency_.global_plan.record(since(t0));
  return GlobalPlan::kPlanned;
}

graph::NodeId LocalExplorer::best_candidate(const RobotPose& robot, const map::WorldModel& world) noexcept {
  // global_paths_ holds Dijkstra from the robot's global node.
  register_frontier_clusters(world);
  // EvaluateGlobalPathways (equation 3), best first; a candidate that turns
  // out seen or visited is retired, and so is one that Dijkstra did not
  // reach in kMaxUnreachedPlans plans in a row (G_G may join it again
  // before that: a passage found).
  const std::size_t k = evaluate_global_pathways(global_paths_, candidates_, options_.repositioning.w_distance, scored_);
  graph::NodeId target = graph::kNoNode;
  for (std::size_t i = 0; i < k && target == graph::kNoNode; ++i) {
    if (candidate_valid(scored_[i].target, robot, world)) {
      target = scored_[i].target;
    } else if (candidates_.retire(scored_[i].target)) {
      ++counters_.candidates_retired;
    }
  }
  const auto ids = candidates_.ids();
  for (std::size_t i = ids.size(); i-- > 0;) {
    if (!global_paths_.reached(ids[i]) && candidates_.note_unreached(ids[i]) >= kMaxUnreachedPlans &&
        candidates_.retire(ids[i])) {
      ++counters_.candidates_retired;
    }
  }
  return target;
}

bool LocalExplorer::replan_or_stop(core::Time now, const RobotPose& robot, const map::WorldModel& world, bool explore,
                                   const char* why) noexcept {
  switch (plan_global(now, robot, world, explore, why)) {
    case GlobalPlan::kPlanned: return true;
    case GlobalPlan::kNoAttach:
    case GlobalPlan::kAtHomeNotStarted:
      // Hold where the robot is and try again with the next sweep.
      state_ = MissionState::kLocalExhausted;
      route_.clear();
      hold_at(robot);
      return false;
    case GlobalPlan::kNoRoute: break;
  }
  emit(now, GlobalEventKind::kHomeUnreachable, robot, home_, 0.0);
  stop(robot, StopReason::kHomeUnreachable);
  return false;
}

void LocalExplorer::follow_route(core::Time now, const RobotPose& robot, const PlanningSpace& space,
                                 const map::WorldModel& world,
                                 const traversability::TraversabilityGrid* terrain) noexcept {
  const auto t0 = Clock::now();
  const RepositioningOptions& o = options_.repositioning;
  // At most a few re-plans in one iteration (each removes edges or retires a
  // candidate, so a pathway is never planned twice through one blockage).
  for (int attempt = 0; attempt < 4; ++attempt) {
    if (route_.empty()) {
      hold_at(robot);
      break;
    }
    const double remaining = route_.advance(robot.position, planar());
    const Eigen::Vector3d to_goal = route_.goal() - robot.position;
    const double goal_d = planar() ? to_goal.head<2>().norm() : to_goal.norm();
    if (goal_d <= (route_home_ ? o.home_tolerance_m : o.goal_tolerance_m)) {
      if (route_home_) {
        emit(now, GlobalEventKind::kHomeReached, robot, route_.goal(), goal_d);
        state_ = MissionState::kComplete;
        route_.clear();
        hold_at(robot);
      } else {
        // The pathway's end: local exploration resumes here (the next
        // iteration); the candidate and those near it are retired.
        emit(now, GlobalEventKind::kArrived, robot, route_.goal(), goal_d);
        if (candidates_.retire(route_target_)) ++counters_.candidates_retired;
        remember_visit(route_.goal());
        state_ = MissionState::kExploring;
        route_.clear();
        hold_at(robot);
      }
      break;
    }
    if (remaining < route_best_remaining_ - 0.5) {
      route_best_remaining_ = remaining;
      route_progress_time_ = now;
    } else if (now - route_progress_time_ >= o.stall_timeout) {
      // No progress: the pathway is given up like a blocked one without
      // removing edges (the map shows nothing in the way).
      emit(now, GlobalEventKind::kStalled, robot, route_.goal(), remaining);
      if (!route_home_) give_up_target();
      const bool home = route_home_;
      enter_replanning(robot);
      if (!replan_or_stop(now, robot, world, !home, "stalled")) break;
      continue;
    }
    // SegmentPath along the pathway, EvaluateSegmentTraversability.
    const double len = segment_length_m(space, options_.steps.segment);
    std::size_t n = route_.segment(robot_node_, len, seg_pts_);
    const LeggedCheck legged = legged_check(world, options_.steps.legged.max_step_m);
    SegmentCheck check = evaluate_segment_traversability(
        world, robot_node_, {seg_pts_.data() + 1, n > 0 ? n - 1 : 0},
        options_.steps.connections.robot_blind_zone_m, planar() ? &legged : nullptr);
    Eigen::Vector3d end = n > 0 ? seg_pts_[n - 1] : robot_node_;
    double checked_m = len;
    const double horizon = space.visibility_m();
    if (check.traversable && horizon > len) {
      // Farther along the pathway, as far as the point cloud sees: an
      // obstacle now mapped across it (a door that closed, a rockfall) is
      // found before the segment reaches it. There the pathway's centre
      // line is ray cast for occupied voxels only (WorldModel::cast_ray):
      // unknown space ahead is not yet a change, and a wall that the sphere
      // of a merged G_G edge grazes is not across the way.
      const std::size_t n_far = route_.segment(robot_node_, horizon, check_pts_);
      for (std::size_t i = 1; i < n_far; ++i) {
        const Eigen::Vector3d d = check_pts_[i] - check_pts_[i - 1];
        const double l = d.norm();
        if (l < 1e-9) continue;
        const map::RayHit hit = world.cast_ray(check_pts_[i - 1], d / l, l, false);
        if (hit.kind != map::RayHit::Kind::kOccupied) continue;
        check.traversable = false;
        check.blocked_at = hit.voxel_center;
        check.distance_m = (hit.voxel_center - robot_node_).norm();
        end = check_pts_[n_far - 1];
        checked_m = horizon;
        break;
      }
    }
    if (!check.traversable) {
      ++counters_.segments_blocked;
      emit(now, GlobalEventKind::kBlocked, robot, check.blocked_at, check.distance_m);
      // OrientedSamplingSpace, SampleNodes, FindAlternativeSegment, towards
      // the end of what was checked.
      const PlanningSpace oss = oriented_sampling_space(robot.position, end, space, o);
      // In a graph of its own: this iteration's sub-graph, its paths and
      // frontier nodes stay what sub_graph() and the pictures show.
      (void)oss_builder_.sample_nodes(oss, world, body_, rng_, oss_graph_);
      (void)oss_builder_.form_connections(oss_graph_, world, body_);
      oss_paths_.run(oss_graph_, 0);
      const graph::NodeId alt = find_alternative_segment(oss_graph_, oss_paths_, end, o.alternative_tolerance_m);
      if (alt != graph::kNoNode) {
        ++counters_.alternatives_found;
        const std::size_t m = path_positions(oss_graph_, oss_paths_, alt, gpath_ids_, gpath_);
        emit(now, GlobalEventKind::kAlternative, robot, oss_graph_.position(alt), oss_paths_.distance(alt));
        const std::size_t rejoin = route_.index_at(robot_node_, checked_m);
        if (m >= 2 && route_.splice({gpath_.data(), m}, rejoin)) {
          enter_replanning(robot);
          n = route_.segment(robot_node_, len, seg_pts_);
          n = refine_end(n, robot, world, terrain);
          issue(n);
          break;
        }
      }
      // RemovePathWay + UpdateGraph: every G_G edge through the blocked
      // zone that the robot sphere can no longer sweep for occupied voxels
      // in the current map leaves G_G (the pathway's blocked edge, and the
      // others the change cuts, so that no other pathway runs into it). A
      // legged robot's edge stays when it clears at the height G_G's nodes
      // were built at or at the body height of legged_check, above what
      // the legs step over: an edge beside a table passed the first when
      // it was made, and a floor voxel mapped one step high fails only the
      // first. Unknown space does not remove an edge: it is no change of
      // the scene. Should none fail (the blockage lies on the leg from the
      // robot to the pathway), the edges at the blocked point go. Then
      // EvaluateGlobalPathways and RePlan on the updated graph.
      const auto edge_ok = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return edge_uncut(world, a, b); };
      const Eigen::Vector3d zone = Eigen::Vector3d::Constant(o.blocked_zone_m);
      std::size_t written = 0;
      std::size_t removed = global_.remove_failing_edges_in_box(check.blocked_at - zone, check.blocked_at + zone,
                                                                edge_ok, removed_scratch_, written);
      keep_removed(written);
      if (removed == 0) {
        const Eigen::Vector3d at = Eigen::Vector3d::Constant(world.config().robot_radius_m);
        removed = global_.remove_edges_in_box(check.blocked_at - at, check.blocked_at + at, removed_scratch_, written);
        keep_removed(written);
      }
      if (!route_home_) give_up_target();
      ++counters_.pathways_removed;
      counters_.global_edges_removed += removed;
      emit(now, GlobalEventKind::kPathwayRemoved, robot, check.blocked_at, check.distance_m,
           static_cast<std::uint32_t>(removed));
      const bool home = route_home_;
      enter_replanning(robot);
      if (!replan_or_stop(now, robot, world, !home, "replanned")) break;
      emit(now, GlobalEventKind::kReplanned, robot, route_.goal(), global_paths_.distance(route_target_));
      continue;
    }
    // Back from a detour or a re-plan once the robot has moved on from where
    // it re-planned.
    if (state_ == MissionState::kReplanning && (robot.position - replan_at_).norm() >= kReplanningDistanceM) {
      state_ = route_home_ ? MissionState::kReturningHome : MissionState::kRepositioning;
    }
    n = refine_end(n, robot, world, terrain);
    if (n >= 1) {
      issue(n);
    } else {
      hold_at(robot);
    }
    break;
  }
  latency_.segment_check.record(since(t0));
}

bool LocalExplorer::edge_uncut(const map::WorldModel& world, const Eigen::Vector3d& a,
                               const Eigen::Vector3d& b) const noexcept {
  if (world.segment_clear(a, b)) return true;
  if (!planar()) return false;
  const double lift = legged_check(world, options_.steps.legged.max_step_m).clearance_m -
                      SubGraphBuilder::legged_clearance_m(world);
  const Eigen::Vector3d up(0.0, 0.0, lift);
  return lift > 0.0 && world.segment_clear(a + up, b + up);
}

}  // namespace stage::explore
