// Automatic routes: a depth-first tour of a generated world's passages that
// stays on the centrelines (free space for the robot's body), has the
// requested length, and starts at the robot.
#include <gtest/gtest.h>

#include "route_builder.hpp"
#include "stage/sim/generator.hpp"

namespace stage::sim_tool {
namespace {

TEST(RouteBuilder, AutoRouteTourStaysInFreeSpaceAndHasTheRequestedLength) {
  sim::GeneratorOptions g;
  g.type = sim::WorldType::kTunnelNetwork;
  g.seed = 2;
  g.length_m = 150.0;
  const sim::GeneratedWorld w = sim::generate_world(g);
  RouteSpec spec;
  spec.automatic = true;
  spec.auto_length_m = 80.0;
  spec.auto_spacing_m = 2.0;
  const Route r = build_route(spec, RobotKind::kLegged, w.world.meta().start, &w.layout);
  ASSERT_GE(r.waypoints_m.size(), 10U);
  EXPECT_NEAR(r.length_m(), 80.0, 2.5);
  EXPECT_NEAR((r.waypoints_m.front() - w.world.meta().start.position_m).head<2>().norm(), 0.0, 1e-9);
  for (std::size_t i = 1; i < r.waypoints_m.size(); ++i) {
    EXPECT_LE((r.waypoints_m[i] - r.waypoints_m[i - 1]).norm(), 2.0 + 1e-6);
    EXPECT_GT((r.waypoints_m[i] - r.waypoints_m[i - 1]).norm(), 1e-6) << "repeated waypoint " << i;
    // A 0.3 m body 0.3..0.6 m above the floor fits at every waypoint.
    EXPECT_FALSE(w.world.cylinder_collides(r.waypoints_m[i], 0.3, 0.3, 0.6)) << "waypoint " << i;
  }
}

TEST(RouteBuilder, AerialRouteFliesAboveTheFloor) {
  sim::GeneratorOptions g;
  g.type = sim::WorldType::kCave;
  g.seed = 1;
  const sim::GeneratedWorld w = sim::generate_world(g);
  RouteSpec spec;
  spec.automatic = true;
  spec.auto_length_m = 60.0;
  spec.auto_height_m = 1.2;
  const Route r = build_route(spec, RobotKind::kAerial, w.world.meta().start, &w.layout);
  ASSERT_GE(r.waypoints_m.size(), 5U);
  for (const auto& p : r.waypoints_m) {
    EXPECT_FALSE(w.world.sphere_collides(p, 0.3)) << p.transpose();
  }
}

TEST(RouteBuilder, AutoRouteNeedsALayout) {
  RouteSpec spec;
  spec.automatic = true;
  EXPECT_THROW((void)build_route(spec, RobotKind::kLegged, sim::StartPose{}, nullptr),
               std::runtime_error);
}

}  // namespace
}  // namespace stage::sim_tool
