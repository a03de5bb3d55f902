// stage_sim: runs a simulator scenario against the planner (docs/simulator.md
// "stage_sim").
//   stage_sim --scenario FILE [--mode hil|lockstep] [--report DIR] [--seed N]
//             [--time-limit S] [--pcap FILE] [--planner PATH] [--quiet]
// Exit codes: 0 the route was completed (or, exploring, local exploration
// was exhausted) without a collision; 1 the run
// failed (collision, timeout, aborted, planner error); 2 bad command line or
// scenario.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <string_view>

#include "modes.hpp"
#include "scenario.hpp"
#include "stage/core/config.hpp"

namespace {

constexpr const char* kUsage =
    "usage: stage_sim --scenario FILE [--mode hil|lockstep] [--report DIR] [--seed N]\n"
    "                 [--time-limit S] [--pcap FILE] [--planner PATH] [--quiet]\n"
    "                 [--save-map-at S[,S...]]\n"
    "  --mode lockstep  (default) the planner's components in this thread on a simulated clock\n"
    "  --mode hil       starts stage_planner (--planner, default: next to stage_sim) and talks\n"
    "                   to it over UDP only (VLP-16 packets, the CAN tunnel, depth frames)\n"
    "  --report DIR     writes report.json, map_topdown.png, explored_volume.png (hil: required)\n"
    "  --seed N         sensor noise and drift seed (default: the scenario's)\n"
    "  --time-limit S   ends the run after S simulated seconds (default: the scenario's)\n"
    "  --pcap FILE      hil: also records every VLP-16 packet sent (stage_pcap replay reads it)\n"
    "  --save-map-at S  lockstep: saves the planner's map around the robot at these simulated\n"
    "                   times into the report directory (map_at_<S>s.ckpt and .json)\n";

std::string self_dir() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

}  // namespace

int main(int argc, char** argv) {
  using namespace stage::sim_tool;
  std::string scenario_path, mode = "lockstep";
  RunOptions opt;
  std::optional<std::uint64_t> seed;
  std::optional<double> time_limit_s;
  opt.planner_binary = self_dir() + "/stage_planner";
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    auto value = [&](const char* name) -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "stage_sim: " << name << " needs a value\n" << kUsage;
        std::exit(2);
      }
      return argv[++i];
    };
    try {
      if (a == "--scenario") {
        scenario_path = value("--scenario");
      } else if (a == "--mode") {
        mode = value("--mode");
      } else if (a == "--report") {
        opt.report_dir = value("--report");
      } else if (a == "--seed") {
        seed = std::stoull(value("--seed"));
      } else if (a == "--time-limit") {
        time_limit_s = std::stod(value("--time-limit"));
        if (!(*time_limit_s > 0.0 && *time_limit_s <= 86400.0)) throw std::out_of_range("range");
      } else if (a == "--pcap") {
        opt.pcap_path = value("--pcap");
      } else if (a == "--save-map-at") {
        std::stringstream list(value("--save-map-at"));
        for (std::string item; std::getline(list, item, ',');) {
          const double t = std::stod(item);
          if (!(t > 0.0 && t <= 86400.0)) throw std::out_of_range("range");
          if (!opt.save_map_at_s.empty() && t <= opt.save_map_at_s.back()) throw std::invalid_argument("order");
          opt.save_map_at_s.push_back(t);
        }
      } else if (a == "--planner") {
        opt.planner_binary = value("--planner");
      } else if (a == "--quiet") {
        opt.quiet = true;
      } else if (a == "--help" || a == "-h") {
        std::cout << kUsage;
        return 0;
      } else {
        std::cerr << "stage_sim: unknown argument '" << a << "'\n" << kUsage;
        return 2;
      }
    } catch (const std::exception&) {
      std::cerr << "stage_sim: bad value for " << a << "\n" << kUsage;
      return 2;
    }
  }
  if (scenario_path.empty()) {
    std::cerr << "stage_sim: --scenario is required\n" << kUsage;
    return 2;
  }
  if (mode != "lockstep" && mode != "hil") {
    std::cerr << "stage_sim: --mode must be hil or lockstep\n";
    return 2;
  }
  Scenario sc;
  try {
    sc = load_scenario(scenario_path);
  } catch (const stage::core::config::ConfigError& e) {
    std::cerr << "stage_sim: invalid scenario:\n" << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "stage_sim: " << e.what() << "\n";
    return 2;
  }
  opt.seed = seed.value_or(sc.seed);
  opt.time_limit = time_limit_s ? stage::core::from_seconds(*time_limit_s) : sc.time_limit;
  if (!opt.save_map_at_s.empty() && (mode != "lockstep" || opt.report_dir.empty())) {
    std::cerr << "stage_sim: --save-map-at needs --mode lockstep and --report DIR\n";
    return 2;
  }
  if (!opt.pcap_path.empty() && mode != "hil") {
    std::cerr << "stage_sim: --pcap records the packets sent in hil mode\n";
    return 2;
  }
  try {
    std::cout << "stage_sim: scenario " << sc.name << " (" << to_string(sc.robot) << "), mode "
              << mode << ", seed " << opt.seed << ", time limit "
              << stage::core::to_seconds(opt.time_limit) << " s" << std::endl;
    const RunResult r = mode == "hil" ? run_hil(sc, opt, std::cout) : run_lockstep(sc, opt, std::cout);
    std::cout << "stage_sim: " << to_string(r.outcome) << ": " << r.report.sim_time_s << " s, "
              << r.report.distance_m << " m, explored " << r.report.explored_volume_m3
              << " m3, coverage " << 100.0 * r.report.coverage << " %, collisions "
              << r.report.collisions.size() << ", planner latency p50/p99/max "
              << r.report.planner_latency_ms.p50 << "/" << r.report.planner_latency_ms.p99 << "/"
              << r.report.planner_latency_ms.max << " ms";
    if (const auto& a = r.report.map_accuracy) {
      std::cout << ", map false free " << 100.0 * a->false_free_share() << " %, unreachable free "
                << 100.0 * a->unreachable_free_share() << " %, walls mapped free "
                << 100.0 * a->surface_free_share() << " %";
    }
    if (!opt.report_dir.empty()) std::cout << ", report in " << opt.report_dir;
    std::cout << std::endl;
    return r.outcome == RunOutcome::kComplete || r.outcome == RunOutcome::kExhausted ||
                   r.outcome == RunOutcome::kStopped
               ? 0
               : 1;
  } catch (const std::exception& e) {
    std::cerr << "stage_sim: " << e.what() << "\n";
    return 1;
  }
}
