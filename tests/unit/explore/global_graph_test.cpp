// Unit tests of the global graph G_G (paper, Algorithm 2: InsertSubGraphs,
// DetectOverlap, FormConnections on the overlap; docs/local_exploration.md,
// "Global graph") and of its SpatialHash, on seeded synthetic sub-graphs:
// overlapping sub-graphs are stitched, the collision check runs only for
// overlap candidates, rejected edges stay out, nearby nodes merge, a full
// graph counts its drops, remove_edges_in_box matches a brute-force check,
// and an update allocates nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/explore/global_graph.hpp"
#include "stage/explore/spatial_hash.hpp"
#include "stage/graph/dijkstra.hpp"
#include "synthetic_sub_graphs.hpp"

namespace stage::explore {
namespace {

using graph::kNoNode;
using graph::NodeId;
using testing::box_space;
using testing::random_sub_graph;

constexpr auto kFree = [](const Eigen::Vector3d&, const Eigen::Vector3d&) noexcept { return true; };
constexpr auto kBlocked = [](const Eigen::Vector3d&, const Eigen::Vector3d&) noexcept { return false; };

// The collision check of a test: records every call, frees what `rule` frees.
struct RecordingCheck {
  struct Call {
    Eigen::Vector3d a;
    Eigen::Vector3d b;
    bool free;
  };
  std::vector<Call>* calls;
  bool (*rule)(const Eigen::Vector3d&, const Eigen::Vector3d&);
  bool operator()(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept {
    const bool free = rule(a, b);
    calls->push_back({a, b, free});
    return free;
  }
};

// A grid sub-graph: nodes every `step` m from `lo` (nx x ny, z = lo.z), edges between grid neighbours.
graph::Graph grid(const Eigen::Vector3d& lo, int nx, int ny, double step = 1.0) {
  graph::Graph g(graph::GraphCapacity{static_cast<std::uint32_t>(nx * ny), 8});
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) g.add_node(lo + Eigen::Vector3d(i * step, j * step, 0.0));
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const auto n = static_cast<NodeId>(j * nx + i);
      if (i + 1 < nx) g.add_edge(n, n + 1, static_cast<float>(step));
      if (j + 1 < ny) g.add_edge(n, n + static_cast<NodeId>(nx), static_cast<float>(step));
    }
  return g;
}

// The default options but room for 5000 global nodes (quick to copy).
GlobalGraphOptions small() {
  GlobalGraphOptions o;
  o.max_nodes = 5000;
  return o;
}

// An axis-aligned planning space over [lo, hi].
PlanningSpace aabb_space(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return box_space(0.5 * (lo + hi), 0.0, hi - lo);
}

graph::Graph sub_graph(const PlanningSpace& space, std::uint64_t seed, std::uint32_t draws = 120) {
  graph::Graph g(graph::GraphCapacity{draws, 16});
  random_sub_graph(space, seed, draws, 0.3, 5, 2.0, kFree, g);
  return g;
}

// G_G's edges as (lower id, higher id) pairs.
std::set<std::pair<NodeId, NodeId>> edge_set(const graph::Graph& g) {
  std::set<std::pair<NodeId, NodeId>> out;
  for (NodeId a = 0; a < g.node_count(); ++a)
    for (const graph::Edge& e : g.neighbours(a)) out.emplace(std::min(a, e.to), std::max(a, e.to));
  return out;
}

TEST(GlobalGraph, TwoOverlappingSubGraphsAreStitched) {
  GlobalGraph gg(small(), 64);
  // First: a 7 x 3 grid on x 0..6; second: a 7 x 3 grid from (4.5, 0.5), no
  // node within the merge distance (0.5 m) of the first's nodes.
  const graph::Graph a = grid({0.0, 0.0, 0.0}, 7, 3);
  const graph::Graph b = grid({4.5, 0.5, 0.0}, 7, 3);
  const PlanningSpace sa = aabb_space({-0.5, -0.5, -1.0}, {6.2, 2.6, 1.0});
  const PlanningSpace sb = aabb_space({4.0, 0.0, -1.0}, {11.0, 3.0, 1.0});

  const GlobalUpdate ua = gg.insert_sub_graph(a, sa, kFree);
  EXPECT_EQ(ua.inserted, 21u);
  EXPECT_EQ(ua.overlap_nodes, 0u);  // no previous planning space
  EXPECT_EQ(ua.collision_checks, 0u);
  EXPECT_EQ(ua.edges_reused, a.edge_count());
  ASSERT_EQ(gg.last_sub_graph_ids().size(), 21u);
  const NodeId from = gg.last_sub_graph_ids()[0];

  const GlobalUpdate ub = gg.insert_sub_graph(b, sb, kFree);
  EXPECT_EQ(ub.inserted, 21u);
  EXPECT_EQ(ub.merged, 0u);
  EXPECT_EQ(ub.overlap_nodes, 6u);  // x = 4.5, 5.5 and y = 0.5, 1.5, 2.5 lie in the first space
  EXPECT_GT(ub.edges_added, 0u);
  EXPECT_EQ(ub.edges_added, ub.collision_checks);
  EXPECT_EQ(gg.graph().edge_count(), a.edge_count() + b.edge_count() + ub.edges_added);
  ASSERT_EQ(gg.last_sub_graph_ids().size(), 21u);
  const NodeId to = gg.last_sub_graph_ids()[20];

  // A path in G_G from the first grid's first node to the second's last.
  graph::ShortestPaths sp(gg.graph().capacity().max_nodes);
  sp.run(gg.graph(), from);
  ASSERT_TRUE(sp.reached(to));
  EXPECT_GE(sp.distance(to), (gg.graph().position(to) - gg.graph().position(from)).norm());

  // Without the overlap connections the two are not joined.
  GlobalGraph apart(small(), 64);
  apart.insert_sub_graph(a, sa, kFree);
  const GlobalUpdate ux = apart.insert_sub_graph(b, sb, kBlocked);
  EXPECT_EQ(ux.edges_added, 0u);
  EXPECT_EQ(ux.edges_rejected, ux.collision_checks);
  sp.run(apart.graph(), from);
  EXPECT_FALSE(sp.reached(to));
}

TEST(GlobalGraph, TheCollisionCheckRunsOnlyForOverlapCandidates) {
  const GlobalGraphOptions o = small();
  GlobalGraph gg(o, 256);
  std::vector<RecordingCheck::Call> calls;
  const RecordingCheck check{&calls, [](const Eigen::Vector3d&, const Eigen::Vector3d&) { return true; }};
  std::vector<NodeId> previous;
  for (std::uint32_t i = 0; i < 6; ++i) {
    const PlanningSpace space = testing::tunnel_space(i);
    const graph::Graph sub = sub_graph(space, 100 + i, 250);
    const bool had_previous = gg.has_previous();
    const PlanningSpace previous_space = gg.previous_space();
    calls.clear();
    const GlobalUpdate u = gg.insert_sub_graph(sub, space, check);
    // InsertSubGraphs checks the new edges a merge moved first (at most
    // one per sub-graph edge), then FormConnections its overlap candidates.
    EXPECT_EQ(calls.size(), u.merged_checks + u.collision_checks) << i;
    EXPECT_LE(u.merged_checks, sub.edge_count()) << i;
    EXPECT_LE(u.collision_checks, u.overlap_nodes * o.max_overlap_neighbours) << i;
    if (!had_previous) {
      EXPECT_EQ(u.collision_checks, 0u);
      EXPECT_EQ(u.overlap_nodes, 0u);
    } else {
      EXPECT_GT(u.collision_checks, 0u) << i;
    }
    const std::set<NodeId> previous_set(previous.begin(), previous.end());
    const std::set<NodeId> current(gg.last_sub_graph_ids().begin(), gg.last_sub_graph_ids().end());
    for (std::size_t k = 0; k < u.merged_checks; ++k) {
      // Both ends are global nodes of this sub-graph, at least one merged.
      EXPECT_TRUE(current.contains(gg.nearest(calls[k].a, 0.0))) << i;
      EXPECT_TRUE(current.contains(gg.nearest(calls[k].b, 0.0))) << i;
    }
    for (std::size_t k = u.merged_checks; k < calls.size(); ++k) {
      const auto& c = calls[k];
      const NodeId na = gg.nearest(c.a, 0.0);
      const NodeId nb = gg.nearest(c.b, 0.0);
      // One end is an overlap node: a node of this sub-graph in the previous planning space ...
      EXPECT_TRUE(previous_space.contains(c.a));
      EXPECT_TRUE(current.contains(na));
      // ... the other a node of the previous sub-graph, within the radius.
      EXPECT_TRUE(previous_set.contains(nb));
      EXPECT_LE((c.a - c.b).norm(), o.connect_radius_m + 1e-12);
      EXPECT_TRUE(gg.graph().has_edge(na, nb));
    }
    previous.assign(gg.last_sub_graph_ids().begin(), gg.last_sub_graph_ids().end());
  }
}

TEST(GlobalGraph, EdgesTheCheckRejectsAreNotAdded) {
  GlobalGraph gg(small(), 256);
  std::vector<RecordingCheck::Call> calls;
  // Refuses every edge that crosses the plane x = 2.
  const RecordingCheck check{&calls, [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
                               return (a.x() - 2.0) * (b.x() - 2.0) > 0.0;
                             }};
  std::size_t sub_edges = 0;
  std::size_t added = 0;
  std::size_t rejected = 0;
  for (std::uint32_t i = 0; i < 4; ++i) {
    const PlanningSpace space = testing::tunnel_space(i, 2.0);
    const graph::Graph sub = sub_graph(space, 7 + i, 200);
    calls.clear();
    const GlobalUpdate u = gg.insert_sub_graph(sub, space, check);
    sub_edges += u.edges_reused;
    added += u.edges_added;
    rejected += u.edges_rejected;
    // Right after the update (a later sub-graph may bring the same pair as its own edge).
    std::size_t refused = 0;
    for (std::size_t k = 0; k < calls.size(); ++k) {
      const auto& c = calls[k];  // the merged edges first, then the overlap candidates
      const NodeId a = gg.nearest(c.a, 0.0);
      const NodeId b = gg.nearest(c.b, 0.0);
      ASSERT_NE(a, kNoNode);
      ASSERT_NE(b, kNoNode);
      if (c.free) {
        EXPECT_TRUE(gg.graph().has_edge(a, b)) << k;
      } else {
        ++refused;
        EXPECT_FALSE(gg.graph().has_edge(a, b));
      }
    }
    EXPECT_EQ(refused, u.edges_rejected + u.merged_rejected);
    EXPECT_EQ(calls.size() - refused, u.edges_added + (u.merged_checks - u.merged_rejected));
  }
  EXPECT_GT(rejected, 0u);
  EXPECT_GT(added, 0u);
  // The edges of G_G are the sub-graphs' (unchecked) and the accepted overlap edges.
  EXPECT_LE(gg.graph().edge_count(), sub_edges + added);
  EXPECT_GE(gg.graph().edge_count(), added);
}

TEST(GlobalGraph, NearbyNodesMergeIntoOne) {
  GlobalGraphOptions o = small();
  o.merge_distance_m = 0.5;
  GlobalGraph gg(o, 64);
  const graph::Graph a = grid({0.0, 0.0, 0.0}, 5, 2);
  const PlanningSpace sa = aabb_space({-0.5, -0.5, -1.0}, {4.5, 1.5, 1.0});
  gg.insert_sub_graph(a, sa, kFree);
  const std::vector<NodeId> ids_a(gg.last_sub_graph_ids().begin(), gg.last_sub_graph_ids().end());
  ASSERT_EQ(gg.graph().node_count(), 10u);

  // The same grid 0.3 m away: every node merges, G_G gains no node; the
  // overlap (all of it) gains the checked diagonals.
  const graph::Graph b = grid({0.2, 0.2, 0.1}, 5, 2);
  const GlobalUpdate ub = gg.insert_sub_graph(b, sa, kFree);
  EXPECT_EQ(ub.merged, 10u);
  EXPECT_EQ(ub.inserted, 0u);
  EXPECT_EQ(gg.graph().node_count(), 10u);
  EXPECT_EQ(std::vector<NodeId>(gg.last_sub_graph_ids().begin(), gg.last_sub_graph_ids().end()), ids_a);
  EXPECT_EQ(ub.edges_reused, b.edge_count());  // all already in G_G
  EXPECT_EQ(ub.overlap_nodes, 10u);
  EXPECT_EQ(gg.graph().edge_count(), a.edge_count() + ub.edges_added);

  // Within one sub-graph: two nodes 0.3 m apart become one global node; the
  // edge between them is left out, the edges to the third node both kept.
  graph::Graph c(graph::GraphCapacity{3, 4});
  c.add_node({10.0, 0.0, 0.0});
  c.add_node({10.3, 0.0, 0.0});
  c.add_node({11.5, 0.0, 0.0});
  c.add_edge(0, 1, 0.3F);
  c.add_edge(0, 2, 1.5F);
  c.add_edge(1, 2, 1.2F);
  const GlobalUpdate uc = gg.insert_sub_graph(c, aabb_space({9.0, -1.0, -1.0}, {12.0, 1.0, 1.0}), kFree);
  EXPECT_EQ(uc.inserted, 2u);
  EXPECT_EQ(uc.merged, 1u);
  const auto ids_c = gg.last_sub_graph_ids();
  EXPECT_EQ(ids_c[0], ids_c[1]);
  EXPECT_EQ(uc.edges_reused, 2u);  // 0-2 and 1-2 are one global edge, found twice
  EXPECT_EQ(gg.graph().neighbours(ids_c[0]).size(), 1u);
  EXPECT_FLOAT_EQ(gg.graph().neighbours(ids_c[0])[0].cost, 1.5F);  // between the global positions
}

// A merge moves an edge off the segment FormConnections checked (into a
// table's leg the checked one passed): a new G_G edge with a merged end is
// checked where G_G puts it and left out when that fails; an edge with no
// merged end, or one G_G already has, is not checked again.
TEST(GlobalGraph, AnEdgeThatAMergeMovedIsCheckedWhereItLies) {
  GlobalGraph gg(small(), 64);
  gg.insert_sub_graph(grid({0.0, 0.0, 0.0}, 5, 1), aabb_space({-0.5, -0.5, -1.0}, {4.5, 0.5, 1.0}), kFree);
  ASSERT_EQ(gg.graph().node_count(), 5u);
  std::vector<RecordingCheck::Call> calls;
  // An obstacle on x < 0.1: refuses every segment with an end there.
  const RecordingCheck check{&calls, [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
                               return a.x() >= 0.1 && b.x() >= 0.1;
                             }};
  graph::Graph c(graph::GraphCapacity{4, 4});
  c.add_node({0.2, 0.3, 0.0});  // merges into global node 0 at (0, 0, 0)
  c.add_node({0.2, 3.0, 0.0});  // new
  c.add_node({1.2, 3.0, 0.0});  // new
  c.add_node({1.1, 0.2, 0.0});  // merges into global node 1 at (1, 0, 0)
  c.add_edge(0, 1, 2.7F);       // moved to (0, 0, 0): checked there, refused
  c.add_edge(1, 2, 1.0F);       // two new ends: as FormConnections checked it
  c.add_edge(2, 3, 2.8F);       // moved to (1, 0, 0): checked, free
  c.add_edge(0, 3, 0.9F);       // global 0-1: G_G has it already
  const GlobalUpdate u = gg.insert_sub_graph(c, aabb_space({-0.5, -0.5, -1.0}, {1.5, 3.5, 1.0}), check);
  EXPECT_EQ(u.merged, 2u);
  EXPECT_EQ(u.inserted, 2u);
  EXPECT_EQ(u.merged_checks, 2u);
  EXPECT_EQ(u.merged_rejected, 1u);
  EXPECT_EQ(u.edges_reused, 3u);
  ASSERT_GE(calls.size(), 2u);
  EXPECT_TRUE(calls[0].a.isApprox(Eigen::Vector3d(0.0, 0.0, 0.0)));
  EXPECT_TRUE(calls[0].b.isApprox(Eigen::Vector3d(0.2, 3.0, 0.0)));
  EXPECT_FALSE(calls[0].free);
  EXPECT_TRUE(calls[1].a.isApprox(Eigen::Vector3d(1.2, 3.0, 0.0)));
  EXPECT_TRUE(calls[1].b.isApprox(Eigen::Vector3d(1.0, 0.0, 0.0)));
  EXPECT_TRUE(calls[1].free);
  const auto ids = gg.last_sub_graph_ids();
  EXPECT_EQ(ids[0], 0u);
  EXPECT_EQ(ids[3], 1u);
  EXPECT_FALSE(gg.graph().has_edge(ids[0], ids[1]));
  EXPECT_TRUE(gg.graph().has_edge(ids[1], ids[2]));
  EXPECT_TRUE(gg.graph().has_edge(ids[2], ids[3]));
  EXPECT_TRUE(gg.graph().has_edge(ids[0], ids[3]));
}

TEST(GlobalGraph, AFullGraphCountsItsDrops) {
  GlobalGraphOptions o;
  o.max_nodes = 10;
  GlobalGraph gg(o, 12);
  const graph::Graph a = grid({0.0, 0.0, 0.0}, 15, 1);  // a chain of 15 nodes, 14 edges
  const GlobalUpdate u = gg.insert_sub_graph(a, aabb_space({-1.0, -1.0, -1.0}, {15.0, 1.0, 1.0}), kFree);
  EXPECT_EQ(u.inserted, 10u);
  EXPECT_EQ(u.nodes_dropped, 5u);  // 2 beyond G_G's room, 3 beyond the sub-graph buffer (12)
  EXPECT_EQ(gg.graph().node_count(), 10u);
  EXPECT_EQ(u.edges_reused, 9u);
  EXPECT_EQ(u.edges_dropped, 5u);  // the edges with a dropped end
  const auto ids = gg.last_sub_graph_ids();
  ASSERT_EQ(ids.size(), 12u);
  EXPECT_EQ(ids[10], kNoNode);
  EXPECT_EQ(ids[11], kNoNode);
  EXPECT_EQ(gg.graph().counters().nodes_dropped, 2u);

  // Full: a new sub-graph elsewhere is dropped whole, never a crash.
  const graph::Graph b = grid({0.0, 5.0, 0.0}, 4, 1);
  const GlobalUpdate ub = gg.insert_sub_graph(b, aabb_space({-1.0, 4.0, -1.0}, {4.0, 6.0, 1.0}), kFree);
  EXPECT_EQ(ub.inserted, 0u);
  EXPECT_EQ(ub.nodes_dropped, 4u);
  EXPECT_EQ(ub.edges_dropped, 3u);
  EXPECT_EQ(gg.graph().node_count(), 10u);

  // A full adjacency row drops the edge, counted.
  GlobalGraphOptions r = small();
  r.max_edges_per_node = 2;
  GlobalGraph narrow(r, 8);
  graph::Graph star(graph::GraphCapacity{5, 4});
  star.add_node({0.0, 0.0, 0.0});
  for (int i = 0; i < 4; ++i) {
    star.add_node({std::cos(i * 1.5), std::sin(i * 1.5), 0.0});
    star.add_edge(0, static_cast<NodeId>(i + 1), 1.0F);
  }
  const GlobalUpdate us = narrow.insert_sub_graph(star, aabb_space({-2.0, -2.0, -1.0}, {2.0, 2.0, 1.0}), kFree);
  EXPECT_EQ(us.edges_reused, 2u);
  EXPECT_EQ(us.edges_dropped, 2u);
}

// Does the segment a-b meet the closed box [lo, hi]? Independent of the
// product's slab test: the distance from the segment's points to the box is
// convex along the segment; its minimum by ternary search.
bool crosses_box_brute_force(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& lo,
                             const Eigen::Vector3d& hi) {
  const auto dist = [&](double t) {
    const Eigen::Vector3d p = a + t * (b - a);
    return (p - p.cwiseMax(lo).cwiseMin(hi)).norm();
  };
  double l = 0.0;
  double h = 1.0;
  for (int i = 0; i < 200; ++i) {
    const double m1 = l + (h - l) / 3.0;
    const double m2 = h - (h - l) / 3.0;
    if (dist(m1) < dist(m2)) {
      h = m2;
    } else {
      l = m1;
    }
  }
  return std::min({dist(0.0), dist(1.0), dist(0.5 * (l + h))}) <= 1e-9;
}

TEST(GlobalGraph, RemoveEdgesInBoxRemovesExactlyTheEdgesThatCrossIt) {
  GlobalGraph full(small(), 300);
  for (std::uint32_t i = 0; i < 5; ++i) {
    const PlanningSpace space = testing::tunnel_space(i);
    full.insert_sub_graph(sub_graph(space, 40 + i, 300), space, kFree);
  }
  // A few long edges too (the blind zone's edges reach farther than 2 m).
  graph::Graph longs(graph::GraphCapacity{2, 2});
  longs.add_node({-3.0, -4.0, 1.6});  // above and below the boxes: new nodes, free rows
  longs.add_node({9.0, 5.0, -1.6});
  longs.add_edge(0, 1, 15.0F);
  full.insert_sub_graph(longs, testing::tunnel_space(0), kFree);
  EXPECT_GE(full.max_edge_length_m(), 14.0);
  const auto all = edge_set(full.graph());
  ASSERT_GT(all.size(), 1000u);

  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> at(-5.0, 20.0);
  std::uniform_real_distribution<double> side(0.0, 3.0);
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> boxes;
  for (int i = 0; i < 12; ++i) {
    const Eigen::Vector3d lo(at(rng), at(rng) * 0.4 - 4.0, side(rng) - 2.0);
    boxes.emplace_back(lo, lo + Eigen::Vector3d(side(rng), side(rng), side(rng)));
  }
  boxes.emplace_back(Eigen::Vector3d(2.0, 0.0, -0.05), Eigen::Vector3d(2.2, 0.2, 0.05));  // small
  boxes.emplace_back(Eigen::Vector3d(-100.0, -100.0, -100.0), Eigen::Vector3d(100.0, 100.0, 100.0));  // everything
  boxes.emplace_back(Eigen::Vector3d(-1e9, -1e9, -1e9), Eigen::Vector3d(1e9, 1e9, 1e9));  // cells beyond the nodes
  boxes.emplace_back(Eigen::Vector3d(2.0, 1.0, 0.0), Eigen::Vector3d(6.0, 1.0, 0.0));  // flat
  std::size_t some = 0;
  for (const auto& [lo, hi] : boxes) {
    GlobalGraph gg = full;
    std::set<std::pair<NodeId, NodeId>> expected;
    for (const auto& [a, b] : all) {
      if (crosses_box_brute_force(gg.graph().position(a), gg.graph().position(b), lo, hi)) expected.insert({a, b});
    }
    const std::size_t removed = gg.remove_edges_in_box(lo, hi);
    EXPECT_EQ(removed, expected.size());
    std::set<std::pair<NodeId, NodeId>> gone;
    const auto left = edge_set(gg.graph());
    std::set_difference(all.begin(), all.end(), left.begin(), left.end(), std::inserter(gone, gone.end()));
    EXPECT_EQ(gone, expected) << lo.transpose() << " .. " << hi.transpose();
    if (!expected.empty() && expected.size() < all.size()) ++some;
  }
  EXPECT_GE(some, 6u);  // most boxes cut some edges, not all
  GlobalGraph gg = full;
  EXPECT_EQ(gg.remove_edges_in_box({1.0, 1.0, 1.0}, {0.0, 2.0, 2.0}), 0u);  // empty box
  EXPECT_EQ(gg.remove_edges_in_box({0.0, 0.0, std::numeric_limits<double>::quiet_NaN()}, {1.0, 1.0, 1.0}), 0u);
  EXPECT_EQ(gg.graph().edge_count(), all.size());
}

TEST(GlobalGraph, NearestMatchesALinearScan) {
  GlobalGraph gg(small(), 300);
  for (std::uint32_t i = 0; i < 3; ++i) {
    const PlanningSpace space = testing::tunnel_space(i);
    gg.insert_sub_graph(sub_graph(space, 70 + i, 300), space, kFree);
  }
  const graph::Graph& g = gg.graph();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-8.0, 16.0);
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng) * 0.6, u(rng) * 0.1);
    const double r = std::array{0.0, 0.3, 0.7, 1.5, 4.0, 1e6}[static_cast<std::size_t>(i) % 6];
    NodeId best = kNoNode;
    double best_d = std::numeric_limits<double>::infinity();
    for (NodeId n = 0; n < g.node_count(); ++n) {
      const double d = (g.position(n) - p).squaredNorm();
      if (d <= r * r && d < best_d) {
        best_d = d;
        best = n;
      }
    }
    EXPECT_EQ(gg.nearest(p, r), best) << p.transpose() << " r " << r;
  }
  EXPECT_EQ(gg.nearest(g.position(17), 0.0), 17u);
  EXPECT_EQ(gg.nearest({std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0}, 1.0), kNoNode);
  EXPECT_EQ(gg.nearest(g.position(17), -1.0), kNoNode);
}

// Distant parts of G_G do not change an update: the same two sub-graphs
// give the same counts in an empty G_G and in one pre-filled far away.
TEST(GlobalGraph, DistantNodesDoNotChangeAnUpdate) {
  const auto run = [](GlobalGraph& gg) {
    const PlanningSpace s0 = testing::tunnel_space(100);
    const PlanningSpace s1 = testing::tunnel_space(101);
    gg.insert_sub_graph(sub_graph(s0, 1, 300), s0, testing::Pillars{});
    return gg.insert_sub_graph(sub_graph(s1, 2, 300), s1, testing::Pillars{});
  };
  GlobalGraphOptions o;
  o.max_nodes = 20000;  // room for the fill and the two
  GlobalGraph empty(o, 300);
  const GlobalUpdate a = run(empty);
  GlobalGraph filled(o, 300);
  for (std::uint32_t i = 0; i < 40; ++i) {
    const PlanningSpace space = testing::tunnel_space(i);
    filled.insert_sub_graph(sub_graph(space, 500 + i, 300), space, testing::Pillars{});
  }
  ASSERT_GT(filled.graph().node_count(), 3000u);
  const GlobalUpdate b = run(filled);
  EXPECT_GT(a.collision_checks, 0u);
  EXPECT_GT(a.edges_rejected, 0u);  // the pillars block some
  EXPECT_EQ(a.collision_checks, b.collision_checks);
  EXPECT_EQ(a.inserted, b.inserted);
  EXPECT_EQ(a.merged, b.merged);
  EXPECT_EQ(a.overlap_nodes, b.overlap_nodes);
  EXPECT_EQ(a.edges_added, b.edges_added);
  EXPECT_EQ(a.edges_rejected, b.edges_rejected);
}

TEST(GlobalGraph, ClearForgetsThePreviousSubGraph) {
  GlobalGraph gg(small(), 300);
  const PlanningSpace s0 = testing::tunnel_space(0);
  const PlanningSpace s1 = testing::tunnel_space(1);
  gg.insert_sub_graph(sub_graph(s0, 1, 300), s0, kFree);
  gg.clear();
  EXPECT_EQ(gg.graph().node_count(), 0u);
  EXPECT_TRUE(gg.last_sub_graph_ids().empty());
  EXPECT_FALSE(gg.has_previous());
  const GlobalUpdate u = gg.insert_sub_graph(sub_graph(s1, 2, 300), s1, kFree);
  EXPECT_EQ(u.overlap_nodes, 0u);
  EXPECT_EQ(u.collision_checks, 0u);
  EXPECT_EQ(gg.graph().node_count(), u.inserted);  // merged only within the new sub-graph
}

TEST(GlobalGraph, InsertSubGraphAllocatesNothing) {
  GlobalGraph gg(small(), 300);
  std::vector<graph::Graph> subs;
  std::vector<PlanningSpace> spaces;
  for (std::uint32_t i = 0; i < 8; ++i) {
    spaces.push_back(testing::tunnel_space(i));
    subs.push_back(sub_graph(spaces.back(), 900 + i, 300));
  }
  const testing::Pillars pillars;
  core::AllocationGuard guard;
  std::uint32_t checks = 0;
  for (std::size_t i = 0; i < subs.size(); ++i) {
    checks += gg.insert_sub_graph(subs[i], spaces[i], pillars).collision_checks;
  }
  const NodeId n = gg.nearest({3.0, 0.0, 0.0}, 2.0);
  const std::size_t removed = gg.remove_edges_in_box({4.0, -1.0, -1.0}, {5.0, 1.0, 1.0});
  gg.clear();
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_GT(checks, 0u);
  EXPECT_NE(n, kNoNode);
  EXPECT_GT(removed, 0u);
}

TEST(GlobalGraphOptions, ValidateNamesTheKey) {
  EXPECT_NO_THROW(validate(GlobalGraphOptions()));
  const auto message = [](const GlobalGraphOptions& x) {
    try {
      validate(x);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  GlobalGraphOptions o;
  o.max_nodes = 0;
  EXPECT_NE(message(o).find("max_nodes"), std::string::npos);
  o = {};
  o.max_edges_per_node = 1;
  EXPECT_NE(message(o).find("max_edges_per_node"), std::string::npos);
  o = {};
  o.merge_distance_m = -0.1;
  EXPECT_NE(message(o).find("merge_distance_m"), std::string::npos);
  o = {};
  o.connect_radius_m = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(o).find("connect_radius_m"), std::string::npos);
  o = {};
  o.max_overlap_neighbours = 0;
  EXPECT_NE(message(o).find("max_overlap_neighbours"), std::string::npos);
  EXPECT_THROW(GlobalGraph(o, 10), std::invalid_argument);
}

TEST(GlobalGraphOptions, StrictReaderTakesKeysAndReportsRanges) {
  GlobalGraphOptions o;
  core::config::load_string("max_nodes: 5000\nmerge_distance_m: 0.4\nmax_overlap_neighbours: 4\n", "global.yaml",
                            [&](core::config::Node& n) { read_config(n, o); });
  EXPECT_EQ(o.max_nodes, 5000u);
  EXPECT_DOUBLE_EQ(o.merge_distance_m, 0.4);
  EXPECT_EQ(o.max_overlap_neighbours, 4u);
  EXPECT_DOUBLE_EQ(o.connect_radius_m, 2.0);  // default kept
  const auto load = [](const std::string& text) {
    GlobalGraphOptions x;
    core::config::load_string(text, "bad.yaml", [&](core::config::Node& n) { read_config(n, x); });
  };
  EXPECT_THROW(load("max_node: 5\n"), core::config::ConfigError);  // unknown key
  try {
    load("connect_radius_m: 50.0\n");
    ADD_FAILURE() << "no error";
  } catch (const core::config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("connect_radius_m"), std::string::npos);
  }
}

TEST(SpatialHash, QueriesMatchABruteForceScan) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-20.0, 20.0);
  std::vector<Eigen::Vector3d> p(2000);
  for (auto& q : p) q = {u(rng), u(rng), u(rng) * 0.2};
  SpatialHash h(static_cast<std::uint32_t>(p.size()), 0);
  for (const double cell : {0.3, 1.0, 2.0}) {
    h.clear(cell);
    for (std::size_t i = 0; i < p.size(); ++i) h.insert(static_cast<NodeId>(i), p[i]);
    for (int t = 0; t < 100; ++t) {
      const Eigen::Vector3d c(u(rng), u(rng), u(rng) * 0.2);
      const double r = 0.1 + 0.05 * t;
      std::vector<NodeId> got;
      h.for_each_within(c, r, p, [&](NodeId id) { got.push_back(id); });
      std::sort(got.begin(), got.end());
      std::vector<NodeId> want;
      for (std::size_t i = 0; i < p.size(); ++i) {
        if ((p[i] - c).squaredNorm() <= r * r) want.push_back(static_cast<NodeId>(i));
      }
      EXPECT_EQ(got, want) << "cell " << cell << " r " << r;
      // A box query returns at least the nodes in the box, each once.
      const Eigen::Vector3d lo = c - Eigen::Vector3d::Constant(r);
      const Eigen::Vector3d hi = c + Eigen::Vector3d(r, 2.0 * r, r);
      std::vector<NodeId> cells;
      h.for_each_in_cells(lo, hi, [&](NodeId id) { cells.push_back(id); });
      std::sort(cells.begin(), cells.end());
      EXPECT_EQ(std::adjacent_find(cells.begin(), cells.end()), cells.end());
      for (std::size_t i = 0; i < p.size(); ++i) {
        if ((p[i].array() >= lo.array()).all() && (p[i].array() <= hi.array()).all()) {
          EXPECT_TRUE(std::binary_search(cells.begin(), cells.end(), static_cast<NodeId>(i)));
        }
      }
    }
  }
  EXPECT_EQ(h.cells_in({0.0, 0.0, 0.0}, {-1.0, 0.0, 0.0}), std::numeric_limits<double>::infinity());
  EXPECT_DOUBLE_EQ(h.cells_in({1.9, 0.1, 0.1}, {2.1, 0.1, 0.1}), 2.0);  // cell 2.0 m from the last clear
}

}  // namespace
}  // namespace stage::explore
