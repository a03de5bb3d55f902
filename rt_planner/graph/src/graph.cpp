// Fixed-storage undirected graph (FormConnections, BuildSubGraph; docs/graph.md).
#include "stage/graph/graph.hpp"

#include <cmath>
#include <limits>

namespace stage::graph {

namespace {
const Eigen::Vector3d kNanPosition = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
}  // namespace

Graph::Graph(const GraphCapacity& capacity)
    : capacity_(capacity),
      positions_(capacity.max_nodes, Eigen::Vector3d::Zero()),
      edges_(static_cast<std::size_t>(capacity.max_nodes) * capacity.max_edges_per_node),
      degree_(capacity.max_nodes, 0U) {}

void Graph::clear() noexcept {
  for (std::uint32_t n = 0; n < node_count_; ++n) degree_[n] = 0;
  node_count_ = 0;
  edge_count_ = 0;
}

NodeId Graph::add_node(const Eigen::Vector3d& position) noexcept {
  if (node_count_ >= capacity_.max_nodes) {
    ++counters_.nodes_dropped;
    return kNoNode;
  }
  const NodeId n = node_count_++;
  positions_[n] = position;
  degree_[n] = 0;
  return n;
}

bool Graph::has_edge(NodeId a, NodeId b) const noexcept {
  if (!valid(a) || !valid(b)) return false;
  // Scan the shorter row.
  if (degree_[b] < degree_[a]) std::swap(a, b);
  const Edge* r = row(a);
  for (std::uint32_t i = 0; i < degree_[a]; ++i) {
    if (r[i].to == b) return true;
  }
  return false;
}

bool Graph::add_edge(NodeId a, NodeId b, float cost) noexcept {
  if (a == b || !valid(a) || !valid(b) || !std::isfinite(cost) || cost < 0.0F) {
    ++counters_.edges_rejected;
    return false;
  }
  if (has_edge(a, b)) return true;
  if (degree_[a] >= capacity_.max_edges_per_node || degree_[b] >= capacity_.max_edges_per_node) {
    ++counters_.edges_dropped;
    return false;
  }
  row(a)[degree_[a]++] = Edge{b, cost};
  row(b)[degree_[b]++] = Edge{a, cost};
  ++edge_count_;
  return true;
}

bool Graph::remove_directed(NodeId from, NodeId to) noexcept {
  Edge* r = row(from);
  const std::uint32_t d = degree_[from];
  for (std::uint32_t i = 0; i < d; ++i) {
    if (r[i].to == to) {
      r[i] = r[d - 1];
      degree_[from] = d - 1;
      return true;
    }
  }
  return false;
}

bool Graph::remove_edge(NodeId a, NodeId b) noexcept {
  if (a == b || !valid(a) || !valid(b)) return false;
  if (!remove_directed(a, b)) return false;
  remove_directed(b, a);  // present too: rows are only ever changed in pairs
  --edge_count_;
  return true;
}

const Eigen::Vector3d& Graph::position(NodeId n) const noexcept {
  return valid(n) ? positions_[n] : kNanPosition;
}

std::span<const Edge> Graph::neighbours(NodeId n) const noexcept {
  if (!valid(n)) return {};
  return {row(n), degree_[n]};
}

}  // namespace stage::graph
