// Benchmarks of stage::map; what they measure and the figures: docs/perf/map.md
// ("What is measured", "Results").
//
// BM_Integrate/<impl>/<res>/<world>: latency per VLP-16 revolution (16 rings
//   x 1800 azimuths) on the same world-frame rays, kIntegrateIterations
//   passes over a fresh map for every <impl>:
//   - stock_default: OcTree::insertPointCloud(lazy_eval=false,
//     discretize=false), stock's default (inner nodes updated and pruned per
//     voxel);
//   - stock_best: insertPointCloud(lazy_eval=true, discretize=true) and one
//     OcTree::updateInnerOccupancy() per revolution, stock at its best
//     comparable use;
//   - local_grid: WorldModel::insert_rays (local grid + batched write-back;
//     the periodic flushes and the final flush to M_G are inside the measured
//     revolutions: the final one is added to the last revolution).
//   Worlds: a procedural tunnel (cylinder + floor) and geb079.bt (a real
//   building, OcTree::castRay). Counters p50_ms / p99_ms / max_ms / mean_ms
//   come from the per-scan times; mismatch_pct is the share of touched voxels
//   (stock_default's update sets) classified differently from stock_default,
//   local_grid also reports mismatch_best_pct against stock_best.
// BM_FrontierUpdate/<small|large>: WorldModel::update_frontiers per scan on a
//   fresh map and on a map pre-filled with an explored tunnel network around
//   the robot's path (tree_nodes counter shows the size ratio).
// BM_Gain/<res>, BM_SegmentFree/<res>: planner queries in a warm window.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "stage/map/world_model.hpp"
#include "stock_compare.hpp"
#include "synthetic_scans.hpp"

namespace {

using namespace stage::map;
using Clock = std::chrono::steady_clock;

constexpr double kMaxRange = 30.0;
constexpr int kScans = 24;

struct Sequence {
  std::vector<std::vector<WorldRay>> rays;  // world frame, one vector per revolution
  std::size_t points = 0;
};

std::vector<WorldRay> to_rays(const std::vector<PointXYZT>& pts, const Eigen::Isometry3d& T) {
  std::vector<WorldRay> out(pts.size());
  ScanView scan{pts, stage::core::time_from_ns(0), stage::core::time_from_ns(100'000'000)};
  const ScanConversion c = scan_to_world(scan, T, T, false, 0.3, out);
  out.resize(c.rays);
  return out;
}

const Sequence& tunnel_sequence() {
  static const Sequence seq = [] {
    Sequence s;
    const auto world = testing::tunnel(2.5, 1.5);
    for (int i = 0; i < kScans; ++i) {
      // 2 m/s at 10 Hz with a slight weave.
      const Eigen::Isometry3d T = testing::pose_at(0.2 * i, 0.1 * std::sin(0.3 * i), 0.8, 0.05 * std::sin(0.2 * i));
      s.rays.push_back(to_rays(testing::make_scan(world, [&](double) { return T; }), T));
      s.points += s.rays.back().size();
    }
    return s;
  }();
  return seq;
}

const Sequence* geb079_sequence() {
  static const std::unique_ptr<Sequence> seq = []() -> std::unique_ptr<Sequence> {
    const std::string path = std::string(STAGE_SHARED_DATA_DIR) + "/worlds/geb079.bt";
    if (!std::filesystem::exists(path)) return nullptr;
    octomap::OcTree world(path);
    auto s = std::make_unique<Sequence>();
    const auto caster = testing::octree_world(world, 60.0);
    for (int i = 0; i < kScans; ++i) {
      // Along the main corridor (y ~ 0, x from -4 m), sensor 1 m above the floor.
      const Eigen::Isometry3d T = testing::pose_at(-4.0 + 0.2 * i, 0.0, 1.0, 0.03 * i);
      s->rays.push_back(to_rays(testing::make_scan(caster, [&](double) { return T; }), T));
      s->points += s->rays.back().size();
    }
    return s;
  }();
  return seq.get();
}

MapConfig bench_config(double res, bool tunnel) {
  MapConfig c;
  c.resolution_m = res;
  c.min_range_m = 0.3;
  c.max_hit_range_m = kMaxRange;
  c.max_free_range_m = kMaxRange;
  // The window follows the site and covers the max range along its long
  // axis (x): rays beyond the window take the slower stock path on M_G.
  c.window_x_m = 64.0;
  c.window_y_m = tunnel ? 12.0 : 16.0;
  c.window_z_m = 6.0;
  c.recenter_distance_m = 2.0;
  c.flush_every_scans = 10;
  c.max_frontiers = 1u << 20;
  c.max_outside_keys = 1u << 21;
  return c;
}

void set_latency_counters(benchmark::State& state, std::vector<double> ms, const std::string& prefix = "") {
  if (ms.empty()) return;
  std::sort(ms.begin(), ms.end());
  const auto at = [&](double q) { return ms[std::min(ms.size() - 1, static_cast<std::size_t>(q * static_cast<double>(ms.size())))]; };
  double sum = 0.0;
  for (double v : ms) sum += v;
  state.counters[prefix + "p50_ms"] = at(0.50);
  state.counters[prefix + "p99_ms"] = at(0.99);
  state.counters[prefix + "max_ms"] = ms.back();
  state.counters[prefix + "mean_ms"] = sum / static_cast<double>(ms.size());
}

// Per-scan times are thread CPU time (CLOCK_THREAD_CPUTIME_ID): the machine
// is shared with compiling engineers, and CPU time is what the planner thread
// spends. Wall-clock means are reported next to them (wall_mean_ms).
struct Stamp {
  double cpu_ms;
  Clock::time_point wall;
};
Stamp now_stamp() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return {static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6, Clock::now()};
}
double ms_since(const Stamp& t0) { return now_stamp().cpu_ms - t0.cpu_ms; }
double wall_ms_since(const Stamp& t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0.wall).count();
}

const Sequence* sequence_for(const std::string& world) {
  return world == "tunnel" ? &tunnel_sequence() : geb079_sequence();
}

// The same number of passes for every implementation (docs/perf/map.md).
constexpr int kIntegrateIterations = 2;

enum class StockMode { kDefault, kBest };

// Returns the thread CPU ms of updateInnerOccupancy (stock_best's share
// that walks the whole tree; 0 for stock_default).
double insert_stock(octomap::OcTree& tree, const octomap::Pointcloud& cloud, const octomap::point3d& origin,
                    StockMode mode) {
  if (mode == StockMode::kDefault) {
    tree.insertPointCloud(cloud, origin, kMaxRange, /*lazy_eval=*/false, /*discretize=*/false);
    return 0.0;
  }
  tree.insertPointCloud(cloud, origin, kMaxRange, /*lazy_eval=*/true, /*discretize=*/true);
  const Stamp t0 = now_stamp();
  tree.updateInnerOccupancy();
  return ms_since(t0);
}

// Untimed reference trees of one sequence, built once per (res, world): stock
// in both modes, and the union of stock_default's per-scan update sets.
struct StockReference {
  std::unique_ptr<octomap::OcTree> default_tree;
  std::unique_ptr<octomap::OcTree> best_tree;
  octomap::KeySet touched;
};

const StockReference& stock_reference(const Sequence& seq, const MapConfig& c, const std::string& key) {
  static std::map<std::string, StockReference> refs;
  StockReference& ref = refs[key];
  if (!ref.default_tree) {
    ref.default_tree = testing::make_stock_tree(c);
    ref.best_tree = testing::make_stock_tree(c);
    for (const auto& rays : seq.rays) {
      octomap::point3d origin;
      const octomap::Pointcloud cloud = testing::to_cloud(rays, origin);
      testing::add_touched(*ref.default_tree, cloud, origin, kMaxRange, ref.touched);
      insert_stock(*ref.default_tree, cloud, origin, StockMode::kDefault);
      insert_stock(*ref.best_tree, cloud, origin, StockMode::kBest);
    }
  }
  return ref;
}

std::string reference_key(double res, const std::string& world) { return std::to_string(res) + "/" + world; }

void BM_IntegrateStock(benchmark::State& state, double res, std::string world, StockMode mode) {
  const Sequence* seq = sequence_for(world);
  if (seq == nullptr) {
    state.SkipWithError("geb079.bt not found");
    return;
  }
  const MapConfig c = bench_config(res, world == "tunnel");
  std::vector<double> per_scan;
  std::vector<double> inner_ms;
  double wall_total = 0.0;
  std::unique_ptr<octomap::OcTree> tree;
  for (auto _ : state) {
    tree = testing::make_stock_tree(c);
    double total = 0.0;
    for (const auto& rays : seq->rays) {
      octomap::point3d origin;
      const octomap::Pointcloud cloud = testing::to_cloud(rays, origin);
      const Stamp t0 = now_stamp();
      inner_ms.push_back(insert_stock(*tree, cloud, origin, mode));
      const double ms = ms_since(t0);
      wall_total += wall_ms_since(t0);
      per_scan.push_back(ms);
      total += ms;
    }
    state.SetIterationTime(total / 1000.0);
  }
  state.counters["tree_nodes"] = static_cast<double>(tree->size());
  state.counters["wall_mean_ms"] = wall_total / static_cast<double>(std::max<std::size_t>(1, per_scan.size()));
  set_latency_counters(state, per_scan);
  if (mode == StockMode::kBest) set_latency_counters(state, inner_ms, "inner_occupancy_");
  state.counters["points_per_scan"] = static_cast<double>(seq->points) / static_cast<double>(seq->rays.size());
  // Classification against stock_default (untimed; 0 for stock_default itself).
  const StockReference& ref = stock_reference(*seq, c, reference_key(res, world));
  const testing::Mismatch mm = testing::compare(*ref.default_tree, *tree, ref.touched);
  state.counters["mismatch_pct"] = mm.percent();
  state.counters["touched_voxels"] = static_cast<double>(mm.touched);
}

void BM_IntegrateLocalGrid(benchmark::State& state, double res, std::string world) {
  const Sequence* seq = sequence_for(world);
  if (seq == nullptr) {
    state.SkipWithError("geb079.bt not found");
    return;
  }
  const MapConfig c = bench_config(res, world == "tunnel");
  std::vector<double> per_scan;
  std::vector<double> frontier_ms;
  std::vector<double> final_flush_ms;
  double wall_total = 0.0;
  std::unique_ptr<WorldModel> map;
  for (auto _ : state) {
    map = std::make_unique<WorldModel>(c);
    double total = 0.0;
    for (const auto& rays : seq->rays) {
      const Stamp t0 = now_stamp();
      IntegrateStatus st = map->insert_rays(rays);
      const double ms = ms_since(t0);
      wall_total += wall_ms_since(t0);
      const Stamp t1 = now_stamp();
      map->update_frontiers(st);
      frontier_ms.push_back(ms_since(t1));
      per_scan.push_back(ms);
      total += ms;
    }
    // The final write-back to M_G (stock's tree holds every scan at this
    // point): timed, and counted in the last revolution.
    const Stamp t2 = now_stamp();
    map->flush();
    const double flush_ms = ms_since(t2);
    wall_total += wall_ms_since(t2);
    per_scan.back() += flush_ms;
    final_flush_ms.push_back(flush_ms);
    total += flush_ms;
    state.SetIterationTime(total / 1000.0);
  }
  state.counters["wall_mean_ms"] = wall_total / static_cast<double>(std::max<std::size_t>(1, per_scan.size()));
  set_latency_counters(state, per_scan);
  set_latency_counters(state, frontier_ms, "frontier_");
  set_latency_counters(state, final_flush_ms, "final_flush_");
  // Classification against both stock modes on the touched voxels (untimed).
  const StockReference& ref = stock_reference(*seq, c, reference_key(res, world));
  const testing::Mismatch mm = testing::compare(*ref.default_tree, *map, ref.touched);
  state.counters["mismatch_pct"] = mm.percent();
  state.counters["mismatch_best_pct"] = testing::compare(*ref.best_tree, *map, ref.touched).percent();
  state.counters["touched_voxels"] = static_cast<double>(mm.touched);
  state.counters["tree_nodes"] = static_cast<double>(map->tree().size());
  state.counters["frontiers"] = static_cast<double>(map->frontier_count());
}

// Large M_G for BM_FrontierUpdate: an explored tunnel network around the
// robot's path, as the map of a mission that has come along the measured
// tunnel. The measured tunnel (the same world as tunnel_sequence) is explored
// from x = -kNetworkBack_m up to the robot's start at x = 0 (scans every
// kPrefillStep_m up to x = -kMaxRange, so the explored part ends at the
// start): the measured scans' rear half lands in explored ground, the front
// half in unknown ground next to it. Four parallel drifts at y = +-10 m and
// +-20 m run from x = -kNetworkBack_m to x = +kNetworkAhead_m, past both sides
// of the measured path. Deterministic (no random numbers).
constexpr double kNetworkBack_m = 300.0;
constexpr double kNetworkAhead_m = 100.0;
constexpr double kPrefillStep_m = 4.0;

void prefill_tunnel(WorldModel& m, double y, double x_from, double x_to) {
  const auto world = testing::tunnel(2.5, 1.5);
  // The drift's world is the tunnel shifted to y: cast from the shifted origin.
  const testing::RayCaster shifted = [&](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    return world(o - Eigen::Vector3d(0.0, y, 0.0), d);
  };
  for (double x = x_from; x <= x_to; x += kPrefillStep_m) {
    const Eigen::Isometry3d T = testing::pose_at(x, y, 0.8);
    IntegrateStatus st = m.insert_rays(to_rays(testing::make_scan(shifted, [&](double) { return T; }), T));
    m.update_frontiers(st);
  }
}

void prefill_network(WorldModel& m) {
  prefill_tunnel(m, 0.0, -kNetworkBack_m, -kMaxRange);
  for (const double y : {-20.0, -10.0, 10.0, 20.0}) prefill_tunnel(m, y, -kNetworkBack_m, kNetworkAhead_m);
  m.flush();
}

// Frontier update latency per scan with M_G small (fresh) vs large (the
// network above). The frontier work per scan follows the voxels whose class
// changed (changed_per_scan); us_per_changed is the cost per such voxel.
void BM_FrontierUpdate(benchmark::State& state, bool large) {
  MapConfig c = bench_config(0.2, true);
  c.max_tree_nodes = 100'000'000;
  c.max_frontiers = std::size_t{1} << 22;
  std::unique_ptr<WorldModel> map;
  std::vector<double> ms;
  double changed = 0.0;
  std::size_t prefill_nodes = 0;
  std::size_t prefill_frontiers = 0;
  for (auto _ : state) {
    map = std::make_unique<WorldModel>(c);
    if (large) prefill_network(*map);
    prefill_nodes = map->tree().size();
    prefill_frontiers = map->frontier_count();
    double total = 0.0;
    for (const auto& rays : tunnel_sequence().rays) {
      IntegrateStatus st = map->insert_rays(rays);
      changed += static_cast<double>(st.changed_voxels);
      const Stamp t0 = now_stamp();
      map->update_frontiers(st);
      const double v = ms_since(t0);
      ms.push_back(v);
      total += v;
    }
    state.SetIterationTime(total / 1000.0);
  }
  set_latency_counters(state, ms);
  double sum_ms = 0.0;
  for (const double v : ms) sum_ms += v;
  const auto scans = static_cast<double>(std::max<std::size_t>(1, ms.size()));
  state.counters["changed_per_scan"] = changed / scans;
  state.counters["us_per_changed"] = changed > 0.0 ? 1000.0 * sum_ms / changed : 0.0;
  state.counters["prefill_tree_nodes"] = static_cast<double>(prefill_nodes);
  state.counters["prefill_frontiers"] = static_cast<double>(prefill_frontiers);
  map->flush();
  state.counters["frontier_overflow"] = static_cast<double>(map->stats().frontier_overflow);
  state.counters["tree_nodes"] = static_cast<double>(map->tree().size());
  state.counters["frontiers"] = static_cast<double>(map->frontier_count());
}

WorldModel& warm_tunnel_map(double res) {
  static std::map<double, std::unique_ptr<WorldModel>> maps;
  auto& m = maps[res];
  if (!m) {
    m = std::make_unique<WorldModel>(bench_config(res, true));
    for (const auto& rays : tunnel_sequence().rays) {
      IntegrateStatus st = m->insert_rays(rays);
      m->update_frontiers(st);
    }
  }
  return *m;
}

void BM_Gain(benchmark::State& state, double res) {
  WorldModel& map = warm_tunnel_map(res);
  std::size_t i = 0;
  VolumetricGain g;
  for (auto _ : state) {
    const Eigen::Vector3d p(0.5 + 0.37 * static_cast<double>(i % 20), 0.3 * std::sin(static_cast<double>(i)), 1.0);
    g = map.gain(p);
    benchmark::DoNotOptimize(g);
    ++i;
  }
  state.counters["sphere_voxels"] = static_cast<double>(g.unknown + g.free + g.occupied);
}

void BM_SegmentFree(benchmark::State& state, double res) {
  WorldModel& map = warm_tunnel_map(res);
  std::size_t i = 0;
  std::size_t free_count = 0;
  for (auto _ : state) {
    const double x = 0.5 + 0.2 * static_cast<double>(i % 10);
    const bool f = map.segment_free({x, 0.0, 0.9}, {x + 2.0, 0.5, 0.9});
    free_count += f ? 1 : 0;
    benchmark::DoNotOptimize(f);
    ++i;
  }
  state.counters["free_fraction"] = static_cast<double>(free_count) / static_cast<double>(std::max<std::size_t>(1, i));
}

void register_all() {
  for (const std::string world : {"tunnel", "geb079"}) {
    for (const double res : {0.2, 0.1}) {
      char name[64];
      std::snprintf(name, sizeof(name), "%.1f/%s", res, world.c_str());
      benchmark::RegisterBenchmark((std::string("BM_Integrate/stock_default/") + name).c_str(), BM_IntegrateStock, res,
                                   world, StockMode::kDefault)
          ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(kIntegrateIterations);
      benchmark::RegisterBenchmark((std::string("BM_Integrate/stock_best/") + name).c_str(), BM_IntegrateStock, res,
                                   world, StockMode::kBest)
          ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(kIntegrateIterations);
      benchmark::RegisterBenchmark((std::string("BM_Integrate/local_grid/") + name).c_str(), BM_IntegrateLocalGrid, res, world)
          ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(kIntegrateIterations);
    }
  }
  benchmark::RegisterBenchmark("BM_FrontierUpdate/small/0.2/tunnel", BM_FrontierUpdate, false)
      ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(1);
  benchmark::RegisterBenchmark("BM_FrontierUpdate/large/0.2/tunnel", BM_FrontierUpdate, true)
      ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(1);
  for (const double res : {0.2, 0.1}) {
    char name[32];
    std::snprintf(name, sizeof(name), "%.1f/tunnel", res);
    benchmark::RegisterBenchmark((std::string("BM_Gain/r2m/") + name).c_str(), BM_Gain, res)->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((std::string("BM_SegmentFree/2m_r0.4/") + name).c_str(), BM_SegmentFree, res)->Unit(benchmark::kMicrosecond);
  }
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
