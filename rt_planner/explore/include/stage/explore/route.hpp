// A known route for the route mission (docs/mission.md): the first mode of the
// STAGE mission state machine (DESIGN.md section 2), used until the
// exploration planner lands and kept afterwards to send a robot along a known
// path. A route is an ordered list of waypoints in the map frame (the frame of
// the pose the base reports, which is also the world frame of the map), each
// with an optional heading, and an optional speed limit for the whole route.
//
// File format (YAML), strict: unknown keys, wrong types and out-of-range
// values are reported with the file and the key path
// ("route.yaml: waypoints[2].y_m: ..."):
//
//   speed_limit_mps: 0.5          # optional, (0, 10]
//   waypoints:                    # at least one
//     - {x_m: 1.0, y_m: 0.0, z_m: 0.0}
//     - {x_m: 4.0, y_m: 2.0, z_m: 0.0, yaw_deg: 90}   # yaw_deg optional
//
// load_route() also accepts the compact list form of a waypoint,
// `[x_m, y_m, z_m]` or `[x_m, y_m, z_m, yaw_deg]`, and converts it to the
// mapping form before the strict read (messages then name the mapping keys,
// e.g. waypoints[2].y_m for the second number of element 2).
//
// Not real-time safe: load at start-up only.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "stage/core/config.hpp"

namespace stage::explore {

/// Largest route a file may hold.
inline constexpr std::size_t kMaxRouteWaypoints = 100'000;

/// One waypoint of a route.
struct RouteWaypoint {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();  ///< [m] map frame
  bool has_yaw = false;  ///< true: the robot should face yaw_rad here
  double yaw_rad = 0.0;  ///< [rad] heading about map z, used when has_yaw
};

struct Route {
  std::vector<RouteWaypoint> waypoints;
  /// [m/s] cap on the cruise speed while following this route; none: the
  /// controller's own cruise speed.
  std::optional<double> speed_limit_mps{};

  /// Length of the polyline through the waypoints [m] (planar: x, y only).
  double length_m(bool planar) const noexcept;
};

/// Reads `waypoints` (mapping form) and `speed_limit_mps` from `node`.
/// Reports (through the node) an empty route, more than kMaxRouteWaypoints,
/// and a waypoint equal to the one before it.
void read_config(core::config::Node& node, Route& out);

/// Loads a route file (mapping or compact list form). Throws
/// core::config::ConfigError naming the file and every bad key.
Route load_route(const std::string& path);

/// Same as load_route on text in memory; `name` stands for the file in messages.
Route load_route_string(const std::string& text, const std::string& name);

}  // namespace stage::explore
