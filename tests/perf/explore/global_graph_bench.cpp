// Cost of one UpdateGlobalGraph (paper, Algorithm 2: InsertSubGraphs,
// DetectOverlap, FormConnections on the overlap; docs/local_exploration.md,
// "Global graph") as G_G grows: a typical sub-graph (about 300 nodes and
// 1000 edges, seeded, in a 12 m x 12 m x 2 m planning space) inserted into a
// G_G pre-filled to 1k, 20k and 100k global nodes by the sub-graphs before it
// along a long tunnel-like path (one every 3 m, so consecutive planning
// spaces overlap by 9 m). The timed sub-graph is the next one along the
// path. The collision check is a cheap deterministic functor: edges crossing
// synthetic pillars beside the path are refused.
//
// The path, the pillars and the sub-graphs' seeds repeat every 60 m (20
// sub-graphs), and the fill stops where the next sub-graph is the 7th of a
// period: at every size the timed update meets the same neighbourhood and
// does the same work (the counters are equal), so only G_G's size differs.
// Each iteration restores the pre-filled G_G by copy-assignment (untimed; it
// reuses the storage). The claim: the time depends on the sub-graph and the
// overlap, not on G_G's size (docs/perf/global_graph.md: the 100k / 1k time
// ratio, target <= 1.2). Run with taskset -c 1 and --benchmark_repetitions=5.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <map>
#include <memory>

#include "stage/explore/global_graph.hpp"
#include "synthetic_sub_graphs.hpp"

namespace {

using namespace stage;

constexpr std::uint32_t kDraws = 310;    // ~300 nodes after the 0.3 m spacing
constexpr std::uint32_t kNearest = 6;    // edges tried per node: ~1000 edges
constexpr std::uint32_t kMaxGlobalNodes = 120000;
// Sub-graphs per period of the path (kTunnelPeriodM / 3 m).
constexpr std::uint32_t kPeriod = 20;

explore::GlobalGraphOptions options() {
  explore::GlobalGraphOptions o;
  o.max_nodes = kMaxGlobalNodes;  // the same storage at every fill level
  return o;
}

// The i-th sub-graph along the path, its edges free of the pillars; the
// seeds repeat with the path's period.
void sub_graph(std::uint32_t i, graph::Graph& out) {
  explore::testing::random_sub_graph(explore::testing::tunnel_space(i), 1000 + i % kPeriod, kDraws, 0.3, kNearest, 2.0,
                                     explore::testing::Pillars{}, out);
}

// A G_G and the sub-graph to insert next, with its planning space.
struct Prefilled {
  explore::GlobalGraph gg{options(), kDraws};
  graph::Graph sub{graph::GraphCapacity{kDraws, 32}};
  explore::PlanningSpace space;
  std::uint32_t index = 0;  // the timed sub-graph's place along the path

  void insert(std::uint32_t i) {
    sub_graph(i, sub);
    gg.insert_sub_graph(sub, explore::testing::tunnel_space(i), explore::testing::Pillars{});
  }
  void time_next(std::uint32_t i) {
    index = i;
    sub_graph(i, sub);
    space = explore::testing::tunnel_space(i);
  }
};

// G_G filled along the path to at least `target` nodes, and on to the 7th
// sub-graph of a period; the timed sub-graph is the next one.
std::unique_ptr<Prefilled> along_path(std::uint32_t target) {
  auto p = std::make_unique<Prefilled>();
  std::uint32_t i = 0;
  for (; p->gg.graph().node_count() < target || i % kPeriod != 6; ++i) p->insert(i);
  p->time_next(i);
  return p;
}

// The timed call, on its own (not inlined) so that valgrind can count its
// instructions alone: --toggle-collect='*timed_insert*'.
[[gnu::noinline]] explore::GlobalUpdate timed_insert(explore::GlobalGraph& gg, const Prefilled& pre,
                                                     const explore::testing::Pillars& pillars) {
  return gg.insert_sub_graph(pre.sub, pre.space, pillars);
}

void BM_InsertSubGraph(benchmark::State& state) {
  static std::map<std::uint32_t, std::unique_ptr<Prefilled>> cache;
  auto& slot = cache[static_cast<std::uint32_t>(state.range(0))];
  if (!slot) slot = along_path(static_cast<std::uint32_t>(state.range(0)));
  const Prefilled& pre = *slot;
  const explore::testing::Pillars pillars;
  explore::GlobalGraph work = pre.gg;
  explore::GlobalUpdate u;
  for (auto _ : state) {
    state.PauseTiming();
    work = pre.gg;  // same sizes: no allocation
    state.ResumeTiming();
    u = timed_insert(work, pre, pillars);
    benchmark::DoNotOptimize(u);
  }
  state.counters["gg_nodes"] = pre.gg.graph().node_count();
  state.counters["gg_edges"] = pre.gg.graph().edge_count();
  state.counters["sub_nodes"] = pre.sub.node_count();
  state.counters["sub_edges"] = pre.sub.edge_count();
  state.counters["checks"] = u.collision_checks;
  state.counters["merged_checks"] = u.merged_checks;
  state.counters["overlap"] = u.overlap_nodes;
  state.counters["inserted"] = u.inserted;
  state.counters["merged"] = u.merged;
  state.counters["reused"] = u.edges_reused;
  state.counters["added"] = u.edges_added;
  state.counters["rejected"] = u.edges_rejected;
  state.counters["dropped"] = u.edges_dropped;
  state.counters["path_index"] = pre.index;
}

BENCHMARK(BM_InsertSubGraph)->Arg(1000)->Arg(20000)->Arg(100000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
