// Graph storage (FormConnections / BuildSubGraph, docs/graph.md): nodes,
// edges in both directions, duplicates, removal, clear, overflow counted,
// invalid ids tolerated.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "stage/graph/graph.hpp"

namespace stage::graph {
namespace {

bool row_has(const Graph& g, NodeId from, NodeId to, float cost) {
  const auto row = g.neighbours(from);
  return std::any_of(row.begin(), row.end(), [&](const Edge& e) { return e.to == to && e.cost == cost; });
}

TEST(Graph, AddNodeGivesConsecutiveIdsAndKeepsPositions) {
  Graph g({.max_nodes = 4, .max_edges_per_node = 2});
  EXPECT_EQ(g.node_count(), 0U);
  EXPECT_EQ(g.add_node({1.0, 2.0, 3.0}), 0U);
  EXPECT_EQ(g.add_node({-1.0, 0.5, 0.0}), 1U);
  EXPECT_EQ(g.node_count(), 2U);
  EXPECT_EQ(g.position(0), Eigen::Vector3d(1.0, 2.0, 3.0));
  EXPECT_EQ(g.position(1), Eigen::Vector3d(-1.0, 0.5, 0.0));
  EXPECT_TRUE(g.neighbours(0).empty());
  EXPECT_EQ(g.capacity().max_nodes, 4U);
  EXPECT_EQ(g.capacity().max_edges_per_node, 2U);
}

TEST(Graph, EdgeIsStoredInBothDirections) {
  Graph g({});
  const NodeId a = g.add_node({0, 0, 0});
  const NodeId b = g.add_node({1, 0, 0});
  ASSERT_TRUE(g.add_edge(a, b, 1.5F));
  EXPECT_EQ(g.edge_count(), 1U);
  ASSERT_EQ(g.neighbours(a).size(), 1U);
  ASSERT_EQ(g.neighbours(b).size(), 1U);
  EXPECT_TRUE(row_has(g, a, b, 1.5F));
  EXPECT_TRUE(row_has(g, b, a, 1.5F));
  EXPECT_TRUE(g.has_edge(a, b));
  EXPECT_TRUE(g.has_edge(b, a));
}

TEST(Graph, RepeatedEdgeIsNotAddedTwiceAndKeepsItsFirstCost) {
  Graph g({});
  g.add_node({0, 0, 0});
  g.add_node({1, 0, 0});
  EXPECT_TRUE(g.add_edge(0, 1, 1.0F));
  EXPECT_TRUE(g.add_edge(0, 1, 2.0F));
  EXPECT_TRUE(g.add_edge(1, 0, 3.0F));
  EXPECT_EQ(g.edge_count(), 1U);
  EXPECT_EQ(g.neighbours(0).size(), 1U);
  EXPECT_EQ(g.neighbours(1).size(), 1U);
  EXPECT_TRUE(row_has(g, 0, 1, 1.0F));
  EXPECT_EQ(g.counters().edges_dropped, 0U);
  EXPECT_EQ(g.counters().edges_rejected, 0U);
}

TEST(Graph, RemoveEdgeRemovesBothDirectionsAndKeepsTheOthers) {
  Graph g({});
  for (int i = 0; i < 4; ++i) g.add_node({double(i), 0, 0});
  ASSERT_TRUE(g.add_edge(0, 1, 1.0F));
  ASSERT_TRUE(g.add_edge(0, 2, 2.0F));
  ASSERT_TRUE(g.add_edge(0, 3, 3.0F));
  ASSERT_TRUE(g.add_edge(1, 2, 4.0F));
  EXPECT_TRUE(g.remove_edge(2, 0));
  EXPECT_EQ(g.edge_count(), 3U);
  EXPECT_FALSE(g.has_edge(0, 2));
  EXPECT_FALSE(g.has_edge(2, 0));
  EXPECT_TRUE(row_has(g, 0, 1, 1.0F));
  EXPECT_TRUE(row_has(g, 0, 3, 3.0F));
  EXPECT_TRUE(row_has(g, 2, 1, 4.0F));
  EXPECT_EQ(g.neighbours(0).size(), 2U);
  EXPECT_EQ(g.neighbours(2).size(), 1U);
  EXPECT_FALSE(g.remove_edge(0, 2)) << "already removed";
  EXPECT_FALSE(g.remove_edge(2, 3)) << "never there";
  EXPECT_EQ(g.edge_count(), 3U);
  // The freed slot is usable again.
  EXPECT_TRUE(g.add_edge(0, 2, 5.0F));
  EXPECT_TRUE(row_has(g, 2, 0, 5.0F));
}

TEST(Graph, ClearKeepsStorageAndCounters) {
  Graph g({.max_nodes = 2, .max_edges_per_node = 1});
  g.add_node({0, 0, 0});
  g.add_node({1, 0, 0});
  EXPECT_EQ(g.add_node({2, 0, 0}), kNoNode);
  ASSERT_TRUE(g.add_edge(0, 1, 1.0F));
  g.clear();
  EXPECT_EQ(g.node_count(), 0U);
  EXPECT_EQ(g.edge_count(), 0U);
  EXPECT_EQ(g.counters().nodes_dropped, 1U);
  EXPECT_EQ(g.capacity().max_nodes, 2U);
  // Full capacity again, with empty rows.
  EXPECT_EQ(g.add_node({5, 0, 0}), 0U);
  EXPECT_EQ(g.add_node({6, 0, 0}), 1U);
  EXPECT_TRUE(g.neighbours(0).empty());
  EXPECT_TRUE(g.neighbours(1).empty());
  EXPECT_EQ(g.position(0), Eigen::Vector3d(5, 0, 0));
  EXPECT_TRUE(g.add_edge(1, 0, 2.0F));
  EXPECT_EQ(g.edge_count(), 1U);
}

TEST(Graph, FullGraphCountsDroppedNodes) {
  Graph g({.max_nodes = 3, .max_edges_per_node = 2});
  for (int i = 0; i < 3; ++i) EXPECT_NE(g.add_node({0, 0, 0}), kNoNode);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(g.add_node({0, 0, 0}), kNoNode);
  EXPECT_EQ(g.node_count(), 3U);
  EXPECT_EQ(g.counters().nodes_dropped, 5U);
}

TEST(Graph, FullRowAtEitherEndCountsAndAddsNeitherDirection) {
  Graph g({.max_nodes = 6, .max_edges_per_node = 2});
  for (int i = 0; i < 6; ++i) g.add_node({double(i), 0, 0});
  ASSERT_TRUE(g.add_edge(0, 1, 1.0F));
  ASSERT_TRUE(g.add_edge(0, 2, 1.0F));
  // Row of 0 full: as the first and as the second end.
  EXPECT_FALSE(g.add_edge(0, 3, 1.0F));
  EXPECT_FALSE(g.add_edge(4, 0, 1.0F));
  EXPECT_EQ(g.counters().edges_dropped, 2U);
  EXPECT_TRUE(g.neighbours(3).empty());
  EXPECT_TRUE(g.neighbours(4).empty());
  EXPECT_EQ(g.neighbours(0).size(), 2U);
  EXPECT_EQ(g.edge_count(), 2U);
  // A repeated edge on a full row is still "there", not an overflow.
  EXPECT_TRUE(g.add_edge(0, 1, 1.0F));
  EXPECT_EQ(g.counters().edges_dropped, 2U);
  // Many more, never a crash.
  for (int k = 0; k < 1000; ++k) g.add_edge(0, static_cast<NodeId>(3 + k % 3), 1.0F);
  EXPECT_EQ(g.counters().edges_dropped, 1002U);
}

TEST(Graph, InvalidIdsSelfLoopsAndBadCostsAreRejected) {
  Graph g({.max_nodes = 4, .max_edges_per_node = 2});
  g.add_node({0, 0, 0});
  g.add_node({1, 0, 0});
  EXPECT_FALSE(g.add_edge(0, 0, 1.0F));
  EXPECT_FALSE(g.add_edge(0, 2, 1.0F)) << "2 is within capacity but not a node";
  EXPECT_FALSE(g.add_edge(kNoNode, 1, 1.0F));
  EXPECT_FALSE(g.add_edge(0, 1, -1.0F));
  EXPECT_FALSE(g.add_edge(0, 1, std::nanf("")));
  EXPECT_FALSE(g.add_edge(0, 1, INFINITY));
  EXPECT_EQ(g.counters().edges_rejected, 6U);
  EXPECT_EQ(g.counters().edges_dropped, 0U);
  EXPECT_EQ(g.edge_count(), 0U);
  EXPECT_TRUE(g.add_edge(0, 1, 0.0F)) << "zero cost is allowed";

  EXPECT_FALSE(g.remove_edge(0, 7));
  EXPECT_FALSE(g.remove_edge(kNoNode, 0));
  EXPECT_FALSE(g.remove_edge(1, 1));
  EXPECT_FALSE(g.has_edge(0, kNoNode));
  EXPECT_TRUE(g.neighbours(2).empty());
  EXPECT_TRUE(g.neighbours(kNoNode).empty());
  EXPECT_TRUE(g.position(2).array().isNaN().all());
  EXPECT_TRUE(g.position(kNoNode).array().isNaN().all());
  EXPECT_FALSE(g.valid(2));
  EXPECT_TRUE(g.valid(1));
}

TEST(Graph, ZeroCapacityIsUsable) {
  Graph g({.max_nodes = 0, .max_edges_per_node = 0});
  EXPECT_EQ(g.add_node({0, 0, 0}), kNoNode);
  EXPECT_FALSE(g.add_edge(0, 1, 1.0F));
  EXPECT_EQ(g.counters().nodes_dropped, 1U);
  Graph h({.max_nodes = 2, .max_edges_per_node = 0});
  h.add_node({0, 0, 0});
  h.add_node({1, 0, 0});
  EXPECT_FALSE(h.add_edge(0, 1, 1.0F));
  EXPECT_EQ(h.counters().edges_dropped, 1U);
}

}  // namespace
}  // namespace stage::graph
