// stage_sim scenario loader (docs/simulator.md "Scenarios").
#include "scenario.hpp"

#include <cstdio>

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "stage/core/config.hpp"

namespace stage::sim_tool {

namespace fs = std::filesystem;
using core::config::Node;
using core::config::Range;

std::string_view to_string(RobotKind kind) noexcept {
  return kind == RobotKind::kAerial ? "aerial" : "legged";
}

namespace {

std::string resolve(const std::string& base_dir, const std::string& p) {
  if (p.empty()) return p;
  const fs::path path(p);
  if (path.is_absolute()) return p;
  return (fs::path(base_dir) / path).lexically_normal().string();
}

void read_route(Node& node, RouteSpec& out) {
  // waypoints: [{x_m, y_m, z_m}, ...] in the world frame.
  node.for_each("waypoints", [&](Node& w, std::size_t) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    w.require("x_m");
    w.require("y_m");
    w.get("x_m", p.x());
    w.get("y_m", p.y());
    w.get("z_m", p.z());
    out.waypoints_m.push_back(p);
  });
  node.get("goal_tolerance_m", out.goal_tolerance_m, Range<double>{0.1, 10.0});
  if (node.has("auto")) {
    out.automatic = true;
    Node& a = node.child("auto");
    a.get("length_m", out.auto_length_m, Range<double>{5.0, 100000.0});
    a.get("spacing_m", out.auto_spacing_m, Range<double>{0.5, 20.0});
    a.get("height_m", out.auto_height_m, Range<double>{0.3, 20.0});
  }
}

}  // namespace

Scenario load_scenario(const std::string& path) {
  Scenario s;
  s.path = path;
  const std::string dir = fs::path(path).parent_path().string();
  std::string planner_config = "planner.yaml";
  core::config::load_file(path, [&](Node& root) {
    Node& sc = root.child("scenario");
    sc.require("name");
    sc.get("name", s.name);
    sc.get_enum("robot", s.robot, {{"legged", RobotKind::kLegged}, {"aerial", RobotKind::kAerial}});
    sc.get("planner_config", planner_config);
    std::int64_t seed = 1;
    sc.get("seed", seed, Range<std::int64_t>{0, {}});
    s.seed = static_cast<std::uint64_t>(seed);
    sc.get_s("time_limit_s", s.time_limit, Range<double>{1.0, 86400.0});
    sc.get_ms("step_ms", s.step, Range<double>{1.0, 20.0});
    sc.get_s("series_period_s", s.series_period, Range<double>{0.1, 60.0});
    sc.get_s("progress_period_s", s.progress_period, Range<double>{0.1, 2.0});
    sc.get_s("hil_checkpoint_period_s", s.hil_checkpoint_period, Range<double>{1.0, 60.0});

    Node& w = root.child("world");
    const bool has_gen = w.has("generate");
    const bool has_file = w.has("file");
    if (has_gen == has_file) {
      w.error("give exactly one of world.generate or world.file");
    }
    if (has_gen) {
      s.generate = true;
      sim::read_config(w.child("generate"), s.generator);
    } else if (has_file) {
      s.generate = false;
      w.get("file", s.world_file);
      s.world_file = resolve(dir, s.world_file);
    }
    if (root.has("start")) {
      Node& st = root.child("start");
      sim::StartPose sp;
      double yaw_deg = 0.0;
      st.require("x_m");
      st.require("y_m");
      st.get("x_m", sp.position_m.x());
      st.get("y_m", sp.position_m.y());
      st.get("z_m", sp.position_m.z());
      st.get("yaw_deg", yaw_deg, Range<double>{-360.0, 360.0});
      sp.yaw_rad = yaw_deg * M_PI / 180.0;
      s.start = sp;
    }

    s.explore = !root.has("route");
    if (!s.explore) {
      Node& r = root.child("route");
      read_route(r, s.route);
      if (s.route.automatic == !s.route.waypoints_m.empty()) {
        r.error("give exactly one of route.waypoints or route.auto");
      }
    }
    sim::read_config(root.child("lidar"), s.lidar);
    Node& d = root.child("depth");
    d.get("enabled", s.depth_enabled);
    d.get("host", s.depth_host);
    d.get("port", s.depth_port, Range<std::uint16_t>{1, 65535});
    app::read_config(d.child("mount"), s.depth_mount);
    sim::read_config(d.child("camera"), s.depth);
    d.get("class_images_at_s", s.class_images_at_s);
    Node& rm = root.child("robot_model");
    if (s.robot == RobotKind::kLegged) {
      sim::read_config(rm, s.legged);
    } else {
      sim::read_config(rm, s.aerial);
    }
    sim::read_config(root.child("base"), s.base);
    sim::read_config(root.child("scene"), s.scene);
  });
  s.planner_config = resolve(dir, planner_config);
  s.planner = app::load_app_config(s.planner_config);
  const auto& p = s.planner;
  std::vector<std::string> problems;
  if (!p.lidar || !p.map || !p.planner || !p.firmware || !p.control) {
    problems.push_back(s.planner_config +
                       ": stage_sim needs a profile with lidar, map, planner, firmware and control");
  }
  const bool aerial = s.robot == RobotKind::kAerial;
  if ((p.robot.type == app::RobotType::kAerial) != aerial) {
    problems.push_back(path + ": scenario.robot is " + std::string(to_string(s.robot)) + " but " +
                       s.planner_config + " robot.type is " +
                       std::string(app::to_string(p.robot.type)));
  }
  if (s.depth_enabled && !p.depth) {
    problems.push_back(path + ": depth.enabled needs a depth: section in " + s.planner_config);
  }
  if (!problems.empty()) throw core::config::ConfigError(problems);
  if (s.depth_enabled) {
    app::DepthOptions& d = *s.planner.depth;
    d.camera = s.depth.intrinsics;
    d.link.port = s.depth_port;
    traversability::TraversabilityOptions& t = s.planner.traversability;
    t.mount_x_m = s.depth_mount.x_m;
    t.mount_y_m = s.depth_mount.y_m;
    t.mount_z_m = s.depth_mount.z_m;
    t.mount_roll_deg = s.depth_mount.roll_deg;
    t.mount_pitch_deg = s.depth_mount.pitch_deg;
    t.mount_yaw_deg = s.depth_mount.yaw_deg;
  }
  return s;
}

std::vector<std::string> planner_depth_overrides(const Scenario& s) {
  std::vector<std::string> args;
  if (!s.depth_enabled || !s.planner.depth) return args;
  const auto num = [](double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return std::string(buf);
  };
  const auto set = [&args](const std::string& key, const std::string& value) {
    args.push_back("--set");
    args.push_back(key + "=" + value);
  };
  const depth::DepthIntrinsics& k = s.planner.depth->camera;
  set("depth.camera.width", std::to_string(k.width));
  set("depth.camera.height", std::to_string(k.height));
  set("depth.camera.fx", num(k.fx));
  set("depth.camera.fy", num(k.fy));
  set("depth.camera.cx", num(k.cx));
  set("depth.camera.cy", num(k.cy));
  set("depth.camera.min_range_m", num(k.min_range_m));
  set("depth.camera.max_range_m", num(k.max_range_m));
  set("depth.camera.depth_unit_m", num(k.depth_unit_m));
  set("depth.link.port", std::to_string(s.planner.depth->link.port));
  const traversability::TraversabilityOptions& t = s.planner.traversability;
  set("traversability.mount_x_m", num(t.mount_x_m));
  set("traversability.mount_y_m", num(t.mount_y_m));
  set("traversability.mount_z_m", num(t.mount_z_m));
  set("traversability.mount_roll_deg", num(t.mount_roll_deg));
  set("traversability.mount_pitch_deg", num(t.mount_pitch_deg));
  set("traversability.mount_yaw_deg", num(t.mount_yaw_deg));
  return args;
}

}  // namespace stage::sim_tool
