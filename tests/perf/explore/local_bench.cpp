// Latency of the steps of local exploration (paper, Algorithm 1;
// docs/local_exploration.md) on a map built from a generated world: a
// tunnel network (seed 1, 0.2 m) swept by a VLP-16-like sensor every 0.5 m
// along the first passage; the steps run at the last sweep's pose with the
// default options. Run with --benchmark_format=json.
#include <benchmark/benchmark.h>

#include <memory>
#include <random>
#include <vector>

#include "stage/explore/local_steps.hpp"
#include "stage/explore/planning_space.hpp"
#include "stage/explore/sub_graph.hpp"
#include "stage/sim/generator.hpp"
#include "synthetic_scans.hpp"

namespace {

using namespace stage;

struct Fixture {
  explore::LocalExploreOptions options;
  std::unique_ptr<map::WorldModel> world;
  std::vector<Eigen::Vector3f> sweep;  // the last sweep, world frame
  explore::RobotPose robot;

  Fixture() {
    sim::GeneratorOptions g;
    g.type = sim::WorldType::kTunnelNetwork;
    g.seed = 1;
    const sim::GeneratedWorld gen = sim::generate_world(g);
    map::MapConfig c;
    c.max_hit_range_m = 30.0;
    c.max_free_range_m = 30.0;
    c.window_z_m = 8.0;
    c.robot_radius_m = 0.4;
    world = std::make_unique<map::WorldModel>(c);
    const auto caster = map::testing::octree_world(gen.world.tree(), 30.0);
    const sim::Passage& p = gen.layout.passages.front();
    const Eigen::Vector2d dir = (p.b - p.a).normalized();
    const double yaw = std::atan2(dir.y(), dir.x());
    map::testing::SensorModel m;
    m.azimuths = 900;
    const double length = std::min((p.b - p.a).norm(), 12.0);
    for (double s = 0.0; s <= length; s += 0.5) {
      const Eigen::Vector2d xy = p.a + s * dir;
      const double floor = p.floor_a_m + (p.floor_b_m - p.floor_a_m) * s / (p.b - p.a).norm();
      const Eigen::Isometry3d T = map::testing::pose_at(xy.x(), xy.y(), floor + 0.7, yaw);
      const auto points = map::testing::make_scan(caster, [&](double) { return T; }, m);
      world->integrate(map::ScanView{points, core::time_from_ns(0), core::time_from_ns(100'000'000)}, T);
      sweep.clear();
      for (const auto& q : points) sweep.push_back((T * Eigen::Vector3d(q.x, q.y, q.z)).cast<float>());
      robot = {T.translation(), yaw};
    }
    world->flush();
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

// Everything a local iteration needs, allocated once.
struct Iteration {
  Fixture& f = fixture();
  explore::PlanningSpaceTuner tuner{f.options.planning_space};
  explore::SubGraphBuilder builder{f.options, 1500};
  graph::Graph graph{graph::GraphCapacity{1500, 16}};
  graph::ShortestPaths paths{1500};
  graph::PointIndex index{f.options.frontier_nodes.max_frontiers};
  map::GainRays rays{f.options.frontier_nodes.gain_rays};
  std::vector<Eigen::Vector3f> frontiers = std::vector<Eigen::Vector3f>(f.options.frontier_nodes.max_frontiers);
  std::vector<explore::FrontierNode> fnodes = std::vector<explore::FrontierNode>(1500);
  std::vector<graph::NodeId> ids = std::vector<graph::NodeId>(1500);
  std::vector<Eigen::Vector3d> path = std::vector<Eigen::Vector3d>(1500);
  std::vector<Eigen::Vector3d> segment = std::vector<Eigen::Vector3d>(64);
  std::mt19937_64 rng{f.options.sampling.seed};
  explore::PlanningSpace space;
  std::size_t frontier_count = 0;
  explore::FrontierNodeCount fcount;
  explore::Candidate best;
  stage::control::RobotType type;

  explicit Iteration(stage::control::RobotType t) : type(t) {}
  explore::RobotBody body() const { return {type, 0.7}; }

  void tune() { space = tuner.tune(f.robot, f.sweep); }
  void query_frontiers() {
    const auto [lo, hi] = space.world_bounds();
    frontier_count = std::min(f.world->frontiers_in_box(lo, hi, frontiers), frontiers.size());
  }
  void build_index() { index.build(std::span<const Eigen::Vector3f>(frontiers.data(), frontier_count)); }
  void sample() { builder.sample_nodes(space, *f.world, body(), rng, graph); }
  void connect() { builder.form_connections(graph, *f.world, body()); }
  void frontier_nodes() {
    fcount = explore::mark_frontier_nodes(graph, index, *f.world, rays, f.robot, f.options.frontier_nodes,
                                          f.options.reward, fnodes);
  }
  void dijkstra() { paths.run(graph, 0); }
  std::size_t choose_and_segment() {
    best = explore::choose_candidate(graph, paths, std::span<const explore::FrontierNode>(fnodes.data(), fcount.written),
                                     f.robot, f.options.reward);
    const std::size_t n = best.node == graph::kNoNode ? 0 : explore::path_positions(graph, paths, best.node, ids, path);
    return explore::segment_path(std::span<const Eigen::Vector3d>(path.data(), n),
                                 explore::segment_length_m(space, f.options.segment), segment);
  }
  void all() {
    tune();
    query_frontiers();
    build_index();
    sample();
    connect();
    frontier_nodes();
    dijkstra();
    benchmark::DoNotOptimize(choose_and_segment());
  }
};

stage::control::RobotType type_of(const benchmark::State& state) {
  return state.range(0) == 0 ? stage::control::RobotType::kLegged : stage::control::RobotType::kAerial;
}

void report(benchmark::State& state, const Iteration& it) {
  state.counters["nodes"] = it.graph.node_count();
  state.counters["edges"] = it.graph.edge_count();
  state.counters["frontiers"] = static_cast<double>(it.frontier_count);
  state.counters["frontier_nodes"] = static_cast<double>(it.fcount.found);
  state.SetLabel(state.range(0) == 0 ? "legged" : "aerial");
}

// Each step timed alone, the steps before it run once outside the loop.
void BM_TunePlanningSpace(benchmark::State& state) {
  Iteration it(type_of(state));
  for (auto _ : state) it.tune();
  state.counters["points"] = static_cast<double>(it.f.sweep.size());
}
void BM_FrontiersInBox(benchmark::State& state) {
  Iteration it(type_of(state));
  it.tune();
  for (auto _ : state) it.query_frontiers();
  report(state, it);
}
void BM_PointIndexBuild(benchmark::State& state) {
  Iteration it(type_of(state));
  it.tune();
  it.query_frontiers();
  for (auto _ : state) it.build_index();
  report(state, it);
}
void BM_SampleNodes(benchmark::State& state) {
  Iteration it(type_of(state));
  it.tune();
  for (auto _ : state) it.sample();
  report(state, it);
}
void BM_FormConnections(benchmark::State& state) {
  Iteration it(type_of(state));
  it.tune();
  it.sample();
  for (auto _ : state) {
    state.PauseTiming();
    for (graph::NodeId n = 0; n < it.graph.node_count(); ++n) {
      while (!it.graph.neighbours(n).empty()) it.graph.remove_edge(n, it.graph.neighbours(n).front().to);
    }
    state.ResumeTiming();
    it.connect();
  }
  report(state, it);
}
void BM_FrontierNodesAndGain(benchmark::State& state) {
  Iteration it(type_of(state));
  it.tune();
  it.query_frontiers();
  it.build_index();
  it.sample();
  it.connect();
  for (auto _ : state) it.frontier_nodes();
  report(state, it);
}
void BM_Dijkstra(benchmark::State& state) {
  Iteration it(type_of(state));
  it.tune();
  it.sample();
  it.connect();
  for (auto _ : state) it.dijkstra();
  report(state, it);
}
void BM_CandidateAndSegment(benchmark::State& state) {
  Iteration it(type_of(state));
  it.all();
  for (auto _ : state) benchmark::DoNotOptimize(it.choose_and_segment());
  report(state, it);
}
void BM_LocalIteration(benchmark::State& state) {
  Iteration it(type_of(state));
  for (auto _ : state) it.all();
  report(state, it);
  state.counters["candidate"] = it.best.node == graph::kNoNode ? -1.0 : static_cast<double>(it.best.node);
}

BENCHMARK(BM_TunePlanningSpace)->Arg(0)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FrontiersInBox)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PointIndexBuild)->Arg(0)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SampleNodes)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FormConnections)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FrontierNodesAndGain)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Dijkstra)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CandidateAndSegment)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_LocalIteration)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
