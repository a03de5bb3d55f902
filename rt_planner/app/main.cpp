// stage_planner: the onboard STAGE planner process (DESIGN.md sections 1 and
// 3). Loads the configuration (with --set overrides and --route), loads and
// checks the mission's route, then hands over to App (start-up, supervisor
// loop with systemd notifications, orderly stop on SIGTERM/SIGINT) and, with
// --stats-out, writes the run's statistics at stop.
// Exit codes: 0 ok, 1 runtime failure, 2 usage or configuration error.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <utility>
#include <string>
#include <string_view>
#include <vector>

#include "stage/app/app.hpp"
#include "stage/app/app_config.hpp"
#include "stage/app/assembly.hpp"
#include "stage/app/command_line.hpp"
#include "stage/app/cpu_affinity.hpp"
#include "stage/app/log.hpp"
#include "stage/app/run_stats.hpp"
#include "stage/app/sd_notify.hpp"
#include "stage/explore/route.hpp"
#include "stage/explore/route_mission.hpp"

namespace {

void print_problems(const stage::core::config::ConfigError& e, const std::string& file) {
  for (const auto& p : e.problems()) std::fprintf(stderr, "stage_planner: error: %s\n", p.c_str());
  std::fprintf(stderr, "stage_planner: %zu problem(s) in %s\n", e.problems().size(), file.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  using namespace stage::app;
  std::vector<std::string_view> args(argv + 1, argv + argc);
  const ParseResult parsed = parse_command_line(args);
  if (!parsed.ok) {
    std::fprintf(stderr, "stage_planner: %s\n%s", parsed.error.c_str(), usage_text().c_str());
    return kExitUsage;
  }
  const CommandLine& cmd = parsed.command;
  if (cmd.action == Action::kHelp) {
    std::fputs(usage_text().c_str(), stdout);
    return kExitOk;
  }
  if (cmd.action == Action::kVersion) {
    std::printf("stage_planner %s\n", STAGE_PLANNER_VERSION);
    return kExitOk;
  }
  AppConfig config;
  std::string route_file;
  if (!cmd.route_path.empty()) {
    std::error_code ec;
    const auto abs = std::filesystem::absolute(cmd.route_path, ec);
    route_file = ec ? cmd.route_path : abs.lexically_normal().string();
  }
  try {
    config = load_app_config(cmd.config_path, cmd.config_overrides(route_file));
  } catch (const stage::core::config::ConfigError& e) {
    print_problems(e, cmd.config_path);
    return kExitUsage;
  }
  // The mission's route: loaded and checked now, so that --check covers it.
  std::optional<stage::explore::Route> route;
  if (config.planner && config.planner->mission && config.planner->mission->type == MissionType::kRoute) {
    const MissionOptions& m = *config.planner->mission;
    if (m.route_file.empty()) {
      std::fprintf(stderr,
                   "stage_planner: error: %s: planner.mission: no route_file; give one or --route FILE\n",
                   cmd.config_path.c_str());
      return kExitUsage;
    }
    try {
      route = stage::explore::load_route(m.route_file);
      (void)stage::explore::RouteMission(*route, m.options);
    } catch (const stage::core::config::ConfigError& e) {
      print_problems(e, m.route_file);
      return kExitUsage;
    } catch (const std::invalid_argument& e) {
      std::fprintf(stderr, "stage_planner: error: %s: %s\n", m.route_file.c_str(), e.what());
      return kExitUsage;
    }
    // A route's speed limit caps the controller's cruise speed.
    if (route->speed_limit_mps && config.control) {
      double& cruise = config.control->path.cruise_speed_mps;
      cruise = std::min(cruise, *route->speed_limit_mps);
    }
  }
  // $STAGE_CPU_AFFINITY (systemd/stage-planner.env): checked by --check too.
  const char* affinity_env = std::getenv("STAGE_CPU_AFFINITY");
  std::string affinity_error;
  const auto main_cpus = parse_cpu_list(affinity_env == nullptr ? "" : affinity_env, affinity_error);
  if (!main_cpus) {
    std::fprintf(stderr, "stage_planner: error: STAGE_CPU_AFFINITY: %s\n", affinity_error.c_str());
    return kExitUsage;
  }
  if (cmd.action == Action::kCheck) {
    std::printf("%s: valid (robot %s, %s, %s planning, %zu threads in the table)\n",
                cmd.config_path.c_str(), config.robot.name.c_str(),
                std::string(to_string(config.robot.type)).c_str(),
                std::string(to_string(config.planning_space())).c_str(), config.threads.size());
    if (config.depth) {
      std::printf("%s: depth thread: source %s, camera %ux%u; librealsense2 %s\n", cmd.config_path.c_str(),
                  std::string(to_string(config.depth->source)).c_str(), config.depth->camera.width,
                  config.depth->camera.height,
                  stage::depth::realsense_available() ? "built in" : "not in this build (source realsense unavailable)");
    }
    if (config.planner && config.planner->mission && config.planner->mission->type == MissionType::kExplore) {
      std::printf("%s: mission explore (STAGE local exploration, docs/local_exploration.md)\n",
                  cmd.config_path.c_str());
    }
    if (route) {
      const bool planar = config.planner->mission->options.planar;
      std::printf("%s: valid route (%zu waypoints, %.1f m%s)\n",
                  config.planner->mission->route_file.c_str(), route->waypoints.size(),
                  route->length_m(planar), planar ? " in x, y" : "");
    }
    return kExitOk;
  }

  const Logger log(config.logging.level);
  try {
    // Before any thread exists, so that every thread inherits the blocked mask.
    const int signal_fd = make_stop_signal_fd();
    log.info("stage_planner " STAGE_PLANNER_VERSION ", config " + cmd.config_path);
    if (!main_cpus->empty()) {
      const std::string failure = pin_calling_thread(*main_cpus);
      if (failure.empty()) {
        log.info("main thread pinned to CPUs " + format_cpu_list(*main_cpus) +
                 " (STAGE_CPU_AFFINITY; inherited by threads without cpu_affinity)");
      } else if (config.process.require_rt) {
        log.error("STAGE_CPU_AFFINITY: " + failure + " and process.require_rt is true");
        return kExitRuntime;
      } else {
        log.warn("STAGE_CPU_AFFINITY: " + failure + "; running unpinned");
      }
    }
    App app(std::move(config), log, Notifier::from_environment(), watchdog_from_environment());
    // Components in start order; each one runs when its config section is present.
    const Assembly parts = add_components(app, log, std::move(route));
    int code = app.run(signal_fd);
    if (!cmd.stats_out_path.empty()) {
      // Every thread has joined: the counters are final.
      RunStatsReport report;
      report.exit_code = code;
      if (parts.planner != nullptr) {
        report.planner_present = true;
        report.planner = parts.planner->run_stats();
      }
      if (parts.controller != nullptr) {
        report.controller_present = true;
        report.controller = parts.controller->run_stats();
      }
      if (parts.depth != nullptr) {
        report.depth_present = true;
        report.depth = parts.depth->run_stats();
      }
      if (parts.lidar != nullptr && parts.lidar->receiver() != nullptr) {
        report.lidar_present = true;
        report.lidar = parts.lidar->receiver()->stats();
      }
      const std::string error = write_text_file_atomically(cmd.stats_out_path, to_json(report));
      if (error.empty()) {
        log.info("statistics written to " + cmd.stats_out_path);
      } else {
        log.error("--stats-out: " + error);
        if (code == kExitOk) code = kExitRuntime;
      }
    }
    return code;
  } catch (const std::exception& e) {
    log.error(std::string("start-up failed: ") + e.what());
    return kExitRuntime;
  }
}
