// Scene changes of the simulated world (docs/simulator.md "Scene changes"): doors that close, rockfalls that block a passage, and re-opening,
// fired at a time and optionally only once the robot cannot see the place.
// Pure: time and the robot position are passed in; applying an event edits
// the ground-truth tree (World::set_box). Configure may throw; update() is
// noexcept, but an edit that fires may allocate in the tree (not real-time
// safe on the firing cycle; a no-op cycle allocates nothing).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim {

enum class SceneAction : std::uint8_t {
  kCloseRegion,  ///< fill a named region (e.g. the door) with solid voxels
  kRockfall,     ///< fill an explicit box with solid voxels
};

/// One scheduled scene change.
struct SceneEventSpec {
  std::string name;
  SceneAction action = SceneAction::kCloseRegion;
  std::string region;   ///< kCloseRegion: region name from the world sidecar
  Box box;              ///< kRockfall: the box [m]
  core::Duration at{};  ///< earliest firing time from the timeline start
  /// Also require the robot not to see the place: the ray from the robot to
  /// the box centre is blocked, or the robot is farther than hidden_distance_m.
  bool when_hidden = false;
  double hidden_distance_m = std::numeric_limits<double>::infinity();
  /// Also require the robot to have been inside this place first (sticky:
  /// once entered, the condition holds), e.g. "the room" so that a door
  /// closes behind the robot whatever its speed: a region name from the world
  /// sidecar, or an explicit box. Empty name and no box = no such condition.
  std::string after_robot_in;
  std::optional<Box> after_robot_in_box{};
  /// Re-open (restore the voxels this event filled) at this time; none = never.
  std::optional<core::Duration> reopen_at{};
};

struct SceneOptions {
  std::vector<SceneEventSpec> events;
};

/// events: [{name, action: close_region|rockfall, region, min_m, max_m, at_s,
/// when_hidden, hidden_distance_m, after_robot_in (region name),
/// after_robot_in_min_m / after_robot_in_max_m (a box), reopen_at_s}]
void read_config(core::config::Node& node, SceneOptions& out);

/// A fired edit, as recorded.
struct FiredEvent {
  std::size_t event = 0;     ///< index into the specs
  bool reopened = false;     ///< false: closed / dropped; true: re-opened
  core::Time time{};
  std::size_t voxels_changed = 0;
};

class SceneTimeline {
 public:
  /// Resolves region names against `meta` and reserves the record. Throws
  /// std::invalid_argument for an unknown region or a reopen before `at`.
  SceneTimeline(std::vector<SceneEventSpec> events, const WorldMeta& meta, core::Time start);

  /// Fires every due event whose condition holds. Returns the number fired.
  std::size_t update(core::Time now, const Eigen::Vector3d& robot_position_m,
                     World& world) noexcept;

  const std::vector<FiredEvent>& fired() const noexcept { return fired_; }
  const std::vector<SceneEventSpec>& events() const noexcept { return events_; }
  /// The box event i edits (a rockfall's box, a closed region's resolved box).
  const Box& box(std::size_t i) const noexcept { return boxes_[i]; }
  /// True once event i has been applied (and not re-opened).
  bool active(std::size_t i) const noexcept { return state_[i].applied && !state_[i].reopened; }
  /// Edits that failed (out of memory in the tree), counted.
  std::size_t failed_edits() const noexcept { return failed_edits_; }

 private:
  struct State {
    bool applied = false;
    bool reopened = false;
    bool armed = false;  ///< the after_robot_in condition has held once
    std::vector<octomap::OcTreeKey> filled;  ///< voxels this event turned solid
  };
  std::vector<SceneEventSpec> events_;
  std::vector<Box> boxes_;
  std::vector<std::optional<Box>> arm_boxes_;  ///< after_robot_in, resolved
  std::vector<State> state_;
  std::vector<FiredEvent> fired_;
  core::Time start_{};
  std::size_t failed_edits_ = 0;
};

}  // namespace stage::sim
