// Scene-change timeline (scene.hpp; docs/simulator.md "Scene changes").
#include "stage/sim/scene.hpp"

#include <stdexcept>

namespace stage::sim {

void read_config(core::config::Node& node, SceneOptions& out) {
  node.for_each("events", [&](core::config::Node& e, std::size_t i) {
    SceneEventSpec spec;
    spec.name = "event_" + std::to_string(i);
    e.get("name", spec.name);
    e.get_enum("action", spec.action,
               {{"close_region", SceneAction::kCloseRegion}, {"rockfall", SceneAction::kRockfall}});
    e.get("region", spec.region);
    std::vector<double> lo;
    std::vector<double> hi;
    e.get("min_m", lo, 3);
    e.get("max_m", hi, 3);
    if (lo.size() == 3) spec.box.min_m = Eigen::Vector3d(lo[0], lo[1], lo[2]);
    if (hi.size() == 3) spec.box.max_m = Eigen::Vector3d(hi[0], hi[1], hi[2]);
    e.get_s("at_s", spec.at, {0.0, 1e6});
    e.get("when_hidden", spec.when_hidden);
    e.get("hidden_distance_m", spec.hidden_distance_m, {0.0, std::nullopt});
    e.get("after_robot_in", spec.after_robot_in);
    if (e.has("after_robot_in_min_m") || e.has("after_robot_in_max_m")) {
      std::vector<double> alo;
      std::vector<double> ahi;
      e.require("after_robot_in_min_m");
      e.require("after_robot_in_max_m");
      e.get("after_robot_in_min_m", alo, 3);
      e.get("after_robot_in_max_m", ahi, 3);
      if (alo.size() == 3 && ahi.size() == 3) {
        spec.after_robot_in_box = Box{Eigen::Vector3d(alo[0], alo[1], alo[2]),
                                      Eigen::Vector3d(ahi[0], ahi[1], ahi[2])};
      }
      if (!spec.after_robot_in.empty()) {
        e.error("after_robot_in", "give a region name or a box, not both");
      }
    }
    if (e.has("reopen_at_s")) {
      core::Duration d{};
      e.get_s("reopen_at_s", d, {0.0, 1e6});
      spec.reopen_at = d;
    }
    if (spec.action == SceneAction::kCloseRegion && spec.region.empty()) {
      e.error("region", "close_region needs a region name");
    }
    if (spec.action == SceneAction::kRockfall && (!e.has("min_m") || !e.has("max_m"))) {
      e.error("rockfall needs min_m and max_m");
    }
    out.events.push_back(spec);
  });
}

SceneTimeline::SceneTimeline(std::vector<SceneEventSpec> events, const WorldMeta& meta,
                             core::Time start)
    : events_(std::move(events)), start_(start) {
  for (const auto& e : events_) {
    Box box = e.box;
    if (e.action == SceneAction::kCloseRegion) {
      const Region* found = nullptr;
      for (const auto& r : meta.regions) {
        if (r.name == e.region) found = &r;
      }
      if (found == nullptr) {
        throw std::invalid_argument("scene event '" + e.name + "': no region '" + e.region +
                                    "' in the world");
      }
      box = found->box;
    }
    if ((box.max_m.array() < box.min_m.array()).any()) {
      throw std::invalid_argument("scene event '" + e.name + "': box max below min");
    }
    if (e.reopen_at && *e.reopen_at < e.at) {
      throw std::invalid_argument("scene event '" + e.name + "': reopen_at before at");
    }
    boxes_.push_back(box);
    std::optional<Box> arm = e.after_robot_in_box;
    if (!e.after_robot_in.empty()) {
      for (const auto& r : meta.regions) {
        if (r.name == e.after_robot_in) arm = r.box;
      }
      if (!arm) {
        throw std::invalid_argument("scene event '" + e.name + "': after_robot_in: no region '" +
                                    e.after_robot_in + "' in the world");
      }
    }
    if (arm && (arm->max_m.array() < arm->min_m.array()).any()) {
      throw std::invalid_argument("scene event '" + e.name + "': after_robot_in box max below min");
    }
    arm_boxes_.push_back(arm);
  }
  state_.resize(events_.size());
  fired_.reserve(2 * events_.size());
}

std::size_t SceneTimeline::update(core::Time now, const Eigen::Vector3d& robot_position_m,
                                  World& world) noexcept {
  std::size_t fired = 0;
  const core::Duration t = now - start_;
  for (std::size_t i = 0; i < events_.size(); ++i) {
    const SceneEventSpec& e = events_[i];
    State& s = state_[i];
    if (!s.armed && (!arm_boxes_[i] || arm_boxes_[i]->contains(robot_position_m))) {
      s.armed = true;
    }
    if (!s.applied && s.armed && t >= e.at) {
      bool go = true;
      if (e.when_hidden) {
        const Eigen::Vector3d c = boxes_[i].centre();
        const bool far = (c - robot_position_m).norm() > e.hidden_distance_m;
        go = far || !world.line_of_sight(robot_position_m, c);
      }
      if (go) {
        try {
          const std::size_t n = world.set_box(boxes_[i], true, &s.filled);
          s.applied = true;
          fired_.push_back(FiredEvent{i, false, now, n});
          ++fired;
        } catch (...) {
          ++failed_edits_;
        }
      }
    }
    if (s.applied && !s.reopened && e.reopen_at && t >= *e.reopen_at) {
      try {
        world.set_keys(s.filled, false);
        s.reopened = true;
        fired_.push_back(FiredEvent{i, true, now, s.filled.size()});
        ++fired;
      } catch (...) {
        ++failed_edits_;
      }
    }
  }
  return fired;
}

}  // namespace stage::sim
