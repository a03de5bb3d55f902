// DijkstraPathsToFrontierNodes: single-source shortest paths with an indexed
// binary heap over preallocated arrays (docs/graph.md).
#include "stage/graph/dijkstra.hpp"

#include <cassert>
#include <limits>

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
      heap_(max_nodes, HeapEntry{kInf, kNoNode}),
      heap_pos_(max_nodes, kNotQueued) {}

// The hole at i moves up until e fits there.
void ShortestPaths::sift_up(std::uint32_t i, HeapEntry e) noexcept {
  while (i > 0) {
    const std::uint32_t parent = (i - 1) / 2;
    if (!before(e, heap_[parent])) break;
    heap_[i] = heap_[parent];
    heap_pos_[heap_[i].node] = i;
    i = parent;
  }
  heap_[i] = e;
  heap_pos_[e.node] = i;
}

// The hole at i moves down until e fits there.
void ShortestPaths::sift_down(std::uint32_t i, HeapEntry e) noexcept {
  for (;;) {
    std::uint32_t child = 2 * i + 1;
    if (child >= heap_size_) break;
    if (child + 1 < heap_size_ && before(heap_[child + 1], heap_[child])) ++child;
    if (!before(heap_[child], e)) break;
    heap_[i] = heap_[child];
    heap_pos_[heap_[i].node] = i;
    i = child;
  }
  heap_[i] = e;
  heap_pos_[e.node] = i;
}

void ShortestPaths::push_or_decrease(NodeId n, double d) noexcept {
  std::uint32_t i = heap_pos_[n];
  assert(i != kSettled);
  if (i == kNotQueued) i = heap_size_++;
  sift_up(i, HeapEntry{d, n});
}

NodeId ShortestPaths::pop_min() noexcept {
  const NodeId top = heap_[0].node;
  heap_pos_[top] = kSettled;
  --heap_size_;
  if (heap_size_ > 0) sift_down(0, heap_[heap_size_]);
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
  push_or_decrease(source, 0.0);
  while (heap_size_ > 0) {
    const NodeId u = pop_min();
    const double du = distance_[u];
    // A settled node never passes the test below (costs are >= 0), so it
    // needs no check of its own.
    for (const Edge& e : g.neighbours(u)) {
      const double d = du + static_cast<double>(e.cost);
      if (d < distance_[e.to]) {
        distance_[e.to] = d;
        previous_[e.to] = u;
        push_or_decrease(e.to, d);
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
