// Simulator ground truth: OcTree queries, .bt + sidecar YAML I/O and the
// reachable free volume (world.hpp, docs/simulator.md).
#include "stage/sim/world.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "stage/core/config.hpp"

namespace stage::sim {
namespace {

octomap::point3d to_point(const Eigen::Vector3d& p) {
  return {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())};
}

void check_resolution(double resolution_m) {
  if (!(resolution_m >= 0.01 && resolution_m <= 1.0)) {
    throw std::invalid_argument("world: resolution must be within [0.01, 1] m");
  }
}

std::string fmt_vec(const Eigen::Vector3d& v) {
  std::ostringstream os;
  os << std::setprecision(10) << '[' << v.x() << ", " << v.y() << ", " << v.z() << ']';
  return os.str();
}

std::string json_vec(const Eigen::Vector3d& v) {
  std::ostringstream os;
  os << std::setprecision(10) << '[' << v.x() << ',' << v.y() << ',' << v.z() << ']';
  return os.str();
}

std::string first_line(const std::string& s) {
  const auto pos = s.find('\n');
  return pos == std::string::npos ? s : s.substr(0, pos);
}

void read_vec3(core::config::Node& node, std::string_view key, Eigen::Vector3d& out) {
  std::vector<double> v;
  node.get(key, v, 3);
  if (v.size() == 3) out = Eigen::Vector3d(v[0], v[1], v[2]);
}

void read_meta(core::config::Node& root, WorldMeta& meta) {
  std::int64_t version = 1;
  root.get("format_version", version, {1, 1});
  root.get("type", meta.type);
  std::int64_t seed = 0;
  root.get("seed", seed, {0, std::nullopt});
  meta.seed = static_cast<std::uint64_t>(seed);
  root.get("resolution_m", meta.resolution_m, {0.0, 1.0});
  root.get("total_length_m", meta.total_length_m, {0.0, std::nullopt});
  root.get("narrowest_passage_m", meta.narrowest_passage_m, {0.0, std::nullopt});
  if (root.has("start")) {
    auto& s = root.child("start");
    meta.has_start = true;
    read_vec3(s, "position_m", meta.start.position_m);
    s.get("yaw_rad", meta.start.yaw_rad, {-10.0, 10.0});
  }
  if (root.has("bounds")) {
    auto& b = root.child("bounds");
    meta.has_bounds = true;
    read_vec3(b, "min_m", meta.bounds.min_m);
    read_vec3(b, "max_m", meta.bounds.max_m);
  }
  root.for_each("regions", [&](core::config::Node& r, std::size_t) {
    Region region;
    r.require("name");
    r.get("name", region.name);
    r.get("kind", region.kind);
    read_vec3(r, "min_m", region.box.min_m);
    read_vec3(r, "max_m", region.box.max_m);
    meta.regions.push_back(region);
  });
}

}  // namespace

World::World(double resolution_m) : resolution_m_(resolution_m) {
  check_resolution(resolution_m);
  tree_ = std::make_unique<octomap::OcTree>(resolution_m);
  meta_.resolution_m = resolution_m;
  occupied_log_odds_ = tree_->getClampingThresMaxLog();
  free_log_odds_ = tree_->getClampingThresMinLog();
}

World::World(std::unique_ptr<octomap::OcTree> tree, WorldMeta meta)
    : tree_(std::move(tree)), meta_(std::move(meta)) {
  if (!tree_) throw std::invalid_argument("world: null tree");
  resolution_m_ = tree_->getResolution();
  check_resolution(resolution_m_);
  meta_.resolution_m = resolution_m_;
  occupied_log_odds_ = tree_->getClampingThresMaxLog();
  free_log_odds_ = tree_->getClampingThresMinLog();
}

World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;
World::~World() = default;

std::string World::sidecar_path(const std::string& bt_path) {
  std::filesystem::path p(bt_path);
  p.replace_extension(".yaml");
  return p.string();
}

World World::load(const std::string& bt_path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(bt_path, ec)) {
    throw std::runtime_error("cannot open world file '" + bt_path + "'");
  }
  std::ifstream in(bt_path, std::ios::binary);
  std::string header;
  std::getline(in, header);
  if (header.rfind("# Octomap OcTree binary file", 0) != 0) {
    throw std::runtime_error("'" + bt_path + "' is not an OctoMap binary (.bt) file");
  }
  in.seekg(0);
  auto tree = std::make_unique<octomap::OcTree>(0.1);
  if (!tree->readBinary(in) || tree->getResolution() <= 0.0) {
    throw std::runtime_error("'" + bt_path + "' is a corrupt OctoMap binary file");
  }
  if (!(tree->getResolution() >= 0.01 && tree->getResolution() <= 1.0)) {
    throw std::runtime_error("'" + bt_path + "': resolution outside [0.01, 1] m");
  }
  WorldMeta meta;
  const std::string side = sidecar_path(bt_path);
  if (std::filesystem::is_regular_file(side, ec)) {
    try {
      core::config::load_file(side, [&](core::config::Node& root) { read_meta(root, meta); });
    } catch (const std::exception& e) {
      throw std::runtime_error("bad world sidecar: " + first_line(e.what()));
    }
  }
  return World(std::move(tree), std::move(meta));
}

void World::save(const std::string& bt_path) const {
  if (!tree_->writeBinaryConst(bt_path)) {
    throw std::runtime_error("cannot write world file '" + bt_path + "'");
  }
  std::ostringstream os;
  os << std::setprecision(10);
  os << "# stage_world sidecar (docs/simulator.md)\n";
  os << "format_version: 1\n";
  os << "type: " << meta_.type << "\n";
  os << "seed: " << meta_.seed << "\n";
  os << "resolution_m: " << resolution_m_ << "\n";
  os << "total_length_m: " << meta_.total_length_m << "\n";
  os << "narrowest_passage_m: " << meta_.narrowest_passage_m << "\n";
  if (meta_.has_start) {
    os << "start:\n  position_m: " << fmt_vec(meta_.start.position_m)
       << "\n  yaw_rad: " << meta_.start.yaw_rad << "\n";
  }
  if (meta_.has_bounds) {
    os << "bounds:\n  min_m: " << fmt_vec(meta_.bounds.min_m)
       << "\n  max_m: " << fmt_vec(meta_.bounds.max_m) << "\n";
  }
  if (!meta_.regions.empty()) {
    os << "regions:\n";
    for (const auto& r : meta_.regions) {
      os << "  - name: " << r.name << "\n    kind: " << r.kind
         << "\n    min_m: " << fmt_vec(r.box.min_m) << "\n    max_m: " << fmt_vec(r.box.max_m)
         << "\n";
    }
  }
  std::ofstream out(sidecar_path(bt_path));
  out << os.str();
  if (!out) throw std::runtime_error("cannot write sidecar '" + sidecar_path(bt_path) + "'");
}

void World::set_occupied(const Eigen::Vector3d& p, bool occupied) {
  tree_->setNodeValue(to_point(p), occupied ? occupied_log_odds_ : free_log_odds_, true);
}

std::size_t World::set_box(const Box& box, bool occupied, std::vector<octomap::OcTreeKey>* changed_keys) {
  octomap::OcTreeKey lo;
  octomap::OcTreeKey hi;
  if (!tree_->coordToKeyChecked(to_point(box.min_m), lo) ||
      !tree_->coordToKeyChecked(to_point(box.max_m), hi)) {
    return 0;
  }
  std::size_t changed = 0;
  for (unsigned x = lo[0]; x <= hi[0]; ++x) {
    for (unsigned y = lo[1]; y <= hi[1]; ++y) {
      for (unsigned z = lo[2]; z <= hi[2]; ++z) {
        const octomap::OcTreeKey key(static_cast<octomap::key_type>(x),
                                     static_cast<octomap::key_type>(y),
                                     static_cast<octomap::key_type>(z));
        const octomap::point3d c = tree_->keyToCoord(key);
        const Eigen::Vector3d ce(c.x(), c.y(), c.z());
        if (!box.contains(ce)) continue;
        const octomap::OcTreeNode* n = tree_->search(key);
        const bool was = n != nullptr && tree_->isNodeOccupied(n);
        if (was == occupied) continue;
        tree_->setNodeValue(key, occupied ? occupied_log_odds_ : free_log_odds_, true);
        if (changed_keys != nullptr) changed_keys->push_back(key);
        ++changed;
      }
    }
  }
  finish_edits();
  return changed;
}

void World::set_keys(const std::vector<octomap::OcTreeKey>& keys, bool occupied) {
  for (const auto& key : keys) {
    tree_->setNodeValue(key, occupied ? occupied_log_odds_ : free_log_odds_, true);
  }
  finish_edits();
}

void World::finish_edits() {
  tree_->updateInnerOccupancy();
  tree_->prune();
}

bool World::is_occupied(const Eigen::Vector3d& p) const noexcept {
  octomap::OcTreeKey key;
  if (!tree_->coordToKeyChecked(to_point(p), key)) return false;
  const octomap::OcTreeNode* n = tree_->search(key);
  return n != nullptr && tree_->isNodeOccupied(n);
}

std::optional<RayHit> World::cast_ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                                      double max_range_m) const noexcept {
  octomap::point3d end;
  if (!tree_->castRay(to_point(origin), to_point(dir), end, true, max_range_m)) {
    return std::nullopt;
  }
  // Entry into the hit voxel by the slab method; the entry face gives the normal.
  const double h = 0.5 * resolution_m_;
  const Eigen::Vector3d c(end.x(), end.y(), end.z());
  double t_entry = -std::numeric_limits<double>::infinity();
  int axis = -1;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(dir[i]) < 1e-12) continue;
    const double t0 = (c[i] - h - origin[i]) / dir[i];
    const double t1 = (c[i] + h - origin[i]) / dir[i];
    const double t_near = std::min(t0, t1);
    if (t_near > t_entry) {
      t_entry = t_near;
      axis = i;
    }
  }
  RayHit hit;
  hit.distance_m = std::max(0.0, t_entry);
  if (hit.distance_m > max_range_m) return std::nullopt;
  if (axis >= 0) hit.normal[axis] = dir[axis] > 0.0 ? -1.0 : 1.0;
  return hit;
}

bool World::line_of_sight(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept {
  const Eigen::Vector3d d = b - a;
  const double len = d.norm();
  if (len < 1e-9) return !is_occupied(a);
  const auto hit = cast_ray(a, d / len, len);
  return !hit.has_value() || hit->distance_m >= len - 1e-6;
}

std::optional<double> World::ground_height(double x_m, double y_m, double z_from_m,
                                           double max_drop_m) const noexcept {
  octomap::OcTreeKey key;
  if (!tree_->coordToKeyChecked(octomap::point3d(static_cast<float>(x_m), static_cast<float>(y_m),
                                                 static_cast<float>(z_from_m)),
                                key)) {
    return std::nullopt;
  }
  const auto steps = static_cast<int>(std::ceil(max_drop_m / resolution_m_));
  for (int i = 0; i <= steps && key[2] > 0; ++i) {
    const octomap::OcTreeNode* n = tree_->search(key);
    if (n != nullptr && tree_->isNodeOccupied(n)) {
      return static_cast<double>(tree_->keyToCoord(key[2])) + 0.5 * resolution_m_;
    }
    key[2] = static_cast<octomap::key_type>(key[2] - 1);
  }
  return std::nullopt;
}

bool World::sphere_collides(const Eigen::Vector3d& centre, double radius_m) const noexcept {
  const Eigen::Vector3d r(radius_m, radius_m, radius_m);
  octomap::OcTreeKey lo;
  octomap::OcTreeKey hi;
  if (!tree_->coordToKeyChecked(to_point(centre - r), lo) ||
      !tree_->coordToKeyChecked(to_point(centre + r), hi)) {
    return true;  // outside the representable world: treat as solid
  }
  const double h = 0.5 * resolution_m_;
  for (unsigned x = lo[0]; x <= hi[0]; ++x) {
    for (unsigned y = lo[1]; y <= hi[1]; ++y) {
      for (unsigned z = lo[2]; z <= hi[2]; ++z) {
        const octomap::OcTreeKey key(static_cast<octomap::key_type>(x),
                                     static_cast<octomap::key_type>(y),
                                     static_cast<octomap::key_type>(z));
        const octomap::point3d c = tree_->keyToCoord(key);
        const Eigen::Vector3d ce(c.x(), c.y(), c.z());
        const Eigen::Vector3d lo_c = ce - Eigen::Vector3d::Constant(h);
        const Eigen::Vector3d hi_c = ce + Eigen::Vector3d::Constant(h);
        const Eigen::Vector3d closest = centre.cwiseMax(lo_c).cwiseMin(hi_c);
        if ((closest - centre).squaredNorm() > radius_m * radius_m) continue;
        const octomap::OcTreeNode* n = tree_->search(key);
        if (n != nullptr && tree_->isNodeOccupied(n)) return true;
      }
    }
  }
  return false;
}

bool World::cylinder_collides(const Eigen::Vector3d& base, double radius_m, double z_low_m,
                              double z_high_m) const noexcept {
  const Eigen::Vector3d lo_p(base.x() - radius_m, base.y() - radius_m, base.z() + z_low_m);
  const Eigen::Vector3d hi_p(base.x() + radius_m, base.y() + radius_m, base.z() + z_high_m);
  octomap::OcTreeKey lo;
  octomap::OcTreeKey hi;
  if (!tree_->coordToKeyChecked(to_point(lo_p), lo) ||
      !tree_->coordToKeyChecked(to_point(hi_p), hi)) {
    return true;
  }
  const double h = 0.5 * resolution_m_;
  for (unsigned x = lo[0]; x <= hi[0]; ++x) {
    for (unsigned y = lo[1]; y <= hi[1]; ++y) {
      const octomap::point3d cxy = tree_->keyToCoord(octomap::OcTreeKey(
          static_cast<octomap::key_type>(x), static_cast<octomap::key_type>(y), lo[2]));
      const double dx = std::max(std::abs(static_cast<double>(cxy.x()) - base.x()) - h, 0.0);
      const double dy = std::max(std::abs(static_cast<double>(cxy.y()) - base.y()) - h, 0.0);
      if (dx * dx + dy * dy > radius_m * radius_m) continue;
      for (unsigned z = lo[2]; z <= hi[2]; ++z) {
        const octomap::OcTreeNode* n = tree_->search(octomap::OcTreeKey(
            static_cast<octomap::key_type>(x), static_cast<octomap::key_type>(y),
            static_cast<octomap::key_type>(z)));
        if (n != nullptr && tree_->isNodeOccupied(n)) return true;
      }
    }
  }
  return false;
}

Box World::occupied_bounds() const {
  Box b;
  b.min_m = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  b.max_m = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  bool any = false;
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    if (!tree_->isNodeOccupied(*it)) continue;
    const octomap::point3d c = it.getCoordinate();
    const double h = 0.5 * it.getSize();
    const Eigen::Vector3d ce(c.x(), c.y(), c.z());
    b.min_m = b.min_m.cwiseMin((ce.array() - h).matrix());
    b.max_m = b.max_m.cwiseMax((ce.array() + h).matrix());
    any = true;
  }
  if (!any) return Box{};
  return b;
}

Box World::effective_bounds() const { return meta_.has_bounds ? meta_.bounds : occupied_bounds(); }

double World::reachable_free_volume_m3(const Eigen::Vector3d& start, const Box& bounds,
                                       Eigen::Vector3d* used_start) const {
  return static_cast<double>(reachable_volume_cells(start, bounds, used_start).size()) *
         kVolumeCellM * kVolumeCellM * kVolumeCellM;
}

ReachableVoxels World::reachable_voxels(const Eigen::Vector3d& start, const Box& bounds) const {
  ReachableVoxels out;
  // 1. Occupancy of the fine voxels inside the bounds, as a dense bitset.
  const Eigen::Vector3d extent = bounds.max_m - bounds.min_m;
  if ((extent.array() <= 0.0).any()) return out;
  octomap::OcTreeKey k_lo;
  octomap::OcTreeKey k_hi;
  if (!tree_->coordToKeyChecked(to_point(bounds.min_m), k_lo) ||
      !tree_->coordToKeyChecked(to_point(bounds.max_m), k_hi)) {
    throw std::runtime_error("world: bounds outside the representable tree");
  }
  const std::int64_t nx = std::int64_t{k_hi[0]} - k_lo[0] + 1;
  const std::int64_t ny = std::int64_t{k_hi[1]} - k_lo[1] + 1;
  const std::int64_t nz = std::int64_t{k_hi[2]} - k_lo[2] + 1;
  const std::int64_t total = nx * ny * nz;
  if (total > 2'000'000'000LL) {  // two bitsets of 250 MB
    throw std::runtime_error("world: bounds too large for the volume flood fill");
  }
  out.key_lo = k_lo;
  out.dims[0] = nx;
  out.dims[1] = ny;
  out.dims[2] = nz;
  std::vector<bool> blocked(static_cast<std::size_t>(total), false);
  std::vector<bool>& seen = out.reached;
  seen.assign(static_cast<std::size_t>(total), false);
  auto index = [&](std::int64_t i, std::int64_t j, std::int64_t k) {
    return static_cast<std::size_t>((k * ny + j) * nx + i);
  };
  const unsigned max_depth = tree_->getTreeDepth();
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    if (!tree_->isNodeOccupied(*it)) continue;
    const octomap::OcTreeKey key = it.getKey();
    const auto side = static_cast<std::int64_t>(1) << (max_depth - it.getDepth());
    // Key of the node's lowest voxel: the key with the low bits cleared.
    std::int64_t lo[3];
    for (int a = 0; a < 3; ++a) lo[a] = (std::int64_t{key[a]} & ~(side - 1)) - k_lo[a];
    const std::int64_t i0 = std::max<std::int64_t>(lo[0], 0);
    const std::int64_t i1 = std::min<std::int64_t>(lo[0] + side - 1, nx - 1);
    const std::int64_t j0 = std::max<std::int64_t>(lo[1], 0);
    const std::int64_t j1 = std::min<std::int64_t>(lo[1] + side - 1, ny - 1);
    const std::int64_t z0 = std::max<std::int64_t>(lo[2], 0);
    const std::int64_t z1 = std::min<std::int64_t>(lo[2] + side - 1, nz - 1);
    for (std::int64_t k = z0; k <= z1; ++k) {
      for (std::int64_t j = j0; j <= j1; ++j) {
        for (std::int64_t i = i0; i <= i1; ++i) blocked[index(i, j, k)] = true;
      }
    }
  }
  // 2. Start voxel: the one holding `start`, else the first free one above it
  //    (up to 1 m: the start pose sits on the floor surface).
  std::int64_t s[3] = {-1, -1, -1};
  for (double dz = 0.0; dz <= 1.0 + 1e-9; dz += 0.5 * resolution_m_) {
    octomap::OcTreeKey k;
    if (!tree_->coordToKeyChecked(to_point(start + Eigen::Vector3d(0, 0, dz)), k)) continue;
    const std::int64_t i = std::int64_t{k[0]} - k_lo[0];
    const std::int64_t j = std::int64_t{k[1]} - k_lo[1];
    const std::int64_t l = std::int64_t{k[2]} - k_lo[2];
    if (i < 0 || j < 0 || l < 0 || i >= nx || j >= ny || l >= nz) continue;
    if (!blocked[index(i, j, l)]) {
      s[0] = i;
      s[1] = j;
      s[2] = l;
      break;
    }
  }
  if (s[0] < 0) return out;
  const octomap::OcTreeKey start_key(static_cast<octomap::key_type>(s[0] + k_lo[0]),
                                     static_cast<octomap::key_type>(s[1] + k_lo[1]),
                                     static_cast<octomap::key_type>(s[2] + k_lo[2]));
  const octomap::point3d c = tree_->keyToCoord(start_key);
  out.start_m = Eigen::Vector3d(c.x(), c.y(), c.z());
  out.has_start = true;
  // 3. 6-connected flood fill of free voxels.
  std::vector<std::size_t>& queue = out.order;
  queue.push_back(index(s[0], s[1], s[2]));
  seen[queue.back()] = true;
  std::size_t head = 0;
  const std::int64_t plane = nx * ny;
  while (head < queue.size()) {
    const auto id = static_cast<std::int64_t>(queue[head++]);
    const std::int64_t k = id / plane;
    const std::int64_t j = (id % plane) / nx;
    const std::int64_t i = id % nx;
    const std::int64_t nb[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k},
                                   {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
    for (const auto& n : nb) {
      if (n[0] < 0 || n[1] < 0 || n[2] < 0 || n[0] >= nx || n[1] >= ny || n[2] >= nz) continue;
      const std::size_t nid = index(n[0], n[1], n[2]);
      if (seen[nid] || blocked[nid]) continue;
      seen[nid] = true;
      queue.push_back(nid);
    }
  }
  return out;
}

bool ReachableVoxels::contains(const octomap::OcTreeKey& key) const noexcept {
  std::int64_t g[3];
  for (int a = 0; a < 3; ++a) {
    g[a] = std::int64_t{key[static_cast<unsigned>(a)]} - key_lo[static_cast<unsigned>(a)];
    if (g[a] < 0 || g[a] >= dims[a]) return false;
  }
  return reached[static_cast<std::size_t>((g[2] * dims[1] + g[1]) * dims[0] + g[0])];
}

std::vector<Eigen::Vector3i> World::reachable_volume_cells(const Eigen::Vector3d& start,
                                                           const Box& bounds,
                                                           Eigen::Vector3d* used_start) const {
  std::vector<Eigen::Vector3i> reached_cells;
  const ReachableVoxels voxels = reachable_voxels(start, bounds);
  if (!voxels.has_start) return reached_cells;
  if (used_start != nullptr) *used_start = voxels.start_m;
  // Every reached voxel marks the kVolumeCellM cell (aligned to bounds.min)
  // holding its centre.
  const Eigen::Vector3d extent = bounds.max_m - bounds.min_m;
  const auto cx = static_cast<std::int64_t>(std::ceil(extent.x() / kVolumeCellM)) + 1;
  const auto cy = static_cast<std::int64_t>(std::ceil(extent.y() / kVolumeCellM)) + 1;
  const auto cz = static_cast<std::int64_t>(std::ceil(extent.z() / kVolumeCellM)) + 1;
  std::vector<bool> cell(static_cast<std::size_t>(cx * cy * cz), false);
  const octomap::point3d origin = tree_->keyToCoord(voxels.key_lo);
  const Eigen::Vector3d o(origin.x(), origin.y(), origin.z());
  const std::int64_t nx = voxels.dims[0];
  const std::int64_t plane = nx * voxels.dims[1];
  for (const std::size_t id_u : voxels.order) {
    const auto id = static_cast<std::int64_t>(id_u);
    const std::int64_t k = id / plane;
    const std::int64_t j = (id % plane) / nx;
    const std::int64_t i = id % nx;
    const Eigen::Vector3d centre =
        o + resolution_m_ * Eigen::Vector3d(static_cast<double>(i), static_cast<double>(j),
                                            static_cast<double>(k));
    const Eigen::Vector3d q = (centre - bounds.min_m) / kVolumeCellM;
    const auto ci = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(q.x())), 0, cx - 1);
    const auto cj = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(q.y())), 0, cy - 1);
    const auto ck = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(q.z())), 0, cz - 1);
    const auto cid = static_cast<std::size_t>((ck * cy + cj) * cx + ci);
    if (!cell[cid]) {
      cell[cid] = true;
      reached_cells.emplace_back(static_cast<int>(ci), static_cast<int>(cj), static_cast<int>(ck));
    }
  }
  return reached_cells;
}

WorldInfo World::info() const {
  WorldInfo info;
  info.nodes = tree_->size();
  info.leaf_nodes = tree_->getNumLeafNodes();
  const double res3 = resolution_m_ * resolution_m_ * resolution_m_;
  double occ = 0.0;
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    if (!tree_->isNodeOccupied(*it)) continue;
    const double s = it.getSize();
    occ += s * s * s / res3;
  }
  info.occupied_voxels = static_cast<std::size_t>(std::llround(occ));
  const Box b = effective_bounds();
  info.min_m = b.min_m;
  info.max_m = b.max_m;
  info.resolution_m = resolution_m_;
  const Eigen::Vector3d start = meta_.has_start ? meta_.start.position_m : b.centre();
  info.reachable_free_volume_m3 = reachable_free_volume_m3(start, b, &info.flood_start_m);
  return info;
}

std::string World::to_json(const WorldInfo& info) {
  std::ostringstream os;
  os << std::setprecision(10);
  os << "{\"nodes\":" << info.nodes << ",\"leaf_nodes\":" << info.leaf_nodes
     << ",\"occupied_voxels\":" << info.occupied_voxels << ",\"bounds\":{\"min_m\":"
     << json_vec(info.min_m) << ",\"max_m\":" << json_vec(info.max_m)
     << "},\"resolution_m\":" << info.resolution_m
     << ",\"reachable_free_volume_m3\":" << info.reachable_free_volume_m3
     << ",\"volume_cell_m\":" << kVolumeCellM << ",\"flood_start_m\":"
     << json_vec(info.flood_start_m) << "}";
  return os.str();
}

}  // namespace stage::sim
