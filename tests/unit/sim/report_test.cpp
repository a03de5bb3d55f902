// Run report: report.json round trip with every required key typed right
// (also the mission states), atomic writes and clear errors;
// map_topdown.png and explored_volume.png written, readable, sized as laid
// out, with the drawn items (also the explore mission's local plan, the
// re-planned route, removed G_G edges and home) at their projected pixels;
// a legend that grows with the picture; the mission states as bands; empty
// inputs still give valid pictures.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "stage/sim/report.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim {
namespace {

std::string temp_path(const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::path(STAGE_BINARY_DIR) / "tests" / "sim_report_tmp";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

RunReport sample_report() {
  RunReport r;
  r.scenario = "corridor_door";
  r.mode = "lockstep";
  r.outcome = "complete";
  r.mission_state = "completed";
  r.seed = 18446744073709551615ULL;  // largest uint64 survives
  r.sim_time_s = 612.5;
  r.coverage = 0.8125;
  r.explored_volume_m3 = 1234.625;
  r.reachable_volume_m3 = 1400.0;
  r.distance_m = 321.75;
  r.planner_cpu_s = 45.5;
  r.planner_latency_ms = {12.5, 48.25, 90.0};
  r.collisions.push_back({101.5, 1.0, 2.0, 0.0, "body"});
  r.collisions.push_back({230.0, -4.5, 7.25, 0.5, "step"});
  r.events.push_back({300.0, "close_door", "close", "region door, out of sight", 2.5});
  r.events.push_back({400.0, "rockfall", "add", "box at (3, 4, 0)", std::nullopt});
  for (int i = 0; i <= 5; ++i) {
    r.series.push_back({static_cast<double>(i), 10.0 * i, 0.1 * i, 2.0 * i});
  }
  r.mission_states = {{0.0, "exploring"}, {120.5, "repositioning"}, {600.0, "complete"}};
  MapAccuracy a;
  a.map_voxel_m = 0.2;
  a.truth_voxel_m = 0.1;
  a.free_voxels = 1000;
  a.false_free_voxels = 5;
  a.unreachable_free_voxels = 2;
  a.outside_bounds_free_voxels = 1;
  a.occupied_voxels = 300;
  a.false_occupied_voxels = 30;
  a.surface_voxels = 400;
  a.surface_occupied_voxels = 350;
  a.surface_free_voxels = 4;
  a.surface_partial_voxels = 6;
  a.surface_unknown_voxels = 40;
  r.map_accuracy = a;
  r.extra = {{"counters", {{"lidar_packets", 1000}, {"dropped", 0}}},
             {"config_file", "corridor_door.yaml"}};
  return r;
}

std::size_t count_colour(const cv::Mat& img, colors::Bgr c) {
  std::size_t n = 0;
  for (int v = 0; v < img.rows; ++v) {
    for (int u = 0; u < img.cols; ++u) {
      const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
      if (p[0] == c.b && p[1] == c.g && p[2] == c.r) ++n;
    }
  }
  return n;
}

bool has_colour(const cv::Mat& img, int u, int v, colors::Bgr c) {
  const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
  return p[0] == c.b && p[1] == c.g && p[2] == c.r;
}

// The colour of the pixel of map point (x, y) in layout l, moved by (du, dv) px.
bool has_colour_at(const cv::Mat& img, const TopDownLayout& l, double x, double y, colors::Bgr c, int du = 0,
                   int dv = 0) {
  const auto [u, v] = l.to_pixel(x, y);
  return has_colour(img, u + du, v + dv, c);
}

TEST(SimReport, JsonHasEveryRequiredKeyWithTheRightType) {
  const std::string path = temp_path("report.json");
  write_report_json(sample_report(), path);
  std::ifstream in(path);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_TRUE(j.at("scenario").is_string());
  EXPECT_TRUE(j.at("mode").is_string());
  EXPECT_TRUE(j.at("seed").is_number_unsigned());
  EXPECT_TRUE(j.at("sim_time_s").is_number());
  EXPECT_TRUE(j.at("mission_state").is_string());
  EXPECT_EQ(j.at("outcome"), "complete");
  ASSERT_TRUE(j.at("coverage").is_number());
  EXPECT_GE(j.at("coverage").get<double>(), 0.0);
  EXPECT_LE(j.at("coverage").get<double>(), 1.0);
  EXPECT_TRUE(j.at("explored_volume_m3").is_number());
  EXPECT_TRUE(j.at("reachable_volume_m3").is_number());
  EXPECT_TRUE(j.at("distance_m").is_number());
  ASSERT_TRUE(j.at("collisions").is_array());
  ASSERT_EQ(j.at("collisions").size(), 2U);
  EXPECT_EQ(j.at("collision_count").get<int>(), 2);
  EXPECT_EQ(j.at("collisions")[1].at("kind").get<std::string>(), "step");
  EXPECT_DOUBLE_EQ(j.at("collisions")[1].at("y").get<double>(), 7.25);
  ASSERT_TRUE(j.at("planner_latency_ms").is_object());
  for (const char* k : {"p50", "p99", "max"})
    EXPECT_TRUE(j.at("planner_latency_ms").at(k).is_number()) << k;
  EXPECT_TRUE(j.at("planner_cpu_s").is_number());
  ASSERT_TRUE(j.at("events").is_array());
  EXPECT_DOUBLE_EQ(j.at("events")[0].at("reaction_s").get<double>(), 2.5);
  EXPECT_TRUE(j.at("events")[1].at("reaction_s").is_null());
  ASSERT_TRUE(j.at("series").is_array());
  ASSERT_EQ(j.at("series").size(), 6U);
  for (const char* k : {"t_s", "explored_volume_m3", "coverage", "distance_m"}) {
    EXPECT_TRUE(j.at("series")[3].at(k).is_number()) << k;
  }
  ASSERT_TRUE(j.at("mission_states").is_array());
  ASSERT_EQ(j.at("mission_states").size(), 3U);
  EXPECT_DOUBLE_EQ(j.at("mission_states")[1].at("t_s").get<double>(), 120.5);
  EXPECT_EQ(j.at("mission_states")[1].at("state").get<std::string>(), "repositioning");
  ASSERT_TRUE(j.at("map_accuracy").is_object());
  EXPECT_DOUBLE_EQ(j.at("map_accuracy").at("false_free_share").get<double>(), 0.005);
  EXPECT_DOUBLE_EQ(j.at("map_accuracy").at("surface_free_share").get<double>(), 0.01);
  EXPECT_EQ(j.at("map_accuracy").at("surface_voxels").get<int>(), 400);
  // extra is merged at the top level.
  EXPECT_EQ(j.at("counters").at("lidar_packets").get<int>(), 1000);
  EXPECT_EQ(j.at("config_file").get<std::string>(), "corridor_door.yaml");
}

TEST(SimReport, JsonRoundTripKeepsEveryField) {
  const RunReport r = sample_report();
  const std::string path = temp_path("round_trip.json");
  write_report_json(r, path);
  const RunReport b = read_report_json(path);
  EXPECT_EQ(b.scenario, r.scenario);
  EXPECT_EQ(b.mode, r.mode);
  EXPECT_EQ(b.mission_state, r.mission_state);
  EXPECT_EQ(b.outcome, r.outcome);
  EXPECT_EQ(b.seed, r.seed);
  EXPECT_DOUBLE_EQ(b.sim_time_s, r.sim_time_s);
  EXPECT_DOUBLE_EQ(b.coverage, r.coverage);
  EXPECT_DOUBLE_EQ(b.explored_volume_m3, r.explored_volume_m3);
  EXPECT_DOUBLE_EQ(b.reachable_volume_m3, r.reachable_volume_m3);
  EXPECT_DOUBLE_EQ(b.distance_m, r.distance_m);
  EXPECT_DOUBLE_EQ(b.planner_cpu_s, r.planner_cpu_s);
  EXPECT_DOUBLE_EQ(b.planner_latency_ms.p50, 12.5);
  EXPECT_DOUBLE_EQ(b.planner_latency_ms.p99, 48.25);
  EXPECT_DOUBLE_EQ(b.planner_latency_ms.max, 90.0);
  ASSERT_EQ(b.collisions.size(), 2U);
  EXPECT_DOUBLE_EQ(b.collisions[1].t_s, 230.0);
  EXPECT_DOUBLE_EQ(b.collisions[1].x, -4.5);
  EXPECT_DOUBLE_EQ(b.collisions[1].z, 0.5);
  EXPECT_EQ(b.collisions[0].kind, "body");
  ASSERT_EQ(b.events.size(), 2U);
  EXPECT_EQ(b.events[0].name, "close_door");
  EXPECT_EQ(b.events[0].action, "close");
  EXPECT_EQ(b.events[0].detail, "region door, out of sight");
  ASSERT_TRUE(b.events[0].reaction_s.has_value());
  EXPECT_DOUBLE_EQ(*b.events[0].reaction_s, 2.5);
  EXPECT_FALSE(b.events[1].reaction_s.has_value());
  ASSERT_EQ(b.series.size(), r.series.size());
  EXPECT_DOUBLE_EQ(b.series[4].explored_volume_m3, 40.0);
  EXPECT_DOUBLE_EQ(b.series[4].coverage, 0.4);
  EXPECT_DOUBLE_EQ(b.series[4].distance_m, 8.0);
  ASSERT_EQ(b.mission_states.size(), 3U);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(b.mission_states[i].t_s, r.mission_states[i].t_s) << i;
    EXPECT_EQ(b.mission_states[i].state, r.mission_states[i].state) << i;
  }
  EXPECT_EQ(b.extra, r.extra);
  ASSERT_TRUE(b.map_accuracy.has_value());
  EXPECT_DOUBLE_EQ(b.map_accuracy->truth_voxel_m, 0.1);
  EXPECT_EQ(b.map_accuracy->false_free_voxels, 5U);
  EXPECT_EQ(b.map_accuracy->false_occupied_voxels, 30U);
  EXPECT_EQ(b.map_accuracy->surface_unknown_voxels, 40U);
  // A report without a map has no map_accuracy key, and reads back so.
  RunReport no_map = r;
  no_map.map_accuracy.reset();
  EXPECT_FALSE(to_json(no_map).contains("map_accuracy"));
  EXPECT_FALSE(from_json(to_json(no_map)).map_accuracy.has_value());
  // A report written before the mission states were recorded reads back
  // without them; the key is standard, so extra cannot repeat it.
  nlohmann::json old = to_json(r);
  old.erase("mission_states");
  const RunReport b_old = from_json(old);
  EXPECT_TRUE(b_old.mission_states.empty());
  EXPECT_FALSE(b_old.extra.contains("mission_states"));
  RunReport repeat = r;
  repeat.extra["mission_states"] = nlohmann::json::array();
  EXPECT_THROW(to_json(repeat), std::invalid_argument);
  old = to_json(r);
  old["mission_states"][0]["state"] = 3;
  EXPECT_THROW(from_json(old), std::runtime_error);
}

TEST(SimReport, NonFiniteNumbersAreWrittenAsNullAndReadAsNaN) {
  RunReport r = sample_report();
  r.coverage = std::numeric_limits<double>::quiet_NaN();
  r.planner_latency_ms.max = std::numeric_limits<double>::infinity();
  const nlohmann::json j = to_json(r);
  EXPECT_TRUE(j.at("coverage").is_null());
  EXPECT_TRUE(j.at("planner_latency_ms").at("max").is_null());
  const RunReport b = from_json(j);
  EXPECT_TRUE(std::isnan(b.coverage));
  EXPECT_TRUE(std::isnan(b.planner_latency_ms.max));
}

TEST(SimReport, WriteReplacesTheFileAtomicallyAndLeavesNoTemporary) {
  // Its own directory: other tests of this binary may write at the same time under ctest -j.
  const std::filesystem::path dir = std::filesystem::path(temp_path("atomic"));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "atomic.json").string();
  RunReport r = sample_report();
  write_report_json(r, path);
  r.sim_time_s = 999.0;
  write_report_json(r, path);
  EXPECT_DOUBLE_EQ(read_report_json(path).sim_time_s, 999.0);
  for (const auto& e :
       std::filesystem::directory_iterator(std::filesystem::path(path).parent_path())) {
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
  }
}

TEST(SimReport, ExtraKeyRepeatingAStandardKeyIsRefused) {
  RunReport r = sample_report();
  r.extra["coverage"] = 0.5;
  EXPECT_THROW(to_json(r), std::invalid_argument);
  r.extra = nlohmann::json::array({1, 2});
  EXPECT_THROW(to_json(r), std::invalid_argument);
  r.extra = nullptr;
  EXPECT_NO_THROW(to_json(r));
}

TEST(SimReport, UnwritablePathThrowsNamingThePath) {
  const std::string path = temp_path("no_such_dir") + "/sub/report.json";
  try {
    write_report_json(sample_report(), path);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_THROW(write_explored_volume_png({}, temp_path("no_such_dir") + "/sub/v.png", 1.0),
               std::runtime_error);
  EXPECT_THROW(write_map_topdown_png(TopDownInputs{}, temp_path("no_such_dir") + "/sub/m.png"),
               std::runtime_error);
}

TEST(SimReport, ReadingABadFileNamesThePathAndTheKey) {
  const std::string missing = temp_path("missing.json");
  std::filesystem::remove(missing);
  EXPECT_THROW(read_report_json(missing), std::runtime_error);

  const std::string garbage = temp_path("garbage.json");
  std::ofstream(garbage) << "{ not json";
  EXPECT_THROW(read_report_json(garbage), std::runtime_error);

  nlohmann::json j = to_json(sample_report());
  j.erase("planner_cpu_s");
  const std::string no_key = temp_path("no_key.json");
  std::ofstream(no_key) << j.dump();
  try {
    read_report_json(no_key);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(no_key), std::string::npos) << msg;
    EXPECT_NE(msg.find("planner_cpu_s"), std::string::npos) << msg;
  }
  j = to_json(sample_report());
  j["series"][0]["coverage"] = "high";
  EXPECT_THROW(from_json(j), std::runtime_error);
  j = to_json(sample_report());
  j["seed"] = -3;
  EXPECT_THROW(from_json(j), std::runtime_error);
}

TEST(SimReport, CollisionRecordsAndLatencySummariesConvertWithUnits) {
  CollisionRecord rec;
  rec.time = core::time_from_ns(12'500'000'000);
  rec.position_m = Eigen::Vector3d(1.5, -2.0, 0.25);
  rec.kind = CollisionKind::kStep;
  const CollisionEntry e = to_collision_entry(rec);
  EXPECT_DOUBLE_EQ(e.t_s, 12.5);
  EXPECT_DOUBLE_EQ(e.x, 1.5);
  EXPECT_DOUBLE_EQ(e.y, -2.0);
  EXPECT_DOUBLE_EQ(e.z, 0.25);
  EXPECT_EQ(e.kind, "step");
  rec.kind = CollisionKind::kDrop;
  EXPECT_EQ(to_collision_entry(rec).kind, "drop");

  core::LatencyHistogram h;
  for (int i = 1; i <= 100; ++i) h.record(core::from_ms(static_cast<double>(i)));
  const RunReport::Latency l = to_latency_ms(h.summary());
  EXPECT_NEAR(l.p50, 50.0, 1.0);
  EXPECT_NEAR(l.p99, 99.0, 1.0);
  EXPECT_NEAR(l.max, 100.0, 0.5);
}

// A 12 x 6 m room at 0.2 m: walls 0.2 m thick, floor at z = 0.
World small_room() {
  World w(0.2);
  w.set_box(Box{Eigen::Vector3d(-0.2, -0.2, -0.2), Eigen::Vector3d(12.2, 6.2, 2.5)}, true);
  w.set_box(Box{Eigen::Vector3d(0.0, 0.0, 0.05), Eigen::Vector3d(12.0, 6.0, 2.4)}, false);
  w.meta().has_bounds = true;
  w.meta().bounds = Box{Eigen::Vector3d(-0.3, -0.3, -0.3), Eigen::Vector3d(12.3, 6.3, 2.6)};
  return w;
}

// The floor area x, y in [1, 3] explored free at z = 1 (0.2 m voxels).
void add_explored_floor(octomap::OcTree& explored) {
  for (double x = 1.1; x < 3.0; x += 0.2) {
    for (double y = 1.1; y < 3.0; y += 0.2) {
      explored.updateNode(octomap::point3d(static_cast<float>(x), static_cast<float>(y), 1.0F),
                          false);
    }
  }
}

TEST(SimReport, TopDownPictureHasTheLayoutSizeAndTheTrajectoryAtItsPixels) {
  const World w = small_room();
  octomap::OcTree explored(0.2);
  // The explored map saw the floor area and one wall voxel column as occupied.
  add_explored_floor(explored);
  explored.updateNode(octomap::point3d(12.1F, 3.1F, 1.0F), true);

  TopDownInputs in;
  in.truth = &w;
  in.explored = &explored;
  in.trajectory = {Eigen::Vector3d(1, 5, 0), Eigen::Vector3d(6, 5, 0), Eigen::Vector3d(10, 5, 0)};
  in.route_waypoints = {Eigen::Vector3d(10, 1, 0)};
  in.frontiers = {Eigen::Vector3d(11, 0.5, 1.0)};
  in.graph_edges = {{Eigen::Vector3d(4, 1, 0), Eigen::Vector3d(8, 1, 0)}};
  in.removed_edges = {{Eigen::Vector3d(4, 3, 0), Eigen::Vector3d(8, 3, 0)}};
  in.collisions = {Eigen::Vector3d(6, 4, 0)};
  in.px_per_m = 20.0;
  const TopDownLayout l = topdown_layout(in);
  EXPECT_DOUBLE_EQ(l.px_per_m, 20.0);
  EXPECT_DOUBLE_EQ(l.z_min_m, 0.25);
  EXPECT_DOUBLE_EQ(l.z_max_m, 1.25);

  const std::string path = temp_path("map_topdown.png");
  write_map_topdown_png(in, path);
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, l.width_px);
  EXPECT_EQ(img.rows, l.height_px);

  // Trajectory: on the polyline (3, 5) and (8, 5).
  for (const double x : {3.0, 8.0}) {
    const auto [u, v] = l.to_pixel(x, 5.0);
    EXPECT_TRUE(has_colour(img, u, v, colors::kTrajectory)) << "x " << x;
  }
  // Ground-truth wall (x = 12.1, y = 1) in dark grey; the explored wall voxel
  // darker blue; explored free floor light blue; the room's unseen interior
  // stays background.
  {
    const auto [u, v] = l.to_pixel(12.1, 1.0);
    EXPECT_TRUE(has_colour(img, u, v, colors::kTruthWall));
  }
  {
    const auto [u, v] = l.to_pixel(12.1, 3.1);
    EXPECT_TRUE(has_colour(img, u, v, colors::kExploredOccupied));
  }
  {
    const auto [u, v] = l.to_pixel(2.0, 2.0);
    EXPECT_TRUE(has_colour(img, u, v, colors::kExploredFree));
  }
  {
    const auto [u, v] = l.to_pixel(5.0, 1.9);
    EXPECT_TRUE(has_colour(img, u, v, colors::kBackground));
  }
  {
    const auto [u, v] = l.to_pixel(6.0, 1.0);
    EXPECT_TRUE(has_colour(img, u, v, colors::kGraphEdge));
  }
  {
    const auto [u, v] = l.to_pixel(6.0, 3.0);
    EXPECT_TRUE(has_colour(img, u, v, colors::kRemovedEdge));
  }
  {
    const auto [u, v] = l.to_pixel(6.0, 4.0);
    EXPECT_TRUE(has_colour(img, u, v, colors::kCollision));
  }
  {
    const auto [u, v] = l.to_pixel(11.0, 0.5);
    EXPECT_TRUE(has_colour(img, u, v, colors::kFrontier));
  }
  {
    // Circle of radius 5 px around the waypoint.
    const auto [u, v] = l.to_pixel(10.0, 1.0);
    EXPECT_TRUE(has_colour(img, u + 5, v, colors::kWaypoint));
  }
}

// map_topdown.png of `in`, written under `name` and read back (empty when unreadable).
cv::Mat topdown_png(const TopDownInputs& in, const std::string& name) {
  const std::string path = temp_path(name);
  write_map_topdown_png(in, path);
  return cv::imread(path, cv::IMREAD_COLOR);
}

// Pixel distance from (u, v) to the segment a-b.
double pixel_distance(int u, int v, std::pair<int, int> a, std::pair<int, int> b) {
  const double ax = a.first, ay = a.second, bx = b.first, by = b.second;
  const double dx = bx - ax, dy = by - ay;
  const double len2 = dx * dx + dy * dy;
  const double t = len2 > 0.0 ? std::clamp(((u - ax) * dx + (v - ay) * dy) / len2, 0.0, 1.0) : 0.0;
  return std::hypot(u - (ax + t * dx), v - (ay + t * dy));
}

TEST(SimReport, TopDownPictureDrawsTheLocalPlanOverTheMapAndUnderTheTrajectory) {
  const World w = small_room();
  octomap::OcTree explored(0.2);
  add_explored_floor(explored);
  TopDownInputs base;
  base.truth = &w;
  base.explored = &explored;
  base.trajectory = {Eigen::Vector3d(1, 5, 0), Eigen::Vector3d(10, 5, 0)};
  base.px_per_m = 20.0;

  // A sub-graph: robot node A, a path A-B-C-D to the chosen frontier node D
  // (crossing the trajectory at (9, 5)), a side edge A-E over the explored
  // floor and a second frontier node F off the path.
  const Eigen::Vector3d a(2, 2, 0), b(6, 2, 0), c(9, 2, 0), d(9, 5.5, 0), e(2, 4, 0), f(4, 4, 0);
  TopDownInputs in = base;
  in.subgraph_nodes = {a, b, c, d, e, f};
  in.subgraph_edges = {{a, b}, {b, c}, {c, d}, {a, e}, {e, f}};
  in.frontier_nodes = {d, f};
  in.chosen_path = {a, b, c, d};

  const TopDownLayout lb = topdown_layout(base);
  const TopDownLayout l = topdown_layout(in);
  // The local plan lies inside the room: the map area is the same.
  const auto map_area = [](const TopDownLayout& t) {
    return std::tie(t.min_x_m, t.max_x_m, t.min_y_m, t.max_y_m, t.px_per_m, t.map_width_px,
                    t.map_height_px);
  };
  EXPECT_EQ(map_area(l), map_area(lb));
  // Empty local plan fields: the legend keeps its 12 rows (40 + 12 * 22 px
  // plus the margins); four more rows with them.
  EXPECT_EQ(lb.height_px, 40 + 12 * 22 + 2 * 30);
  EXPECT_EQ(l.height_px, lb.height_px + 4 * 22);

  const cv::Mat img = topdown_png(in, "map_local_plan.png");
  ASSERT_EQ(img.size(), cv::Size(l.width_px, l.height_px));
  const auto at = [&](double x, double y, colors::Bgr colour, int du = 0, int dv = 0) {
    return has_colour_at(img, l, x, y, colour, du, dv);
  };
  // The side edge over the explored floor; its far node a dot on top.
  EXPECT_TRUE(at(2.0, 2.5, colors::kSubGraphEdge));
  EXPECT_TRUE(at(2.0, 4.0, colors::kSubGraphNode));
  // The chosen path, thick (over the edges B-C and C-D).
  for (const int du : {-1, 0, 1}) {
    EXPECT_TRUE(at(9.0, 3.5, colors::kChosenPath, du)) << "du " << du;
    EXPECT_TRUE(at(7.5, 2.0, colors::kChosenPath, 0, du)) << "dv " << du;
  }
  // The trajectory over the path where they cross.
  EXPECT_TRUE(at(9.0, 5.0, colors::kTrajectory));
  // Frontier nodes: green discs with a black ring; the path over the one it
  // ends at.
  EXPECT_TRUE(at(f.x(), f.y(), colors::kFrontierNode));
  EXPECT_TRUE(at(f.x(), f.y(), colors::kFrontierNode, 2));
  EXPECT_TRUE(at(f.x(), f.y(), colors::Bgr{0, 0, 0}, 3));  // the ring
  EXPECT_TRUE(at(d.x(), d.y(), colors::kChosenPath));
  EXPECT_TRUE(at(d.x(), d.y(), colors::Bgr{0, 0, 0}, 0, -3));  // the ring beyond the path's end
  // Each layer has its legend swatch.
  const int legend_x0 = l.map_x0_px + l.map_width_px;
  const cv::Mat legend = img(cv::Rect(legend_x0, 0, img.cols - legend_x0, img.rows));
  for (const colors::Bgr colour : {colors::kSubGraphEdge, colors::kSubGraphNode,
                                   colors::kFrontierNode, colors::kChosenPath}) {
    EXPECT_GT(count_colour(legend, colour), 0U);
  }

  // Without the local plan: none of its colours anywhere, and the map area
  // is the same pixel for pixel away from the local plan's geometry.
  const cv::Mat img_b = topdown_png(base, "map_no_local_plan.png");
  ASSERT_EQ(img_b.size(), cv::Size(lb.width_px, lb.height_px));
  for (const colors::Bgr colour : {colors::kSubGraphEdge, colors::kSubGraphNode,
                                   colors::kFrontierNode, colors::kChosenPath}) {
    EXPECT_EQ(count_colour(img_b, colour), 0U);
  }
  std::vector<std::pair<std::pair<int, int>, std::pair<int, int>>> segments;
  for (const auto& [p, q] : in.subgraph_edges) {
    segments.emplace_back(l.to_pixel(p.x(), p.y()), l.to_pixel(q.x(), q.y()));
  }
  std::size_t compared = 0;
  std::size_t differing = 0;
  for (int v = l.map_y0_px; v < l.map_y0_px + l.map_height_px; ++v) {
    for (int u = l.map_x0_px; u < l.map_x0_px + l.map_width_px; ++u) {
      bool near = false;
      for (const auto& [p, q] : segments) near = near || pixel_distance(u, v, p, q) <= 8.0;
      if (near) continue;
      ++compared;
      if (img.at<cv::Vec3b>(v, u) != img_b.at<cv::Vec3b>(v, u)) ++differing;
    }
  }
  EXPECT_GT(compared, static_cast<std::size_t>(l.map_width_px * l.map_height_px) / 2);
  EXPECT_EQ(differing, 0U);
}

TEST(SimReport, TopDownPictureDrawsTheRemovedEdgesTheReplannedRouteAndHome) {
  const World w = small_room();
  TopDownInputs base;
  base.truth = &w;
  base.trajectory = {Eigen::Vector3d(1, 5, 0), Eigen::Vector3d(10, 5, 0)};
  base.px_per_m = 20.0;
  TopDownInputs in = base;
  in.removed_edges = {{Eigen::Vector3d(3, 1.5, 0), Eigen::Vector3d(8, 1.5, 0)}};
  // Back from the trajectory's end, along it, then away from it.
  in.replanned_route = {Eigen::Vector3d(10, 5, 0), Eigen::Vector3d(6, 5, 0),
                        Eigen::Vector3d(6, 3, 0), Eigen::Vector3d(3, 3, 0)};
  in.home = Eigen::Vector3d(1, 5, 0);

  const TopDownLayout lb = topdown_layout(base);
  const TopDownLayout l = topdown_layout(in);
  EXPECT_DOUBLE_EQ(l.ui_scale, 1.0);
  EXPECT_EQ(l.px_per_m, lb.px_per_m);
  // Two legend rows more (route, home); the removed edges' row is always there.
  EXPECT_EQ(l.height_px, lb.height_px + 2 * 22);

  const cv::Mat img = topdown_png(in, "map_global_layer.png");
  ASSERT_EQ(img.size(), cv::Size(l.width_px, l.height_px));
  const auto at = [&](double x, double y, colors::Bgr colour, int du = 0, int dv = 0) {
    return has_colour_at(img, l, x, y, colour, du, dv);
  };
  // Removed G_G edge: 3 px thick.
  for (const int dv : {-1, 0, 1}) EXPECT_TRUE(at(5.5, 1.5, colors::kRemovedEdge, 0, dv)) << dv;
  // The route: a 7 px band; where it retraces the trajectory, the trajectory
  // stays on top with the band either side of it.
  for (const int d : {-3, 0, 3}) {
    EXPECT_TRUE(at(6.0, 4.0, colors::kReplannedRoute, d)) << d;
    EXPECT_TRUE(at(4.5, 3.0, colors::kReplannedRoute, 0, d)) << d;
  }
  EXPECT_TRUE(at(8.0, 5.0, colors::kTrajectory));
  EXPECT_TRUE(at(8.0, 5.0, colors::kReplannedRoute, 0, -3));
  EXPECT_TRUE(at(8.0, 5.0, colors::kReplannedRoute, 0, 3));
  // Home: a gold triangle over the trajectory's start, outlined in black.
  EXPECT_TRUE(at(1.0, 5.0, colors::kHome));
  EXPECT_TRUE(at(1.0, 5.0, colors::kHome, 0, 6));
  EXPECT_TRUE(at(1.0, 5.0, colors::Bgr{0, 0, 0}, 0, 8));
  // Each has its legend swatch.
  const int legend_x0 = l.map_x0_px + l.map_width_px;
  const cv::Mat legend = img(cv::Rect(legend_x0, 0, img.cols - legend_x0, img.rows));
  for (const colors::Bgr colour : {colors::kRemovedEdge, colors::kReplannedRoute, colors::kHome}) {
    EXPECT_GT(count_colour(legend, colour), 0U);
  }
  // Without them: the route and home colours nowhere.
  const cv::Mat img_b = topdown_png(base, "map_no_global_layer.png");
  EXPECT_EQ(count_colour(img_b, colors::kReplannedRoute), 0U);
  EXPECT_EQ(count_colour(img_b, colors::kHome), 0U);
}

// Row ranges [first, last] of the text lines in `img`'s columns [u0, u1):
// runs of rows holding a dark (text) pixel.
std::vector<std::pair<int, int>> text_lines(const cv::Mat& img, int u0, int u1) {
  std::vector<std::pair<int, int>> lines;
  bool in_line = false;
  for (int v = 0; v < img.rows; ++v) {
    bool dark = false;
    for (int u = u0; u < u1 && !dark; ++u) {
      const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
      dark = p[0] < 100 && p[1] < 100 && p[2] < 100;
    }
    if (dark && !in_line) lines.emplace_back(v, v);
    if (dark) lines.back().second = v;
    in_line = dark;
  }
  return lines;
}

TEST(SimReport, LegendAndScaleBarGrowWithThePictureSoThatTheTextStaysReadable) {
  // Up to kUiReferencePx of map: the base sizes.
  TopDownInputs small;
  small.trajectory = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(20, 10, 0)};
  const TopDownLayout ls = topdown_layout(small);
  EXPECT_DOUBLE_EQ(ls.ui_scale, 1.0);
  EXPECT_DOUBLE_EQ(ls.font_scale(), kBaseFontScale);
  EXPECT_DOUBLE_EQ(ls.line_scale(), 1.0);

  // A 400 x 300 m site asked at 10 px/m: clamped to kMaxImageSidePx, the
  // legend grown with it. A trajectory along y = 0, then up x = 400.
  TopDownInputs big;
  big.trajectory = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(400, 0, 0),
                    Eigen::Vector3d(400, 300, 0)};
  big.px_per_m = 10.0;
  const TopDownLayout l = topdown_layout(big);
  EXPECT_LE(l.width_px, kMaxImageSidePx);
  EXPECT_LE(l.height_px, kMaxImageSidePx);
  EXPECT_GT(l.ui_scale, 6.0);  // the picture at scale 1 is kMaxImageSidePx wide
  EXPECT_DOUBLE_EQ(l.font_scale(), kBaseFontScale * l.ui_scale);
  EXPECT_DOUBLE_EQ(l.line_scale(), 0.5 * l.ui_scale);
  // The legend's column and the bottom (scale bar) grow like the text, the
  // margins like the lines.
  EXPECT_EQ(l.map_x0_px, static_cast<int>(std::lround(30 * l.line_scale())));
  EXPECT_GE(l.width_px - (l.map_x0_px + l.map_width_px), static_cast<int>(230 * l.ui_scale));
  EXPECT_GE(l.height_px - (l.map_y0_px + l.map_height_px), static_cast<int>(50 * l.ui_scale));

  const cv::Mat img = topdown_png(big, "map_large_legend.png");
  ASSERT_EQ(img.size(), cv::Size(l.width_px, l.height_px));
  // The legend's label column: the title, 9 rows and 3 lines of text, each
  // at least 1.5 % of the picture's height.
  const int legend_x0 = l.map_x0_px + l.map_width_px + l.map_x0_px;
  const int labels_u0 = legend_x0 + static_cast<int>(std::lround(34 * l.ui_scale));
  const auto lines = text_lines(img, labels_u0, img.cols);
  ASSERT_EQ(lines.size(), 13U);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const int h = lines[i].second - lines[i].first + 1;
    EXPECT_GE(h, 0.015 * img.rows) << "line " << i << ": " << h << " px of " << img.rows;
  }
  EXPECT_LT(lines.back().second, l.height_px - l.map_y0_px);
  // The same legend at scale 1 (the small picture): about 10 px text.
  const cv::Mat img_s = topdown_png(small, "map_small_legend.png");
  const auto lines_s =
      text_lines(img_s, ls.map_x0_px + ls.map_width_px + ls.map_x0_px + 34, img_s.cols);
  ASSERT_EQ(lines_s.size(), 13U);
  EXPECT_LT(lines_s[1].second - lines_s[1].first + 1, 16);
  // The scale bar under the map, then its label, as tall as the legend's
  // text: the columns after the bar's first gap.
  const int map_bottom = l.map_y0_px + l.map_height_px;
  const cv::Mat strip =
      img(cv::Rect(0, map_bottom + 2, l.map_x0_px + l.map_width_px, l.height_px - map_bottom - 2));
  const auto dark_column = [&](int u) { return !text_lines(strip, u, u + 1).empty(); };
  int label_u0 = -1;
  bool bar_seen = false;
  bool gap_seen = false;
  for (int u = 0; u < strip.cols && label_u0 < 0; ++u) {
    const bool dark = dark_column(u);
    if (dark && gap_seen) label_u0 = u;
    bar_seen = bar_seen || dark;
    gap_seen = gap_seen || (bar_seen && !dark);
  }
  ASSERT_GE(label_u0, 0);
  const auto label = text_lines(strip, label_u0, strip.cols);
  ASSERT_EQ(label.size(), 1U);
  EXPECT_GE(label.front().second - label.front().first + 1, 0.015 * img.rows);
  // Lines grow too: the trajectory is line_scale x 2 px wide.
  const auto [u, v] = l.to_pixel(200.0, 0.0);
  for (const int dv : {-2, 0, 2}) {
    EXPECT_TRUE(has_colour(img, u, v + dv, colors::kTrajectory)) << dv;
  }

  // Every optional legend row at once: the legend still fits.
  TopDownInputs all = big;
  all.subgraph_nodes = {Eigen::Vector3d(10, 10, 0)};
  all.subgraph_edges = {{Eigen::Vector3d(10, 10, 0), Eigen::Vector3d(12, 10, 0)}};
  all.frontier_nodes = {Eigen::Vector3d(12, 10, 0)};
  all.chosen_path = {Eigen::Vector3d(10, 10, 0), Eigen::Vector3d(12, 10, 0)};
  all.replanned_route = {Eigen::Vector3d(20, 0, 0), Eigen::Vector3d(10, 0, 0)};
  all.home = Eigen::Vector3d(0, 0, 0);
  all.terrain = TerrainLayer{};
  const TopDownLayout la = topdown_layout(all);
  EXPECT_LE(la.width_px, kMaxImageSidePx);
  EXPECT_LE(la.height_px, kMaxImageSidePx);
  const cv::Mat img_a = topdown_png(all, "map_large_legend_all.png");
  const int labels_a = la.map_x0_px + la.map_width_px + la.map_x0_px +
                       static_cast<int>(std::lround(34 * la.ui_scale));
  EXPECT_EQ(text_lines(img_a, labels_a, img_a.cols).size(), 13U + 10U);
}

TEST(SimReport, DefaultSliceFollowsTheTrajectoryUpARamp) {
  // Two levels: a floor at z = 0 for x < 6 and a floor at z = 3 for x >= 6
  // (top faces), each with a 2 m high wall along y = 4. The robot walks on
  // both. A fixed slice over the whole trajectory (0.25 .. 4.25 m) would
  // draw the upper floor as wall; the default slice must not.
  World w(0.2);
  w.set_box(Box{Eigen::Vector3d(0.0, 0.0, -0.2), Eigen::Vector3d(5.99, 4.0, -0.01)}, true);
  w.set_box(Box{Eigen::Vector3d(6.0, 0.0, 2.8), Eigen::Vector3d(12.0, 4.0, 2.99)}, true);
  w.set_box(Box{Eigen::Vector3d(0.0, 4.0, 0.0), Eigen::Vector3d(5.99, 4.2, 2.0)}, true);
  w.set_box(Box{Eigen::Vector3d(6.0, 4.0, 3.0), Eigen::Vector3d(12.0, 4.2, 5.0)}, true);
  TopDownInputs in;
  in.truth = &w;
  for (double x = 0.5; x < 12.0; x += 0.5) in.trajectory.emplace_back(x, 1.0, x < 6.0 ? 0.0 : 3.0);
  const TopDownLayout l = topdown_layout(in);
  EXPECT_TRUE(l.follows_trajectory);
  const std::string path = temp_path("map_ramp.png");
  write_map_topdown_png(in, path);
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  for (const double x : {2.0, 9.0}) {
    const auto [uw, vw] = l.to_pixel(x, 4.1);
    EXPECT_TRUE(has_colour(img, uw, vw, colors::kTruthWall)) << "wall at x " << x;
    const auto [uf, vf] = l.to_pixel(x, 2.5);
    EXPECT_TRUE(has_colour(img, uf, vf, colors::kBackground)) << "floor at x " << x;
  }
  // A fixed slice given by the caller is used as is: the upper floor shows.
  in.z_range_m = std::make_pair(0.25, 4.25);
  const TopDownLayout fixed = topdown_layout(in);
  EXPECT_FALSE(fixed.follows_trajectory);
  write_map_topdown_png(in, path);
  const cv::Mat img2 = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img2.empty());
  const auto [uf, vf] = fixed.to_pixel(9.0, 2.5);
  EXPECT_TRUE(has_colour(img2, uf, vf, colors::kTruthWall));
}

TEST(SimReport, TopDownPictureIsClampedToTheMaximumSide) {
  TopDownInputs in;
  in.trajectory = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1000, 200, 0)};
  in.px_per_m = 10.0;
  const TopDownLayout l = topdown_layout(in);
  EXPECT_LT(l.px_per_m, 10.0);
  EXPECT_LE(l.width_px, kMaxImageSidePx);
  EXPECT_LE(l.height_px, kMaxImageSidePx);
  const std::string path = temp_path("map_large.png");
  write_map_topdown_png(in, path);
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, l.width_px);
  const auto [u, v] = l.to_pixel(500.0, 100.0);
  EXPECT_TRUE(has_colour(img, u, v, colors::kTrajectory));
}

TEST(SimReport, EmptyTopDownInputsStillWriteAValidPicture) {
  const std::string path = temp_path("map_empty.png");
  write_map_topdown_png(TopDownInputs{}, path);
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  const TopDownLayout l = topdown_layout(TopDownInputs{});
  EXPECT_EQ(img.cols, l.width_px);
  EXPECT_EQ(img.rows, l.height_px);
  // Nothing in the map area but the background (the legend has swatches).
  const cv::Mat map_area = img(cv::Rect(l.map_x0_px, l.map_y0_px, l.map_width_px, l.map_height_px));
  EXPECT_EQ(count_colour(map_area, colors::kBackground),
            static_cast<std::size_t>(l.map_width_px) * static_cast<std::size_t>(l.map_height_px));

  // Ground truth only, no explored map.
  const World w = small_room();
  TopDownInputs truth_only;
  truth_only.truth = &w;
  write_map_topdown_png(truth_only, path);
  const cv::Mat img2 = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img2.empty());
  EXPECT_GT(count_colour(img2, colors::kTruthWall), 100U);
}

TEST(SimReport, VolumePlotHasItsSizeTheCurveAndTheReachableLine) {
  const RunReport r = sample_report();
  const std::string path = temp_path("explored_volume.png");
  write_explored_volume_png(r.series, path, 60.0);
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, kVolumePlotWidthPx);
  EXPECT_EQ(img.rows, kVolumePlotHeightPx);
  EXPECT_GT(count_colour(img, colors::kVolumeCurve), 200U);
  EXPECT_GT(count_colour(img, colors::kCoverageCurve), 200U);
  EXPECT_GT(count_colour(img, colors::kReachableLine), 200U);
}

// Pixels of colour `c` in `img` and their mean column (-1: none).
std::pair<std::size_t, double> colour_pixels(const cv::Mat& img, colors::Bgr c) {
  std::size_t n = 0;
  double sum_u = 0.0;
  for (int v = 0; v < img.rows; ++v) {
    for (int u = 0; u < img.cols; ++u) {
      if (has_colour(img, u, v, c)) {
        ++n;
        sum_u += u;
      }
    }
  }
  return {n, n > 0 ? sum_u / static_cast<double>(n) : -1.0};
}

TEST(SimReport, VolumePlotShowsTheMissionStatesAsBandsWithAKey) {
  std::vector<SeriesRow> rows;
  for (int t = 0; t <= 100; t += 5) {
    rows.push_back({static_cast<double>(t), 10.0 * t, 0.005 * t, 0.5 * t});
  }
  const std::vector<MissionStateEntry> states = {{0.0, "exploring"},
                                                 {40.0, "repositioning"},
                                                 {70.0, "returning_home"},
                                                 {100.0, "complete"}};
  const std::string path = temp_path("explored_volume_states.png");
  write_explored_volume_png(rows, path, 800.0, states);
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, kVolumePlotWidthPx);
  EXPECT_EQ(img.rows, kVolumePlotHeightPx);
  // Bands in time order, wide as their time spans (40, 30, 30 of 100 s over
  // a 430 px high plot), the curves drawn over them.
  const auto exploring = colour_pixels(img, colors::mission_state_colour("exploring"));
  const auto repositioning = colour_pixels(img, colors::mission_state_colour("repositioning"));
  const auto home = colour_pixels(img, colors::mission_state_colour("returning_home"));
  const auto complete = colour_pixels(img, colors::mission_state_colour("complete"));
  EXPECT_GT(exploring.first, 60000U);
  EXPECT_GT(repositioning.first, 45000U);
  EXPECT_GT(home.first, 45000U);
  EXPECT_LT(exploring.second, repositioning.second);
  EXPECT_LT(repositioning.second, home.second);
  // The last change at the end of the data: no band, only its key swatch.
  EXPECT_GT(complete.first, 50U);
  EXPECT_LT(complete.first, 400U);
  EXPECT_GT(count_colour(img, colors::kVolumeCurve), 200U);
  EXPECT_GT(count_colour(img, colors::kCoverageCurve), 200U);

  // Without states: no bands.
  const std::string plain = temp_path("explored_volume_no_states.png");
  write_explored_volume_png(rows, plain, 800.0);
  const cv::Mat img_b = cv::imread(plain, cv::IMREAD_COLOR);
  ASSERT_FALSE(img_b.empty());
  EXPECT_EQ(count_colour(img_b, colors::mission_state_colour("exploring")), 0U);

  // One colour per known state, none of them white; other names are grey.
  const std::vector<std::string> names = {"idle",     "running", "exploring", "repositioning",
                                          "replanning", "returning_home", "complete", "stopped",
                                          "local_exhausted", "aborted"};
  std::vector<std::tuple<int, int, int>> seen;
  for (const std::string& n : names) {
    const colors::Bgr c = colors::mission_state_colour(n);
    seen.emplace_back(c.b, c.g, c.r);
    EXPECT_FALSE(c.b == 255 && c.g == 255 && c.r == 255) << n;
  }
  std::sort(seen.begin(), seen.end());
  EXPECT_EQ(std::unique(seen.begin(), seen.end()), seen.end());
  const colors::Bgr other = colors::mission_state_colour("timeout");
  EXPECT_TRUE(other.b == colors::kOtherState.b && other.g == colors::kOtherState.g &&
              other.r == colors::kOtherState.r);
}

TEST(SimReport, EmptySeriesStillWritesAValidVolumePlot) {
  const std::string path = temp_path("explored_volume_empty.png");
  write_explored_volume_png({}, path, 0.0);
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, kVolumePlotWidthPx);
  EXPECT_EQ(img.rows, kVolumePlotHeightPx);
  EXPECT_EQ(count_colour(img, colors::kReachableLine), 0U);
  // Non-finite rows are skipped, not drawn.
  std::vector<SeriesRow> rows = {{0.0, 0.0, 0.0, 0.0},
                                 {std::numeric_limits<double>::quiet_NaN(), 5.0, 0.1, 1.0},
                                 {10.0, 20.0, 0.5, 3.0},
                                 {12.0, 1e300, 0.6, 4.0}};  // nonsense: skipped, no endless ticks
  write_explored_volume_png(rows, path, 40.0);
  const cv::Mat img2 = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img2.empty());
  EXPECT_GT(count_colour(img2, colors::kVolumeCurve), 100U);
}

}  // namespace
}  // namespace stage::sim
