// The graph library's planner-iteration costs (docs/graph.md "Benchmarks"):
//   BM_ShortestPaths          ShortestPaths::run on a 1500-node sub-graph of
//                             ~16 edges per node (the paper's local sample cap)
//   BM_BaselineDijkstraStd    the same search written plainly: adjacency as
//                             std::vector<std::vector<>>, std::priority_queue
//                             with lazy deletion, buffers allocated per run
//   BM_PointIndexBuildQuery   PointIndex::build on 20k frontier-like points,
//                             then count_within at 1500 node positions
//   BM_BaselineLinearScan     the same 1500 counts by a linear scan over the
//                             20k points (what the authors' research code does)
// Nodes and points: seeded uniform in a 24 x 24 x 6 m box (the local planning
// space). Counters: p50/p99/max wall time per iteration [us], allocations per
// iteration (needs stage::alloc_guard), and the workload's size.
#include <benchmark/benchmark.h>

#include "../../support/allocation_count.hpp"

#include <algorithm>
#include <cstdint>
#include <functional>
#include <limits>
#include <queue>
#include <random>
#include <utility>
#include <vector>

#include "stage/core/time.hpp"
#include "stage/graph/dijkstra.hpp"
#include "stage/graph/point_index.hpp"

namespace {

using namespace stage::graph;
using stage::test_support::allocations_now;

constexpr std::uint32_t kNodes = 1500;
constexpr std::uint32_t kEdgesPerNode = 16;
constexpr std::size_t kPoints = 20000;

Eigen::Vector3d random_in_box(std::mt19937& rng) {
  std::uniform_real_distribution<double> xy(-12.0, 12.0);
  std::uniform_real_distribution<double> z(-3.0, 3.0);
  const double x = xy(rng);
  const double y = xy(rng);
  return {x, y, z(rng)};
}

// Each node is connected to its nearest others until its row is full (an
// edge to a node whose row is full is dropped), costs are lengths.
const Graph& sub_graph() {
  static const Graph g = [] {
    Graph graph({.max_nodes = kNodes, .max_edges_per_node = kEdgesPerNode});
    std::mt19937 rng(2024);
    for (std::uint32_t i = 0; i < kNodes; ++i) graph.add_node(random_in_box(rng));
    std::vector<std::pair<double, NodeId>> by_distance;
    for (NodeId a = 0; a < kNodes; ++a) {
      by_distance.clear();
      for (NodeId b = 0; b < kNodes; ++b) {
        if (b != a) by_distance.emplace_back((graph.position(a) - graph.position(b)).norm(), b);
      }
      std::sort(by_distance.begin(), by_distance.end());
      for (const auto& [d, b] : by_distance) {
        if (graph.neighbours(a).size() >= kEdgesPerNode) break;
        graph.add_edge(a, b, static_cast<float>(d));
      }
    }
    return graph;
  }();
  return g;
}

const std::vector<Eigen::Vector3f>& points() {
  static const std::vector<Eigen::Vector3f> p = [] {
    std::mt19937 rng(77);
    std::vector<Eigen::Vector3f> v(kPoints);
    for (auto& q : v) q = random_in_box(rng).cast<float>();
    return v;
  }();
  return p;
}

struct Timings {
  std::vector<double> us;
  std::uint64_t allocs0 = allocations_now();
  std::uint64_t iterations = 0;

  Timings() { us.reserve(1 << 18); }
  void add(double v) {
    if (us.size() < us.capacity()) us.push_back(v);
    ++iterations;
  }
  void report(benchmark::State& state) {
    const std::uint64_t allocs = allocations_now() - allocs0;
    std::sort(us.begin(), us.end());
    auto pct = [&](double p) {
      return us.empty() ? 0.0 : us[static_cast<std::size_t>(p / 100.0 * static_cast<double>(us.size() - 1))];
    };
    state.counters["p50_us"] = pct(50);
    state.counters["p99_us"] = pct(99);
    state.counters["max_us"] = us.empty() ? 0.0 : us.back();
    state.counters["allocs_per_iter"] =
        iterations ? static_cast<double>(allocs) / static_cast<double>(iterations) : 0.0;
  }
};

template <class F>
double timed_us(F&& f) {
  const auto t0 = stage::core::MonotonicClock::now();
  f();
  return stage::core::to_us(stage::core::MonotonicClock::now() - t0);
}

void BM_ShortestPaths(benchmark::State& state) {
  const Graph& g = sub_graph();
  ShortestPaths sp(kNodes);
  NodeId source = 0;
  Timings t;
  for (auto _ : state) {
    const double us = timed_us([&] { sp.run(g, source); });
    benchmark::DoNotOptimize(sp.distance(kNodes - 1));
    state.SetIterationTime(us * 1e-6);
    t.add(us);
    source = (source + 97) % kNodes;
  }
  t.report(state);
  state.counters["nodes"] = g.node_count();
  state.counters["edges_per_node"] = 2.0 * g.edge_count() / g.node_count();
}

// A textbook Dijkstra, as one writes it without a real-time budget.
void baseline_dijkstra(const std::vector<std::vector<std::pair<NodeId, float>>>& adj, NodeId source,
                       std::vector<double>& dist, std::vector<NodeId>& prev) {
  dist.assign(adj.size(), std::numeric_limits<double>::infinity());
  prev.assign(adj.size(), kNoNode);
  using Item = std::pair<double, NodeId>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  dist[source] = 0.0;
  queue.emplace(0.0, source);
  while (!queue.empty()) {
    const auto [d, u] = queue.top();
    queue.pop();
    if (d > dist[u]) continue;
    for (const auto& [v, c] : adj[u]) {
      const double nd = d + static_cast<double>(c);
      if (nd < dist[v]) {
        dist[v] = nd;
        prev[v] = u;
        queue.emplace(nd, v);
      }
    }
  }
}

void BM_BaselineDijkstraStd(benchmark::State& state) {
  const Graph& g = sub_graph();
  std::vector<std::vector<std::pair<NodeId, float>>> adj(g.node_count());
  for (NodeId a = 0; a < g.node_count(); ++a) {
    for (const Edge& e : g.neighbours(a)) adj[a].emplace_back(e.to, e.cost);
  }
  NodeId source = 0;
  Timings t;
  for (auto _ : state) {
    const double us = timed_us([&] {
      std::vector<double> dist;
      std::vector<NodeId> prev;
      baseline_dijkstra(adj, source, dist, prev);
      benchmark::DoNotOptimize(dist.back());
    });
    state.SetIterationTime(us * 1e-6);
    t.add(us);
    source = (source + 97) % kNodes;
  }
  t.report(state);
  state.counters["nodes"] = g.node_count();
}

// Query centres: the sub-graph's nodes; radius [cm] from the benchmark's argument.
void BM_PointIndexBuildQuery(benchmark::State& state) {
  const Graph& g = sub_graph();
  const double radius_m = static_cast<double>(state.range(0)) * 0.01;
  PointIndex index(kPoints);
  std::vector<double> build_us;
  std::vector<double> query_us;
  build_us.reserve(1 << 16);
  query_us.reserve(1 << 16);
  std::size_t found = 0;
  Timings t;
  for (auto _ : state) {
    const double b = timed_us([&] { index.build(points()); });
    const double q = timed_us([&] {
      found = 0;
      for (NodeId n = 0; n < g.node_count(); ++n) found += index.count_within(g.position(n), radius_m);
    });
    benchmark::DoNotOptimize(found);
    state.SetIterationTime((b + q) * 1e-6);
    t.add(b + q);
    if (build_us.size() < build_us.capacity()) {
      build_us.push_back(b);
      query_us.push_back(q);
    }
  }
  t.report(state);
  std::sort(build_us.begin(), build_us.end());
  std::sort(query_us.begin(), query_us.end());
  state.counters["build_p50_us"] = build_us.empty() ? 0.0 : build_us[build_us.size() / 2];
  state.counters["queries_p50_us"] = query_us.empty() ? 0.0 : query_us[query_us.size() / 2];
  state.counters["mean_count"] = static_cast<double>(found) / g.node_count();
  state.counters["points"] = static_cast<double>(index.size());
}

void BM_BaselineLinearScan(benchmark::State& state) {
  const Graph& g = sub_graph();
  const double radius_m = static_cast<double>(state.range(0)) * 0.01;
  PointIndex index(kPoints);
  index.build(points());  // only as the point store: count_within_linear never reads the tree
  std::size_t found = 0;
  Timings t;
  for (auto _ : state) {
    const double us = timed_us([&] {
      found = 0;
      for (NodeId n = 0; n < g.node_count(); ++n) found += index.count_within_linear(g.position(n), radius_m);
    });
    benchmark::DoNotOptimize(found);
    state.SetIterationTime(us * 1e-6);
    t.add(us);
  }
  t.report(state);
  state.counters["mean_count"] = static_cast<double>(found) / g.node_count();
  state.counters["points"] = static_cast<double>(index.size());
}

BENCHMARK(BM_ShortestPaths)->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BaselineDijkstraStd)->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PointIndexBuildQuery)->Arg(100)->Arg(200)->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BaselineLinearScan)->Arg(100)->Arg(200)->UseManualTime()->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
