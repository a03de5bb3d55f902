// The sub-graph S_G^i of the STAGE paper's local exploration (DESIGN.md
// section 2, steps FormConnections and BuildSubGraph; docs/graph.md): an
// undirected graph in fixed storage, node positions plus one adjacency row
// of max_edges_per_node entries per node, sized once from config.
//
// Real-time safety: the constructor allocates (not real-time safe); every
// other member is noexcept and allocates nothing. A full graph or a full
// adjacency row is counted in counters(), never a crash. Invalid ids are
// tolerated: position() gives a NaN vector, neighbours() an empty span.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

namespace stage::graph {

using NodeId = std::uint32_t;
inline constexpr NodeId kNoNode = 0xFFFFFFFFu;

struct GraphCapacity {
  std::uint32_t max_nodes = 1500;          ///< the paper's "at most 1500 local samples"
  std::uint32_t max_edges_per_node = 16;   ///< fixed-size adjacency row per node
};

struct Edge {
  NodeId to = kNoNode;
  float cost = 0.0F;  ///< [m] length
};

struct GraphCounters {
  std::uint64_t nodes_dropped = 0;   ///< add_node on a full graph
  std::uint64_t edges_dropped = 0;   ///< add_edge with a full adjacency row (either end)
  std::uint64_t edges_rejected = 0;  ///< add_edge with a == b, an invalid id, or a cost that is NaN, infinite or negative
};

class Graph {
 public:
  /// Allocates max_nodes positions and max_nodes * max_edges_per_node edges.
  explicit Graph(const GraphCapacity& capacity);

  /// Removes every node and edge; keeps the storage and the counters.
  void clear() noexcept;
  /// The new node's id (ids are 0..node_count()-1, in order); kNoNode when full (counted).
  NodeId add_node(const Eigen::Vector3d& position) noexcept;
  /// Adds a-b in both directions. False when a row is full (counted in
  /// edges_dropped; neither direction is added) or when a == b, an id is
  /// invalid or the cost is not a finite value >= 0 (counted in
  /// edges_rejected). A repeated edge is not added twice and keeps its first
  /// cost (returns true).
  bool add_edge(NodeId a, NodeId b, float cost) noexcept;
  /// Removes a-b in both directions; false if absent. O(max_edges_per_node):
  /// the last entry of each row moves into the freed slot.
  bool remove_edge(NodeId a, NodeId b) noexcept;
  /// True when a-b is an edge.
  bool has_edge(NodeId a, NodeId b) const noexcept;

  std::uint32_t node_count() const noexcept { return node_count_; }
  std::uint32_t edge_count() const noexcept { return edge_count_; }  ///< undirected edges
  bool valid(NodeId n) const noexcept { return n < node_count_; }
  /// The node's position; a NaN vector for an invalid id.
  const Eigen::Vector3d& position(NodeId n) const noexcept;
  /// The node's edges, in no particular order; empty for an invalid id.
  std::span<const Edge> neighbours(NodeId n) const noexcept;
  const GraphCapacity& capacity() const noexcept { return capacity_; }
  const GraphCounters& counters() const noexcept { return counters_; }

 private:
  Edge* row(NodeId n) noexcept { return edges_.data() + static_cast<std::size_t>(n) * capacity_.max_edges_per_node; }
  const Edge* row(NodeId n) const noexcept {
    return edges_.data() + static_cast<std::size_t>(n) * capacity_.max_edges_per_node;
  }
  bool remove_directed(NodeId from, NodeId to) noexcept;

  GraphCapacity capacity_;
  std::vector<Eigen::Vector3d> positions_;  ///< max_nodes entries
  std::vector<Edge> edges_;                 ///< max_nodes rows of max_edges_per_node
  std::vector<std::uint32_t> degree_;       ///< used entries of each row
  std::uint32_t node_count_ = 0;
  std::uint32_t edge_count_ = 0;
  GraphCounters counters_;
};

}  // namespace stage::graph
