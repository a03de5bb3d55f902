// stage_planner --stats-out: see stage/app/run_stats.hpp and docs/mission.md.
#include "stage/app/run_stats.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string_view>

#include <nlohmann/json.hpp>

#include "stage/control/supervisor.hpp"

namespace stage::app {
namespace {

double ms(core::Duration d) { return core::to_ms(d); }

// Non-finite numbers are written as null (nlohmann's default).
nlohmann::ordered_json latency_ms(const core::LatencyHistogram::Summary& l) {
  return {{"p50", ms(l.p50)}, {"p90", ms(l.p90)}, {"p99", ms(l.p99)},
          {"max", ms(l.max)}, {"mean", ms(l.mean)}, {"count", l.count}};
}

}  // namespace

std::string to_json(const RunStatsReport& r) {
  const PlannerComponent::RunStats& p = r.planner;
  nlohmann::ordered_json j;
  j["planner_latency_ms"] = latency_ms(p.latency);
  j["sweep_integration_ms"] = latency_ms(p.integration);
  j["planner_cpu_s"] = p.cpu_s;
  j["planner_present"] = r.planner_present;
  j["planner_iterations"] = p.counters.iterations;
  j["scans_integrated"] = p.counters.scans_integrated;
  j["scans_no_pose"] = p.counters.scans_no_pose;
  j["scans_held"] = p.counters.scans_held;
  j["scans_refused"] = p.counters.scans_refused;
  j["points_dropped"] = p.counters.points_dropped;
  j["checkpoints_written"] = p.counters.checkpoints_written;
  j["checkpoint_failures"] = p.counters.checkpoint_failures;
  j["checkpoints_skipped_busy"] = p.counters.checkpoints_skipped_busy;
  j["mission_state"] = p.has_mission ? std::string(explore::to_string(p.mission_state)) : "none";
  j["waypoints_reached"] = p.waypoints_reached;
  j["route_waypoints"] = p.route_waypoints;
  j["remaining_m"] = p.remaining_m;
  j["segments_issued"] = p.segments_issued;
  j["segments_written"] = p.counters.segments_written;
  j["mission_no_state"] = p.counters.mission_no_state;
  // The explore mission: the same JSON as stage_sim's lockstep report.
  j["explore"] = to_json(p.explore);
  j["explore"]["present"] = p.has_explore;
  j["map_nodes"] = p.map_nodes;
  j["frontiers"] = p.frontiers;
  const ControllerComponent::RunStats& c = r.controller;
  j["controller"] = {
      {"present", r.controller_present},
      {"ticks", c.counters.ticks},
      {"solves", c.counters.solves},
      {"reversal_brakes", c.counters.reversal_brakes},
      {"solver_failures", c.counters.solver_failures},
      {"segments_loaded", c.counters.segments_loaded},
      {"segments_rejected", c.counters.segments_rejected},
      {"deadline_misses", c.counters.deadline_misses},
      {"overruns", c.counters.overruns},
      {"supervisor_mode",
       r.controller_present ? std::string(control::to_string(c.supervisor_mode)) : "none"},
      {"frames_sent", c.frames_sent},
      {"send_failures", c.send_failures},
      {"tick_p50_us", core::to_us(c.tick.p50)},
      {"tick_p99_us", core::to_us(c.tick.p99)},
      {"tick_max_us", core::to_us(c.tick.max)},
      {"stop_ramp_ms", c.stop_ramp_ms},
      {"stop_timeouts", c.stop_timeouts},
      {"final_frames_sent", c.final_frames_sent}};
  const velodyne::LidarRxStats& l = r.lidar;
  const std::uint64_t packet_drops = l.foreign + l.wrong_size + l.truncated + l.decode_error_total();
  const std::uint64_t scan_drops = l.scans_queue_full + l.scans_no_buffer + l.scans_partial_dropped;
  j["lidar"] = {{"present", r.lidar_present},
                {"packets", l.data_packets + l.position_packets},
                {"data_packets", l.data_packets},
                {"position_packets", l.position_packets},
                {"scans", l.scans_published},
                {"drops", packet_drops + scan_drops},
                {"packet_drops", packet_drops},
                {"scan_drops", scan_drops},
                // scan_drops by cause: the planner too slow to take them
                // (queue full, every buffer in use), and partial revolutions
                // (at start and stop; publish_partial_scans false).
                {"scans_queue_full", l.scans_queue_full},
                {"scans_no_buffer", l.scans_no_buffer},
                {"scans_partial_dropped", l.scans_partial_dropped},
                {"missing_packets", l.missing_packets}};
  const DepthComponent::RunStats& d = r.depth;
  j["depth"] = {{"present", r.depth_present},
                {"source", r.depth_present ? d.source : "none"},
                {"frames", d.frames.frames},
                {"received", d.frames.taken},
                {"dropped", d.frames.dropped()},
                {"superseded", d.frames.superseded},
                {"lost", d.frames.lost},
                {"errors", d.frames.errors},
                {"processed", d.terrain.processed},
                {"no_pose", d.terrain.no_pose},
                {"rejected", d.terrain.rejected},
                {"pose_waits", d.terrain.waits},
                {"grids_published", d.grids_published},
                {"cpu_s", d.cpu_s}};
  j["terrain_grid"] = {{"cells_per_side", d.grid_cells_per_side},
                       {"cell_m", d.grid_cell_m},
                       {"origin_ix", d.grid_origin_ix},
                       {"origin_iy", d.grid_origin_iy},
                       {"cells_flat", d.cells_flat},
                       {"cells_rough", d.cells_rough},
                       {"cells_step", d.cells_step},
                       {"cells_obstacle", d.cells_obstacle},
                       {"class_image", d.class_image_path},
                       {"grid_image", d.grid_image_path}};
  j["planner_terrain_grids"] = p.counters.terrain_grids;
  j["exit_code"] = r.exit_code < 0 ? 0 : r.exit_code;
  return j.dump(2) + "\n";
}

std::string write_text_file_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) return tmp + ": cannot open: " + std::strerror(errno);
  const bool wrote = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  const bool closed = std::fclose(f) == 0;
  if (!wrote || !closed) {
    std::remove(tmp.c_str());
    return tmp + ": write failed";
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string e = std::strerror(errno);
    std::remove(tmp.c_str());
    return path + ": rename failed: " + e;
  }
  return "";
}

}  // namespace stage::app
