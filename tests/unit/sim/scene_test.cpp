// Scene changes: fire at their time, wait for the robot to be out of sight
// (blocked ray or distance), re-open, and are recorded with their time.
#include <gtest/gtest.h>

#include "stage/sim/generator.hpp"
#include "stage/sim/scene.hpp"

namespace stage::sim {
namespace {

using core::Time;

Time at_s(double s) { return Time{} + core::from_seconds(s); }

GeneratedWorld corridor() {
  GeneratorOptions o;
  o.type = WorldType::kCorridorDoor;
  o.seed = 5;
  o.resolution_m = 0.2;
  o.length_m = 12.0;
  return generate_world(o);
}

const Region& door_of(const World& w) {
  for (const auto& r : w.meta().regions) {
    if (r.name == "door") return r;
  }
  throw std::runtime_error("no door");
}

TEST(SceneTimeline, ClosesTheDoorAtItsTimeAndReopensIt) {
  auto g = corridor();
  World& w = g.world;
  const Box door = door_of(w).box;
  const Eigen::Vector3d before = door.centre() - Eigen::Vector3d(1.5, 0, 0);
  const Eigen::Vector3d after = door.centre() + Eigen::Vector3d(1.5, 0, 0);
  SceneEventSpec close;
  close.name = "close_door";
  close.region = "door";
  close.at = core::from_seconds(2.0);
  close.reopen_at = core::from_seconds(5.0);
  SceneTimeline timeline({close}, w.meta(), Time{});
  const Eigen::Vector3d robot = w.meta().start.position_m;
  EXPECT_EQ(timeline.update(at_s(1.0), robot, w), 0U);
  EXPECT_TRUE(w.line_of_sight(before, after));
  EXPECT_EQ(timeline.update(at_s(2.0), robot, w), 1U);
  EXPECT_FALSE(w.line_of_sight(before, after));
  EXPECT_TRUE(timeline.active(0));
  EXPECT_EQ(timeline.update(at_s(3.0), robot, w), 0U);
  EXPECT_EQ(timeline.update(at_s(5.5), robot, w), 1U);
  EXPECT_TRUE(w.line_of_sight(before, after));
  ASSERT_EQ(timeline.fired().size(), 2U);
  EXPECT_EQ(timeline.fired()[0].time, at_s(2.0));
  EXPECT_FALSE(timeline.fired()[0].reopened);
  EXPECT_GT(timeline.fired()[0].voxels_changed, 0U);
  EXPECT_EQ(timeline.fired()[1].time, at_s(5.5));
  EXPECT_TRUE(timeline.fired()[1].reopened);
  EXPECT_EQ(timeline.fired()[1].voxels_changed, timeline.fired()[0].voxels_changed);
}

TEST(SceneTimeline, RockfallWaitsUntilTheRobotCannotSeeThePlace) {
  // Two rooms joined by an L: the robot sees the rockfall box from the
  // first position, not from behind the wall.
  World w(0.2);
  w.set_box(Box{Eigen::Vector3d(-1, -1, -0.4), Eigen::Vector3d(11, 11, 3.4)}, true);
  w.set_box(Box{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(10, 2, 3)}, false);    // along x
  w.set_box(Box{Eigen::Vector3d(8, 2, 0), Eigen::Vector3d(10, 10, 3)}, false);   // along y
  SceneEventSpec fall;
  fall.name = "rockfall";
  fall.action = SceneAction::kRockfall;
  fall.box = Box{Eigen::Vector3d(5, 0, 0), Eigen::Vector3d(6, 2, 3)};
  fall.at = core::from_seconds(1.0);
  fall.when_hidden = true;
  SceneTimeline timeline({fall}, w.meta(), Time{});
  const Eigen::Vector3d visible(1.0, 1.0, 1.0);
  const Eigen::Vector3d hidden(9.0, 9.0, 1.0);
  EXPECT_EQ(timeline.update(at_s(0.5), hidden, w), 0U);   // too early
  EXPECT_EQ(timeline.update(at_s(1.5), visible, w), 0U);  // in sight
  EXPECT_FALSE(w.is_occupied(fall.box.centre()));
  EXPECT_EQ(timeline.update(at_s(2.5), hidden, w), 1U);
  EXPECT_TRUE(w.is_occupied(fall.box.centre()));
  ASSERT_EQ(timeline.fired().size(), 1U);
  EXPECT_EQ(timeline.fired()[0].time, at_s(2.5));
  // The walls around the rockfall were solid before: re-opening would not
  // touch them (only voxels the event filled are recorded).
  EXPECT_LT(timeline.fired()[0].voxels_changed, 5U * 10U * 15U + 1U);
}

TEST(SceneTimeline, DistanceCountsAsOutOfSight) {
  World w(0.2);
  SceneEventSpec fall;
  fall.action = SceneAction::kRockfall;
  fall.box = Box{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 1, 1)};
  fall.when_hidden = true;
  fall.hidden_distance_m = 10.0;
  SceneTimeline timeline({fall}, w.meta(), Time{});
  EXPECT_EQ(timeline.update(at_s(1.0), Eigen::Vector3d(5, 0, 0), w), 0U);
  EXPECT_EQ(timeline.update(at_s(2.0), Eigen::Vector3d(20, 0, 0), w), 1U);
}

TEST(SceneTimeline, UnknownRegionIsAConfigurationError) {
  World w(0.2);
  SceneEventSpec close;
  close.region = "door";
  EXPECT_THROW(SceneTimeline({close}, w.meta(), Time{}), std::invalid_argument);
}

TEST(SceneTimeline, ReadsEventsFromYaml) {
  SceneOptions o;
  core::config::load_string(
      "events:\n"
      "  - {name: d, action: close_region, region: door, at_s: 3, reopen_at_s: 9}\n"
      "  - {name: r, action: rockfall, min_m: [0, 0, 0], max_m: [1, 1, 1], at_s: 1,"
      " when_hidden: true, hidden_distance_m: 15}\n",
      "scene.yaml", [&](core::config::Node& n) { read_config(n, o); });
  ASSERT_EQ(o.events.size(), 2U);
  EXPECT_EQ(o.events[0].at, core::from_seconds(3.0));
  ASSERT_TRUE(o.events[0].reopen_at.has_value());
  EXPECT_EQ(*o.events[0].reopen_at, core::from_seconds(9.0));
  EXPECT_EQ(o.events[1].action, SceneAction::kRockfall);
  EXPECT_TRUE(o.events[1].when_hidden);
  EXPECT_DOUBLE_EQ(o.events[1].hidden_distance_m, 15.0);
  EXPECT_EQ(o.events[1].box.max_m, Eigen::Vector3d(1, 1, 1));
  EXPECT_THROW(core::config::load_string("events:\n  - {action: rockfall, at_s: 1}\n", "s.yaml",
                                         [&](core::config::Node& n) { read_config(n, o); }),
               core::config::ConfigError);
}

TEST(SceneTimeline, AfterRobotInArmsOnlyOnceTheRobotWasInsideThenFiresWhenFar) {
  // corridor_door: the door closes behind the robot once it has entered the
  // room and walked away from the doorway, whatever its speed.
  auto g = corridor();
  World& w = g.world;
  const Box door = door_of(w).box;
  SceneEventSpec close;
  close.name = "close_behind";
  close.region = "door";
  close.after_robot_in = "room";
  close.when_hidden = true;
  close.hidden_distance_m = 3.0;
  SceneTimeline timeline({close}, w.meta(), Time{});
  const Eigen::Vector3d far_in_corridor = door.centre() - Eigen::Vector3d(8.0, 0, 0);
  const Eigen::Vector3d in_room_near = door.centre() + Eigen::Vector3d(1.0, 0, 0);
  const Eigen::Vector3d in_room_far = door.centre() + Eigen::Vector3d(4.0, 0, 0);
  // Far from the door but never in the room: not armed.
  EXPECT_EQ(timeline.update(at_s(1.0), far_in_corridor, w), 0U);
  // In the room but near the door: armed, not fired.
  EXPECT_EQ(timeline.update(at_s(2.0), in_room_near, w), 0U);
  EXPECT_FALSE(timeline.active(0));
  // Deeper in the room: fires.
  EXPECT_EQ(timeline.update(at_s(3.0), in_room_far, w), 1U);
  EXPECT_TRUE(timeline.active(0));
  EXPECT_TRUE(w.is_occupied(door.centre()));
}

TEST(SceneTimeline, AfterRobotInRejectsAnUnknownRegion) {
  auto g = corridor();
  SceneEventSpec e;
  e.name = "bad";
  e.region = "door";
  e.after_robot_in = "no_such_room";
  EXPECT_THROW(SceneTimeline({e}, g.world.meta(), Time{}), std::invalid_argument);
}

}  // namespace
}  // namespace stage::sim
