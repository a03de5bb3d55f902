// stage_planner --stats-out: see stage/app/run_stats.hpp and docs/mission.md.
#include "stage/app/run_stats.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string_view>

#include "stage/control/supervisor.hpp"

namespace stage::app {
namespace {

// Minimal JSON object writer: keys are plain identifiers, strings are
// escaped, non-finite numbers become null.
class JsonObject {
 public:
  explicit JsonObject(std::string& out, int indent) : out_(out), indent_(indent) { out_ += "{"; }

  void number(std::string_view key, double v) {
    char buf[64];
    if (std::isfinite(v)) {
      std::snprintf(buf, sizeof buf, "%.9g", v);
    } else {
      std::snprintf(buf, sizeof buf, "null");
    }
    raw(key, buf);
  }
  void integer(std::string_view key, std::uint64_t v) { raw(key, std::to_string(v)); }
  void boolean(std::string_view key, bool v) { raw(key, v ? "true" : "false"); }
  void string(std::string_view key, std::string_view v) { raw(key, quoted(v)); }
  /// Starts a nested object under `key`; close it with end().
  JsonObject object(std::string_view key) {
    next_key(key);
    return JsonObject(out_, indent_ + 2);
  }
  void end() {
    out_ += '\n';
    out_.append(static_cast<std::size_t>(indent_), ' ');
    out_ += '}';
  }

 private:
  static std::string quoted(std::string_view v) {
    std::string q(1, '"');
    for (const char c : v) {
      if (c == '"' || c == '\\') {
        q += '\\';
        q += c;
      } else if (static_cast<unsigned char>(c) < 0x20) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
        q += buf;
      } else {
        q += c;
      }
    }
    q += '"';
    return q;
  }
  void next_key(std::string_view key) {
    out_ += first_ ? "\n" : ",\n";
    first_ = false;
    out_.append(static_cast<std::size_t>(indent_ + 2), ' ');
    out_ += quoted(key);
    out_ += ": ";
  }
  void raw(std::string_view key, const std::string& text) {
    next_key(key);
    out_ += text;
  }

  std::string& out_;
  int indent_;
  bool first_ = true;
};

double ms(core::Duration d) { return core::to_ms(d); }

}  // namespace

std::string to_json(const RunStatsReport& r) {
  std::string out;
  JsonObject root(out, 0);
  const PlannerComponent::RunStats& p = r.planner;
  {
    JsonObject lat = root.object("planner_latency_ms");
    lat.number("p50", ms(p.latency.p50));
    lat.number("p90", ms(p.latency.p90));
    lat.number("p99", ms(p.latency.p99));
    lat.number("max", ms(p.latency.max));
    lat.number("mean", ms(p.latency.mean));
    lat.integer("count", p.latency.count);
    lat.end();
  }
  root.number("planner_cpu_s", p.cpu_s);
  root.boolean("planner_present", r.planner_present);
  root.integer("planner_iterations", p.counters.iterations);
  root.integer("scans_integrated", p.counters.scans_integrated);
  root.integer("scans_no_pose", p.counters.scans_no_pose);
  root.integer("scans_refused", p.counters.scans_refused);
  root.integer("points_dropped", p.counters.points_dropped);
  root.integer("checkpoints_written", p.counters.checkpoints_written);
  root.integer("checkpoint_failures", p.counters.checkpoint_failures);
  root.string("mission_state", p.has_mission ? explore::to_string(p.mission_state) : "none");
  root.integer("waypoints_reached", p.waypoints_reached);
  root.integer("route_waypoints", p.route_waypoints);
  root.number("remaining_m", p.remaining_m);
  root.integer("segments_issued", p.segments_issued);
  root.integer("segments_written", p.counters.segments_written);
  root.integer("mission_no_state", p.counters.mission_no_state);
  root.integer("map_nodes", p.map_nodes);
  root.integer("frontiers", p.frontiers);
  {
    const ControllerComponent::RunStats& c = r.controller;
    JsonObject ctl = root.object("controller");
    ctl.boolean("present", r.controller_present);
    ctl.integer("ticks", c.counters.ticks);
    ctl.integer("solves", c.counters.solves);
    ctl.integer("solver_failures", c.counters.solver_failures);
    ctl.integer("segments_loaded", c.counters.segments_loaded);
    ctl.integer("segments_rejected", c.counters.segments_rejected);
    ctl.integer("deadline_misses", c.counters.deadline_misses);
    ctl.integer("overruns", c.counters.overruns);
    ctl.string("supervisor_mode", r.controller_present ? control::to_string(c.supervisor_mode) : "none");
    ctl.integer("frames_sent", c.frames_sent);
    ctl.integer("send_failures", c.send_failures);
    ctl.number("tick_p50_us", core::to_us(c.tick.p50));
    ctl.number("tick_p99_us", core::to_us(c.tick.p99));
    ctl.number("tick_max_us", core::to_us(c.tick.max));
    ctl.end();
  }
  {
    const velodyne::LidarRxStats& l = r.lidar;
    const std::uint64_t packet_drops = l.foreign + l.wrong_size + l.truncated + l.decode_error_total();
    const std::uint64_t scan_drops = l.scans_queue_full + l.scans_no_buffer + l.scans_partial_dropped;
    JsonObject lid = root.object("lidar");
    lid.boolean("present", r.lidar_present);
    lid.integer("packets", l.data_packets + l.position_packets);
    lid.integer("data_packets", l.data_packets);
    lid.integer("position_packets", l.position_packets);
    lid.integer("scans", l.scans_published);
    lid.integer("drops", packet_drops + scan_drops);
    lid.integer("packet_drops", packet_drops);
    lid.integer("scan_drops", scan_drops);
    lid.integer("missing_packets", l.missing_packets);
    lid.end();
  }
  root.integer("exit_code", static_cast<std::uint64_t>(r.exit_code < 0 ? 0 : r.exit_code));
  root.end();
  out += "\n";
  return out;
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
