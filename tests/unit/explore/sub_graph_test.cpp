// Unit tests of SampleNodes, FormConnections and BuildSubGraph
// (docs/local_exploration.md) on world models built in the test from
// synthetic sweeps: legged nodes lie on the floor of a ramp, never on a
// wall or in unknown space; edges never cross a wall, a ledge or unknown
// space; the same seed gives the same graph; a full graph is counted.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/explore/local_explorer.hpp"
#include "stage/explore/local_steps.hpp"
#include "stage/explore/sub_graph.hpp"
#include "test_worlds.hpp"

namespace stage::explore {
namespace {

using map::testing::pose_at;
using map::testing::RayCaster;
using map::testing::SensorModel;

using testing::flat;
using testing::ledge;
using testing::ramp;
using testing::room;
using testing::scan;
using testing::test_map_config;

PlanningSpace box(const Eigen::Vector3d& origin, double back, double front) {
  PlanningSpace s;
  s.origin = origin;
  s.min_local = {-back, -3.0, -1.5};
  s.max_local = {front, 3.0, 2.5};
  return s;
}

constexpr RobotBody kLegged{control::RobotType::kLegged, 0.7};
constexpr RobotBody kAerial{control::RobotType::kAerial, 0.3};

TEST(SampleNodes, LeggedNodesLieOnTheRampFloorNeverOnAWallOrInUnknown) {
  map::WorldModel world(test_map_config());
  scan(world, room(ramp), ramp, {-2.0, 1.0, 3.0, 5.0});
  LocalExploreOptions o;
  SubGraphBuilder builder(o, 1500);
  graph::Graph g(graph::GraphCapacity{1500, 16});
  std::mt19937_64 rng(o.sampling.seed);
  const SampleStats st = builder.sample_nodes(box({0.0, 0.0, 1.0}, 4.0, 7.9), world, kLegged, rng, g);
  ASSERT_GT(st.nodes, 50u);
  EXPECT_EQ(st.nodes, g.node_count());
  const double clearance = SubGraphBuilder::legged_clearance_m(world);
  int on_ramp = 0;
  for (graph::NodeId n = 0; n < g.node_count(); ++n) {
    const Eigen::Vector3d& p = g.position(n);
    // On the floor: the node's ground is the floor under it (to a voxel).
    EXPECT_NEAR(p.z() - clearance, ramp(p.x()), 0.25) << p.transpose();
    // Never in a wall, never in unknown space.
    EXPECT_LT(std::abs(p.y()), 3.0 - 0.3) << p.transpose();
    EXPECT_EQ(world.occupancy(p), map::Occupancy::kFree) << p.transpose();
    EXPECT_TRUE(world.segment_free(p, p)) << p.transpose();
    on_ramp += (p.x() > 2.0 && p.x() < 4.5) ? 1 : 0;
  }
  EXPECT_GT(on_ramp, 5);
  EXPECT_EQ(st.draws, o.sampling.max_samples);
  EXPECT_GT(st.rejected_blocked + st.rejected_ground, 0u);
}

TEST(SampleNodes, NoNodeInTheUnseenHalfAndNodeZeroIsTheRobot) {
  map::WorldModel world(test_map_config());
  // Only the +x half of each sweep: the room behind x ~ -2 stays unknown.
  scan(world, room(flat), flat, {-1.0}, -std::numbers::pi / 2, std::numbers::pi / 2);
  LocalExploreOptions o;
  SubGraphBuilder builder(o, 1500);
  graph::Graph g(graph::GraphCapacity{1500, 16});
  std::mt19937_64 rng(3);
  for (const RobotBody& body : {kLegged, kAerial}) {
    const Eigen::Vector3d robot(-1.0, 0.0, 1.0);
    builder.sample_nodes(box(robot, 3.0, 6.0), world, body, rng, g);
    ASSERT_GT(g.node_count(), 10u);
    EXPECT_NEAR(g.position(0).x(), robot.x(), 1e-12);
    EXPECT_NEAR(g.position(0).y(), robot.y(), 1e-12);
    for (graph::NodeId n = 1; n < g.node_count(); ++n) {
      EXPECT_GT(g.position(n).x(), -1.8) << g.position(n).transpose();
      EXPECT_TRUE(world.segment_free(g.position(n), g.position(n)));
    }
  }
}

TEST(SampleNodes, AerialNodesFillTheFreeVolumeAtTheMinimumDistance) {
  map::WorldModel world(test_map_config());
  scan(world, room(flat), flat, {-2.0, 1.0, 4.0});
  LocalExploreOptions o;
  SubGraphBuilder builder(o, 1500);
  graph::Graph g(graph::GraphCapacity{1500, 16});
  std::mt19937_64 rng(o.sampling.seed);
  builder.sample_nodes(box({0.0, 0.0, 1.5}, 3.0, 6.0), world, kAerial, rng, g);
  ASSERT_GT(g.node_count(), 100u);
  double z_min = 10.0;
  double z_max = -10.0;
  for (graph::NodeId a = 0; a < g.node_count(); ++a) {
    z_min = std::min(z_min, g.position(a).z());
    z_max = std::max(z_max, g.position(a).z());
    EXPECT_TRUE(world.segment_free(g.position(a), g.position(a)));
    for (graph::NodeId b = a + 1; b < g.node_count(); ++b) {
      EXPECT_GE((g.position(a) - g.position(b)).norm(), o.sampling.min_node_distance_m);
    }
  }
  EXPECT_GT(z_max - z_min, 2.0);  // 3D: spread over the height, not on the floor
}

bool crosses(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double x) {
  return (a.x() - x) * (b.x() - x) < 0.0;
}

double ExploreTestBlind() { return LocalExploreOptions{}.connections.robot_blind_zone_m; }

TEST(FormConnections, NoEdgeThroughAWallOrAcrossUnknown) {
  map::WorldModel world(test_map_config());
  // A full wall at x = 2, both sides scanned.
  scan(world, room(flat, 2.0), flat, {-1.0, 0.5, 3.5, 5.5});
  LocalExploreOptions o;
  SubGraphBuilder builder(o, 1500);
  graph::Graph g(graph::GraphCapacity{1500, 16});
  std::mt19937_64 rng(o.sampling.seed);
  for (const RobotBody& body : {kLegged, kAerial}) {
    const auto [s, c] = builder.build(box({0.5, 0.0, 1.0}, 4.0, 7.0), world, body, rng, g);
    ASSERT_GT(c.edges, 100u);
    int left = 0;
    int right = 0;
    for (graph::NodeId n = 0; n < g.node_count(); ++n) {
      (g.position(n).x() < 2.0 ? left : right) += 1;
      for (const graph::Edge& e : g.neighbours(n)) {
        EXPECT_FALSE(crosses(g.position(n), g.position(e.to), 2.0)) << g.position(n).transpose();
        EXPECT_LE(e.cost, o.connections.max_edge_length_m + 1e-6);
        EXPECT_NEAR(e.cost, (g.position(n) - g.position(e.to)).norm(), 1e-5);
      }
    }
    EXPECT_GT(left, 10);
    EXPECT_GT(right, 10);
    EXPECT_GT(c.rejected_collision, 0u);
  }
  // Half-seen room: every edge is free with the robot radius (unknown not traversable).
  map::WorldModel half(test_map_config());
  scan(half, room(flat), flat, {-1.0}, -std::numbers::pi / 2, std::numbers::pi / 2);
  builder.build(box({-1.0, 0.0, 1.0}, 3.0, 6.0), half, kAerial, rng, g);
  ASSERT_GT(g.edge_count(), 10u);
  for (graph::NodeId n = 0; n < g.node_count(); ++n) {
    for (const graph::Edge& e : g.neighbours(n)) {
      // Edges from the robot's node: along the centre line over the blind
      // zone, with the robot radius beyond (FormConnections, docs/local_exploration.md).
      Eigen::Vector3d a = g.position(n);
      const Eigen::Vector3d b = g.position(e.to);
      if (n == 0 || e.to == 0) {
        const Eigen::Vector3d robot = n == 0 ? a : b;
        const Eigen::Vector3d other = n == 0 ? b : a;
        const double blind = std::min(ExploreTestBlind(), (other - robot).norm());
        const Eigen::Vector3d cut = robot + (other - robot).normalized() * blind;
        EXPECT_TRUE(half.line_free(robot, cut));
        EXPECT_TRUE(half.segment_clear(robot, cut));
        EXPECT_TRUE(half.segment_free(cut, other));
      } else {
        EXPECT_TRUE(half.segment_free(a, b));
      }
      EXPECT_GT(std::min(g.position(n).x(), g.position(e.to).x()), -1.8);
    }
  }
}

// Inside the blind zone an edge from the robot's node still keeps the robot
// radius from what the map shows occupied (a low box mapped from farther
// away, beside the robot's way), while unknown voxels there pass
// (docs/local_exploration.md, "FormConnections").
TEST(FormConnections, BlindZoneEdgesKeepTheRadiusFromMappedObstacles) {
  // A 0.35 m high box at x in [1.4, 1.6], y in [0.2, 0.4] on a flat floor.
  const RayCaster base = room(flat);
  const RayCaster with_box = [base](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    for (double t = 0.02; t < 20.0; t += 0.02) {
      const Eigen::Vector3d p = o + t * d;
      if (p.x() >= 1.4 && p.x() <= 1.6 && p.y() >= 0.2 && p.y() <= 0.4 && p.z() <= 0.35) return t;
    }
    return base(o, d);
  };
  map::WorldModel world(test_map_config());
  scan(world, with_box, flat, {-2.0, -1.0});
  ASSERT_EQ(world.occupancy({1.5, 0.3, 0.3}), map::Occupancy::kOccupied);
  LocalExploreOptions o;
  o.connections.robot_blind_zone_m = 3.5;  // the box lies inside it
  o.connections.max_neighbours = 64;       // edges from the robot in every direction
  o.sampling.min_node_distance_m = 0.5;
  SubGraphBuilder builder(o, 1500);
  graph::Graph g(graph::GraphCapacity{1500, 64});
  std::mt19937_64 rng(o.sampling.seed);
  const auto [s, c] = builder.build(box({0.5, 0.0, 0.0}, 3.0, 5.0), world, kLegged, rng, g);
  ASSERT_GT(g.neighbours(0).size(), 2u);
  // Distance in x, y from the segment a-b to the box's footprint.
  const auto to_box = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= 200; ++i) {
      const Eigen::Vector3d p = a + (b - a) * (i / 200.0);
      const double dx = std::max({1.4 - p.x(), 0.0, p.x() - 1.6});
      const double dy = std::max({0.2 - p.y(), 0.0, p.y() - 0.4});
      best = std::min(best, std::hypot(dx, dy));
    }
    return best;
  };
  for (const graph::Edge& e : g.neighbours(0)) {
    // The conservative sphere on 0.2 m voxels keeps at least a voxel less
    // than the 0.3 m radius; a centre-line check alone lets an edge graze it.
    EXPECT_GT(to_box(g.position(0), g.position(e.to)), 0.1) << g.position(e.to).transpose();
  }
  EXPECT_GT(c.rejected_collision, 0u);
}

TEST(FormConnections, LeggedEdgesClimbTheRampButNotALedge) {
  LocalExploreOptions o;
  SubGraphBuilder builder(o, 1500);
  graph::Graph g(graph::GraphCapacity{1500, 16});
  std::mt19937_64 rng(o.sampling.seed);
  map::WorldModel ramp_world(test_map_config());
  scan(ramp_world, room(ramp), ramp, {-2.0, 1.0, 3.0, 5.0});
  builder.build(box({0.0, 0.0, 1.0}, 4.0, 7.9), ramp_world, kLegged, rng, g);
  int climbing = 0;
  for (graph::NodeId n = 0; n < g.node_count(); ++n) {
    for (const graph::Edge& e : g.neighbours(n)) climbing += crosses(g.position(n), g.position(e.to), 3.0) ? 1 : 0;
  }
  EXPECT_GT(climbing, 2);  // the ramp's middle is crossed
  map::WorldModel ledge_world(test_map_config());
  scan(ledge_world, room(ledge), ledge, {-2.0, 0.5, 3.5, 5.5});
  const auto [s, c] = builder.build(box({0.0, 0.0, 1.0}, 4.0, 7.9), ledge_world, kLegged, rng, g);
  int low = 0;
  int high = 0;
  for (graph::NodeId n = 0; n < g.node_count(); ++n) {
    (g.position(n).x() < 2.0 ? low : high) += 1;
    for (const graph::Edge& e : g.neighbours(n)) EXPECT_FALSE(crosses(g.position(n), g.position(e.to), 2.0));
  }
  EXPECT_GT(low, 10);
  EXPECT_GT(high, 10);  // both levels are within the elevation change
  EXPECT_GT(c.rejected_step, 0u);
}

TEST(BuildSubGraph, SameSeedSameGraphAndOverflowIsCounted) {
  map::WorldModel world(test_map_config());
  scan(world, room(flat), flat, {-2.0, 1.0, 4.0});
  LocalExploreOptions o;
  SubGraphBuilder builder(o, 1500);
  const PlanningSpace space = box({0.0, 0.0, 1.0}, 3.0, 6.0);
  const auto run = [&](std::uint64_t seed, graph::Graph& g) {
    std::mt19937_64 rng(seed);
    return builder.build(space, world, kAerial, rng, g);
  };
  graph::Graph a(graph::GraphCapacity{1500, 16});
  graph::Graph b(graph::GraphCapacity{1500, 16});
  run(11, a);
  run(11, b);
  ASSERT_EQ(a.node_count(), b.node_count());
  ASSERT_EQ(a.edge_count(), b.edge_count());
  for (graph::NodeId n = 0; n < a.node_count(); ++n) {
    ASSERT_EQ(a.position(n), b.position(n));
    ASSERT_EQ(a.neighbours(n).size(), b.neighbours(n).size());
    for (std::size_t i = 0; i < a.neighbours(n).size(); ++i) EXPECT_EQ(a.neighbours(n)[i].to, b.neighbours(n)[i].to);
  }
  run(12, b);
  EXPECT_NE(a.position(1), b.position(1));
  // A small graph: nodes and edges beyond the capacity are counted, never stored.
  graph::Graph small(graph::GraphCapacity{20, 2});
  const auto [s, c] = run(11, small);
  EXPECT_EQ(small.node_count(), 20u);
  EXPECT_GT(s.dropped_full, 0u);
  EXPECT_EQ(small.counters().nodes_dropped, s.dropped_full);
  EXPECT_GT(c.dropped_full, 0u);
  for (graph::NodeId n = 0; n < small.node_count(); ++n) EXPECT_LE(small.neighbours(n).size(), 2u);
  // A graph larger than the builder's storage: nodes beyond it are not added (counted).
  SubGraphBuilder tiny(o, 10);
  graph::Graph big(graph::GraphCapacity{100, 8});
  std::mt19937_64 rng(5);
  const SampleStats ts = tiny.sample_nodes(space, world, kAerial, rng, big);
  EXPECT_EQ(ts.nodes, 10u);
  EXPECT_EQ(big.node_count(), 10u);
  EXPECT_GT(ts.dropped_full, 0u);
}

// One local iteration's steps after BuildSubGraph's warm-up allocate nothing
// (the kd-tree build is left out: nanoflann allocates its nodes, see
// stage/graph/point_index.hpp).
// Visited candidates (docs/local_exploration.md): once the robot has reached
// the frontier node it was sent to, frontier nodes near that place are no
// candidates; without a new sweep nothing there changed, so the next
// iteration must choose elsewhere (or find none).
TEST(LocalExplorer, AReachedCandidateIsNotChosenAgain) {
  map::MapConfig mc = test_map_config();
  mc.unknown_traversable = true;  // aerial
  map::WorldModel world(mc);
  // The +x half of the room seen from x = -1: frontiers along the seen edge.
  scan(world, room(flat), flat, {-1.0}, -std::numbers::pi / 2, std::numbers::pi / 2);
  ExploreMissionOptions o;
  LocalExplorer x(o, kAerial);
  control::PathSegment seg{};
  const ControllerView none{};
  core::Time now = core::time_from_ns(1'000'000'000);
  const RobotPose start{{-1.0, 0.0, 1.0}, 0.0};
  ASSERT_TRUE(x.update(now, start, none, world.last_rays(), world, nullptr, seg));
  ASSERT_EQ(x.state(), MissionState::kExploring);
  ASSERT_FALSE(x.chosen_path().empty());
  const Eigen::Vector3d first = x.chosen_path().back();
  EXPECT_EQ(x.counters().visited, 0u);
  // The robot arrives there (no new sweep: nothing is re-planned yet).
  now += core::from_ms(100);
  (void)x.update(now, RobotPose{first, 0.0}, none, {}, world, nullptr, seg);
  EXPECT_EQ(x.counters().visited, 1u);
  // The next iteration, from there, with the same map.
  now += o.replan_period;
  ASSERT_TRUE(x.update(now, RobotPose{first, 0.0}, none, world.last_rays(), world, nullptr, seg));
  EXPECT_GT(x.last_iteration().visited_frontier_nodes, 0u);
  if (x.state() == MissionState::kExploring) {
    ASSERT_FALSE(x.chosen_path().empty());
    EXPECT_GT((x.chosen_path().back() - first).norm(), o.visited_radius_m);
  }
}

TEST(LocalSteps, AnIterationAllocatesNothingAfterConfiguration) {
  map::WorldModel world(test_map_config());
  scan(world, room(flat), flat, {-1.0}, -std::numbers::pi / 2, std::numbers::pi / 2);
  LocalExploreOptions o;
  PlanningSpaceTuner tuner(o.planning_space);
  SubGraphBuilder builder(o, 1500);
  graph::Graph g(graph::GraphCapacity{1500, 16});
  graph::ShortestPaths paths(1500);
  const map::GainRays rays(o.frontier_nodes.gain_rays);
  std::vector<Eigen::Vector3f> frontiers(o.frontier_nodes.max_frontiers);
  graph::PointIndex index(o.frontier_nodes.max_frontiers);
  std::vector<FrontierNode> fnodes(1500);
  std::vector<graph::NodeId> ids(1500);
  std::vector<Eigen::Vector3d> path(1500);
  std::vector<Eigen::Vector3d> segment(64);
  std::vector<Eigen::Vector3f> sweep;
  for (int i = 0; i < 360; ++i) {
    const double a = i * std::numbers::pi / 180.0;
    sweep.emplace_back(Eigen::Vector3d(-1.0 + 2.5 * std::cos(a), 2.5 * std::sin(a), 1.0).cast<float>());
  }
  const RobotPose robot{{-1.0, 0.0, 1.0}, 0.0};
  std::mt19937_64 rng(o.sampling.seed);
  const PlanningSpace space = tuner.tune(robot, sweep);
  const auto [lo, hi] = space.world_bounds();
  const std::size_t nf = std::min(world.frontiers_in_box(lo, hi, frontiers), frontiers.size());
  index.build(std::span<const Eigen::Vector3f>(frontiers.data(), nf));
  builder.build(space, world, kAerial, rng, g);  // warm-up

  core::AllocationGuard guard;
  const PlanningSpace s2 = tuner.tune(robot, sweep);
  const std::size_t nf2 = world.frontiers_in_box(lo, hi, frontiers);
  const auto [ss, cs] = builder.build(s2, world, kAerial, rng, g);
  paths.run(g, 0);
  const FrontierNodeCount fc = mark_frontier_nodes(g, index, world, rays, robot, o.frontier_nodes, o.reward, fnodes);
  const Candidate best = choose_candidate(g, paths, std::span<const FrontierNode>(fnodes.data(), fc.written), robot, o.reward);
  const std::size_t np = best.node == graph::kNoNode ? 0 : path_positions(g, paths, best.node, ids, path);
  const std::size_t ns = segment_path(std::span<const Eigen::Vector3d>(path.data(), np), segment_length_m(s2, o.segment), segment);
  EXPECT_EQ(guard.allocations(), 0u);

  EXPECT_EQ(nf2, nf);
  EXPECT_GT(nf, 0u);
  EXPECT_GT(cs.edges, 0u);
  EXPECT_GT(fc.written, 0u);
  ASSERT_NE(best.node, graph::kNoNode);
  EXPECT_GE(ns, 2u);
  EXPECT_GT(ss.nodes, 1u);
}

}  // namespace
}  // namespace stage::explore
