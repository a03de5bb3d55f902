// SampleNodes, FormConnections, BuildSubGraph (docs/local_exploration.md).
#include "stage/explore/sub_graph.hpp"

#include <algorithm>
#include <cmath>

namespace stage::explore {

namespace {

// Uniform in [0, 1) from the top 53 bits of one raw draw (portable, unlike
// std::uniform_real_distribution).
double uniform01(std::mt19937_64& rng) noexcept {
  return static_cast<double>(rng() >> 11U) * (1.0 / 9007199254740992.0);
}

}  // namespace

SubGraphBuilder::SubGraphBuilder(const LocalExploreOptions& options, std::uint32_t max_nodes)
    : options_(options), max_nodes_(max_nodes), hash_(max_nodes, 4096) {
  validate(options_);
  positions_.resize(max_nodes);
  candidates_.reserve(max_nodes);
}

double SubGraphBuilder::legged_clearance_m(const map::WorldModel& world) noexcept {
  return world.config().robot_radius_m + world.config().resolution_m;
}

SampleStats SubGraphBuilder::sample_nodes(const PlanningSpace& space, const map::WorldModel& world, const RobotBody& body,
                                          std::mt19937_64& rng, graph::Graph& out) noexcept {
  SampleStats st;
  out.clear();
  const bool legged = body.type == control::RobotType::kLegged;
  const double res = world.config().resolution_m;
  const double clearance = legged_clearance_m(world);
  const double min_d = options_.sampling.min_node_distance_m;
  hash_.clear(std::max(min_d, res));
  std::uint32_t count = 0;
  const auto keep = [&](const Eigen::Vector3d& p) {
    // Beyond the builder's own storage the node is not added (counted like a full graph).
    const graph::NodeId id = out.node_count() < max_nodes_ ? out.add_node(p) : graph::kNoNode;
    if (id == graph::kNoNode) {
      ++st.dropped_full;
      return;
    }
    positions_[id] = p;
    hash_.insert(id, p);
    count = id + 1;
    ++st.nodes;
  };

  // Node 0: the robot. Legged: a legged base's position is its ground
  // contact (docs/firmware_protocol.md); the node sits `clearance` above the
  // ground under it, the mapped one when the lidar has seen it, else the
  // contact point (the floor under the robot is often in its blind zone).
  double ground0 = space.origin.z();
  Eigen::Vector3d node0 = space.origin;
  if (legged) {
    if (const auto g = world.ground_height(space.origin + Eigen::Vector3d(0.0, 0.0, res))) ground0 = *g;
    node0.z() = ground0 + clearance;
  }
  keep(node0);

  const double max_elev = options_.legged.max_elevation_change_m;
  const double top = std::max(body.height_m - world.config().robot_radius_m, clearance);
  for (std::uint32_t i = 0; i < options_.sampling.max_samples; ++i) {
    ++st.draws;
    const double ux = uniform01(rng);
    const double uy = uniform01(rng);
    const double uz = uniform01(rng);
    const Eigen::Vector3d local(space.min_local.x() + ux * (space.max_local.x() - space.min_local.x()),
                                space.min_local.y() + uy * (space.max_local.y() - space.min_local.y()),
                                space.min_local.z() + uz * (space.max_local.z() - space.min_local.z()));
    Eigen::Vector3d p = space.to_world(local);
    if (legged) {
      // Dropped onto the ground below the highest allowed ground.
      const auto g = world.ground_height({p.x(), p.y(), ground0 + max_elev + res});
      if (!g || std::abs(*g - ground0) > max_elev) {
        ++st.rejected_ground;
        continue;
      }
      p.z() = *g + clearance;
    }
    bool close = false;
    if (min_d > 0.0 && count > 0) {
      hash_.for_each_within(p, min_d, positions_, [&](graph::NodeId) { close = true; });
    }
    if (close) {
      ++st.rejected_close;
      continue;
    }
    const Eigen::Vector3d body_top = legged ? Eigen::Vector3d(p.x(), p.y(), p.z() - clearance + top) : p;
    if (!world.segment_free(p, body_top)) {
      ++st.rejected_blocked;
      continue;
    }
    keep(p);
  }
  return st;
}

bool SubGraphBuilder::ground_steps_ok(const map::WorldModel& world, const Eigen::Vector3d& a,
                                      const Eigen::Vector3d& b, double blind_m) const noexcept {
  const double res = world.config().resolution_m;
  const double clearance = legged_clearance_m(world);
  const double horizontal = std::hypot(b.x() - a.x(), b.y() - a.y());
  const auto steps = static_cast<int>(std::ceil(horizontal / res));
  double previous = a.z() - clearance;
  for (int i = 1; i <= steps; ++i) {
    const double t = static_cast<double>(i) / steps;
    const Eigen::Vector3d p = a + t * (b - a);
    const auto g = world.ground_height(p);
    // In the lidar's blind zone around the robot the ground may not be
    // mapped yet (the robot stands on it; the depth camera's grid covers
    // it for RefinePathSegment): unknown ground passes there, a mapped one
    // must still be within a step.
    if (!g && t * horizontal <= blind_m) continue;
    if (!g || std::abs(*g - previous) > options_.legged.max_step_m) return false;
    previous = *g;
  }
  return std::abs((b.z() - clearance) - previous) <= options_.legged.max_step_m;
}

ConnectStats SubGraphBuilder::form_connections(graph::Graph& g, const map::WorldModel& world,
                                               const RobotBody& body) noexcept {
  ConnectStats st;
  const std::uint32_t n = std::min(g.node_count(), max_nodes_);
  const double max_len = options_.connections.max_edge_length_m;
  const bool legged = body.type == control::RobotType::kLegged;
  hash_.clear(max_len);
  for (graph::NodeId i = 0; i < n; ++i) {
    positions_[i] = g.position(i);
    hash_.insert(i, positions_[i]);
  }
  for (graph::NodeId i = 0; i < n; ++i) {
    candidates_.clear();
    // The robot's node reaches past its blind zone: nodes fit only where the
    // lidar has seen the whole body sphere (docs/local_exploration.md).
    const double reach = i == 0 ? max_len + options_.connections.robot_blind_zone_m : max_len;
    hash_.for_each_within(positions_[i], reach, positions_, [&](graph::NodeId j) {
      if (j > i && j < n) candidates_.push_back({(positions_[j] - positions_[i]).norm(), j});
    });
    const std::size_t k = std::min<std::size_t>(candidates_.size(), options_.connections.max_neighbours);
    std::partial_sort(candidates_.begin(), candidates_.begin() + static_cast<std::ptrdiff_t>(k), candidates_.end(),
                      [](const Candidate& x, const Candidate& y) {
                        return x.distance < y.distance || (x.distance == y.distance && x.id < y.id);
                      });
    for (std::size_t c = 0; c < k; ++c) {
      const graph::NodeId j = candidates_[c].id;
      ++st.tried;
      if (legged && !ground_steps_ok(world, positions_[i], positions_[j],
                                     i == 0 ? options_.connections.robot_blind_zone_m : 0.0)) {
        ++st.rejected_step;
        continue;
      }
      // The robot stands in its own body volume, and around it the lidar's
      // blind zone is unknown by geometry (above and below its vertical
      // field of view): over the first robot_blind_zone_m an edge from node
      // 0 needs its centre line known free and no occupied voxel within the
      // robot radius (unknown ones pass: segment_clear) from one radius out
      // (where the robot stands it already is); beyond, the full check.
      Eigen::Vector3d from = positions_[i];
      if (i == 0) {
        const double blind = std::min(options_.connections.robot_blind_zone_m, candidates_[c].distance);
        const Eigen::Vector3d cut = from + (positions_[j] - from).normalized() * blind;
        if (!world.line_free(from, cut) || !world.segment_clear(from, cut, world.config().robot_radius_m)) {
          ++st.rejected_collision;
          continue;
        }
        from = cut;
      }
      if (!world.segment_free(from, positions_[j])) {
        ++st.rejected_collision;
        continue;
      }
      if (!g.add_edge(i, j, static_cast<float>(candidates_[c].distance))) {
        ++st.dropped_full;
        continue;
      }
      ++st.edges;
    }
  }
  return st;
}

std::pair<SampleStats, ConnectStats> SubGraphBuilder::build(const PlanningSpace& space, const map::WorldModel& world,
                                                            const RobotBody& body, std::mt19937_64& rng,
                                                            graph::Graph& out) noexcept {
  const SampleStats s = sample_nodes(space, world, body, rng, out);
  const ConnectStats c = form_connections(out, world, body);
  return {s, c};
}

}  // namespace stage::explore
