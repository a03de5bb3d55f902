// The graph library's real-time paths allocate nothing after construction
// (docs/graph.md "Real-time safety"): Graph add/remove/clear, ShortestPaths
// run/path_to, PointIndex count_within; counted by stage::alloc_guard
// (operator new and malloc). PointIndex::build does allocate (nanoflann's
// node pool): its count per build is measured and recorded here.
#include <gtest/gtest.h>

#include <array>
#include <random>
#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/graph/dijkstra.hpp"
#include "stage/graph/point_index.hpp"

namespace stage::graph {
namespace {

void sink(std::size_t v) { asm volatile("" : : "g"(v) : "memory"); }

std::vector<Eigen::Vector3f> random_points(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-10.0F, 10.0F);
  std::vector<Eigen::Vector3f> p(n);
  for (auto& v : p) v = {u(rng), u(rng), u(rng)};
  return p;
}

TEST(GraphNoAllocation, GuardSeesARealAllocation) {
  core::AllocationGuard guard;
  auto* v = new std::vector<int>(10);
  asm volatile("" : : "g"(v) : "memory");
  delete v;
  EXPECT_GE(guard.allocations(), 1U);
}

TEST(GraphNoAllocation, GraphAndShortestPathsAllocateNothing) {
  const GraphCapacity cap{.max_nodes = 1500, .max_edges_per_node = 16};
  Graph g(cap);
  ShortestPaths sp(cap.max_nodes);
  std::array<NodeId, 1500> path{};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 20.0);
  std::vector<Eigen::Vector3d> positions(1600);
  for (auto& p : positions) p = {u(rng), u(rng), 0.0};

  core::AllocationGuard guard;
  for (int round = 0; round < 3; ++round) {
    g.clear();
    for (const auto& p : positions) g.add_node(p);  // 100 over capacity: counted
    for (NodeId a = 0; a < g.node_count(); ++a) {
      for (NodeId k = 1; k <= 20; ++k) {  // more than a row holds: counted
        const NodeId b = (a + k * 37) % g.node_count();
        g.add_edge(a, b, static_cast<float>((g.position(a) - g.position(b)).norm()));
      }
    }
    for (NodeId a = 0; a < g.node_count(); a += 5) g.remove_edge(a, (a + 37) % g.node_count());
    g.add_edge(0, 0, 1.0F);
    g.remove_edge(kNoNode, 3);
    sp.run(g, static_cast<NodeId>(round));
    for (NodeId t = 0; t < g.node_count(); t += 50) sink(sp.path_to(t, path));
    sink(sp.path_to(g.node_count() - 1, std::span<NodeId>(path.data(), 1)));
    sink(static_cast<std::size_t>(sp.distance(7)));
  }
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_EQ(guard.deallocations(), 0U);
  EXPECT_GT(g.counters().nodes_dropped, 0U);
  EXPECT_GT(g.counters().edges_dropped, 0U);
  EXPECT_TRUE(sp.ok());
}

TEST(GraphNoAllocation, CountWithinAllocatesNothing) {
  const auto pts = random_points(20000, 11);
  PointIndex index(20000);
  index.build(pts);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  std::vector<Eigen::Vector3d> centres(1500);
  for (auto& c : centres) c = {u(rng), u(rng), u(rng)};

  core::AllocationGuard guard;
  std::size_t total = 0;
  for (const auto& c : centres) {
    total += index.count_within(c, 0.5);
    total += index.count_within(c, 3.0);
    total += index.count_within_linear(c, 0.5);
  }
  EXPECT_EQ(guard.allocations(), 0U);
  EXPECT_EQ(guard.deallocations(), 0U);
  EXPECT_GT(total, 0U);
}

// Not real-time safe, by design: measured so that docs/graph.md can state it.
TEST(GraphNoAllocation, BuildAllocatesOnlyNanoflannsNodePool) {
  if (!core::c_allocator_counted()) GTEST_SKIP() << "nanoflann's pool uses malloc, not counted under this sanitizer";
  for (const std::size_t n : {1000U, 20000U}) {
    const auto pts = random_points(n, 17);
    PointIndex index(n);
    index.build(pts);  // the first build: nothing to free yet
    std::uint64_t first = 0;
    for (int k = 0; k < 3; ++k) {
      core::AllocationGuard guard;
      index.build(pts);
      if (k == 0) first = guard.allocations();
      EXPECT_EQ(guard.allocations(), first) << "the same points take the same blocks";
      EXPECT_EQ(guard.allocations(), guard.deallocations()) << "a rebuild frees what the last build took";
    }
    EXPECT_GT(first, 0U);
    // Blocks of 8 KiB: a small fraction of the point count.
    EXPECT_LT(first, n / 40 + 2) << n;
    RecordProperty("allocations_per_build_" + std::to_string(n), static_cast<int>(first));
    std::printf("PointIndex::build of %zu points: %llu allocations (nanoflann node pool)\n", n,
                static_cast<unsigned long long>(first));
  }
}

}  // namespace
}  // namespace stage::graph
