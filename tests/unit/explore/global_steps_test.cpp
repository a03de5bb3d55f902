// Unit tests of the steps of global re-positioning (docs/global_planning.md):
// the global frontier candidates, EvaluateGlobalPathways against equation 3
// computed by hand, EvaluateSegmentTraversability on world models built in
// the test from synthetic sweeps (a wall that appears after the pathway was
// mapped blocks it, with the first blocked point and its distance; a ledge
// blocks a legged robot), O_ss, FindAlternativeSegment, and SegmentPath
// along a pathway with RouteFollower; none of them allocates.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <vector>

#include "stage/core/alloc_guard.hpp"
#include "stage/explore/global_steps.hpp"
#include "stage/graph/dijkstra.hpp"
#include "stage/graph/graph.hpp"
#include "test_worlds.hpp"

namespace stage::explore {
namespace {

TEST(GlobalCandidates, AddRetireAndAFullSet) {
  GlobalCandidates c(10, 3);
  EXPECT_TRUE(c.add(4, 2.5));
  EXPECT_TRUE(c.add(7, 1.0, true));
  EXPECT_TRUE(c.add(4, 3.0));  // an update, not a second entry
  EXPECT_EQ(c.size(), 2U);
  EXPECT_DOUBLE_EQ(c.reward(4), 3.0);
  EXPECT_TRUE(c.from_cluster(7));
  EXPECT_FALSE(c.from_cluster(4));
  EXPECT_DOUBLE_EQ(c.reward(5), 0.0);
  EXPECT_TRUE(c.add(1, 0.5));
  EXPECT_FALSE(c.add(2, 0.5));   // full
  EXPECT_FALSE(c.add(10, 0.5));  // not a node of G_G
  EXPECT_FALSE(c.add(3, std::numeric_limits<double>::quiet_NaN()));
  EXPECT_EQ(c.dropped(), 3U);
  EXPECT_TRUE(c.retire(4));
  EXPECT_FALSE(c.retire(4));
  EXPECT_FALSE(c.contains(4));
  EXPECT_EQ(c.size(), 2U);
  EXPECT_TRUE(c.contains(7) && c.contains(1));
  EXPECT_TRUE(c.add(2, 0.5));  // room again
  c.clear();
  EXPECT_EQ(c.size(), 0U);
  EXPECT_FALSE(c.contains(7));
}

// 0 - 1 - 2 - 3 along x (1 m edges), 1 - 4 a 5 m branch, 5 unconnected.
graph::Graph test_graph() {
  graph::Graph g(graph::GraphCapacity{8, 4});
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(2, 0, 0),
                                   Eigen::Vector3d(3, 0, 0), Eigen::Vector3d(1, 5, 0), Eigen::Vector3d(9, 9, 0)}) {
    g.add_node(p);
  }
  g.add_edge(0, 1, 1.0F);
  g.add_edge(1, 2, 1.0F);
  g.add_edge(2, 3, 1.0F);
  g.add_edge(1, 4, 5.0F);
  return g;
}

TEST(EvaluateGlobalPathways, EquationThreeByHand) {
  const graph::Graph g = test_graph();
  graph::ShortestPaths paths(8);
  paths.run(g, 0);
  GlobalCandidates c(8, 8);
  c.add(2, 1.0);
  c.add(3, 2.0);
  c.add(4, 4.0);
  c.add(5, 9.0);  // not reached
  c.add(0, 5.0);  // the source: no pathway
  std::array<ScoredPathway, 8> out{};
  std::size_t unreached = 0;
  const double w_d = 0.5;
  const std::size_t n = evaluate_global_pathways(paths, c, w_d, out, &unreached);
  ASSERT_EQ(n, 3U);
  EXPECT_EQ(unreached, 1U);
  // lambda_R = sum of the path's candidate rewards (source included) - W_d d.
  // to 3: 5 (node 0) + 1 (node 2) + 2 (node 3) - 0.5 x 3 = 6.5
  // to 4: 5 + 4 - 0.5 x 6 = 6.0;  to 2: 5 + 1 - 0.5 x 2 = 5.0
  EXPECT_EQ(out[0].target, 3U);
  EXPECT_DOUBLE_EQ(out[0].score, 6.5);
  EXPECT_DOUBLE_EQ(out[0].reward_sum, 8.0);
  EXPECT_DOUBLE_EQ(out[0].distance_m, 3.0);
  EXPECT_EQ(out[1].target, 4U);
  EXPECT_DOUBLE_EQ(out[1].score, 6.0);
  EXPECT_EQ(out[2].target, 2U);
  EXPECT_DOUBLE_EQ(out[2].score, 5.0);
  // A heavier distance weight prefers the near one.
  EXPECT_EQ(evaluate_global_pathways(paths, c, 3.0, out), 3U);
  EXPECT_EQ(out[0].target, 2U);  // 6 - 6 = 0 against 8 - 9 and 9 - 18
  // A buffer of one keeps the best only.
  EXPECT_EQ(evaluate_global_pathways(paths, c, w_d, std::span<ScoredPathway>(out.data(), 1)), 1U);
  // No Dijkstra run: nothing is reached.
  graph::ShortestPaths none(8);
  EXPECT_EQ(evaluate_global_pathways(none, c, w_d, out, &unreached), 0U);
  EXPECT_EQ(unreached, c.size());
}

using testing::flat;
using testing::ledge;
using testing::room;
using testing::scan;
using testing::test_map_config;

TEST(EvaluateSegmentTraversability, AWallThatAppearsBlocksTheMappedPathwayAtItsFirstPoint) {
  map::WorldModel map(test_map_config());
  scan(map, room(flat), flat, {-2.0, 0.0, 2.0, 4.0, 6.0});
  // A pathway along the room, 1 m up, mapped free.
  const Eigen::Vector3d robot(-2.0, 0.0, 1.0);
  const std::array<Eigen::Vector3d, 3> segment{Eigen::Vector3d(0.0, 0.2, 1.0), Eigen::Vector3d(3.0, 0.0, 1.0),
                                               Eigen::Vector3d(5.5, 0.0, 1.0)};
  const double blind = 1.0;
  EXPECT_TRUE(evaluate_segment_traversability(map, robot, segment, blind).traversable);
  // The wall at x = 4 appears (a door closes, a rockfall) and is seen from
  // the robot's side.
  scan(map, room(flat, 4.0), flat, {-2.0, 0.0, 2.0});
  const SegmentCheck c = evaluate_segment_traversability(map, robot, segment, blind);
  ASSERT_FALSE(c.traversable);
  EXPECT_EQ(c.leg, 2U);  // the leg 3 -> 5.5 crosses it
  // The first point whose sphere touches the wall: within the robot radius
  // and a voxel before it.
  EXPECT_GT(c.blocked_at.x(), 4.0 - 0.1 - 0.3 - 0.2 - 1e-9);
  EXPECT_LT(c.blocked_at.x(), 4.0);
  EXPECT_NEAR(c.distance_m, (c.blocked_at - robot).norm(), 1e-12);
  EXPECT_GT(c.distance_m, 5.0);
  // A segment that stops before the wall is still traversable.
  const std::array<Eigen::Vector3d, 2> short_segment{Eigen::Vector3d(0.0, 0.0, 1.0), Eigen::Vector3d(3.0, 0.0, 1.0)};
  EXPECT_TRUE(evaluate_segment_traversability(map, robot, short_segment, blind).traversable);
  // The queries allocate nothing.
  core::AllocationGuard guard;
  (void)evaluate_segment_traversability(map, robot, segment, blind);
  EXPECT_EQ(guard.allocations(), 0U);
}

TEST(EvaluateSegmentTraversability, UnknownSpaceOutsideTheBlindZoneBlocks) {
  map::WorldModel map(test_map_config());
  scan(map, room(flat), flat, {-2.0});
  const Eigen::Vector3d robot(-2.0, 0.0, 1.0);
  // Behind the room's wall at x = 8 nothing was seen: the wall blocks
  // before it.
  const std::array<Eigen::Vector3d, 1> through_wall{Eigen::Vector3d(10.0, 0.0, 1.0)};
  const SegmentCheck c = evaluate_segment_traversability(map, robot, through_wall, 1.0);
  EXPECT_FALSE(c.traversable);
  EXPECT_LT(c.blocked_at.x(), 8.0);
}

TEST(EvaluateSegmentTraversability, ALedgeBlocksALeggedRobotButAFlatFloorDoesNot) {
  map::WorldModel map(test_map_config());
  scan(map, room(ledge), ledge, {-2.0, 0.0, 1.0, 3.0, 5.0});
  const LeggedCheck legged = legged_check(map, 0.25);
  EXPECT_DOUBLE_EQ(legged.clearance_m, std::max(0.3 + 0.2, 0.25 + 0.3 + 0.1));
  const Eigen::Vector3d robot(-2.0, 0.0, legged.clearance_m);
  const std::array<Eigen::Vector3d, 1> flat_part{Eigen::Vector3d(1.4, 0.0, legged.clearance_m)};
  EXPECT_TRUE(evaluate_segment_traversability(map, robot, flat_part, 1.0, &legged).traversable);
  const std::array<Eigen::Vector3d, 1> up_the_ledge{Eigen::Vector3d(4.0, 0.0, 0.6 + legged.clearance_m)};
  const SegmentCheck c = evaluate_segment_traversability(map, robot, up_the_ledge, 1.0, &legged);
  ASSERT_FALSE(c.traversable);
  EXPECT_NEAR(c.blocked_at.x(), 2.0, 0.3);
}

TEST(OrientedSamplingSpace, ABoxFromTheRobotTowardsTheSegmentEnd) {
  RepositioningOptions o;
  o.oss_width_m = 4.0;
  o.oss_margin_m = 1.0;
  PlanningSpace space;
  space.min_local = Eigen::Vector3d(-5.0, -5.0, -1.0);
  space.max_local = Eigen::Vector3d(5.0, 5.0, 2.0);
  const Eigen::Vector3d robot(1.0, 1.0, 0.5);
  const Eigen::Vector3d end(1.0, 5.0, 0.5);  // straight +y
  const PlanningSpace s = oriented_sampling_space(robot, end, space, o);
  EXPECT_NEAR(s.yaw_rad, std::numbers::pi / 2, 1e-12);
  EXPECT_TRUE(s.contains(robot));
  EXPECT_TRUE(s.contains(end));
  EXPECT_TRUE(s.contains(Eigen::Vector3d(1.0, 5.9, 0.5)));   // the margin beyond the end
  EXPECT_FALSE(s.contains(Eigen::Vector3d(1.0, 6.1, 0.5)));
  EXPECT_TRUE(s.contains(Eigen::Vector3d(2.9, 3.0, 0.5)));   // half the width aside
  EXPECT_FALSE(s.contains(Eigen::Vector3d(3.1, 3.0, 0.5)));
  EXPECT_DOUBLE_EQ(s.min_local.z(), -1.0);
  EXPECT_DOUBLE_EQ(s.max_local.z(), 2.0);
}

TEST(FindAlternativeSegment, TheReachedNodeNearestTheEnd) {
  graph::Graph g = test_graph();
  graph::ShortestPaths paths(8);
  paths.run(g, 0);
  EXPECT_EQ(find_alternative_segment(g, paths, Eigen::Vector3d(2.9, 0.2, 0.0), 0.5), 3U);
  EXPECT_EQ(find_alternative_segment(g, paths, Eigen::Vector3d(1.0, 4.5, 0.0), 1.0), 4U);
  // Node 5 is near but not reached; nothing else within the tolerance.
  EXPECT_EQ(find_alternative_segment(g, paths, Eigen::Vector3d(9.0, 9.2, 0.0), 1.0), graph::kNoNode);
  // The robot's own node (0) is never the alternative.
  EXPECT_EQ(find_alternative_segment(g, paths, Eigen::Vector3d(0.0, 0.1, 0.0), 0.5), graph::kNoNode);
}

TEST(RouteFollower, ProgressSegmentsAndADetour) {
  RouteFollower r(16);
  const std::array<Eigen::Vector3d, 4> pts{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(4, 0, 0), Eigen::Vector3d(4, 4, 0),
                                           Eigen::Vector3d(8, 4, 0)};
  r.set(pts);
  EXPECT_EQ(r.points().size(), 4U);
  EXPECT_NEAR(r.advance(Eigen::Vector3d(1.0, 0.2, 0.0), true), 11.0, 1e-12);
  EXPECT_EQ(r.leg(), 0U);
  std::array<Eigen::Vector3d, 8> seg{};
  // 5 m from the robot along the route: to (4, 0), then 2 m up.
  std::size_t n = r.segment(Eigen::Vector3d(1.0, 0.0, 0.0), 5.0, seg);
  ASSERT_EQ(n, 3U);
  EXPECT_TRUE(seg[0].isApprox(Eigen::Vector3d(1, 0, 0)));
  EXPECT_TRUE(seg[1].isApprox(Eigen::Vector3d(4, 0, 0)));
  EXPECT_TRUE(seg[2].isApprox(Eigen::Vector3d(4, 2, 0)));
  EXPECT_EQ(r.index_at(Eigen::Vector3d(1.0, 0.0, 0.0), 5.0), 2U);
  // On the second leg now; never back.
  EXPECT_NEAR(r.advance(Eigen::Vector3d(4.1, 1.0, 0.0), true), 7.0, 1e-12);
  EXPECT_EQ(r.leg(), 1U);
  (void)r.advance(Eigen::Vector3d(1.0, 0.0, 0.0), true);
  EXPECT_EQ(r.leg(), 1U);
  // A detour from the robot that rejoins the route at (8, 4).
  const std::array<Eigen::Vector3d, 3> detour{Eigen::Vector3d(4, 1, 0), Eigen::Vector3d(6, 2, 0), Eigen::Vector3d(7, 4, 0)};
  ASSERT_TRUE(r.splice(detour, 3));
  ASSERT_EQ(r.points().size(), 4U);
  EXPECT_TRUE(r.goal().isApprox(Eigen::Vector3d(8, 4, 0)));
  EXPECT_TRUE(r.points()[1].isApprox(Eigen::Vector3d(6, 2, 0)));
  EXPECT_FALSE(r.splice(detour, 9));  // beyond the route
  // Full: a detour that does not fit is refused and the route kept.
  RouteFollower small(3);
  small.set(pts);
  EXPECT_EQ(small.points().size(), 3U);
  EXPECT_FALSE(small.splice(detour, 1));
  EXPECT_EQ(small.points().size(), 3U);
}

TEST(RepositioningOptions, RangesAreChecked) {
  RepositioningOptions o;
  EXPECT_NO_THROW(validate(o));
  o.w_distance = -1.0;
  EXPECT_THROW(validate(o), std::invalid_argument);
  o = RepositioningOptions{};
  o.return_home.battery_reserve_pct = 120.0;
  EXPECT_THROW(validate(o), std::invalid_argument);
  o = RepositioningOptions{};
  o.stall_timeout = core::from_ms(10);
  EXPECT_THROW(validate(o), std::invalid_argument);
}

}  // namespace
}  // namespace stage::explore
