// Run recording shared by stage_sim's modes (see run_common.hpp).
#include "run_common.hpp"

#include "stage/explore/local_explorer.hpp"
#include "stage/traversability/snapshot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <ostream>
#include <stdexcept>
#include <utility>

namespace stage::sim_tool {

std::string_view to_string(RunOutcome o) noexcept {
  switch (o) {
    case RunOutcome::kRunning: return "running";
    case RunOutcome::kComplete: return "complete";
    case RunOutcome::kTimeout: return "timeout";
    case RunOutcome::kCollision: return "collision";
    case RunOutcome::kAborted: return "aborted";
    case RunOutcome::kError: return "error";
    case RunOutcome::kExhausted: return "local_exhausted";
    case RunOutcome::kStopped: return "stopped";
  }
  return "error";
}

std::vector<Eigen::Vector3d> frontier_centroids(const map::WorldModel& world) {
  std::vector<map::FrontierCluster> clusters(512);
  const std::size_t n = world.frontier_clusters(clusters);
  std::vector<Eigen::Vector3d> out;
  for (std::size_t i = 0; i < n; ++i) out.push_back(clusters[i].centroid);
  return out;
}

void make_dirs(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error(dir + ": cannot create the folder: " + ec.message());
}

namespace {

const char* collision_kind(sim::CollisionKind k) {
  switch (k) {
    case sim::CollisionKind::kBody: return "body";
    case sim::CollisionKind::kStep: return "step";
    case sim::CollisionKind::kDrop: return "drop";
  }
  return "body";
}

}  // namespace

RunRecorder::RunRecorder(const Scenario& scenario, Plant& plant, std::string mode,
                         const RunOptions& options, core::Time start, std::ostream& progress_out)
    : scenario_(scenario),
      plant_(plant),
      mode_(std::move(mode)),
      options_(options),
      start_(start),
      out_(progress_out),
      coverage_(plant.world(), plant.start_pose().position_m, plant.world().effective_bounds()),
      accuracy_(plant.world(), plant.start_pose().position_m, plant.world().effective_bounds()),
      next_series_(start),
      next_progress_(start) {
  const auto& specs = plant.scene().events();
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const sim::SceneEventSpec& spec = specs[i];
    Watch w;
    w.event = i;
    w.name = spec.name;
    w.action = spec.action == sim::SceneAction::kRockfall ? "rockfall" : "close_region";
    sim::Box b = spec.box;
    if (spec.action == sim::SceneAction::kCloseRegion) {
      for (const auto& r : plant.world().meta().regions) {
        if (r.name == spec.region) b = r.box;
      }
    }
    w.box = b;
    watches_.push_back(w);
    if (spec.reopen_at) {
      w.reopened = true;
      w.action = "reopen";
      watches_.push_back(w);
    }
  }
}

double RunRecorder::sim_time_s(core::Time now) const noexcept {
  return core::to_seconds(now - start_);
}

void RunRecorder::poll_events(core::Time now) {
  (void)now;
  const auto& fired = plant_.scene().fired();
  for (; fired_seen_ < fired.size(); ++fired_seen_) {
    const sim::FiredEvent& f = fired[fired_seen_];
    for (Watch& w : watches_) {
      if (w.event == f.event && w.reopened == f.reopened && !w.fired) {
        w.fired = true;
        w.fired_at = f.time;
        w.voxels = f.voxels_changed;
      }
    }
  }
}

namespace {
constexpr int kProbe = 4;  // a kProbe^3 lattice over each changed box
}  // namespace

std::vector<Eigen::Vector3d> RunRecorder::probe_points() const {
  std::vector<Eigen::Vector3d> pts;
  for (const Watch& w : watches_) {
    if (w.observed) continue;
    for (int i = 0; i < kProbe; ++i) {
      for (int j = 0; j < kProbe; ++j) {
        for (int k = 0; k < kProbe; ++k) {
          const Eigen::Vector3d f((i + 0.5) / kProbe, (j + 0.5) / kProbe, (k + 0.5) / kProbe);
          pts.push_back(w.box.min_m + (w.box.max_m - w.box.min_m).cwiseProduct(f));
        }
      }
    }
  }
  return pts;
}

void RunRecorder::observe_answers(core::Time now, const std::vector<map::Occupancy>& answers) {
  // Before the change: the answers are the baseline. After: the map shows a
  // close or rockfall once at least kMinChanged probe points that were not
  // occupied in the baseline read occupied (the lidar sees the new face, not
  // the inside), a re-open once as many that were occupied read free.
  constexpr int kPoints = kProbe * kProbe * kProbe;
  constexpr int kMinChanged = 3;
  std::size_t idx = 0;
  for (Watch& w : watches_) {
    if (w.observed) continue;
    if (idx + kPoints > answers.size()) return;
    const auto first = answers.begin() + static_cast<std::ptrdiff_t>(idx);
    idx += kPoints;
    if (!w.fired) {
      w.baseline.assign(first, first + kPoints);
      continue;
    }
    int changed = 0;
    for (int n = 0; n < kPoints; ++n) {
      const map::Occupancy before = w.baseline.empty() ? map::Occupancy::kUnknown : w.baseline[static_cast<std::size_t>(n)];
      const map::Occupancy o = first[n];
      if (!w.reopened && o == map::Occupancy::kOccupied && before != map::Occupancy::kOccupied) ++changed;
      if (w.reopened && o == map::Occupancy::kFree && before == map::Occupancy::kOccupied) ++changed;
    }
    w.last_changed = changed;
    if (changed >= kMinChanged) w.observed = now;
  }
}

void RunRecorder::observe_map(core::Time now,
                              const std::function<map::Occupancy(const Eigen::Vector3d&)>& occupancy) {
  const std::vector<Eigen::Vector3d> pts = probe_points();
  if (pts.empty()) return;
  std::vector<map::Occupancy> answers;
  answers.reserve(pts.size());
  for (const auto& p : pts) answers.push_back(occupancy(p));
  observe_answers(now, answers);
}

void RunRecorder::add_sample(core::Time now, const sim::CoverageSample& sample) {
  latest_ = sample;
  sim::SeriesRow row;
  row.t_s = sim_time_s(now);
  row.explored_volume_m3 = sample.explored_volume_m3;
  row.coverage = sample.coverage;
  row.distance_m = plant_.distance_m();
  series_.push_back(row);
  while (next_series_ <= now) next_series_ += scenario_.series_period;
}

void RunRecorder::progress(core::Time now, std::string_view mission, std::size_t reached,
                           std::size_t total, bool force) {
  // Every call, before the line's throttle: a state held for less than a
  // progress period still shows in the report.
  if (mission_states_.empty() || mission_states_.back().state != mission) {
    mission_states_.push_back({sim_time_s(now), std::string(mission)});
  }
  if (!force && now < next_progress_) return;
  while (next_progress_ <= now) next_progress_ += scenario_.progress_period;
  if (options_.quiet) return;
  char line[256];
  std::snprintf(line, sizeof line,
                "stage_sim: t=%.1fs explored=%.1fm3 coverage=%.1f%% distance=%.1fm mission=%.*s "
                "waypoints=%zu/%zu collisions=%zu",
                sim_time_s(now), latest_.explored_volume_m3, 100.0 * latest_.coverage,
                plant_.distance_m(), static_cast<int>(mission.size()), mission.data(), reached,
                total, plant_.robot().collisions().size());
  out_ << line << std::endl;
}

sim::RunReport RunRecorder::make_report(core::Time now, RunOutcome outcome, std::string mission_state) const {
  sim::RunReport r;
  r.scenario = scenario_.name;
  r.mode = mode_;
  r.seed = options_.seed;
  r.sim_time_s = sim_time_s(now);
  r.outcome = std::string(to_string(outcome));
  r.mission_state = std::move(mission_state);
  r.coverage = latest_.coverage;
  r.explored_volume_m3 = latest_.explored_volume_m3;
  r.reachable_volume_m3 = coverage_.reachable_volume_m3();
  r.distance_m = plant_.distance_m();
  for (const sim::CollisionRecord& c : plant_.robot().collisions()) {
    sim::CollisionEntry e;
    e.t_s = sim_time_s(c.time);
    e.x = c.position_m.x();
    e.y = c.position_m.y();
    e.z = c.position_m.z();
    e.kind = collision_kind(c.kind);
    r.collisions.push_back(e);
  }
  for (const Watch& w : watches_) {
    if (!w.fired) continue;
    sim::EventEntry e;
    e.t_s = sim_time_s(w.fired_at);
    e.name = w.name;
    e.action = w.action;
    e.detail = std::to_string(w.voxels) + " voxels changed";
    if (w.observed) {
      e.reaction_s = core::to_seconds(*w.observed - w.fired_at);
    } else if (w.last_changed >= 0) {
      e.detail += "; not shown by the map: " + std::to_string(w.last_changed) + " of " +
                  std::to_string(kProbe * kProbe * kProbe) + " probe points changed";
    }
    r.events.push_back(e);
  }
  std::sort(r.events.begin(), r.events.end(),
            [](const sim::EventEntry& a, const sim::EventEntry& b) { return a.t_s < b.t_s; });
  r.series = series_;
  r.mission_states = mission_states_;
  return r;
}

void TerrainEventWatch::update(core::Time now, const traversability::TraversabilityGrid& grid) {
  for (const sim::FiredEvent& f : scene_.fired()) {
    const bool known = std::any_of(entries_.begin(), entries_.end(),
                                   [&](const Entry& e) { return e.event == f.event; });
    if (!f.reopened && !known) entries_.push_back(Entry{f.event, f.time, 0, std::nullopt});
  }
  for (Entry& e : entries_) {
    const bool reopened = std::any_of(scene_.fired().begin(), scene_.fired().end(), [&](const sim::FiredEvent& f) {
      return f.event == e.event && f.reopened && f.time <= now;
    });
    if (reopened) continue;
    const sim::Box& b = scene_.box(e.event);
    const traversability::CellKey lo = grid.key_of({b.min_m.x(), b.min_m.y()});
    const traversability::CellKey hi = grid.key_of({b.max_m.x(), b.max_m.y()});
    std::uint32_t n = 0;
    for (std::int32_t iy = lo.iy; iy <= hi.iy; ++iy) {
      for (std::int32_t ix = lo.ix; ix <= hi.ix; ++ix) {
        const traversability::CellState* cell = grid.cell({ix, iy});
        if (cell != nullptr && cell->cls == traversability::TerrainClass::kObstacle && cell->frame != 0) ++n;
      }
    }
    e.max_cells = std::max(e.max_cells, n);
    if (n > 0 && !e.first) e.first = now;
  }
}

nlohmann::json TerrainEventWatch::to_json(const RunRecorder& rec) const {
  nlohmann::json a = nlohmann::json::array();
  for (const Entry& e : entries_) {
    nlohmann::json j = {{"name", scene_.events()[e.event].name},
                        {"fired_t_s", rec.sim_time_s(e.fired)},
                        {"obstacle_cells_max", e.max_cells}};
    j["obstacle_seen_after_s"] = e.first ? nlohmann::json(core::to_seconds(*e.first - e.fired)) : nlohmann::json();
    a.push_back(std::move(j));
  }
  return a;
}

sim::TerrainLayer terrain_layer(const traversability::TraversabilityGrid& grid) {
  const cv::Mat img = traversability::grid_class_image(grid);
  sim::TerrainLayer t;
  t.cells_per_side = img.cols;
  t.classes.assign(img.datastart, img.dataend);
  t.cell_m = grid.cell_m();
  t.min_x_m = grid.origin().ix * grid.cell_m();
  t.min_y_m = grid.origin().iy * grid.cell_m();
  return t;
}

sim::TerrainLayer terrain_layer_from_pgm(const std::string& path, std::int32_t origin_ix,
                                         std::int32_t origin_iy, double cell_m) {
  traversability::PgmImage img = traversability::read_pgm(path);
  if (img.width != img.height) throw std::runtime_error(path + ": the grid picture is not square");
  sim::TerrainLayer t;
  t.cells_per_side = img.width;
  t.classes = std::move(img.pixels);
  t.cell_m = cell_m;
  t.min_x_m = origin_ix * cell_m;
  t.min_y_m = origin_iy * cell_m;
  return t;
}

void add_local_plan(const explore::LocalExplorer& explorer, sim::TopDownInputs& in) {
  const graph::Graph& g = explorer.sub_graph();
  in.subgraph_nodes.clear();
  in.subgraph_edges.clear();
  in.subgraph_nodes.reserve(g.node_count());
  in.subgraph_edges.reserve(g.edge_count());
  for (graph::NodeId n = 0; n < g.node_count(); ++n) {
    in.subgraph_nodes.push_back(g.position(n));
    // Every edge sits in both ends' rows: take it from its lower id's row.
    for (const graph::Edge& e : g.neighbours(n)) {
      if (n < e.to) in.subgraph_edges.emplace_back(g.position(n), g.position(e.to));
    }
  }
  in.frontier_nodes.clear();
  for (const explore::FrontierNode& f : explorer.frontier_nodes()) {
    if (g.valid(f.node)) in.frontier_nodes.push_back(g.position(f.node));
  }
  const auto path = explorer.chosen_path();
  in.chosen_path.assign(path.begin(), path.end());
  // The global layer: the pathway in execution, the G_G edges the
  // re-planner removed, home.
  const auto route = explorer.route();
  in.replanned_route.assign(route.begin(), route.end());
  const auto removed = explorer.removed_edges();
  in.removed_edges.assign(removed.begin(), removed.end());
  in.home.reset();
  if (explorer.has_home()) in.home = explorer.home();
  // The global graph G_G (UpdateGlobalGraph of every iteration).
  const graph::Graph& gg = explorer.global_graph().graph();
  in.graph_edges.clear();
  in.graph_edges.reserve(gg.edge_count());
  for (graph::NodeId n = 0; n < gg.node_count(); ++n) {
    for (const graph::Edge& e : gg.neighbours(n)) {
      if (n < e.to) in.graph_edges.emplace_back(gg.position(n), gg.position(e.to));
    }
  }
}

void RunRecorder::write(sim::RunReport& report, const octomap::OcTree* explored,
                        const std::vector<Eigen::Vector3d>& frontiers,
                        const sim::TerrainLayer* terrain,
                        const explore::LocalExplorer* explorer) const {
  if (explored != nullptr) report.map_accuracy = accuracy_.measure(*explored);
  if (options_.report_dir.empty()) return;
  make_dirs(options_.report_dir);
  sim::write_report_json(report, options_.report_dir + "/report.json");
  sim::TopDownInputs in;
  in.truth = &plant_.world();
  in.explored = explored;
  in.px_per_m = 20.0;  // clamped by the writer for large sites
  in.trajectory = plant_.trajectory();
  in.route_waypoints = plant_.route().waypoints_m;
  in.frontiers = frontiers;
  for (const auto& c : plant_.robot().collisions()) in.collisions.push_back(c.position_m);
  if (terrain != nullptr) in.terrain = *terrain;
  if (explorer != nullptr) add_local_plan(*explorer, in);
  sim::write_map_topdown_png(in, options_.report_dir + "/map_topdown.png");
  sim::write_explored_volume_png(report.series, options_.report_dir + "/explored_volume.png",
                                 report.reachable_volume_m3, report.mission_states);
}

}  // namespace stage::sim_tool
