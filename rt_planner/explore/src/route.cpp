// Route files of the route mission: see stage/explore/route.hpp and
// docs/mission.md (format, units, ranges).
#include "stage/explore/route.hpp"

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>

namespace stage::explore {
namespace {

using core::config::ConfigError;
using core::config::Node;
using core::config::Range;

constexpr double kMaxHorizontal_m = 1e5;
constexpr double kMaxVertical_m = 1e4;
constexpr double kSamePoint_m = 1e-6;

double deg2rad(double d) { return d * std::numbers::pi / 180.0; }

// The compact list form [x, y, z] / [x, y, z, yaw_deg] becomes the mapping
// form, so that one strict reader checks both. Problems with the list shape
// itself go to `problems`.
// Returns true when something was converted.
bool convert_list_waypoints(YAML::Node& root, const std::string& name,
                            std::vector<std::string>& problems) {
  if (!root.IsMap()) return false;
  YAML::Node list = root["waypoints"];
  if (!list || !list.IsSequence()) return false;
  bool any = false;
  for (std::size_t i = 0; i < list.size(); ++i) any = any || list[i].IsSequence();
  if (!any) return false;
  static constexpr const char* kKeys[] = {"x_m", "y_m", "z_m", "yaw_deg"};
  YAML::Node converted(YAML::NodeType::Sequence);
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node element = list[i];
    if (!element.IsSequence()) {
      converted.push_back(element);
      continue;
    }
    const std::string where = name + ": waypoints[" + std::to_string(i) + "]";
    if (element.size() != 3 && element.size() != 4) {
      problems.push_back(where + ": expected [x_m, y_m, z_m] or [x_m, y_m, z_m, yaw_deg], found " +
                         std::to_string(element.size()) + " values");
      continue;
    }
    YAML::Node m(YAML::NodeType::Map);
    for (std::size_t k = 0; k < element.size(); ++k) m[kKeys[k]] = element[k];
    converted.push_back(m);
  }
  root["waypoints"] = converted;
  return true;
}

}  // namespace

double Route::length_m(bool planar) const noexcept {
  double sum = 0.0;
  for (std::size_t i = 1; i < waypoints.size(); ++i) {
    Eigen::Vector3d d = waypoints[i].position_m - waypoints[i - 1].position_m;
    if (planar) d.z() = 0.0;
    sum += d.norm();
  }
  return sum;
}

void read_config(Node& node, Route& out) {
  out.waypoints.clear();
  if (node.has("speed_limit_mps")) {
    double v = 0.0;
    node.get("speed_limit_mps", v, Range<double>{0.01, 10.0});
    if (v > 0.0) out.speed_limit_mps = v;
  }
  node.require("waypoints");
  std::size_t seen = 0;
  node.for_each("waypoints", [&](Node& w, std::size_t i) {
    ++seen;
    for (const char* key : {"x_m", "y_m", "z_m"}) w.require(key);
    RouteWaypoint p;
    double x = std::nan(""), y = std::nan(""), z = std::nan("");
    w.get("x_m", x, Range<double>{-kMaxHorizontal_m, kMaxHorizontal_m});
    w.get("y_m", y, Range<double>{-kMaxHorizontal_m, kMaxHorizontal_m});
    w.get("z_m", z, Range<double>{-kMaxVertical_m, kMaxVertical_m});
    if (w.has("yaw_deg")) {
      double yaw_deg = 0.0;
      w.get("yaw_deg", yaw_deg, Range<double>{-360.0, 360.0});
      p.has_yaw = true;
      p.yaw_rad = deg2rad(yaw_deg);
    }
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) return;  // reported
    p.position_m = Eigen::Vector3d(x, y, z);
    if (!out.waypoints.empty() && i > 0 &&
        (p.position_m - out.waypoints.back().position_m).norm() < kSamePoint_m) {
      w.error("is the same point as the waypoint before it (a route needs distinct consecutive points)");
      return;
    }
    if (out.waypoints.size() < kMaxRouteWaypoints) out.waypoints.push_back(p);
  });
  if (seen > kMaxRouteWaypoints) {
    node.error("waypoints", std::to_string(seen) + " waypoints: at most " +
                                std::to_string(kMaxRouteWaypoints) + " are allowed");
  } else if (node.has("waypoints") && seen == 0) {
    node.error("waypoints", "needs at least one waypoint");
  }
}

Route load_route_string(const std::string& text, const std::string& name) {
  std::string strict_text = text;
  try {
    YAML::Node root = YAML::Load(text);
    std::vector<std::string> problems;
    if (convert_list_waypoints(root, name, problems)) {
      if (!problems.empty()) throw ConfigError(problems);
      YAML::Emitter emitter;
      emitter << root;
      if (emitter.good()) strict_text = emitter.c_str();
    }
  } catch (const YAML::Exception&) {
    // A syntax error: the strict loader below reports it with line and column.
  }
  Route route;
  core::config::load_string(strict_text, name, [&](Node& root) { read_config(root, route); });
  return route;
}

Route load_route(const std::string& path) {
  std::string text;
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) throw ConfigError({path + ": cannot open: " + std::strerror(errno)});
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw ConfigError({path + ": read error"});
  return load_route_string(text, path);
}

}  // namespace stage::explore
