// Run report of stage_sim: report.json, map_topdown.png, explored_volume.png
// (report.hpp, docs/sim_report.md).
#include "stage/sim/report.hpp"

#include "stage/traversability/grid.hpp"
#include "stage/traversability/snapshot.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string_view>

namespace stage::sim {
namespace {

constexpr std::array<std::string_view, 19> kStandardKeys = {
    "format_version",      "scenario",      "mode",       "seed",
    "sim_time_s",          "outcome",       "mission_state", "coverage",   "explored_volume_m3",
    "reachable_volume_m3", "distance_m",    "collisions", "collision_count",
    "planner_latency_ms",  "planner_cpu_s", "events",     "series",
    "map_accuracy",        "mission_states"};
constexpr int kFormatVersion = 1;

bool is_standard_key(const std::string& key) {
  return std::find(kStandardKeys.begin(), kStandardKeys.end(), key) != kStandardKeys.end();
}

nlohmann::json num(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

// --- reading ---------------------------------------------------------------

[[noreturn]] void bad_key(const std::string& where, const std::string& what) {
  throw std::runtime_error("report: key '" + where + "' " + what);
}

const nlohmann::json& member(const nlohmann::json& j, const std::string& key,
                             const std::string& where) {
  const auto it = j.find(key);
  if (it == j.end()) bad_key(where + key, "is missing");
  return *it;
}

double get_number(const nlohmann::json& j, const std::string& key, const std::string& where = "") {
  const nlohmann::json& v = member(j, key, where);
  if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
  if (!v.is_number()) bad_key(where + key, "must be a number");
  return v.get<double>();
}

std::string get_string(const nlohmann::json& j, const std::string& key,
                       const std::string& where = "") {
  const nlohmann::json& v = member(j, key, where);
  if (!v.is_string()) bad_key(where + key, "must be a string");
  return v.get<std::string>();
}

const nlohmann::json& get_array(const nlohmann::json& j, const std::string& key) {
  const nlohmann::json& v = member(j, key, "");
  if (!v.is_array()) bad_key(key, "must be a list");
  return v;
}

const nlohmann::json& get_object(const nlohmann::json& v, const std::string& where) {
  if (!v.is_object()) bad_key(where, "must be an object");
  return v;
}

std::size_t get_count(const nlohmann::json& j, const std::string& key, const std::string& where) {
  const nlohmann::json& v = member(j, key, where);
  if (!v.is_number_unsigned()) bad_key(where + key, "must be a non-negative integer");
  return v.get<std::size_t>();
}

// The counts of MapAccuracy with their report.json keys (docs/sim_report.md
// "Map accuracy"); the shares are derived from them.
constexpr std::array<std::pair<std::string_view, std::size_t MapAccuracy::*>, 11> kAccuracyCounts = {{
    {"free_voxels", &MapAccuracy::free_voxels},
    {"false_free_voxels", &MapAccuracy::false_free_voxels},
    {"unreachable_free_voxels", &MapAccuracy::unreachable_free_voxels},
    {"outside_bounds_free_voxels", &MapAccuracy::outside_bounds_free_voxels},
    {"occupied_voxels", &MapAccuracy::occupied_voxels},
    {"false_occupied_voxels", &MapAccuracy::false_occupied_voxels},
    {"surface_voxels", &MapAccuracy::surface_voxels},
    {"surface_occupied_voxels", &MapAccuracy::surface_occupied_voxels},
    {"surface_free_voxels", &MapAccuracy::surface_free_voxels},
    {"surface_partial_voxels", &MapAccuracy::surface_partial_voxels},
    {"surface_unknown_voxels", &MapAccuracy::surface_unknown_voxels},
}};

// --- files -----------------------------------------------------------------

void write_file_atomic(const std::string& path, const char* data, std::size_t size) {
  const std::filesystem::path target(path);
  std::filesystem::path tmp = target;
  std::string tmp_name = ".";  // appended piecewise: GCC 12 -Wrestrict false positive on "." + s
  tmp_name += target.filename().string();
  tmp_name += ".tmp";
  tmp.replace_filename(tmp_name);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      throw std::runtime_error("cannot write '" + path + "': cannot create " + tmp.string());
    out.write(data, static_cast<std::streamsize>(size));
    out.close();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw std::runtime_error("cannot write '" + path + "': write failed");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, target, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw std::runtime_error("cannot write '" + path + "': " + ec.message());
  }
}

void write_png(const cv::Mat& img, const std::string& path) {
  std::vector<unsigned char> buf;
  bool ok = false;
  try {
    ok = cv::imencode(".png", img, buf);
  } catch (const cv::Exception& e) {
    throw std::runtime_error("cannot write '" + path + "': PNG encoding failed: " + e.what());
  }
  if (!ok) throw std::runtime_error("cannot write '" + path + "': PNG encoding failed");
  write_file_atomic(path, reinterpret_cast<const char*>(buf.data()), buf.size());
}

// --- drawing helpers -------------------------------------------------------

cv::Scalar bgr(colors::Bgr c) {
  return {static_cast<double>(c.b), static_cast<double>(c.g), static_cast<double>(c.r)};
}

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kFontScale = kBaseFontScale;
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrey(160, 160, 160);
const cv::Scalar kLightGrey(225, 225, 225);

/// Stroke width of text drawn at `scale`: 1 px below 3 times the base size,
/// then 1 px more per twice the base size (thin strokes on large text are
/// hard to read).
int text_thickness(double scale) {
  return std::max(1, static_cast<int>(std::lround(scale / (2.0 * kBaseFontScale))));
}

void text(cv::Mat& img, const std::string& s, int x, int y, const cv::Scalar& colour = kBlack,
          double scale = kFontScale) {
  cv::putText(img, s, cv::Point(x, y), kFont, scale, colour, text_thickness(scale), cv::LINE_AA);
}

int text_width(const std::string& s, double scale = kFontScale) {
  int baseline = 0;
  return cv::getTextSize(s, kFont, scale, text_thickness(scale), &baseline).width;
}

/// A length of the base layout [px] at size factor `scale`, rounded.
int scaled(double px, double scale) { return static_cast<int>(std::lround(px * scale)); }

std::string fmt(double v, int precision = 3) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", precision, v);
  return buf;
}

/// 1, 2 or 5 times a power of ten, near `raw`.
double nice_step(double raw) {
  if (!(raw > 0.0) || !std::isfinite(raw)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double m = raw / p;
  if (m < 1.5) return p;
  if (m < 3.5) return 2.0 * p;
  if (m < 7.5) return 5.0 * p;
  return 10.0 * p;
}

void dashed_line(cv::Mat& img, cv::Point a, cv::Point b, const cv::Scalar& colour, int dash_px) {
  const double len = std::hypot(static_cast<double>(b.x - a.x), static_cast<double>(b.y - a.y));
  if (len < 1.0) return;
  const int n = static_cast<int>(len / dash_px);
  for (int i = 0; i < n; i += 2) {
    const double t0 = static_cast<double>(i) * dash_px / len;
    const double t1 = std::min(1.0, static_cast<double>(i + 1) * dash_px / len);
    const cv::Point p0(a.x + static_cast<int>(std::lround(t0 * (b.x - a.x))),
                       a.y + static_cast<int>(std::lround(t0 * (b.y - a.y))));
    const cv::Point p1(a.x + static_cast<int>(std::lround(t1 * (b.x - a.x))),
                       a.y + static_cast<int>(std::lround(t1 * (b.y - a.y))));
    cv::line(img, p0, p1, colour, 2, cv::LINE_8);
  }
}

bool finite2(const Eigen::Vector3d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()); }

// Top-down layout constants [px].
constexpr int kMarginPx = 30;
constexpr int kLegendWidthPx = 230;
constexpr int kBottomPx = 50;
constexpr int kLegendRowPx = 22;
constexpr double kPadM = 1.0;

/// Rows of the legend: the swatches draw_legend draws for these inputs and
/// the three text lines under them.
int legend_rows(const TopDownInputs& in) {
  int rows = 9 + 3;  // 9 swatches always drawn; the slice (up to 2 lines), the axes
  if (in.terrain) rows += 4;
  for (const bool drawn : {!in.subgraph_edges.empty(), !in.subgraph_nodes.empty(),
                           !in.frontier_nodes.empty(), !in.chosen_path.empty(),
                           !in.replanned_route.empty(), in.home.has_value()}) {
    if (drawn) ++rows;
  }
  return rows;
}

/// The margins around the map and the legend at size factor `scale` [px]:
/// they grow like the lines (white space needs no more), the bottom one,
/// which holds the scale bar, like the text.
int margin_px(double scale) { return scaled(kMarginPx, line_scale_for(scale)); }

/// Height of the legend with `rows` rows at size factor `scale` [px] (the
/// title, the rows, the margins above and below).
int legend_height_px(int rows, double scale) {
  return scaled(40, scale) + rows * scaled(kLegendRowPx, scale) + 2 * margin_px(scale);
}

}  // namespace

// --- report.json -----------------------------------------------------------

CollisionEntry to_collision_entry(const CollisionRecord& record) {
  CollisionEntry e;
  e.t_s = core::to_seconds(record.time);
  e.x = record.position_m.x();
  e.y = record.position_m.y();
  e.z = record.position_m.z();
  switch (record.kind) {
    case CollisionKind::kBody:
      e.kind = "body";
      break;
    case CollisionKind::kStep:
      e.kind = "step";
      break;
    case CollisionKind::kDrop:
      e.kind = "drop";
      break;
  }
  return e;
}

RunReport::Latency to_latency_ms(const core::LatencyHistogram::Summary& summary) {
  return {core::to_ms(summary.p50), core::to_ms(summary.p99), core::to_ms(summary.max)};
}

nlohmann::json to_json(const RunReport& r) {
  nlohmann::json j = nlohmann::json::object();
  j["format_version"] = kFormatVersion;
  j["scenario"] = r.scenario;
  j["mode"] = r.mode;
  j["seed"] = r.seed;
  j["sim_time_s"] = num(r.sim_time_s);
  j["outcome"] = r.outcome;
  j["mission_state"] = r.mission_state;
  j["coverage"] = num(r.coverage);
  j["explored_volume_m3"] = num(r.explored_volume_m3);
  j["reachable_volume_m3"] = num(r.reachable_volume_m3);
  j["distance_m"] = num(r.distance_m);
  nlohmann::json collisions = nlohmann::json::array();
  for (const CollisionEntry& c : r.collisions) {
    collisions.push_back(
        {{"t_s", num(c.t_s)}, {"x", num(c.x)}, {"y", num(c.y)}, {"z", num(c.z)}, {"kind", c.kind}});
  }
  j["collisions"] = std::move(collisions);
  j["collision_count"] = r.collisions.size();
  j["planner_latency_ms"] = {{"p50", num(r.planner_latency_ms.p50)},
                             {"p99", num(r.planner_latency_ms.p99)},
                             {"max", num(r.planner_latency_ms.max)}};
  j["planner_cpu_s"] = num(r.planner_cpu_s);
  nlohmann::json events = nlohmann::json::array();
  for (const EventEntry& e : r.events) {
    events.push_back({{"t_s", num(e.t_s)},
                      {"name", e.name},
                      {"action", e.action},
                      {"detail", e.detail},
                      {"reaction_s", e.reaction_s ? num(*e.reaction_s) : nlohmann::json(nullptr)}});
  }
  j["events"] = std::move(events);
  nlohmann::json series = nlohmann::json::array();
  for (const SeriesRow& s : r.series) {
    series.push_back({{"t_s", num(s.t_s)},
                      {"explored_volume_m3", num(s.explored_volume_m3)},
                      {"coverage", num(s.coverage)},
                      {"distance_m", num(s.distance_m)}});
  }
  j["series"] = std::move(series);
  nlohmann::json states = nlohmann::json::array();
  for (const MissionStateEntry& m : r.mission_states) {
    states.push_back({{"t_s", num(m.t_s)}, {"state", m.state}});
  }
  j["mission_states"] = std::move(states);
  if (r.map_accuracy) {
    const MapAccuracy& a = *r.map_accuracy;
    nlohmann::json acc = {{"map_voxel_m", num(a.map_voxel_m)},
                          {"truth_voxel_m", num(a.truth_voxel_m)},
                          {"false_free_share", num(a.false_free_share())},
                          {"unreachable_free_share", num(a.unreachable_free_share())},
                          {"false_occupied_share", num(a.false_occupied_share())},
                          {"surface_free_share", num(a.surface_free_share())},
                          {"surface_occupied_share", num(a.surface_occupied_share())}};
    for (const auto& [key, field] : kAccuracyCounts) acc[std::string(key)] = a.*field;
    j["map_accuracy"] = std::move(acc);
  }
  if (!r.extra.is_null()) {
    if (!r.extra.is_object()) throw std::invalid_argument("report: extra must be a JSON object");
    for (auto it = r.extra.begin(); it != r.extra.end(); ++it) {
      if (is_standard_key(it.key())) {
        throw std::invalid_argument("report: extra key '" + it.key() + "' repeats a standard key");
      }
      j[it.key()] = it.value();
    }
  }
  return j;
}

RunReport from_json(const nlohmann::json& j) {
  if (!j.is_object()) throw std::runtime_error("report: the top level must be an object");
  RunReport r;
  r.scenario = get_string(j, "scenario");
  r.mode = get_string(j, "mode");
  r.mission_state = get_string(j, "mission_state");
  // Reports written before the outcome had its own key: none.
  if (j.contains("outcome")) r.outcome = get_string(j, "outcome");
  {
    const nlohmann::json& seed = member(j, "seed", "");
    if (!seed.is_number_integer() ||
        (seed.is_number_integer() && !seed.is_number_unsigned() && seed.get<std::int64_t>() < 0)) {
      bad_key("seed", "must be a non-negative integer");
    }
    r.seed = seed.get<std::uint64_t>();
  }
  r.sim_time_s = get_number(j, "sim_time_s");
  r.coverage = get_number(j, "coverage");
  r.explored_volume_m3 = get_number(j, "explored_volume_m3");
  r.reachable_volume_m3 = get_number(j, "reachable_volume_m3");
  r.distance_m = get_number(j, "distance_m");
  r.planner_cpu_s = get_number(j, "planner_cpu_s");
  const nlohmann::json& lat = get_object(member(j, "planner_latency_ms", ""), "planner_latency_ms");
  r.planner_latency_ms.p50 = get_number(lat, "p50", "planner_latency_ms.");
  r.planner_latency_ms.p99 = get_number(lat, "p99", "planner_latency_ms.");
  r.planner_latency_ms.max = get_number(lat, "max", "planner_latency_ms.");
  for (const nlohmann::json& c : get_array(j, "collisions")) {
    get_object(c, "collisions[]");
    CollisionEntry e;
    e.t_s = get_number(c, "t_s", "collisions[].");
    e.x = get_number(c, "x", "collisions[].");
    e.y = get_number(c, "y", "collisions[].");
    e.z = get_number(c, "z", "collisions[].");
    e.kind = get_string(c, "kind", "collisions[].");
    r.collisions.push_back(std::move(e));
  }
  for (const nlohmann::json& ev : get_array(j, "events")) {
    get_object(ev, "events[]");
    EventEntry e;
    e.t_s = get_number(ev, "t_s", "events[].");
    e.name = get_string(ev, "name", "events[].");
    e.action = get_string(ev, "action", "events[].");
    e.detail = get_string(ev, "detail", "events[].");
    const nlohmann::json& reaction = member(ev, "reaction_s", "events[].");
    if (!reaction.is_null()) e.reaction_s = get_number(ev, "reaction_s", "events[].");
    r.events.push_back(std::move(e));
  }
  for (const nlohmann::json& s : get_array(j, "series")) {
    get_object(s, "series[]");
    SeriesRow row;
    row.t_s = get_number(s, "t_s", "series[].");
    row.explored_volume_m3 = get_number(s, "explored_volume_m3", "series[].");
    row.coverage = get_number(s, "coverage", "series[].");
    row.distance_m = get_number(s, "distance_m", "series[].");
    r.series.push_back(row);
  }
  // Reports written before the mission states were recorded: none.
  if (j.contains("mission_states")) {
    for (const nlohmann::json& m : get_array(j, "mission_states")) {
      get_object(m, "mission_states[]");
      MissionStateEntry e;
      e.t_s = get_number(m, "t_s", "mission_states[].");
      e.state = get_string(m, "state", "mission_states[].");
      r.mission_states.push_back(std::move(e));
    }
  }
  if (const auto it = j.find("map_accuracy"); it != j.end()) {
    const nlohmann::json& acc = get_object(*it, "map_accuracy");
    MapAccuracy a;
    a.map_voxel_m = get_number(acc, "map_voxel_m", "map_accuracy.");
    a.truth_voxel_m = get_number(acc, "truth_voxel_m", "map_accuracy.");
    for (const auto& [key, field] : kAccuracyCounts) {
      a.*field = get_count(acc, std::string(key), "map_accuracy.");
    }
    r.map_accuracy = a;
  }
  r.extra = nlohmann::json::object();
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!is_standard_key(it.key())) r.extra[it.key()] = it.value();
  }
  return r;
}

void write_report_json(const RunReport& report, const std::string& path) {
  const std::string text_out = to_json(report).dump(2) + "\n";
  write_file_atomic(path, text_out.data(), text_out.size());
}

RunReport read_report_json(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read report '" + path + "'");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error("report '" + path + "' is not valid JSON: " + e.what());
  }
  try {
    return from_json(j);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("report '" + path + "': " + e.what());
  }
}

// --- map_topdown.png -------------------------------------------------------

std::pair<int, int> TopDownLayout::to_pixel(double x_m, double y_m) const noexcept {
  const double u = static_cast<double>(map_x0_px) + (x_m - min_x_m) * px_per_m;
  const double v = static_cast<double>(map_y0_px) + (max_y_m - y_m) * px_per_m;
  const double lim = 1e6;  // keeps wild inputs inside int for OpenCV's clipping
  return {static_cast<int>(std::lround(std::clamp(u, -lim, lim))),
          static_cast<int>(std::lround(std::clamp(v, -lim, lim)))};
}

TopDownLayout topdown_layout(const TopDownInputs& in) {
  TopDownLayout l;
  double min_x = std::numeric_limits<double>::infinity();
  double min_y = min_x;
  double max_x = -min_x;
  double max_y = -min_x;
  const auto grow = [&](const Eigen::Vector3d& p) {
    if (!finite2(p)) return;
    min_x = std::min(min_x, p.x());
    max_x = std::max(max_x, p.x());
    min_y = std::min(min_y, p.y());
    max_y = std::max(max_y, p.y());
  };
  std::optional<Box> bounds;
  if (in.truth != nullptr) {
    const Box b = in.truth->effective_bounds();
    if ((b.max_m.array() > b.min_m.array()).all()) {
      bounds = b;
      grow(b.min_m);
      grow(b.max_m);
    }
  }
  for (const auto& p : in.trajectory) grow(p);
  for (const auto& p : in.route_waypoints) grow(p);
  for (const auto& p : in.frontiers) grow(p);
  for (const auto& p : in.collisions) grow(p);
  for (const auto& p : in.subgraph_nodes) grow(p);
  for (const auto& p : in.frontier_nodes) grow(p);
  for (const auto& p : in.chosen_path) grow(p);
  for (const auto& p : in.replanned_route) grow(p);
  if (in.home) grow(*in.home);
  for (const auto* edges : {&in.graph_edges, &in.removed_edges, &in.subgraph_edges}) {
    for (const auto& e : *edges) {
      grow(e.first);
      grow(e.second);
    }
  }
  if (!(min_x <= max_x)) {
    min_x = -5.0;
    max_x = 5.0;
    min_y = -5.0;
    max_y = 5.0;
  }
  l.min_x_m = min_x - kPadM;
  l.max_x_m = max_x + kPadM;
  l.min_y_m = min_y - kPadM;
  l.max_y_m = max_y + kPadM;
  const double w_m = l.max_x_m - l.min_x_m;
  const double h_m = l.max_y_m - l.min_y_m;

  const double requested_ppm =
      (std::isfinite(in.px_per_m) && in.px_per_m > 0.0) ? in.px_per_m : 10.0;
  const int rows = legend_rows(in);
  // The sizes with margins, legend and scale bar at size factor `scale`.
  const auto size_at = [&](double scale) {
    const int margin = margin_px(scale);
    const int legend_w = scaled(kLegendWidthPx, scale);
    const int bottom = scaled(kBottomPx, scale);
    // One pixel of slack for the ceil below.
    double ppm = requested_ppm;
    ppm = std::min(ppm, static_cast<double>(kMaxImageSidePx - 3 * margin - legend_w - 1) / w_m);
    ppm = std::min(ppm, static_cast<double>(kMaxImageSidePx - margin - bottom - 1) / h_m);
    l.ui_scale = scale;
    l.px_per_m = ppm;
    l.map_x0_px = margin;
    l.map_y0_px = margin;
    l.map_width_px = std::max(1, static_cast<int>(std::ceil(w_m * ppm)));
    l.map_height_px = std::max(1, static_cast<int>(std::ceil(h_m * ppm)));
    l.width_px = l.map_x0_px + l.map_width_px + margin + legend_w + margin;
    l.height_px =
        std::max(l.map_y0_px + l.map_height_px + bottom, legend_height_px(rows, scale));
  };
  size_at(1.0);
  // Text, legend and lines grow with the picture as laid out at scale 1 (the
  // map then shrinks to make room; the factor is not recomputed), at most so
  // far that the legend still fits (each rounded length of legend_height_px
  // can add half a pixel).
  const double wanted = static_cast<double>(std::max(l.width_px, l.height_px)) / kUiReferencePx;
  const double fits = (kMaxImageSidePx - 2.0 - 0.5 * rows) / legend_height_px(rows, 1.0);
  const double scale = std::clamp(wanted, 1.0, std::max(1.0, fits));
  if (scale > 1.0) size_at(scale);

  // The z slice.
  if (in.z_range_m && std::isfinite(in.z_range_m->first) && std::isfinite(in.z_range_m->second)) {
    l.z_min_m = std::min(in.z_range_m->first, in.z_range_m->second);
    l.z_max_m = std::max(in.z_range_m->first, in.z_range_m->second);
  } else {
    double zlo = std::numeric_limits<double>::infinity();
    double zhi = -zlo;
    for (const auto& p : in.trajectory) {
      if (!std::isfinite(p.z())) continue;
      zlo = std::min(zlo, p.z());
      zhi = std::max(zhi, p.z());
    }
    l.follows_trajectory = zlo <= zhi;
    if (!(zlo <= zhi) && in.truth != nullptr && in.truth->meta().has_start) {
      zlo = zhi = in.truth->meta().start.position_m.z();
    }
    if (zlo <= zhi) {
      l.z_min_m = zlo + kSliceLowM;
      l.z_max_m = zhi + kSliceHighM;
    } else if (bounds) {
      l.z_min_m = bounds->centre().z() - 0.5;
      l.z_max_m = bounds->centre().z() + 0.5;
    } else {
      l.z_min_m = kSliceLowM;
      l.z_max_m = kSliceHighM;
    }
  }
  return l;
}

namespace {

/// The z slice per place: fixed, or kSliceLowM..kSliceHighM above the
/// nearest trajectory point's z on kSliceCellM cells (cells without a
/// trajectory point take the value of the nearest one, breadth first).
class Slice {
 public:
  Slice(const TopDownInputs& in, const TopDownLayout& l) : l_(l) {
    if (!l.follows_trajectory) return;
    x0_ = l.min_x_m;
    y0_ = l.min_y_m;
    nx_ = std::max(1, static_cast<int>(std::ceil((l.max_x_m - l.min_x_m) / kSliceCellM)));
    ny_ = std::max(1, static_cast<int>(std::ceil((l.max_y_m - l.min_y_m) / kSliceCellM)));
    const float unset = std::numeric_limits<float>::infinity();
    zref_.assign(static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_), unset);
    std::vector<std::size_t> queue;
    for (const auto& p : in.trajectory) {
      if (!finite2(p) || !std::isfinite(p.z())) continue;
      const std::size_t c = cell(p.x(), p.y());
      if (zref_[c] == unset) queue.push_back(c);
      zref_[c] = std::min(zref_[c], static_cast<float>(p.z()));
    }
    for (std::size_t head = 0; head < queue.size(); ++head) {
      const std::size_t c = queue[head];
      const int i = static_cast<int>(c % static_cast<std::size_t>(nx_));
      const int j = static_cast<int>(c / static_cast<std::size_t>(nx_));
      const int nb[4][2] = {{i - 1, j}, {i + 1, j}, {i, j - 1}, {i, j + 1}};
      for (const auto& n : nb) {
        if (n[0] < 0 || n[1] < 0 || n[0] >= nx_ || n[1] >= ny_) continue;
        const std::size_t k = static_cast<std::size_t>(n[1]) * static_cast<std::size_t>(nx_) +
                              static_cast<std::size_t>(n[0]);
        if (zref_[k] != unset) continue;
        zref_[k] = zref_[c];
        queue.push_back(k);
      }
    }
  }

  /// True when [z_lo, z_hi] at (x, y) overlaps the slice there.
  bool overlaps(double x, double y, double z_lo, double z_hi) const noexcept {
    if (!l_.follows_trajectory) return z_hi >= l_.z_min_m && z_lo <= l_.z_max_m;
    const double ref = static_cast<double>(zref_[cell(x, y)]);
    return z_hi >= ref + kSliceLowM && z_lo <= ref + kSliceHighM;
  }

 private:
  std::size_t cell(double x, double y) const noexcept {
    const int i = std::clamp(static_cast<int>(std::floor((x - x0_) / kSliceCellM)), 0, nx_ - 1);
    const int j = std::clamp(static_cast<int>(std::floor((y - y0_) / kSliceCellM)), 0, ny_ - 1);
    return static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_) +
           static_cast<std::size_t>(i);
  }

  const TopDownLayout& l_;
  double x0_ = 0.0;
  double y0_ = 0.0;
  int nx_ = 1;
  int ny_ = 1;
  std::vector<float> zref_;
};

/// Fills the xy footprint of every leaf of `tree` in the z slice whose
/// occupancy is `occupied`.
void draw_tree(cv::Mat& img, const TopDownLayout& l, const Slice& slice,
               const octomap::OcTree& tree, bool occupied, const cv::Scalar& colour) {
  const octomap::point3d lo(static_cast<float>(l.min_x_m), static_cast<float>(l.min_y_m),
                            static_cast<float>(l.z_min_m));
  const octomap::point3d hi(static_cast<float>(l.max_x_m), static_cast<float>(l.max_y_m),
                            static_cast<float>(l.z_max_m));
  const cv::Rect clip(l.map_x0_px, l.map_y0_px, l.map_width_px, l.map_height_px);
  for (auto it = tree.begin_leafs_bbx(lo, hi), end = tree.end_leafs_bbx(); it != end; ++it) {
    if (tree.isNodeOccupied(*it) != occupied) continue;
    const double h = 0.5 * it.getSize();
    const double x = it.getX();
    const double y = it.getY();
    const double z = it.getZ();
    if (!slice.overlaps(x, y, z - h, z + h)) continue;
    const auto [u0, v0] = l.to_pixel(x - h, y + h);
    const auto [u1, v1] = l.to_pixel(x + h, y - h);
    const cv::Rect r = cv::Rect(u0, v0, std::max(1, u1 - u0), std::max(1, v1 - v0)) & clip;
    if (r.area() > 0) img(r).setTo(colour);
  }
}

cv::Point px(const TopDownLayout& l, const Eigen::Vector3d& p) {
  const auto [u, v] = l.to_pixel(p.x(), p.y());
  return {u, v};
}

void draw_edges(cv::Mat& img, const TopDownLayout& l,
                const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& edges,
                colors::Bgr colour, int thickness) {
  for (const auto& [a, b] : edges) {
    if (finite2(a) && finite2(b))
      cv::line(img, px(l, a), px(l, b), bgr(colour), thickness, cv::LINE_8);
  }
}

/// The points as one polyline (repeated pixels dropped; a single pixel as a dot).
void draw_polyline(cv::Mat& img, const TopDownLayout& l, const std::vector<Eigen::Vector3d>& points,
                   colors::Bgr colour, int thickness) {
  std::vector<cv::Point> poly;
  poly.reserve(points.size());
  for (const auto& p : points) {
    if (!finite2(p)) continue;
    const cv::Point q = px(l, p);
    if (poly.empty() || poly.back() != q) poly.push_back(q);
  }
  if (poly.size() == 1) {
    cv::circle(img, poly.front(), std::max(1, thickness / 2), bgr(colour), cv::FILLED, cv::LINE_8);
  } else if (poly.size() > 1) {
    cv::polylines(img, poly, false, bgr(colour), thickness, cv::LINE_8);
  }
}

/// Line width / marker size `base_px` of the scale-1 picture in layout `l`.
int line_px(const TopDownLayout& l, double base_px) {
  return std::max(1, static_cast<int>(std::lround(base_px * l.line_scale())));
}

/// A frontier node: a filled disc with a black ring (7 px across at scale 1).
void draw_frontier_node(cv::Mat& img, const TopDownLayout& l, cv::Point p) {
  cv::circle(img, p, line_px(l, 3), kBlack, cv::FILLED, cv::LINE_8);
  cv::circle(img, p, line_px(l, 2), bgr(colors::kFrontierNode), cv::FILLED, cv::LINE_8);
}

/// Home: a gold triangle pointing up with a black outline, centred on `p`
/// (17 px across at scale 1, larger than the other markers: one per picture).
void draw_home(cv::Mat& img, const TopDownLayout& l, cv::Point p) {
  const int r = line_px(l, 8);
  const std::array<cv::Point, 3> tri = {cv::Point(p.x, p.y - r), cv::Point(p.x - r, p.y + r),
                                        cv::Point(p.x + r, p.y + r)};
  cv::fillConvexPoly(img, tri.data(), static_cast<int>(tri.size()), bgr(colors::kHome), cv::LINE_8);
  const std::vector<cv::Point> outline(tri.begin(), tri.end());
  cv::polylines(img, outline, true, kBlack, line_px(l, 1), cv::LINE_8);
}

cv::Scalar class_bgr(std::uint8_t cls) {
  const auto c = traversability::class_colour_bgr(static_cast<traversability::TerrainClass>(cls));
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

// The grid's known cells, half-transparent over what is drawn so far.
void draw_terrain(cv::Mat& img, const TopDownLayout& l, const TerrainLayer& t) {
  const int n = t.cells_per_side;
  if (n <= 0 || t.classes.size() != static_cast<std::size_t>(n) * static_cast<std::size_t>(n)) return;
  cv::Mat overlay = img.clone();
  cv::Mat mask(img.rows, img.cols, CV_8UC1, cv::Scalar(0));
  for (int row = 0; row < n; ++row) {
    for (int col = 0; col < n; ++col) {
      const std::uint8_t c = t.classes[static_cast<std::size_t>(row) * static_cast<std::size_t>(n) +
                                       static_cast<std::size_t>(col)];
      if (c == 0 || c > 4) continue;
      const double x0 = t.min_x_m + col * t.cell_m;
      const double y1 = t.min_y_m + (n - row) * t.cell_m;
      const auto [u0, v0] = l.to_pixel(x0, y1);
      const auto [u1, v1] = l.to_pixel(x0 + t.cell_m, y1 - t.cell_m);
      const cv::Rect r(cv::Point(u0, v0), cv::Point(std::max(u1, u0 + 1), std::max(v1, v0 + 1)));
      cv::rectangle(overlay, r, class_bgr(c), cv::FILLED);
      cv::rectangle(mask, r, cv::Scalar(255), cv::FILLED);
    }
  }
  cv::Mat blended;
  cv::addWeighted(overlay, 0.55, img, 0.45, 0.0, blended);
  blended.copyTo(img, mask);
}

void draw_legend(cv::Mat& img, const TopDownLayout& l, const TopDownInputs& in) {
  // Every length of the scale-1 legend times ui_scale, the swatches' lines
  // as wide as on the map.
  const double s = l.ui_scale;
  const double font = l.font_scale();
  const int x0 = l.map_x0_px + l.map_width_px + l.map_x0_px;  // one margin right of the map
  const int row_px = scaled(kLegendRowPx, s);
  int y = l.map_y0_px + scaled(10, s);
  text(img, "legend", x0, y, kBlack, 0.55 * s);
  y += scaled(14, s);
  const auto row = [&](const std::string& label, auto&& swatch) {
    y += row_px;
    swatch(cv::Point(x0 + scaled(12, s), y - scaled(5, s)));
    text(img, label, x0 + scaled(34, s), y, kBlack, font);
  };
  const cv::Size box_size(scaled(16, s), scaled(12, s));
  const auto box_at = [&](cv::Point p) {
    return cv::Rect(cv::Point(p.x - box_size.width / 2, p.y - box_size.height / 2), box_size);
  };
  const auto box = [&](colors::Bgr c) {
    return [&, c](cv::Point p) {
      cv::rectangle(img, box_at(p), bgr(c), cv::FILLED);
      cv::rectangle(img, box_at(p), kGrey, std::max(1, scaled(1, s)));
    };
  };
  const auto line = [&](colors::Bgr c, int base_px) {
    return [&, c, base_px](cv::Point p) {
      const int half = scaled(10, s);
      cv::line(img, cv::Point(p.x - half, p.y), cv::Point(p.x + half, p.y), bgr(c),
               line_px(l, base_px), cv::LINE_8);
    };
  };
  row("ground truth walls", box(colors::kTruthWall));
  row("explored free", box(colors::kExploredFree));
  row("explored occupied", box(colors::kExploredOccupied));
  row("global graph edge", line(colors::kGraphEdge, 1));
  row("removed G_G edge", line(colors::kRemovedEdge, 3));
  if (!in.subgraph_edges.empty()) row("local sub-graph edge", line(colors::kSubGraphEdge, 1));
  if (!in.subgraph_nodes.empty()) {
    row("local sub-graph node", [&](cv::Point p) {
      cv::circle(img, p, line_px(l, 1), bgr(colors::kSubGraphNode), cv::FILLED, cv::LINE_8);
    });
  }
  if (!in.frontier_nodes.empty())
    row("frontier node", [&](cv::Point p) { draw_frontier_node(img, l, p); });
  if (!in.replanned_route.empty()) row("re-planned route", line(colors::kReplannedRoute, 7));
  if (!in.chosen_path.empty()) row("path to chosen node", line(colors::kChosenPath, 4));
  row("trajectory", line(colors::kTrajectory, 2));
  if (in.home) row("home", [&](cv::Point p) { draw_home(img, l, p); });
  row("route waypoint", [&](cv::Point p) {
    cv::circle(img, p, line_px(l, 5), bgr(colors::kWaypoint), line_px(l, 2), cv::LINE_8);
  });
  row("frontier", [&](cv::Point p) {
    cv::circle(img, p, line_px(l, 2), bgr(colors::kFrontier), cv::FILLED, cv::LINE_8);
  });
  row("collision", [&](cv::Point p) {
    cv::drawMarker(img, p, bgr(colors::kCollision), cv::MARKER_CROSS, line_px(l, 12), line_px(l, 2),
                   cv::LINE_8);
  });
  if (in.terrain) {
    const auto cls_box = [&](std::uint8_t c) {
      return [&, c](cv::Point p) { cv::rectangle(img, box_at(p), class_bgr(c), cv::FILLED); };
    };
    row("terrain flat", cls_box(1));
    row("terrain rough", cls_box(2));
    row("terrain step", cls_box(3));
    row("terrain obstacle", cls_box(4));
  }
  y += row_px;
  if (l.follows_trajectory) {
    text(img, "slice " + fmt(kSliceLowM) + " .. " + fmt(kSliceHighM) + " m", x0, y, kBlack, font);
    y += row_px;
    text(img, "above the trajectory", x0, y, kBlack, font);
  } else {
    text(img, "slice z " + fmt(l.z_min_m) + " .. " + fmt(l.z_max_m) + " m", x0, y, kBlack, font);
  }
  y += row_px;
  text(img, "x right, y up", x0, y, kBlack, font);
}

void draw_scale_bar(cv::Mat& img, const TopDownLayout& l) {
  const double s = l.ui_scale;
  const double len_m = nice_step(100.0 * s / l.px_per_m);
  const int len_px = std::max(1, static_cast<int>(std::lround(len_m * l.px_per_m)));
  const int x0 = l.map_x0_px;
  const int y0 = l.map_y0_px + l.map_height_px + scaled(25, s);
  const int tick = scaled(5, s);
  const int thin = std::max(1, scaled(1, s));
  cv::line(img, cv::Point(x0, y0), cv::Point(x0 + len_px, y0), kBlack, scaled(3, s), cv::LINE_8);
  cv::line(img, cv::Point(x0, y0 - tick), cv::Point(x0, y0 + tick), kBlack, thin, cv::LINE_8);
  cv::line(img, cv::Point(x0 + len_px, y0 - tick), cv::Point(x0 + len_px, y0 + tick), kBlack, thin,
           cv::LINE_8);
  text(img, fmt(len_m) + " m", x0 + len_px + scaled(8, s), y0 + tick, kBlack, l.font_scale());
}

}  // namespace

void write_map_topdown_png(const TopDownInputs& in, const std::string& path) {
  const TopDownLayout l = topdown_layout(in);
  const Slice slice(in, l);
  cv::Mat img(l.height_px, l.width_px, CV_8UC3, bgr(colors::kBackground));
  if (in.explored != nullptr)
    draw_tree(img, l, slice, *in.explored, false, bgr(colors::kExploredFree));
  if (in.terrain) draw_terrain(img, l, *in.terrain);
  if (in.truth != nullptr)
    draw_tree(img, l, slice, in.truth->tree(), true, bgr(colors::kTruthWall));
  if (in.explored != nullptr)
    draw_tree(img, l, slice, *in.explored, true, bgr(colors::kExploredOccupied));
  cv::rectangle(img,
                cv::Rect(l.map_x0_px - 1, l.map_y0_px - 1, l.map_width_px + 2, l.map_height_px + 2),
                kGrey, 1);

  draw_edges(img, l, in.graph_edges, colors::kGraphEdge, line_px(l, 1));
  // Removed after G_G was drawn from: thicker, so that one stands out among the kept ones.
  draw_edges(img, l, in.removed_edges, colors::kRemovedEdge, line_px(l, 3));
  // The explore mission's last local plan: over the map, under the trajectory.
  draw_edges(img, l, in.subgraph_edges, colors::kSubGraphEdge, line_px(l, 1));
  for (const auto& n : in.subgraph_nodes) {
    if (finite2(n))
      cv::circle(img, px(l, n), line_px(l, 1), bgr(colors::kSubGraphNode), cv::FILLED, cv::LINE_8);
  }
  for (const auto& f : in.frontiers) {
    if (finite2(f))
      cv::circle(img, px(l, f), line_px(l, 1), bgr(colors::kFrontier), cv::FILLED, cv::LINE_8);
  }
  for (const auto& f : in.frontier_nodes) {
    if (finite2(f)) draw_frontier_node(img, l, px(l, f));
  }
  // The global pathway in execution: a wide band under the chosen path and
  // the trajectory, which it often retraces (re-positioning goes back through
  // explored space), so both stay visible on it.
  draw_polyline(img, l, in.replanned_route, colors::kReplannedRoute, line_px(l, 7));
  draw_polyline(img, l, in.chosen_path, colors::kChosenPath, line_px(l, 4));
  draw_polyline(img, l, in.trajectory, colors::kTrajectory, line_px(l, 2));
  if (in.home && finite2(*in.home)) draw_home(img, l, px(l, *in.home));
  for (const auto& w : in.route_waypoints) {
    if (finite2(w))
      cv::circle(img, px(l, w), line_px(l, 5), bgr(colors::kWaypoint), line_px(l, 2), cv::LINE_8);
  }
  for (const auto& c : in.collisions) {
    if (finite2(c)) {
      cv::drawMarker(img, px(l, c), bgr(colors::kCollision), cv::MARKER_CROSS, line_px(l, 12),
                     line_px(l, 2), cv::LINE_8);
    }
  }
  draw_legend(img, l, in);
  draw_scale_bar(img, l);
  write_png(img, path);
}

void write_class_image_png(const std::vector<std::uint8_t>& classes, int width, int height,
                           const std::string& path) {
  if (width <= 0 || height <= 0 ||
      classes.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height)) {
    throw std::runtime_error("cannot write '" + path + "': class image size does not match");
  }
  const int scale = std::max(1, (424 + width - 1) / width);
  const int legend_h = 26;
  cv::Mat img(height * scale + legend_h, std::max(width * scale, 424), CV_8UC3, bgr(colors::kBackground));
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const std::uint8_t c = classes[static_cast<std::size_t>(v) * static_cast<std::size_t>(width) +
                                     static_cast<std::size_t>(u)];
      cv::rectangle(img, cv::Rect(u * scale, v * scale, scale, scale), class_bgr(c <= 4 ? c : 0),
                    cv::FILLED);
    }
  }
  const char* names[] = {"unknown", "flat", "rough", "step", "obstacle"};
  int x = 6;
  const int y = height * scale + 18;
  for (std::uint8_t c = 0; c <= 4; ++c) {
    cv::rectangle(img, cv::Rect(x, y - 11, 14, 12), class_bgr(c), cv::FILLED);
    text(img, names[c], x + 18, y);
    x += 84;
  }
  write_png(img, path);
}

// --- explored_volume.png ---------------------------------------------------

colors::Bgr colors::mission_state_colour(std::string_view state) noexcept {
  // Light tints, far enough apart to tell neighbouring bands apart.
  static constexpr std::array<std::pair<std::string_view, Bgr>, 10> kPalette = {{
      {"idle", {240, 240, 240}},             // near white
      {"running", {250, 225, 200}},          // light blue
      {"exploring", {210, 245, 210}},        // light green
      {"repositioning", {180, 240, 250}},    // light yellow
      {"replanning", {190, 215, 255}},       // peach
      {"returning_home", {245, 210, 230}},   // lavender
      {"complete", {240, 235, 190}},         // light cyan
      {"stopped", {200, 200, 250}},          // light red
      {"local_exhausted", {175, 190, 210}},  // taupe
      {"aborted", {200, 180, 235}},          // pink
  }};
  for (const auto& [name, colour] : kPalette) {
    if (name == state) return colour;
  }
  return kOtherState;
}

void write_explored_volume_png(const std::vector<SeriesRow>& series, const std::string& path,
                               double reachable_volume_m3,
                               const std::vector<MissionStateEntry>& mission_states) {
  constexpr int kLeft = 80;
  constexpr int kRight = 80;
  constexpr int kTop = 50;
  constexpr int kBottom = 60;
  const int pw = kVolumePlotWidthPx - kLeft - kRight;
  const int ph = kVolumePlotHeightPx - kTop - kBottom;
  cv::Mat img(kVolumePlotHeightPx, kVolumePlotWidthPx, CV_8UC3, bgr(colors::kBackground));

  std::vector<SeriesRow> rows;
  rows.reserve(series.size());
  // Values beyond 1e12 (s, m^3) are nonsense and would overflow the ticks.
  constexpr double kLimit = 1e12;
  for (const SeriesRow& s : series) {
    if (std::abs(s.t_s) < kLimit && std::abs(s.explored_volume_m3) < kLimit) rows.push_back(s);
  }
  std::vector<MissionStateEntry> states;
  for (const MissionStateEntry& m : mission_states) {
    if (std::abs(m.t_s) < kLimit) states.push_back(m);
  }
  const double reachable =
      reachable_volume_m3 > 0.0 && reachable_volume_m3 < kLimit ? reachable_volume_m3 : 0.0;
  double t_max = 0.0;
  double v_max = reachable;
  for (const SeriesRow& s : rows) {
    t_max = std::max(t_max, s.t_s);
    v_max = std::max(v_max, s.explored_volume_m3);
  }
  for (const MissionStateEntry& m : states) t_max = std::max(t_max, m.t_s);
  const double t_end = t_max;  // the end of the data: where the last state's band ends
  if (!(t_max > 0.0)) t_max = 1.0;
  v_max = v_max > 0.0 ? 1.1 * v_max : 1.0;
  const double t_step = nice_step(t_max / 6.0);
  const double v_step = nice_step(v_max / 5.0);
  t_max = std::ceil(t_max / t_step) * t_step;
  v_max = std::ceil(v_max / v_step) * v_step;

  const auto to_px = [&](double t, double v) {
    return cv::Point(kLeft + static_cast<int>(std::lround(t / t_max * pw)),
                     kTop + ph - static_cast<int>(std::lround(v / v_max * ph)));
  };

  // Mission states: background bands, each from its change to the next one
  // (the last to the end of the data), under the grid and the curves.
  for (std::size_t i = 0; i < states.size(); ++i) {
    const double t1 = i + 1 < states.size() ? states[i + 1].t_s : t_end;
    const int u0 = std::clamp(to_px(states[i].t_s, 0.0).x, kLeft, kLeft + pw);
    const int u1 = std::clamp(to_px(t1, 0.0).x, kLeft, kLeft + pw);
    if (u1 > u0) {
      cv::rectangle(img, cv::Rect(u0, kTop, u1 - u0, ph),
                    bgr(colors::mission_state_colour(states[i].state)), cv::FILLED);
    }
  }

  // Grid, ticks and labels.
  for (double t = 0.0; t <= t_max + 1e-9 * t_max; t += t_step) {
    const cv::Point p = to_px(t, 0.0);
    cv::line(img, cv::Point(p.x, kTop), cv::Point(p.x, kTop + ph), kLightGrey, 1, cv::LINE_8);
    cv::line(img, p, cv::Point(p.x, p.y + 5), kBlack, 1, cv::LINE_8);
    const std::string s = fmt(t, 4);
    text(img, s, p.x - text_width(s) / 2, p.y + 20);
  }
  for (double v = 0.0; v <= v_max + 1e-9 * v_max; v += v_step) {
    const cv::Point p = to_px(0.0, v);
    cv::line(img, cv::Point(kLeft, p.y), cv::Point(kLeft + pw, p.y), kLightGrey, 1, cv::LINE_8);
    cv::line(img, cv::Point(p.x - 5, p.y), p, kBlack, 1, cv::LINE_8);
    const std::string s = fmt(v, 4);
    text(img, s, p.x - 8 - text_width(s), p.y + 5);
  }
  cv::rectangle(img, cv::Rect(kLeft, kTop, pw + 1, ph + 1), kBlack, 1, cv::LINE_8);
  text(img, "time [s]", kLeft + pw / 2 - text_width("time [s]") / 2, kTop + ph + 45);
  text(img, "explored volume [m^3]", 8, kTop - 12);

  // Reachable volume and the coverage axis (100 % at the reachable line).
  if (reachable > 0.0) {
    const int y = to_px(0.0, reachable).y;
    dashed_line(img, cv::Point(kLeft, y), cv::Point(kLeft + pw, y), bgr(colors::kReachableLine), 8);
    text(img, "reachable " + fmt(reachable, 4) + " m^3", kLeft + 6, y - 6,
         bgr(colors::kReachableLine));
    for (int pct = 0; pct <= 100; pct += 25) {
      const int yy = to_px(0.0, reachable * pct / 100.0).y;
      cv::line(img, cv::Point(kLeft + pw, yy), cv::Point(kLeft + pw + 5, yy), kBlack, 1,
               cv::LINE_8);
      text(img, std::to_string(pct), kLeft + pw + 9, yy + 5, bgr(colors::kCoverageCurve));
    }
    text(img, "coverage [%]", kLeft + pw - text_width("coverage [%]") + 70, kTop - 12,
         bgr(colors::kCoverageCurve));
  }

  // Curves.
  std::vector<cv::Point> volume;
  std::vector<cv::Point> covered;
  for (const SeriesRow& s : rows) {
    volume.push_back(to_px(s.t_s, s.explored_volume_m3));
    if (reachable > 0.0 && std::isfinite(s.coverage)) {
      covered.push_back(to_px(s.t_s, std::clamp(s.coverage, 0.0, 1.0) * reachable));
    }
  }
  if (covered.size() > 1)
    cv::polylines(img, covered, false, bgr(colors::kCoverageCurve), 2, cv::LINE_8);
  if (volume.size() > 1) {
    cv::polylines(img, volume, false, bgr(colors::kVolumeCurve), 2, cv::LINE_8);
  } else if (volume.size() == 1) {
    cv::circle(img, volume.front(), 3, bgr(colors::kVolumeCurve), cv::FILLED, cv::LINE_8);
  }

  // Title and key.
  std::string title = "explored volume over time";
  if (!rows.empty()) {
    const SeriesRow& last = rows.back();
    title += ": " + fmt(last.explored_volume_m3, 5) + " m^3 at " + fmt(last.t_s, 5) + " s";
    if (std::isfinite(last.coverage)) title += ", coverage " + fmt(100.0 * last.coverage, 4) + " %";
  } else {
    const std::string none = "no samples";
    text(img, none, kLeft + pw / 2 - text_width(none, 0.8) / 2, kTop + ph / 2, kGrey, 0.8);
  }
  text(img, title, kLeft, 25, kBlack, 0.55);
  const int kx = kLeft + 12;
  int ky = kTop + 20;
  // The states seen, in order of first appearance, flow in rows after the
  // curves' key, up to about half the plot's width; the key then sits on a
  // light box, readable over the bands.
  struct StateKey {
    std::string name;
    cv::Point at;  // the swatch's lower-left corner, the text's baseline
  };
  std::vector<StateKey> state_keys;
  constexpr int kRowPx = 18;
  constexpr int kSwatchPx = 14;
  int key_right = kx + 30 + text_width(reachable > 0.0 ? "covered reachable volume (coverage)"
                                                       : "explored volume");
  {
    const int wrap = kx + pw / 2 + 60;
    int x = kx;
    int y = ky + (reachable > 0.0 ? 2 : 1) * kRowPx;
    for (const MissionStateEntry& m : states) {
      const bool known = std::any_of(state_keys.begin(), state_keys.end(),
                                     [&](const StateKey& k) { return k.name == m.state; });
      if (known) continue;
      const int w = kSwatchPx + 4 + text_width(m.state);
      if (x > kx && x + w > wrap) {
        x = kx;
        y += kRowPx;
      }
      state_keys.push_back({m.state, cv::Point(x, y)});
      key_right = std::max(key_right, x + w);
      x += w + 14;
    }
  }
  if (!state_keys.empty()) {
    const cv::Rect box = cv::Rect(cv::Point(kx - 8, kTop + 6),
                                  cv::Point(key_right + 8, state_keys.back().at.y + 8)) &
                         cv::Rect(kLeft + 1, kTop + 1, pw - 1, ph - 1);
    cv::Mat under = img(box);
    under.convertTo(under, -1, 0.2, 0.8 * 255.0);  // 80 % white over what is drawn
    cv::rectangle(img, box, kGrey, 1, cv::LINE_8);
  }
  cv::line(img, cv::Point(kx, ky - 4), cv::Point(kx + 24, ky - 4), bgr(colors::kVolumeCurve), 2,
           cv::LINE_8);
  text(img, "explored volume", kx + 30, ky);
  if (reachable > 0.0) {
    ky += kRowPx;
    cv::line(img, cv::Point(kx, ky - 4), cv::Point(kx + 24, ky - 4), bgr(colors::kCoverageCurve), 2,
             cv::LINE_8);
    text(img, "covered reachable volume (coverage)", kx + 30, ky);
  }
  for (const StateKey& k : state_keys) {
    const cv::Rect swatch(k.at.x, k.at.y - 11, kSwatchPx, 12);
    cv::rectangle(img, swatch, bgr(colors::mission_state_colour(k.name)), cv::FILLED);
    cv::rectangle(img, swatch, kGrey, 1, cv::LINE_8);
    text(img, k.name, k.at.x + kSwatchPx + 4, k.at.y);
  }
  write_png(img, path);
}

}  // namespace stage::sim
