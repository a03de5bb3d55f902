// DijkstraPathsToFrontierNodes: single-source shortest paths with an indexed
// binary heap over preallocated arrays (docs/graph.md).
#include "stage/graph/dijkstra.hpp"

#include <limits>
#include <utility>

namespace stage::graph {

namespace {
constexpr std::uint32_t kNotQueued = 0xFFFFFFFFu;
constexpr std::uint32_t kSettled = 0xFFFFFFFEu;
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

ShortestPaths::ShortestPaths(std::uint32_t max_nodes)
    : max_nodes_(max_nodes),
      distance_(max_nodes, kInf),
      previous_(max_nodes, kNoNode),
      heap_(max_nodes, kNoNode),
      heap_pos_(max_nodes, kNotQueued) {}

bool ShortestPaths::heap_less(std::uint32_t i, std::uint32_t j) const noexcept {
  const NodeId a = heap_[i];
  const NodeId b = heap_[j];
  if (distance_[a] != distance_[b]) return distance_[a] < distance_[b];
  return a < b;
}

void ShortestPaths::heap_swap(std::uint32_t i, std::uint32_t j) noexcept {
  std::swap(heap_[i], heap_[j]);
  heap_pos_[heap_[i]] = i;
  heap_pos_[heap_[j]] = j;
}

void ShortestPaths::sift_up(std::uint32_t i) noexcept {
  while (i > 0) {
    const std::uint32_t parent = (i - 1) / 2;
    if (!heap_less(i, parent)) break;
    heap_swap(i, parent);
    i = parent;
  }
}

void ShortestPaths::sift_down(std::uint32_t i) noexcept {
  for (;;) {
    const std::uint32_t l = 2 * i + 1;
    if (l >= heap_size_) break;
    std::uint32_t best = l;
    if (l + 1 < heap_size_ && heap_less(l + 1, l)) best = l + 1;
    if (!heap_less(best, i)) break;
    heap_swap(i, best);
    i = best;
  }
}

void ShortestPaths::push_or_decrease(NodeId n) noexcept {
  if (heap_pos_[n] == kNotQueued) {
    heap_[heap_size_] = n;
    heap_pos_[n] = heap_size_;
    ++heap_size_;
  }
  sift_up(heap_pos_[n]);
}

NodeId ShortestPaths::pop_min() noexcept {
  const NodeId top = heap_[0];
  --heap_size_;
  if (heap_size_ > 0) {
    heap_[0] = heap_[heap_size_];
    heap_pos_[heap_[0]] = 0;
    sift_down(0);
  }
  heap_pos_[top] = kSettled;
  return top;
}

void ShortestPaths::run(const Graph& g, NodeId source) noexcept {
  // Reset what the previous run touched and what this one will use.
  const std::uint32_t n = g.node_count() > max_nodes_ ? max_nodes_ : g.node_count();
  const std::uint32_t reset = n > node_count_ ? n : node_count_;
  for (std::uint32_t i = 0; i < reset; ++i) {
    distance_[i] = kInf;
    previous_[i] = kNoNode;
    heap_pos_[i] = kNotQueued;
  }
  heap_size_ = 0;
  node_count_ = n;
  source_ = source;
  ok_ = g.node_count() <= max_nodes_ && g.valid(source);
  if (!ok_) {
    node_count_ = 0;
    return;
  }

  distance_[source] = 0.0;
  push_or_decrease(source);
  while (heap_size_ > 0) {
    const NodeId u = pop_min();
    const double du = distance_[u];
    for (const Edge& e : g.neighbours(u)) {
      if (heap_pos_[e.to] == kSettled) continue;
      const double d = du + static_cast<double>(e.cost);
      if (d < distance_[e.to]) {
        distance_[e.to] = d;
        previous_[e.to] = u;
        push_or_decrease(e.to);
      }
    }
  }
}

bool ShortestPaths::reached(NodeId n) const noexcept { return n < node_count_ && distance_[n] < kInf; }

double ShortestPaths::distance(NodeId n) const noexcept { return n < node_count_ ? distance_[n] : kInf; }

NodeId ShortestPaths::previous(NodeId n) const noexcept { return n < node_count_ ? previous_[n] : kNoNode; }

std::size_t ShortestPaths::path_to(NodeId target, std::span<NodeId> out) const noexcept {
  if (!reached(target)) return 0;
  std::size_t count = 1;
  for (NodeId v = target; v != source_; v = previous_[v]) ++count;
  if (count > out.size()) return 0;
  std::size_t i = count;
  for (NodeId v = target;; v = previous_[v]) {
    out[--i] = v;
    if (v == source_) break;
  }
  return count;
}

}  // namespace stage::graph
