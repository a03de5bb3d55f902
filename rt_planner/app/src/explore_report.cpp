// The explore mission's figures as JSON: see stage/app/explore_report.hpp.
#include "stage/app/explore_report.hpp"

#include <algorithm>

namespace stage::app {

namespace {

nlohmann::ordered_json latency_ms(const core::LatencyHistogram::Summary& l) {
  return {{"p50", core::to_ms(l.p50)}, {"p90", core::to_ms(l.p90)}, {"p99", core::to_ms(l.p99)},
          {"max", core::to_ms(l.max)}, {"mean", core::to_ms(l.mean)}, {"count", l.count}};
}

nlohmann::ordered_json xyz(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

}  // namespace

ExploreStepSummaries step_summaries(const explore::StepLatencies& l) noexcept {
  return {l.frontiers.summary(), l.tune.summary(),   l.sample.summary(),      l.connect.summary(),
          l.gain.summary(),      l.dijkstra.summary(), l.candidate.summary(), l.global.summary(),
          l.global_plan.summary(), l.segment_check.summary(), l.iteration.summary()};
}

ExploreSnapshot snapshot(const explore::LocalExplorer& x, core::Time mission_start) {
  ExploreSnapshot s;
  s.counters = x.counters();
  s.steps = step_summaries(x.latencies());
  s.global_nodes = x.global_graph().graph().node_count();
  s.global_edges = x.global_graph().graph().edge_count();
  s.candidates = x.candidates().size();
  s.stop_reason = x.stop_reason();
  s.home = x.home();
  s.events_total = x.event_count();
  const std::uint64_t kept = std::min<std::uint64_t>(x.event_count(), explore::LocalExplorer::kMaxEvents);
  for (std::uint64_t seq = x.event_count() - kept; seq < x.event_count(); ++seq) s.events.push_back(x.event(seq));
  s.mission_start = mission_start;
  return s;
}

nlohmann::ordered_json to_json(const explore::GlobalEvent& e, core::Time mission_start) {
  return {{"t_s", core::to_seconds(e.time - mission_start)},
          {"kind", explore::to_string(e.kind)},
          {"robot", xyz(e.robot)},
          {"at", xyz(e.at)},
          {"distance_m", e.distance_m},
          {"edges_removed", e.edges_removed},
          {"detail", e.detail}};
}

nlohmann::ordered_json to_json(const ExploreSnapshot& s) {
  const explore::ExploreCounters& e = s.counters;
  nlohmann::ordered_json steps;
  for (std::size_t i = 0; i < kExploreSteps.size(); ++i) steps[kExploreSteps[i]] = latency_ms(s.steps[i]);
  nlohmann::ordered_json events = nlohmann::ordered_json::array();
  for (const explore::GlobalEvent& ev : s.events) events.push_back(to_json(ev, s.mission_start));
  return {{"iterations", e.iterations},
          {"segments_issued", e.segments_issued},
          {"exhausted_iterations", e.exhausted_iterations},
          {"replans_segment_done", e.replans_done},
          {"replans_unsafe", e.replans_unsafe},
          {"replans_period", e.replans_period},
          {"refined_segment_ends", e.refined},
          {"no_traversable_end", e.no_traversable_end},
          {"frontiers_dropped", e.frontiers_dropped},
          {"nodes_dropped", e.nodes_dropped},
          {"edges_dropped", e.edges_dropped},
          {"gain_over_budget", e.gain_over_budget},
          {"visited", e.visited},
          {"global_nodes", s.global_nodes},
          {"global_edges", s.global_edges},
          {"global_collision_checks", e.global_collision_checks},
          {"global_merged_rejected", e.global_merged_rejected},
          {"global_nodes_dropped", e.global_nodes_dropped},
          {"global_edges_dropped", e.global_edges_dropped},
          {"global_plans", e.global_plans},
          {"global_candidates_left", s.candidates},
          {"candidates_retired", e.candidates_retired},
          {"cluster_candidates", e.cluster_candidates},
          {"segments_blocked", e.segments_blocked},
          {"alternatives_found", e.alternatives_found},
          {"pathways_removed", e.pathways_removed},
          {"global_edges_removed", e.global_edges_removed},
          {"attach_failed", e.attach_failed},
          {"stop_reason", explore::to_string(s.stop_reason)},
          {"home", xyz(s.home)},
          {"step_latency_ms", steps},
          {"events_total", s.events_total},
          {"events", events}};
}

}  // namespace stage::app
