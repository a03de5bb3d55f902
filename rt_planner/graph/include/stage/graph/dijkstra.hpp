// DijkstraPathsToFrontierNodes of the STAGE paper (DESIGN.md section 2,
// local step 8 and global step 4; docs/graph.md): single-source shortest
// paths over a Graph, with an indexed binary heap (decrease-key) in arrays
// preallocated for max_nodes, reused between runs.
//
// Real-time safety: the constructor allocates (not real-time safe); run()
// and every query are noexcept and allocate nothing.
// Ties: nodes are settled in order of (distance, id) and a predecessor is
// replaced only by a strictly shorter path, so among equally short paths the
// one through the earliest settled predecessor wins: the result is
// deterministic for a given graph.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "stage/graph/graph.hpp"

namespace stage::graph {

class ShortestPaths {
 public:
  /// Allocates the distance, predecessor and heap arrays for max_nodes nodes.
  explicit ShortestPaths(std::uint32_t max_nodes);

  /// Distances from source to every node of g. Nothing is reached (ok() is
  /// false) when source is not a node of g or g has more than max_nodes
  /// nodes. O((V + E) log V).
  void run(const Graph& g, NodeId source) noexcept;
  /// False when the last run was refused (invalid source, graph too large) or none ran yet.
  bool ok() const noexcept { return ok_; }
  NodeId source() const noexcept { return source_; }
  std::uint32_t max_nodes() const noexcept { return max_nodes_; }

  bool reached(NodeId n) const noexcept;
  /// [m] +inf when not reached.
  double distance(NodeId n) const noexcept;
  /// kNoNode at the source and for an unreached node.
  NodeId previous(NodeId n) const noexcept;
  /// The path source..target (inclusive, in that order) into out; returns the
  /// node count, 0 when unreached or out is too small. O(path length).
  std::size_t path_to(NodeId target, std::span<NodeId> out) const noexcept;

 private:
  bool heap_less(std::uint32_t i, std::uint32_t j) const noexcept;
  void heap_swap(std::uint32_t i, std::uint32_t j) noexcept;
  void sift_up(std::uint32_t i) noexcept;
  void sift_down(std::uint32_t i) noexcept;
  void push_or_decrease(NodeId n) noexcept;
  NodeId pop_min() noexcept;

  std::uint32_t max_nodes_;
  std::uint32_t node_count_ = 0;  ///< nodes of the last run's graph
  NodeId source_ = kNoNode;
  bool ok_ = false;
  std::vector<double> distance_;
  std::vector<NodeId> previous_;
  std::vector<NodeId> heap_;               ///< binary min-heap of node ids
  std::vector<std::uint32_t> heap_pos_;    ///< position in heap_, kNotQueued, or kSettled
  std::uint32_t heap_size_ = 0;
};

}  // namespace stage::graph
