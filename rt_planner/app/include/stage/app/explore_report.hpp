// The explore mission's figures as JSON, written the same way by
// stage_planner --stats-out (run_stats.cpp) and stage_sim's lockstep report
// (docs/global_planning.md, "Events"; docs/sim_report.md): the counters,
// the per-step latencies and the global planner's events. Not real-time
// safe (allocates): called after the planner thread ended, or by the
// simulator between runs.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

#include "stage/core/latency_histogram.hpp"
#include "stage/core/time.hpp"
#include "stage/explore/local_explorer.hpp"

namespace stage::app {

/// The explore mission's steps, in StepLatencies order.
inline constexpr std::array<const char*, 11> kExploreSteps = {
    "frontiers", "tune", "sample", "connect", "gain", "dijkstra",
    "candidate", "global", "global_plan", "segment_check", "iteration"};
using ExploreStepSummaries = std::array<core::LatencyHistogram::Summary, kExploreSteps.size()>;
ExploreStepSummaries step_summaries(const explore::StepLatencies& l) noexcept;

/// What a report needs of an explore mission at its end.
struct ExploreSnapshot {
  explore::ExploreCounters counters{};
  ExploreStepSummaries steps{};
  std::uint32_t global_nodes = 0, global_edges = 0;
  std::size_t candidates = 0;  ///< global frontier candidates left
  explore::StopReason stop_reason = explore::StopReason::kNone;
  Eigen::Vector3d home{Eigen::Vector3d::Zero()};
  std::vector<explore::GlobalEvent> events;  ///< the ring's events, oldest first
  std::uint64_t events_total = 0;            ///< every event (more than events: the oldest were overwritten)
  core::Time mission_start{};                ///< event times are reported from here
};
ExploreSnapshot snapshot(const explore::LocalExplorer& x, core::Time mission_start);

/// {"iterations": ..., ..., "step_latency_ms": {...}, "events": [...]}.
nlohmann::ordered_json to_json(const ExploreSnapshot& s);
/// One event: {"t_s", "kind", "robot", "at", "distance_m", "edges_removed", "detail"}.
nlohmann::ordered_json to_json(const explore::GlobalEvent& e, core::Time mission_start);

}  // namespace stage::app
