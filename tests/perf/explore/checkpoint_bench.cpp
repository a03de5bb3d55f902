// Whole local-exploration iterations (explore::LocalExplorer, the planner
// core's explore mission; docs/local_exploration.md "The iteration") on map
// checkpoints recorded from the explore scenarios with
// `stage_sim --save-map-at` (tests/data/explore/README.md): the map around
// the robot at that moment, the robot's pose, and the planner profile of the
// run, whose `planner.explore` options are used unchanged.
//
// The sweep TunePlanningSpace sizes the planning space from is cast in the
// recorded map from the lidar's pose (16 rings of +-15 deg x 900 azimuths,
// to the first occupied voxel within 30 m) and integrated once, as the
// planner thread integrates every sweep before it plans. Every benchmark
// iteration is one LocalExplorer iteration (each call is one replan_period
// later, with the sweep): the per-step histograms are reported as counters.
// Run with --benchmark_format=json; docs/perf/explore.md has the figures.
#include <benchmark/benchmark.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "stage/app/app_config.hpp"
#include "stage/explore/local_explorer.hpp"
#include "stage/map/world_model.hpp"

namespace {

using namespace stage;

const std::string kDataDir = std::string(STAGE_SOURCE_DIR) + "/tests/data/explore";

struct Recorded {
  app::AppConfig config;
  std::unique_ptr<map::WorldModel> world;
  explore::RobotPose robot;
  explore::RobotBody body;
};

Recorded load_recorded(const std::string& stem) {
  std::ifstream in(kDataDir + "/" + stem + ".json");
  if (!in) throw std::runtime_error("cannot open " + kDataDir + "/" + stem + ".json");
  const nlohmann::json j = nlohmann::json::parse(in);
  Recorded r;
  // The profile by its file name, from this checkout's config/sim.
  const std::string profile = std::filesystem::path(j.at("planner_config").get<std::string>()).filename().string();
  r.config = app::load_app_config(std::string(STAGE_SOURCE_DIR) + "/config/sim/" + profile);
  if (!r.config.map || !r.config.planner) throw std::runtime_error(profile + ": no map: or planner: section");
  r.world = std::make_unique<map::WorldModel>(*r.config.map);
  const map::CheckpointResult c = r.world->load_checkpoint(kDataDir + "/" + stem + ".ckpt");
  if (!c.ok) throw std::runtime_error(c.message);
  const auto& p = j.at("position_m");
  r.robot = {Eigen::Vector3d(p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>()),
             j.at("yaw_rad").get<double>()};
  r.body = {r.config.robot.type == app::RobotType::kAerial ? control::RobotType::kAerial
                                                           : control::RobotType::kLegged,
            r.config.robot.height_m};
  // The sweep from the lidar's pose, cast in the recorded map.
  const Eigen::Isometry3d T_world_base =
      Eigen::Translation3d(r.robot.position) * Eigen::AngleAxisd(r.robot.yaw_rad, Eigen::Vector3d::UnitZ());
  const Eigen::Isometry3d T = T_world_base * r.config.planner->sensor_mount.to_isometry();
  std::vector<map::PointXYZT> points;
  constexpr double kDeg = std::numbers::pi / 180.0;
  for (int ring = 0; ring < 16; ++ring) {
    const double el = (-15.0 + 2.0 * ring) * kDeg;
    for (int a = 0; a < 900; ++a) {
      const double az = 2.0 * std::numbers::pi * a / 900.0;
      const Eigen::Vector3d d_s(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const map::RayHit hit = r.world->cast_ray(T.translation(), T.linear() * d_s, 30.0, /*stop_at_unknown=*/false);
      if (hit.kind != map::RayHit::Kind::kOccupied) continue;
      const Eigen::Vector3f q = (d_s * hit.distance_m).cast<float>();
      points.push_back({q.x(), q.y(), q.z(), 0});
    }
  }
  const map::ScanView scan{points, core::time_from_ns(0), core::time_from_ns(100'000'000)};
  if (!r.world->integrate(scan, T).ok) throw std::runtime_error(stem + ": the cast sweep was not integrated");
  return r;
}

void BM_LocalIteration(benchmark::State& state, const std::string& stem) {
  Recorded r;
  try {
    r = load_recorded(stem);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  explore::ExploreMissionOptions o = r.config.planner->explore;
  explore::LocalExplorer x(o, r.body);
  control::PathSegment segment{};
  core::Time now = core::time_from_ns(1'000'000'000);
  const explore::ControllerView no_feedback{};
  for (auto _ : state) {
    now += o.replan_period;
    benchmark::DoNotOptimize(x.update(now, r.robot, no_feedback, r.world->last_rays(), *r.world, nullptr, segment));
  }
  const explore::StepLatencies& l = x.latencies();
  const auto ms = [](const core::LatencyHistogram& h, double p) { return core::to_ms(h.percentile(p)); };
  state.counters["iterations"] = static_cast<double>(x.counters().iterations);
  state.counters["iteration_p50_ms"] = ms(l.iteration, 50.0);
  state.counters["iteration_p99_ms"] = ms(l.iteration, 99.0);
  state.counters["frontiers_p50_ms"] = ms(l.frontiers, 50.0);
  state.counters["tune_p50_ms"] = ms(l.tune, 50.0);
  state.counters["sample_p50_ms"] = ms(l.sample, 50.0);
  state.counters["connect_p50_ms"] = ms(l.connect, 50.0);
  state.counters["dijkstra_p50_ms"] = ms(l.dijkstra, 50.0);
  state.counters["gain_p50_ms"] = ms(l.gain, 50.0);
  state.counters["candidate_p50_ms"] = ms(l.candidate, 50.0);
  const explore::IterationView& v = x.last_iteration();
  state.counters["nodes"] = v.nodes;
  state.counters["edges"] = v.edges;
  state.counters["frontiers"] = static_cast<double>(v.frontiers);
  state.counters["frontier_nodes"] = v.frontier_nodes;
  state.counters["gain_nodes"] = v.gain_nodes;
  state.counters["over_budget"] = v.over_budget_frontier_nodes;
}

// One benchmark per recorded checkpoint in tests/data/explore (sorted names).
const int kRegistered = [] {
  std::vector<std::string> stems;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(kDataDir, ec)) {
    if (e.path().extension() == ".ckpt") stems.push_back(e.path().stem().string());
  }
  std::sort(stems.begin(), stems.end());
  for (const std::string& s : stems) {
    benchmark::RegisterBenchmark(("BM_LocalIteration/" + s).c_str(), BM_LocalIteration, s)
        ->Unit(benchmark::kMillisecond);
  }
  return static_cast<int>(stems.size());
}();

}  // namespace

BENCHMARK_MAIN();
