// DijkstraPathsToFrontierNodes (docs/graph.md): known distances and paths on
// hand-made graphs (a textbook graph, a grid, two components, ties), the
// path buffer, reuse between runs, and a seeded random graph against
// Floyd-Warshall.
#include <gtest/gtest.h>

#include <array>
#include <initializer_list>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "stage/graph/dijkstra.hpp"

namespace stage::graph {
namespace {

std::vector<NodeId> path(const ShortestPaths& sp, NodeId target, std::size_t buffer = 64) {
  std::vector<NodeId> out(buffer, kNoNode);
  out.resize(sp.path_to(target, out));
  return out;
}

struct E {
  NodeId a;
  NodeId b;
  float cost;
};

// n nodes on the x axis and the given edges (each must be added).
Graph make_graph(std::uint32_t n, std::initializer_list<E> edges) {
  Graph g({.max_nodes = n, .max_edges_per_node = 4});
  for (std::uint32_t i = 0; i < n; ++i) g.add_node({double(i), 0, 0});
  for (const E& e : edges) EXPECT_TRUE(g.add_edge(e.a, e.b, e.cost));
  return g;
}

// The six-node example of many textbooks.
Graph textbook() {
  return make_graph(6, {{0, 1, 7}, {0, 2, 9}, {0, 5, 14}, {1, 2, 10}, {1, 3, 15},
                        {2, 3, 11}, {2, 5, 2}, {3, 4, 6}, {4, 5, 9}});
}

TEST(ShortestPaths, TextbookGraphDistancesAndPaths) {
  const Graph g = textbook();
  ShortestPaths sp(6);
  sp.run(g, 0);
  ASSERT_TRUE(sp.ok());
  const std::array<double, 6> want{0, 7, 9, 20, 20, 11};
  for (NodeId n = 0; n < 6; ++n) {
    EXPECT_TRUE(sp.reached(n));
    EXPECT_DOUBLE_EQ(sp.distance(n), want[n]) << n;
  }
  EXPECT_EQ(sp.previous(0), kNoNode);
  EXPECT_EQ(path(sp, 4), (std::vector<NodeId>{0, 2, 5, 4}));
  EXPECT_EQ(path(sp, 3), (std::vector<NodeId>{0, 2, 3}));
  EXPECT_EQ(path(sp, 0), (std::vector<NodeId>{0}));
  // From another source, on the same object.
  sp.run(g, 4);
  EXPECT_DOUBLE_EQ(sp.distance(0), 20.0);
  EXPECT_DOUBLE_EQ(sp.distance(1), 21.0);
  EXPECT_EQ(path(sp, 0), (std::vector<NodeId>{4, 5, 2, 0}));
}

TEST(ShortestPaths, GridDistancesAreManhattanAndPathsAreUnitSteps) {
  constexpr int kW = 7;
  constexpr int kH = 5;
  Graph g({.max_nodes = kW * kH, .max_edges_per_node = 4});
  auto id = [](int x, int y) { return NodeId(y * kW + x); };
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) g.add_node({double(x), double(y), 0});
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (x + 1 < kW) {
        ASSERT_TRUE(g.add_edge(id(x, y), id(x + 1, y), 1.0F));
      }
      if (y + 1 < kH) {
        ASSERT_TRUE(g.add_edge(id(x, y), id(x, y + 1), 1.0F));
      }
    }
  ShortestPaths sp(kW * kH);
  sp.run(g, id(2, 1));
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const NodeId n = id(x, y);
      const double manhattan = std::abs(x - 2) + std::abs(y - 1);
      EXPECT_DOUBLE_EQ(sp.distance(n), manhattan);
      const auto p = path(sp, n);
      ASSERT_EQ(p.size(), std::size_t(manhattan) + 1);
      EXPECT_EQ(p.front(), id(2, 1));
      EXPECT_EQ(p.back(), n);
      for (std::size_t i = 1; i < p.size(); ++i) EXPECT_TRUE(g.has_edge(p[i - 1], p[i]));
    }
}

TEST(ShortestPaths, OtherComponentIsUnreached) {
  const Graph g = make_graph(6, {{0, 1, 1}, {1, 2, 1}, {3, 4, 1}, {4, 5, 1}});
  ShortestPaths sp(6);
  sp.run(g, 1);
  ASSERT_TRUE(sp.ok());
  EXPECT_TRUE(sp.reached(0));
  EXPECT_TRUE(sp.reached(2));
  for (NodeId n = 3; n < 6; ++n) {
    EXPECT_FALSE(sp.reached(n));
    EXPECT_TRUE(std::isinf(sp.distance(n)));
    EXPECT_EQ(sp.previous(n), kNoNode);
    EXPECT_TRUE(path(sp, n).empty());
  }
  EXPECT_EQ(path(sp, 2), (std::vector<NodeId>{1, 2}));
}

TEST(ShortestPaths, TiesGoThroughTheEarliestSettledPredecessor) {
  // Three paths 0..3 of length 2: 0-2-3 and 0-1-3 (edges of 1 m; 2 is
  // connected first) and 0-4-3 (0.5 m then 1.5 m).
  Graph g = make_graph(5, {{0, 2, 1}, {2, 3, 1}, {0, 1, 1}, {1, 3, 1}, {0, 4, 0.5F}, {4, 3, 1.5F}});
  ShortestPaths sp(5);
  sp.run(g, 0);
  EXPECT_DOUBLE_EQ(sp.distance(3), 2.0);
  // 4 is settled first (0.5) and offers 2.0 first; 1 and 2 offer the same 2.0 later.
  EXPECT_EQ(sp.previous(3), 4U);
  // Without 4-3: 1 and 2 are settled at 1 m, 1 first (lower id), whatever the
  // order in which the edges were added.
  g.remove_edge(4, 3);
  sp.run(g, 0);
  EXPECT_EQ(sp.previous(3), 1U);
  EXPECT_EQ(path(sp, 3), (std::vector<NodeId>{0, 1, 3}));
  // The same answer every time.
  for (int k = 0; k < 3; ++k) {
    sp.run(g, 0);
    EXPECT_EQ(sp.previous(3), 1U);
  }
}

TEST(ShortestPaths, PathToWithATooSmallBufferReturnsZero) {
  const Graph g = textbook();
  ShortestPaths sp(6);
  sp.run(g, 0);
  std::array<NodeId, 4> exact{};
  EXPECT_EQ(sp.path_to(4, exact), 4U);
  EXPECT_EQ(exact, (std::array<NodeId, 4>{0, 2, 5, 4}));
  std::array<NodeId, 3> small{kNoNode, kNoNode, kNoNode};
  EXPECT_EQ(sp.path_to(4, small), 0U);
  EXPECT_EQ(small, (std::array<NodeId, 3>{kNoNode, kNoNode, kNoNode})) << "nothing written";
  EXPECT_EQ(sp.path_to(0, std::span<NodeId>{}), 0U);
  EXPECT_EQ(sp.path_to(kNoNode, exact), 0U);
}

TEST(ShortestPaths, InvalidSourceOrTooLargeGraphReachesNothing) {
  const Graph g = textbook();
  ShortestPaths sp(6);
  EXPECT_FALSE(sp.ok()) << "before any run";
  EXPECT_FALSE(sp.reached(0));
  sp.run(g, 6);
  EXPECT_FALSE(sp.ok());
  EXPECT_FALSE(sp.reached(0));
  ShortestPaths small(5);
  small.run(g, 0);
  EXPECT_FALSE(small.ok());
  for (NodeId n = 0; n < 6; ++n) EXPECT_FALSE(small.reached(n));
  EXPECT_TRUE(std::isinf(small.distance(0)));
}

TEST(ShortestPaths, ReuseAfterALargerGraphLeavesNoStaleResults) {
  const Graph big = textbook();
  Graph two({.max_nodes = 6, .max_edges_per_node = 4});
  two.add_node({0, 0, 0});
  two.add_node({1, 0, 0});
  two.add_node({2, 0, 0});
  two.add_edge(0, 1, 3.0F);
  ShortestPaths sp(6);
  sp.run(big, 0);
  sp.run(two, 0);
  EXPECT_DOUBLE_EQ(sp.distance(1), 3.0);
  EXPECT_FALSE(sp.reached(2));
  EXPECT_FALSE(sp.reached(5)) << "not a node of the last graph";
  EXPECT_EQ(sp.previous(5), kNoNode);
}

TEST(ShortestPaths, SeededRandomGraphMatchesFloydWarshall) {
  constexpr std::uint32_t kN = 60;
  std::mt19937 rng(12345);
  std::uniform_int_distribution<std::uint32_t> pick(0, kN - 1);
  std::uniform_real_distribution<float> cost(0.1F, 2.0F);
  Graph g({.max_nodes = kN, .max_edges_per_node = 6});
  for (std::uint32_t i = 0; i < kN; ++i) g.add_node({0, 0, 0});
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> fw(kN * kN, kInf);
  for (std::uint32_t i = 0; i < kN; ++i) fw[i * kN + i] = 0.0;
  for (int k = 0; k < 150; ++k) {
    const NodeId a = pick(rng);
    const NodeId b = pick(rng);
    const float c = cost(rng);
    if (a == b || g.has_edge(a, b)) continue;
    if (g.add_edge(a, b, c)) {
      fw[a * kN + b] = fw[b * kN + a] = c;
    }
  }
  for (std::uint32_t k = 0; k < kN; ++k)
    for (std::uint32_t i = 0; i < kN; ++i)
      for (std::uint32_t j = 0; j < kN; ++j)
        fw[i * kN + j] = std::min(fw[i * kN + j], fw[i * kN + k] + fw[k * kN + j]);
  ShortestPaths sp(kN);
  for (NodeId s = 0; s < kN; s += 7) {
    sp.run(g, s);
    for (NodeId t = 0; t < kN; ++t) {
      const double want = fw[s * kN + t];
      if (std::isinf(want)) {
        EXPECT_FALSE(sp.reached(t));
        continue;
      }
      EXPECT_NEAR(sp.distance(t), want, 1e-9) << s << "->" << t;
      // The path's own length is the distance.
      const auto p = path(sp, t, kN);
      ASSERT_FALSE(p.empty());
      double len = 0.0;
      for (std::size_t i = 1; i < p.size(); ++i) {
        for (const Edge& e : g.neighbours(p[i - 1]))
          if (e.to == p[i]) len += static_cast<double>(e.cost);
      }
      EXPECT_NEAR(len, sp.distance(t), 1e-9);
    }
  }
}

}  // namespace
}  // namespace stage::graph
