// The route a stage_sim run sends the robot along (until the STAGE planner
// is built, the mission is a waypoint route; docs/simulator.md "Scenarios", route.auto):
// explicit waypoints from the scenario, or an automatic tour of a generated
// world's centreline graph: depth-first from the junction nearest the start,
// along every passage not yet driven, back along the way it came at dead
// ends, until the requested length; waypoints every `spacing_m` on the
// passage centrelines, on the floor (legged) or `height_m` above it (aerial).
// Planned on the ground truth, like an operator who knows the site.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "scenario.hpp"
#include "stage/sim/generator.hpp"

namespace stage::sim_tool {

struct Route {
  std::vector<Eigen::Vector3d> waypoints_m;
  double length_m() const;
};

/// Builds the route; `layout` is required for an automatic route. Throws
/// std::runtime_error when the route cannot be built.
Route build_route(const RouteSpec& spec, RobotKind robot, const sim::StartPose& start,
                  const sim::Layout* layout);

/// Writes the route in stage_planner's --route file format (docs/mission.md).
void write_route_file(const Route& route, const std::string& path);

}  // namespace stage::sim_tool
