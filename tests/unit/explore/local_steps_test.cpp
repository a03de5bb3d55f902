// Unit tests of the per-node and per-path steps of local exploration
// (docs/local_exploration.md): equation 2 against hand-computed values (and
// where its literal form overflows), the heading wrap, mark_frontier_nodes
// (k_nn rule, gain, overflow), ComputeCandidatePath (field of view,
// reachability, ties), SegmentPath, and the options' strict reader.
#include <gtest/gtest.h>

#include <array>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/explore/local_options.hpp"
#include "stage/explore/local_steps.hpp"

namespace stage::explore {
namespace {

RewardOptions unit_weights() {
  RewardOptions w;
  w.w_i = w.w_u = w.w_f = w.w_o = w.w_h = 1.0;
  return w;
}

TEST(LocalReward, MatchesEquationTwoByHand) {
  const RewardOptions w = unit_weights();
  const map::VolumetricGain g{2, 1, 1};  // v_u, v_f, v_o
  const RobotPose robot{{0.0, 0.0, 0.0}, 0.0};
  // log((e^2 + e^1) / e^1) - |atan2(1, 1) - 0|
  const double expected = std::log((std::exp(2.0) + std::exp(1.0)) / std::exp(1.0)) - std::numbers::pi / 4;
  EXPECT_NEAR(local_reward(g, {1.0, 1.0, 0.0}, robot, w), expected, 1e-12);
  // Weights scale their terms: W_i = 2, W_h = 0.5, W_u = 0.5.
  RewardOptions w2 = w;
  w2.w_i = 2.0;
  w2.w_h = 0.5;
  w2.w_u = 0.5;
  const double expected2 = 2.0 * std::log((std::exp(1.0) + std::exp(1.0)) / std::exp(1.0)) - 0.5 * std::numbers::pi / 2;
  EXPECT_NEAR(local_reward(g, {0.0, 3.0, 0.0}, robot, w2), expected2, 1e-12);
}

TEST(LocalReward, HugeCountsStayFiniteWhereTheLiteralFormOverflows) {
  const RewardOptions w = unit_weights();
  const map::VolumetricGain g{1'000'000, 10, 3};
  const double literal = std::log((std::exp(1e6) + std::exp(10.0)) / std::exp(3.0));
  EXPECT_FALSE(std::isfinite(literal));  // inf / inf = NaN
  EXPECT_DOUBLE_EQ(volumetric_reward(g, w), 1e6 - 3.0);
  // Equal huge terms: log(2 e^a) = a + log 2.
  const map::VolumetricGain same{2'000'000, 2'000'000, 0};
  EXPECT_DOUBLE_EQ(volumetric_reward(same, w), 2e6 + std::log(2.0));
  // Huge occupied counts: a large negative, still finite.
  const map::VolumetricGain walls{0, 0, 4'000'000};
  EXPECT_DOUBLE_EQ(volumetric_reward(walls, w), std::log(2.0) - 4e6);
  EXPECT_TRUE(std::isfinite(local_reward(g, {1.0, 0.0, 0.0}, RobotPose{}, w)));
}

TEST(LocalReward, HeadingDeviationWrapsAroundPi) {
  constexpr double kDeg = std::numbers::pi / 180.0;
  const RobotPose robot{{1.0, 1.0, 0.0}, 170.0 * kDeg};
  // Bearing -170 deg: 20 deg from a heading of 170 deg, not 340.
  const Eigen::Vector3d node(1.0 + std::cos(-170.0 * kDeg), 1.0 + std::sin(-170.0 * kDeg), 0.0);
  EXPECT_NEAR(heading_deviation_rad(node, robot), 20.0 * kDeg, 1e-12);
  EXPECT_NEAR(heading_deviation_rad({1.0, 3.0, 0.0}, RobotPose{{1.0, 1.0, 0.0}, -std::numbers::pi / 2}), std::numbers::pi,
              1e-12);
  EXPECT_DOUBLE_EQ(heading_deviation_rad({1.0, 1.0, 5.0}, RobotPose{{1.0, 1.0, 0.0}, 0.0}), 0.0);
}

map::MapConfig void_config() {
  map::MapConfig c;
  c.window_x_m = 8.0;
  c.window_y_m = 8.0;
  c.window_z_m = 4.0;
  c.max_frontiers = 1u << 12;
  c.max_outside_keys = 1u << 12;
  return c;
}

TEST(MarkFrontierNodes, KnnRuleSelectsNodesAndComputesTheirGain) {
  graph::Graph g(graph::GraphCapacity{8, 4});
  g.add_node({0.0, 0.0, 1.0});  // robot
  g.add_node({2.0, 0.0, 1.0});  // 8 frontiers around it
  g.add_node({0.0, 2.0, 1.0});  // 3 frontiers around it
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 8; ++i) pts.emplace_back(2.0f + 0.1f * static_cast<float>(i % 3), 0.1f * static_cast<float>(i / 3), 1.0f);
  for (int i = 0; i < 3; ++i) pts.emplace_back(0.1f * static_cast<float>(i), 2.0f, 1.0f);
  graph::PointIndex index(64);
  index.build(pts);
  const map::WorldModel world(void_config());  // everything unknown
  const map::GainRays rays{map::GainRayOptions{}};
  FrontierNodeOptions o;
  o.k_nn = 5;
  o.radius_m = 1.0;
  const RobotPose robot{{0.0, 0.0, 1.0}, 0.0};
  std::vector<FrontierNode> out(4);
  const FrontierNodeCount c = mark_frontier_nodes(g, index, world, rays, robot, o, unit_weights(), out);
  ASSERT_EQ(c.found, 1u);
  ASSERT_EQ(c.written, 1u);
  EXPECT_EQ(out[0].node, 1u);
  EXPECT_EQ(out[0].frontiers, 8u);
  EXPECT_GT(out[0].gain.unknown, 0u);
  EXPECT_EQ(out[0].gain.free + out[0].gain.occupied, 0u);
  EXPECT_DOUBLE_EQ(out[0].reward, local_reward(out[0].gain, g.position(1), robot, unit_weights()));
  // "More than k_nn": with k_nn = 3 node 2 (exactly 3) still does not qualify, with 2 it does.
  o.k_nn = 3;
  EXPECT_EQ(mark_frontier_nodes(g, index, world, rays, robot, o, unit_weights(), out).found, 1u);
  o.k_nn = 2;
  EXPECT_EQ(mark_frontier_nodes(g, index, world, rays, robot, o, unit_weights(), out).found, 2u);
  // A full output: counted, not written.
  const FrontierNodeCount full = mark_frontier_nodes(g, index, world, rays, robot, o, unit_weights(), std::span<FrontierNode>(out.data(), 1));
  EXPECT_EQ(full.found, 2u);
  EXPECT_EQ(full.written, 1u);
  EXPECT_EQ(full.dropped, 1u);
}

// The gain budget and the reachability filter (docs/local_exploration.md,
// "Gain budget"): nodes the paths do not reach get no gain; of the rest, the
// max_gain_nodes with the most frontier voxels (ties: lower id), in id order.
TEST(MarkFrontierNodes, GainBudgetKeepsNodesWithMostFrontiersAndSkipsUnreachable) {
  graph::Graph g(graph::GraphCapacity{8, 4});
  g.add_node({0.0, 0.0, 1.0});  // 0: robot, no frontier near
  // Nodes 1..4 along +x, 3 m apart, with 9, 7, 8, 7 frontier voxels around
  // them; node 5 has 12 but is not connected to the robot.
  const std::array<int, 5> counts{9, 7, 8, 7, 12};
  std::vector<Eigen::Vector3f> pts;
  for (int n = 0; n < 5; ++n) {
    const float x = n < 4 ? 3.0f * static_cast<float>(n + 1) : 0.0f;
    const float y = n < 4 ? 0.0f : 6.0f;
    g.add_node({x, y, 1.0});
    for (int i = 0; i < counts[static_cast<std::size_t>(n)]; ++i) {
      pts.emplace_back(x + 0.05f * static_cast<float>(i % 4), y + 0.05f * static_cast<float>(i / 4), 1.0f);
    }
  }
  g.add_edge(0, 1, 3.0F);
  g.add_edge(1, 2, 3.0F);
  g.add_edge(2, 3, 3.0F);
  g.add_edge(3, 4, 3.0F);
  graph::ShortestPaths paths(8);
  paths.run(g, 0);
  graph::PointIndex index(64);
  index.build(pts);
  const map::WorldModel world(void_config());
  const map::GainRays rays{map::GainRayOptions{}};
  FrontierNodeOptions o;
  o.k_nn = 5;
  o.radius_m = 1.0;
  o.max_gain_nodes = 2;
  const RobotPose robot{{0.0, 0.0, 1.0}, 0.0};
  std::vector<FrontierNode> out(8);
  const FrontierNodeCount c = mark_frontier_nodes(g, index, world, rays, robot, o, unit_weights(), out, &paths);
  EXPECT_EQ(c.found, 5u);
  EXPECT_EQ(c.unreachable, 1u);  // node 5
  EXPECT_EQ(c.over_budget, 2u);  // nodes 2 and 4 (7 each)
  ASSERT_EQ(c.written, 2u);
  EXPECT_EQ(out[0].node, 1u);  // 9 frontiers
  EXPECT_EQ(out[1].node, 3u);  // 8 frontiers
  for (std::size_t i = 0; i < c.written; ++i) {
    EXPECT_GT(out[i].gain.unknown, 0u);
    EXPECT_DOUBLE_EQ(out[i].reward, local_reward(out[i].gain, g.position(out[i].node), robot, unit_weights()));
  }
  // A tie at the budget's edge goes to the lower id: budget 3 takes node 2, not 4.
  o.max_gain_nodes = 3;
  const FrontierNodeCount t = mark_frontier_nodes(g, index, world, rays, robot, o, unit_weights(), out, &paths);
  ASSERT_EQ(t.written, 3u);
  EXPECT_EQ(out[0].node, 1u);
  EXPECT_EQ(out[1].node, 2u);
  EXPECT_EQ(out[2].node, 3u);
  // Without paths every qualifying node is a candidate for the budget.
  o.max_gain_nodes = 20000;
  const FrontierNodeCount all = mark_frontier_nodes(g, index, world, rays, robot, o, unit_weights(), out);
  EXPECT_EQ(all.written, 5u);
  EXPECT_EQ(all.unreachable, 0u);
  EXPECT_EQ(all.over_budget, 0u);
  EXPECT_EQ(all.no_gain, 0u);
  // Gain means unknown voxels in sight: with a threshold above what the rays
  // can count, no node has gain.
  o.min_unknown_voxels = 1000000;
  const FrontierNodeCount none = mark_frontier_nodes(g, index, world, rays, robot, o, unit_weights(), out);
  EXPECT_EQ(none.written, 0u);
  EXPECT_EQ(none.no_gain, 5u);
}

// A line 0 - 1 - 2 - 3 along +x, node 4 along +y from 0, node 5 unconnected.
struct LineGraph {
  graph::Graph g{graph::GraphCapacity{8, 4}};
  graph::ShortestPaths paths{8};
  LineGraph() {
    for (double x : {0.0, 1.0, 2.0, 3.0}) g.add_node({x, 0.0, 0.0});
    g.add_node({0.0, 1.0, 0.0});
    g.add_node({5.0, 5.0, 0.0});
    g.add_edge(0, 1, 1.0F);
    g.add_edge(1, 2, 1.0F);
    g.add_edge(2, 3, 1.0F);
    g.add_edge(0, 4, 1.0F);
    paths.run(g, 0);
  }
};

FrontierNode fnode(graph::NodeId n, double reward) {
  FrontierNode f;
  f.node = n;
  f.reward = reward;
  return f;
}

TEST(ChooseCandidate, BestRewardInViewAmongReachableNodes) {
  LineGraph lg;
  const RobotPose robot{{0.0, 0.0, 0.0}, 0.0};
  RewardOptions o;
  // Node 4 (off to the side, 90 deg) has the best reward but is out of the 40 deg view; 5 is unreachable; 0 is the source.
  const std::vector<FrontierNode> f{fnode(0, 100.0), fnode(2, 3.0), fnode(3, 5.0), fnode(4, 9.0), fnode(5, 50.0)};
  const Candidate c = choose_candidate(lg.g, lg.paths, f, robot, o);
  EXPECT_EQ(c.node, 3u);
  EXPECT_TRUE(c.in_fov);
  EXPECT_DOUBLE_EQ(c.distance_m, 3.0);
  EXPECT_EQ(c.reachable, 3u);
  EXPECT_EQ(c.in_view, 2u);
  // Facing +y, nothing is in view: fallback takes the best reachable (node 4)...
  const RobotPose facing_back{{0.0, 0.0, 0.0}, std::numbers::pi};
  const Candidate any = choose_candidate(lg.g, lg.paths, f, facing_back, o);
  EXPECT_EQ(any.node, 4u);
  EXPECT_FALSE(any.in_fov);
  // ... without fallback, nothing.
  o.fov_fallback = false;
  EXPECT_EQ(choose_candidate(lg.g, lg.paths, f, facing_back, o).node, graph::kNoNode);
}

TEST(ChooseCandidate, TiesGoToTheShorterPathThenTheLowerId) {
  LineGraph lg;
  const RobotPose robot{{0.0, 0.0, 0.0}, 0.0};
  const RewardOptions o;
  EXPECT_EQ(choose_candidate(lg.g, lg.paths, std::vector<FrontierNode>{fnode(3, 2.0), fnode(1, 2.0), fnode(2, 2.0)}, robot, o).node, 1u);
  // Same reward, same distance: nodes 1 and 4 are both 1 m away; 4 is out of view, so widen the view.
  RewardOptions wide = o;
  wide.fov_deg = 360.0;
  EXPECT_EQ(choose_candidate(lg.g, lg.paths, std::vector<FrontierNode>{fnode(4, 2.0), fnode(1, 2.0)}, robot, wide).node, 1u);
  EXPECT_EQ(choose_candidate(lg.g, lg.paths, std::vector<FrontierNode>{}, robot, o).node, graph::kNoNode);
}

TEST(SegmentPath, CutsThePathAtTheLengthAndScalesWithVisibility) {
  const std::vector<Eigen::Vector3d> path{{0.0, 0.0, 0.0}, {1.0, 0.0, 0.0}, {1.0, 2.0, 0.0}};
  std::vector<Eigen::Vector3d> out(8);
  ASSERT_EQ(segment_path(path, 2.0, out), 3u);
  EXPECT_TRUE(out[2].isApprox(Eigen::Vector3d(1.0, 1.0, 0.0)));
  ASSERT_EQ(segment_path(path, 10.0, out), 3u);  // shorter path: whole
  EXPECT_TRUE(out[2].isApprox(path[2]));
  ASSERT_EQ(segment_path(path, 1.0, out), 2u);  // cut exactly at a vertex
  EXPECT_TRUE(out[1].isApprox(path[1]));
  EXPECT_EQ(segment_path(path, 3.0, std::span<Eigen::Vector3d>(out.data(), 2)), 2u);
  EXPECT_EQ(segment_path({}, 3.0, out), 0u);
  // Length from visibility: 0.5 x mean extent, clamped.
  PlanningSpace narrow;
  narrow.min_local = {-6.0, -1.0, -1.0};
  narrow.max_local = {6.0, 1.0, 1.0};
  const SegmentOptions so;
  EXPECT_DOUBLE_EQ(segment_length_m(narrow, so), 0.5 * 0.25 * (12.0 + 2.0));
  PlanningSpace tiny;
  tiny.min_local = {-0.5, -0.5, -1.0};
  tiny.max_local = {0.5, 0.5, 1.0};
  EXPECT_DOUBLE_EQ(segment_length_m(tiny, so), so.min_length_m);
}

TEST(SegmentPath, ChosenCandidatePathComesOutAsPositions) {
  LineGraph lg;
  std::vector<graph::NodeId> ids(8);
  std::vector<Eigen::Vector3d> pos(8);
  ASSERT_EQ(path_positions(lg.g, lg.paths, 3, ids, pos), 4u);
  EXPECT_TRUE(pos[0].isApprox(Eigen::Vector3d::Zero()));
  EXPECT_TRUE(pos[3].isApprox(Eigen::Vector3d(3.0, 0.0, 0.0)));
  EXPECT_EQ(path_positions(lg.g, lg.paths, 5, ids, pos), 0u);  // unreached
  EXPECT_EQ(path_positions(lg.g, lg.paths, 3, ids, std::span<Eigen::Vector3d>(pos.data(), 2)), 0u);
}

TEST(LocalExploreOptions, StrictReaderTakesKeysAndReportsRangesAndUnknownKeys) {
  LocalExploreOptions o;
  core::config::load_string(
      "planning_space: {max_extent_m: 8.0}\n"
      "sampling: {max_samples: 500, min_node_distance_m: 0.4, seed: 7}\n"
      "frontier_nodes: {k_nn: 3, gain_rays: {range_m: 4.0, azimuth_rays: 12}}\n"
      "reward: {fov_deg: 60.0, fov_fallback: false}\n",
      "explore.yaml", [&](core::config::Node& n) { read_config(n, o); });
  EXPECT_DOUBLE_EQ(o.planning_space.max_extent_m, 8.0);
  EXPECT_EQ(o.sampling.max_samples, 500u);
  EXPECT_EQ(o.sampling.seed, 7u);
  EXPECT_EQ(o.frontier_nodes.k_nn, 3u);
  EXPECT_EQ(o.frontier_nodes.gain_rays.azimuth_rays, 12u);
  EXPECT_FALSE(o.reward.fov_fallback);
  EXPECT_DOUBLE_EQ(o.connections.max_edge_length_m, 2.0);  // default kept
  const auto load = [](const std::string& text) {
    LocalExploreOptions x;
    core::config::load_string(text, "bad.yaml", [&](core::config::Node& n) { read_config(n, x); });
  };
  EXPECT_THROW(load("sampling: {max_sample: 5}\n"), core::config::ConfigError);                     // unknown key
  EXPECT_THROW(load("planning_space: {min_extent_m: 7.0, max_extent_m: 6.0}\n"), core::config::ConfigError);
  EXPECT_THROW(load("frontier_nodes: {gain_rays: {elevation_rays: 0}}\n"), core::config::ConfigError);
  try {
    load("segment: {max_length_m: 0.5}\n");
    ADD_FAILURE() << "no error";
  } catch (const core::config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("segment.max_length_m"), std::string::npos) << e.what();
  }
  LocalExploreOptions bad;
  bad.reward.w_h = -1.0;
  EXPECT_THROW(validate(bad), std::invalid_argument);
  EXPECT_NO_THROW(validate(LocalExploreOptions{}));
}

}  // namespace
}  // namespace stage::explore
