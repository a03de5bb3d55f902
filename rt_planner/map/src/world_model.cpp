// World model: M_G on OctoMap, the rolling local grid M_L, incremental
// frontiers, gain and planner queries (docs/world_model.md; STAGE steps 1,
// 2, 4, 5, 7).
#include "stage/map/world_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <sys/mman.h>

#include "ray_walk.hpp"

namespace stage::map {

namespace {

// Conservative bytes per OcTree node for the memory cap: 16 B per node plus
// one 8-pointer child array (64 B) per inner node, with up to half of the
// nodes inner in sparse maps. memory_usage_bytes() gives the exact figure.
constexpr std::size_t kBytesPerNodeEstimate = 48;

octomap::point3d to_point(const Eigen::Vector3f& v) { return octomap::point3d(v.x(), v.y(), v.z()); }

octomap::OcTreeKey offset_key(const octomap::OcTreeKey& k, const std::array<std::int16_t, 3>& d) noexcept {
  return octomap::OcTreeKey(static_cast<octomap::key_type>(k.k[0] + d[0]),
                            static_cast<octomap::key_type>(k.k[1] + d[1]),
                            static_cast<octomap::key_type>(k.k[2] + d[2]));
}

}  // namespace

Occupancy classify(const octomap::OcTree& tree, const octomap::OcTreeKey& key) noexcept {
  const octomap::OcTreeNode* node = tree.search(key);
  if (node == nullptr) return Occupancy::kUnknown;
  return tree.isNodeOccupied(node) ? Occupancy::kOccupied : Occupancy::kFree;
}

WorldModel::WorldModel(const MapConfig& config)
    : config_(config), frontiers_(config.max_frontiers), cluster_visited_(config.max_frontiers) {
  validate(config_);
  tree_ = std::make_unique<octomap::OcTree>(config_.resolution_m);
  tree_->setProbHit(config_.prob_hit);
  tree_->setProbMiss(config_.prob_miss);
  tree_->setClampingThresMin(config_.clamp_min);
  tree_->setClampingThresMax(config_.clamp_max);
  tree_->setOccupancyThres(config_.occupancy_threshold);
  hit_log_ = tree_->getProbHitLog();
  miss_log_ = tree_->getProbMissLog();
  clamp_min_log_ = tree_->getClampingThresMinLog();
  clamp_max_log_ = tree_->getClampingThresMaxLog();
  occ_log_ = tree_->getOccupancyThresLog();

  const double res = config_.resolution_m;
  // Dimensions rounded up to whole 8x8x8 bricks.
  const auto cells = [&](double m) {
    const auto c = static_cast<std::uint32_t>(std::ceil(m / res - 1e-9));
    return (c + kBrick - 1) / kBrick * kBrick;
  };
  dims_ = {cells(config_.window_x_m), cells(config_.window_y_m), cells(config_.window_z_m)};
  const std::size_t n = std::size_t{dims_[0]} * dims_[1] * dims_[2];
  cells_.assign(n, Cell{});
  stamps_.assign(n, 0);
  // Huge pages for the hot arrays where the kernel allows it (THP madvise).
  for (const auto& [p, bytes] : {std::pair<void*, std::size_t>{cells_.data(), n * sizeof(Cell)},
                                 std::pair<void*, std::size_t>{stamps_.data(), n * sizeof(std::uint16_t)}}) {
    const auto page = static_cast<std::uintptr_t>(2u << 20);
    const auto begin = (reinterpret_cast<std::uintptr_t>(p) + page - 1) & ~(page - 1);
    const auto end = (reinterpret_cast<std::uintptr_t>(p) + bytes) & ~(page - 1);
    if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
  }
  // Brick layout: index = brick(bx, by, bz) * 512 + (lx * 64 + ly * 8 + lz), a
  // sum of one term per axis, so a ray's consecutive voxels share cache lines.
  const std::uint32_t brick_cells = kBrick * kBrick * kBrick;
  const std::uint32_t bricks_y = dims_[1] / kBrick;
  const std::uint32_t bricks_z = dims_[2] / kBrick;
  xoff_.resize(65536);
  yoff_.resize(65536);
  zoff_.resize(65536);
  for (std::uint32_t k = 0; k < 65536; ++k) {
    const std::uint32_t wx = k % dims_[0];
    const std::uint32_t wy = k % dims_[1];
    const std::uint32_t wz = k % dims_[2];
    xoff_[k] = (wx / kBrick) * bricks_y * bricks_z * brick_cells + (wx % kBrick) * kBrick * kBrick;
    yoff_[k] = (wy / kBrick) * bricks_z * brick_cells + (wy % kBrick) * kBrick;
    zoff_[k] = (wz / kBrick) * brick_cells + wz % kBrick;
  }
  // Worst-case capacities, reserved once: pages are committed only when used.
  touched_.reserve(n);
  dirty_.reserve(n);
  checked_.reserve(n);
  changed_.reserve(n + 2 * config_.max_outside_keys);
  flush_buf_.reserve(n);
  flush_tmp_.reserve(n);
  radix_count_.assign(65536, 0);
  outside_free_.reserve(config_.max_outside_keys);
  outside_hit_.reserve(config_.max_outside_keys);
  rays_.resize(config_.max_points_per_scan);
  cluster_queue_.reserve(config_.max_frontiers);
  sphere_memo_.assign(kSphereMemoSlots, SphereMemo{});
  node_cap_ = std::min(config_.max_tree_nodes, config_.max_memory_mb * (std::size_t{1} << 20) / kBytesPerNodeEstimate);
  build_offsets();
}

WorldModel::~WorldModel() = default;

void WorldModel::build_offsets() {
  neighbours_.clear();
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz) {
        const int manhattan = std::abs(dx) + std::abs(dy) + std::abs(dz);
        if (manhattan == 0) continue;
        if (config_.frontier_connectivity == Connectivity::k6 && manhattan != 1) continue;
        neighbours_.push_back({static_cast<std::int16_t>(dx), static_cast<std::int16_t>(dy), static_cast<std::int16_t>(dz)});
      }
  const double res = config_.resolution_m;
  // Gain sphere: voxel centres within the radius.
  const int g = static_cast<int>(std::ceil(config_.gain_radius_m / res));
  const double g2 = (config_.gain_radius_m / res) * (config_.gain_radius_m / res);
  gain_offsets_.clear();
  for (int dx = -g; dx <= g; ++dx)
    for (int dy = -g; dy <= g; ++dy)
      for (int dz = -g; dz <= g; ++dz)
        if (double(dx * dx + dy * dy + dz * dz) <= g2)
          gain_offsets_.push_back({static_cast<std::int16_t>(dx), static_cast<std::int16_t>(dy), static_cast<std::int16_t>(dz)});
  // The same sphere as z-runs per (dx, dy) column, for the in-window fast path.
  gain_spans_.clear();
  for (int dx = -g; dx <= g; ++dx)
    for (int dy = -g; dy <= g; ++dy) {
      int h = -1;
      while (double((dx * dx + dy * dy + (h + 1) * (h + 1))) <= g2) ++h;
      if (h >= 0)
        gain_spans_.push_back({static_cast<std::int16_t>(dx), static_cast<std::int16_t>(dy), static_cast<std::int16_t>(h)});
    }
  gain_reach_ = g;
  // Robot sphere, conservative: every voxel whose closest point lies within
  // the radius of the sample voxel's centre.
  const double rr = config_.robot_radius_m / res;
  const int r = static_cast<int>(std::ceil(rr + 0.5));
  robot_offsets_.clear();
  for (int dx = -r; dx <= r; ++dx)
    for (int dy = -r; dy <= r; ++dy)
      for (int dz = -r; dz <= r; ++dz) {
        const double cx = std::max(std::abs(dx) - 0.5, 0.0);
        const double cy = std::max(std::abs(dy) - 0.5, 0.0);
        const double cz = std::max(std::abs(dz) - 0.5, 0.0);
        if (cx * cx + cy * cy + cz * cz <= rr * rr + 1e-9)
          robot_offsets_.push_back({static_cast<std::int16_t>(dx), static_cast<std::int16_t>(dy), static_cast<std::int16_t>(dz)});
      }
}

octomap::OcTreeKey WorldModel::key_of(std::uint32_t idx) const noexcept {
  const std::uint32_t brick = idx / (kBrick * kBrick * kBrick);
  const std::uint32_t local = idx % (kBrick * kBrick * kBrick);
  const std::uint32_t bricks_y = dims_[1] / kBrick;
  const std::uint32_t bricks_z = dims_[2] / kBrick;
  const std::uint32_t w[3] = {(brick / (bricks_y * bricks_z)) * kBrick + local / (kBrick * kBrick),
                              ((brick / bricks_z) % bricks_y) * kBrick + (local / kBrick) % kBrick,
                              (brick % bricks_z) * kBrick + local % kBrick};
  octomap::OcTreeKey k;
  for (int i = 0; i < 3; ++i) {
    const auto n = static_cast<int>(dims_[static_cast<std::size_t>(i)]);
    const int o = origin_[static_cast<std::size_t>(i)];
    const int shift = ((static_cast<int>(w[i]) - o % n) % n + n) % n;
    k.k[i] = static_cast<octomap::key_type>(o + shift);
  }
  return k;
}

Eigen::Vector3d WorldModel::key_center(const octomap::OcTreeKey& k) const noexcept {
  return {tree_->keyToCoord(k.k[0]), tree_->keyToCoord(k.k[1]), tree_->keyToCoord(k.k[2])};
}

void WorldModel::load(std::uint32_t idx, const octomap::OcTreeKey& k) const noexcept {
  // M_L bricks are the 8x8x8 key blocks of tree depth 13. When M_G has no
  // node there, the whole block is unknown: load its cells in one go instead
  // of one full tree descent each (most first touches are in unseen space).
  if (tree_->search(k, tree_->getTreeDepth() - 3) == nullptr) {
    const auto base = [&](int i) { return static_cast<int>(k.k[i]) & ~static_cast<int>(kBrick - 1); };
    const int bx = base(0), by = base(1), bz = base(2);
    for (int x = bx; x < bx + static_cast<int>(kBrick); ++x)
      for (int y = by; y < by + static_cast<int>(kBrick); ++y)
        for (int z = bz; z < bz + static_cast<int>(kBrick); ++z) {
          const octomap::OcTreeKey kk(static_cast<octomap::key_type>(x), static_cast<octomap::key_type>(y),
                                      static_cast<octomap::key_type>(z));
          if (!in_window(kk)) continue;
          Cell& c = cells_[index_of(kk)];
          if ((c.flags & kLoaded) == 0) c.flags = static_cast<std::uint8_t>((c.flags & (kChecked | kHit)) | kLoaded);
        }
    return;
  }
  std::uint8_t f = kLoaded;
  const octomap::OcTreeNode* node = tree_->search(k);
  if (node != nullptr) {
    cells_[idx].value = node->getLogOdds();
    f |= kKnown;
    // Only free voxels can be frontiers: skip the set lookup otherwise.
    if (node->getLogOdds() < occ_log_ && frontiers_.contains(pack_key(k))) f |= kFrontier;
  }
  cells_[idx].flags = static_cast<std::uint8_t>((cells_[idx].flags & (kChecked | kHit)) | f);
}

Occupancy WorldModel::classify_cell(std::uint32_t idx) const noexcept {
  if ((cells_[idx].flags & kKnown) == 0) return Occupancy::kUnknown;
  return cells_[idx].value >= occ_log_ ? Occupancy::kOccupied : Occupancy::kFree;
}

Occupancy WorldModel::state(const octomap::OcTreeKey& k) const noexcept {
  if (in_window(k)) {
    const std::uint32_t idx = index_of(k);
    if ((cells_[idx].flags & kLoaded) == 0) load(idx, k);
    return classify_cell(idx);
  }
  return classify(*tree_, k);
}

Occupancy WorldModel::state_loading(const octomap::OcTreeKey& k) noexcept {
  if (!in_window(k)) return classify(*tree_, k);
  const std::uint32_t idx = index_of(k);
  if ((cells_[idx].flags & kLoaded) == 0) load(idx, k);
  return classify_cell(idx);
}

void WorldModel::reset_window() noexcept {
  for (Cell& c : cells_) c.flags = 0;
  dirty_.clear();
  placed_ = false;
  new_unflushed_ = 0;
}

std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> WorldModel::window_bounds() const noexcept {
  if (!placed_) return std::nullopt;
  const double res = config_.resolution_m;
  Eigen::Vector3d lo;
  Eigen::Vector3d hi;
  for (int i = 0; i < 3; ++i) {
    const auto u = static_cast<std::size_t>(i);
    lo[i] = tree_->keyToCoord(static_cast<octomap::key_type>(origin_[u])) - 0.5 * res;
    hi[i] = lo[i] + static_cast<double>(dims_[u]) * res;
  }
  return std::make_pair(lo, hi);
}

namespace {

// Child index of `k` at tree level `bit` (OcTreeBaseImpl::computeChildIdx).
constexpr unsigned child_at(std::uint64_t morton, int bit) noexcept {
  return static_cast<unsigned>((morton >> (3 * bit)) & 7u);
}

std::uint64_t morton_of(const octomap::OcTreeKey& k) noexcept {
  std::uint64_t m = 0;
  for (int b = 15; b >= 0; --b) {
    const unsigned c = ((k.k[0] >> b) & 1u) | (((k.k[1] >> b) & 1u) << 1) | (((k.k[2] >> b) & 1u) << 2);
    m |= std::uint64_t{c} << (3 * b);
  }
  return m;
}

}  // namespace

// One descent for a sorted batch: the same node operations as
// OccupancyOcTreeBase::setNodeValueRecurs (expand pruned leaves, create
// children, set the leaf, then prune or update the inner occupancy on the way
// up), but every inner node is visited once per batch instead of once per voxel.
void WorldModel::write_batch(octomap::OcTreeNode* node, bool just_created, int bit, std::size_t begin,
                             std::size_t end) noexcept {
  if (bit < 0) {
    node->setLogOdds(cells_[flush_buf_[begin].idx].value);
    return;
  }
  std::size_t i = begin;
  while (i < end) {
    const unsigned child = child_at(flush_buf_[i].morton, bit);
    std::size_t j = i + 1;
    while (j < end && child_at(flush_buf_[j].morton, bit) == child) ++j;
    bool created = false;
    if (!tree_->nodeChildExists(node, child)) {
      if (!tree_->nodeHasChildren(node) && !just_created) {
        tree_->expandNode(node);
      } else {
        tree_->createNodeChild(node, child);
        created = true;
      }
    }
    write_batch(tree_->getNodeChild(node, child), created, bit - 1, i, j);
    i = j;
  }
  if (!tree_->pruneNode(node)) node->updateOccupancyChildren();
}

void WorldModel::flush() noexcept {
  flush_buf_.clear();
  for (const std::uint32_t idx : dirty_) {
    if ((cells_[idx].flags & kDirty) == 0) continue;
    flush_buf_.push_back({morton_of(key_of(idx)), idx});
    cells_[idx].flags = static_cast<std::uint8_t>(cells_[idx].flags & ~kDirty);
  }
  dirty_.clear();
  if (!flush_buf_.empty()) {
    // LSD radix sort on the 48-bit Morton code, 16 bits per pass (three
    // passes, preallocated buffers): much cheaper than a comparison sort for
    // the hundreds of thousands of voxels of a 0.1 m batch.
    const std::size_t count = flush_buf_.size();
    flush_tmp_.resize(count);
    FlushEntry* src = flush_buf_.data();
    FlushEntry* dst = flush_tmp_.data();
    for (int pass = 0; pass < 3; ++pass) {
      const int shift = 16 * pass;
      std::fill(radix_count_.begin(), radix_count_.end(), 0u);
      for (std::size_t i = 0; i < count; ++i) ++radix_count_[(src[i].morton >> shift) & 0xFFFFu];
      std::uint32_t sum = 0;
      for (std::uint32_t& c : radix_count_) {
        const std::uint32_t v = c;
        c = sum;
        sum += v;
      }
      for (std::size_t i = 0; i < count; ++i) dst[radix_count_[(src[i].morton >> shift) & 0xFFFFu]++] = src[i];
      std::swap(src, dst);
    }
    if (src != flush_buf_.data()) std::copy(src, src + count, flush_buf_.data());
    if (tree_->getRoot() == nullptr) {
      // OctoMap creates the root inside its own update path only.
      const FlushEntry& first = flush_buf_.front();
      tree_->setNodeValue(key_of(first.idx), cells_[first.idx].value, /*lazy_eval=*/true);
    }
    write_batch(tree_->getRoot(), false, 15, 0, flush_buf_.size());
    stats_.written_back += flush_buf_.size();
  }
  new_unflushed_ = 0;
  scans_since_flush_ = 0;
  ++stats_.flushes;
}

bool WorldModel::capped() noexcept {
  if (tree_->size() + new_unflushed_ >= node_cap_) {
    stats_.memory_cap_reached = true;
    return true;
  }
  return false;
}

void WorldModel::place_window(const octomap::OcTreeKey& center) noexcept {
  std::array<int, 3> next{};
  for (std::size_t i = 0; i < 3; ++i) next[i] = static_cast<int>(center.k[i]) - static_cast<int>(dims_[i] / 2);
  if (!placed_) {
    origin_ = next;
    placed_ = true;
    return;
  }
  // Leaving voxels are written back; entering ones load lazily on first touch.
  flush();
  const auto inside = [&](std::size_t axis, int key) {
    return static_cast<std::uint32_t>(key - next[axis]) < dims_[axis];
  };
  const auto clear = [&](int kx, int ky, int kz) {
    cells_[xoff_[static_cast<std::uint16_t>(kx)] + yoff_[static_cast<std::uint16_t>(ky)] +
           zoff_[static_cast<std::uint16_t>(kz)]]
        .flags = 0;
  };
  // Cost proportional to the leaving voxels (plus one check per x-y column).
  for (std::uint32_t x = 0; x < dims_[0]; ++x) {
    const int kx = origin_[0] + static_cast<int>(x);
    const bool x_in = inside(0, kx);
    for (std::uint32_t y = 0; y < dims_[1]; ++y) {
      const int ky = origin_[1] + static_cast<int>(y);
      if (!x_in || !inside(1, ky)) {
        for (std::uint32_t z = 0; z < dims_[2]; ++z) clear(kx, ky, origin_[2] + static_cast<int>(z));
        continue;
      }
      // Only the z range that leaves: below or above the new window.
      const int z_lo = origin_[2];
      const int z_hi = origin_[2] + static_cast<int>(dims_[2]);
      for (int kz = z_lo; kz < std::min(z_hi, next[2]); ++kz) clear(kx, ky, kz);
      for (int kz = std::max(z_lo, next[2] + static_cast<int>(dims_[2])); kz < z_hi; ++kz) clear(kx, ky, kz);
    }
  }
  origin_ = next;
  ++stats_.scrolls;
}

IntegrateStatus WorldModel::integrate(const ScanView& scan, const Eigen::Isometry3d& T_world_sensor) noexcept {
  return integrate(scan, T_world_sensor, T_world_sensor);
}

IntegrateStatus WorldModel::integrate(const ScanView& scan, const Eigen::Isometry3d& T_world_sensor_start,
                                      const Eigen::Isometry3d& T_world_sensor_end) noexcept {
  IntegrateStatus st = insert_scan(scan, T_world_sensor_start, T_world_sensor_end);
  if (st.ok) update_frontiers(st);
  return st;
}

IntegrateStatus WorldModel::integrate(const ScanView& scan, const PoseHistory& history,
                                      const Eigen::Isometry3d& T_base_sensor) noexcept {
  IntegrateStatus st;
  if (!config_.deskew) {
    const PoseLookup l = history.lookup(scan.start);
    if (l.ok()) return integrate(scan, l.pose() * T_base_sensor);
    st.pose_lookup = l;
  } else {
    const DeskewResult d = deskewer_.convert(scan, history, T_base_sensor, config_.min_range_m, rays_);
    if (d.ok) {
      st = insert_converted(d.conversion);
      if (st.ok) update_frontiers(st);
      return st;
    }
    st.pose_lookup = d.failed;
  }
  st.ok = false;
  st.no_pose = true;
  st.dropped_points = scan.points.size();
  stats_.dropped_points += scan.points.size();
  return st;
}

IntegrateStatus WorldModel::insert_scan(const ScanView& scan, const Eigen::Isometry3d& T_world_sensor_start,
                                        const Eigen::Isometry3d& T_world_sensor_end) noexcept {
  const ScanConversion c = scan_to_world(scan, T_world_sensor_start, T_world_sensor_end, config_.deskew,
                                         config_.min_range_m, rays_);
  return insert_converted(c);
}

IntegrateStatus WorldModel::insert_converted(const ScanConversion& c) noexcept {
  last_rays_ = c.rays;
  IntegrateStatus st = insert_rays(std::span<const WorldRay>(rays_.data(), c.rays));
  const std::size_t dropped = c.invalid + c.too_close + c.truncated;
  st.dropped_points += dropped;
  stats_.dropped_points += dropped;
  return st;
}

IntegrateStatus WorldModel::insert_rays(std::span<const WorldRay> rays) noexcept {
  IntegrateStatus st;
  changed_.clear();
  if (rays.empty()) return st;
  ++revision_;  // every memoised query answer is stale from here on

  // Window placement / scrolling around the sensor.
  octomap::OcTreeKey sensor_key;
  if (!detail::key_checked(*tree_, to_point(rays.front().origin), sensor_key)) {
    st.ok = false;
    st.dropped_points = rays.size();
    stats_.dropped_points += rays.size();
    return st;
  }
  const double res = config_.resolution_m;
  const int recenter_xy = static_cast<int>(config_.recenter_distance_m / res);
  const int recenter_z = std::min(recenter_xy, static_cast<int>(dims_[2] / 4));
  bool move = !placed_;
  if (placed_) {
    for (std::size_t i = 0; i < 3; ++i) {
      const int centre = origin_[i] + static_cast<int>(dims_[i] / 2);
      const int limit = i == 2 ? recenter_z : recenter_xy;
      if (std::abs(static_cast<int>(sensor_key.k[i]) - centre) > limit) move = true;
    }
  }
  if (move) {
    st.scrolled = placed_;
    st.flushed = placed_;
    place_window(sensor_key);
  }

  if (++scan_id_ == 0) {  // 16-bit stamps wrap every 65535 scans
    std::fill(stamps_.begin(), stamps_.end(), std::uint16_t{0});
    scan_id_ = 1;
  }
  ++stats_.scans;
  touched_.clear();
  outside_free_.clear();
  outside_hit_.clear();

  const std::uint16_t sid = scan_id_;
  const auto mark = [&](const octomap::OcTreeKey& k, bool hit) {
    if (in_window(k)) {
      const std::uint32_t idx = index_of(k);
      if (stamps_[idx] != sid) {
        stamps_[idx] = sid;
        cells_[idx].flags = static_cast<std::uint8_t>(cells_[idx].flags & ~kHit);
        touched_.push_back(idx);
      }
      if (hit) cells_[idx].flags |= kHit;
    } else {
      auto& buf = hit ? outside_hit_ : outside_free_;
      if (buf.size() < buf.capacity()) {
        buf.push_back(pack_key(k));
      } else {
        ++st.outside_overflow;
      }
    }
  };

  const double max_hit = config_.max_hit_range_m;
  const double max_free = config_.max_free_range_m;
  // Keys are computed once per point: the origin's once per run of rays with
  // the same origin (a whole scan without deskew), the end's once for the
  // walk and the hit.
  Eigen::Vector3f last_origin = Eigen::Vector3f::Zero();
  bool have_origin = false;
  bool origin_ok = false;
  octomap::OcTreeKey ko;
  for (const WorldRay& r : rays) {
    const octomap::point3d o = to_point(r.origin);
    const octomap::point3d p = to_point(r.end);
    if (!have_origin || r.origin != last_origin) {
      origin_ok = detail::key_checked(*tree_, o, ko);
      last_origin = r.origin;
      have_origin = true;
    }
    const double d = (p - o).norm();
    const bool hit = d <= max_hit;
    const bool truncated = d > max_free;
    const octomap::point3d free_end = truncated ? o + (p - o).normalized() * static_cast<float>(max_free) : p;
    ++st.rays;
    octomap::OcTreeKey kf;
    const bool free_end_ok = detail::key_checked(*tree_, free_end, kf);
    const bool walked = origin_ok && free_end_ok;
    if (walked) {
      detail::walk_ray_keys(*tree_, o, ko, free_end, kf, [&](const octomap::OcTreeKey& k) {
        mark(k, false);
        return true;
      });
    }
    bool counted = !walked;
    if (hit) {
      octomap::OcTreeKey ke = kf;
      if (truncated ? detail::key_checked(*tree_, p, ke) : free_end_ok) {
        mark(ke, true);
      } else {
        counted = true;
      }
    }
    if (counted) ++st.dropped_points;
  }

  // Apply this scan's update set to M_L: the same float arithmetic as
  // OccupancyOcTreeBase::updateNodeLogOdds (add, then clamp), once per voxel.
  const std::size_t tree_nodes = tree_->size();
  for (const std::uint32_t idx : touched_) {
    if ((cells_[idx].flags & kLoaded) == 0) load(idx, key_of(idx));
    std::uint8_t f = cells_[idx].flags;
    const bool hit = (f & kHit) != 0;
    float v;
    if ((f & kKnown) != 0) {
      v = cells_[idx].value;
      if (hit ? v >= clamp_max_log_ : v <= clamp_min_log_) continue;  // stock's early abort
    } else {
      if (tree_nodes + new_unflushed_ >= node_cap_) {  // memory cap: M_G stops growing
        stats_.memory_cap_reached = true;
        ++st.refused_new_voxels;
        continue;
      }
      v = 0.0f;
      ++new_unflushed_;
    }
    const Occupancy before = classify_cell(idx);
    const std::uint64_t became_known = before == Occupancy::kUnknown ? kBecameKnown : 0;
    v += hit ? hit_log_ : miss_log_;
    if (v < clamp_min_log_) {
      v = clamp_min_log_;
    } else if (v > clamp_max_log_) {
      v = clamp_max_log_;
    }
    cells_[idx].value = v;
    f |= kKnown;
    if ((f & kDirty) == 0) {
      f |= kDirty;
      dirty_.push_back(idx);
    }
    cells_[idx].flags = f;
    ++st.updated_voxels;
    if (classify_cell(idx) != before) changed_.push_back(pack_key(key_of(idx)) | became_known);
  }
  apply_outside(st);
  st.changed_voxels = changed_.size();
  stats_.dropped_points += st.dropped_points;
  stats_.outside_overflow += st.outside_overflow;
  stats_.refused_new_voxels += st.refused_new_voxels;

  if (++scans_since_flush_ >= config_.flush_every_scans ||
      (config_.max_dirty_voxels > 0 && dirty_.size() >= config_.max_dirty_voxels)) {
    flush();
    st.flushed = true;
  }
  return st;
}

void WorldModel::apply_outside(IntegrateStatus& st) noexcept {
  if (outside_free_.empty() && outside_hit_.empty()) return;
  std::sort(outside_hit_.begin(), outside_hit_.end());
  outside_hit_.erase(std::unique(outside_hit_.begin(), outside_hit_.end()), outside_hit_.end());
  std::sort(outside_free_.begin(), outside_free_.end());
  outside_free_.erase(std::unique(outside_free_.begin(), outside_free_.end()), outside_free_.end());
  const auto update = [&](std::uint64_t packed, bool hit) {
    const octomap::OcTreeKey k = unpack_key(packed);
    const Occupancy before = classify(*tree_, k);
    if (before == Occupancy::kUnknown && capped()) {
      ++st.refused_new_voxels;
      return;
    }
    tree_->updateNode(k, hit, /*lazy_eval=*/false);
    ++st.updated_voxels;
    ++st.outside_voxels;
    if (classify(*tree_, k) != before) changed_.push_back(packed | (before == Occupancy::kUnknown ? kBecameKnown : 0));
  };
  for (const std::uint64_t packed : outside_free_) {
    if (!std::binary_search(outside_hit_.begin(), outside_hit_.end(), packed)) update(packed, false);
  }
  for (const std::uint64_t packed : outside_hit_) update(packed, true);
}

void WorldModel::recheck_frontier(const octomap::OcTreeKey& k, IntegrateStatus& st) noexcept {
  const bool inside = in_window(k);
  std::uint32_t idx = 0;
  Occupancy s;
  if (inside) {
    idx = index_of(k);
    if ((cells_[idx].flags & kChecked) != 0) return;
    if ((cells_[idx].flags & kLoaded) == 0) load(idx, k);
    cells_[idx].flags |= kChecked;
    checked_.push_back(idx);
    s = classify_cell(idx);
  } else {
    s = classify(*tree_, k);
  }
  bool frontier = false;
  if (s == Occupancy::kFree) {
    std::uint32_t unknown = 0;
    for (const auto& d : neighbours_) {
      if (state_loading(offset_key(k, d)) == Occupancy::kUnknown && ++unknown >= config_.frontier_min_unknown) {
        frontier = true;
        break;
      }
    }
  }
  const std::uint64_t packed = pack_key(k);
  const bool was = inside ? (cells_[idx].flags & kFrontier) != 0 : frontiers_.contains(packed);
  if (frontier == was) return;
  if (frontier) {
    if (frontiers_.insert(packed) == FlatKeySet::Insert::kFull) {
      ++stats_.frontier_overflow;
      return;
    }
    ++st.frontiers_added;
    if (inside) cells_[idx].flags |= kFrontier;
  } else {
    frontiers_.erase(packed);
    ++st.frontiers_removed;
    if (inside) cells_[idx].flags = static_cast<std::uint8_t>(cells_[idx].flags & ~kFrontier);
  }
}

bool WorldModel::frontier_member(const octomap::OcTreeKey& k) const noexcept {
  if (in_window(k)) {
    const std::uint32_t idx = index_of(k);
    if ((cells_[idx].flags & kLoaded) != 0) return (cells_[idx].flags & kFrontier) != 0;
  }
  return frontiers_.contains(pack_key(k));
}

void WorldModel::update_frontiers(IntegrateStatus& st) noexcept {
  checked_.clear();
  // A changed voxel is rechecked itself. Its neighbours' unknown counts only
  // drop, and only when it became known: then only neighbours that are
  // frontiers now can change (close), so only those are rechecked.
  for (const std::uint64_t entry : changed_) {
    const octomap::OcTreeKey k = unpack_key(entry & ~kBecameKnown);
    recheck_frontier(k, st);
    if ((entry & kBecameKnown) == 0) continue;
    for (const auto& d : neighbours_) {
      const octomap::OcTreeKey nk = offset_key(k, d);
      if (frontier_member(nk)) recheck_frontier(nk, st);
    }
  }
  for (const std::uint32_t idx : checked_) cells_[idx].flags = static_cast<std::uint8_t>(cells_[idx].flags & ~kChecked);
  checked_.clear();
  changed_.clear();
}

// --- queries ------------------------------------------------------------------

Occupancy WorldModel::occupancy(const Eigen::Vector3d& p) const noexcept {
  octomap::OcTreeKey k;
  if (!detail::key_checked(*tree_, p.x(), p.y(), p.z(), k)) return Occupancy::kUnknown;
  return state(k);
}

bool WorldModel::is_frontier(const Eigen::Vector3d& p) const noexcept {
  octomap::OcTreeKey k;
  if (!detail::key_checked(*tree_, p.x(), p.y(), p.z(), k)) return false;
  return frontiers_.contains(pack_key(k));
}

RayHit WorldModel::cast_ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double max_range_m,
                            bool stop_at_unknown) const noexcept {
  RayHit hit;
  const double n = direction.norm();
  if (!(n > 0.0) || !std::isfinite(n) || !(max_range_m > 0.0) || !origin.allFinite()) return hit;
  const Eigen::Vector3d end = origin + direction / n * max_range_m;
  const octomap::point3d o(static_cast<float>(origin.x()), static_cast<float>(origin.y()), static_cast<float>(origin.z()));
  const octomap::point3d e(static_cast<float>(end.x()), static_cast<float>(end.y()), static_cast<float>(end.z()));
  const auto check = [&](const octomap::OcTreeKey& k) {
    const Occupancy s = state(k);
    if (s == Occupancy::kOccupied || (stop_at_unknown && s == Occupancy::kUnknown)) {
      hit.kind = s == Occupancy::kOccupied ? RayHit::Kind::kOccupied : RayHit::Kind::kUnknown;
      hit.voxel_center = key_center(k);
      hit.distance_m = (hit.voxel_center - origin).norm();
      return false;
    }
    return true;
  };
  if (!detail::walk_ray(*tree_, o, e, check)) {
    if (stop_at_unknown) {
      hit.kind = RayHit::Kind::kUnknown;
      hit.voxel_center = origin;
    }
    return hit;
  }
  octomap::OcTreeKey ke;
  if (hit.kind == RayHit::Kind::kNone && detail::key_checked(*tree_, e, ke)) check(ke);
  return hit;
}

bool WorldModel::segment_free(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept {
  return sweep_sphere(a, b, config_.unknown_traversable ? kSphereOccupied : kSphereOccupied | kSphereUnknown, 0.0);
}

bool WorldModel::segment_clear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double skip_m) const noexcept {
  return sweep_sphere(a, b, kSphereOccupied, skip_m);
}

bool WorldModel::sweep_sphere(const Eigen::Vector3d& a, const Eigen::Vector3d& b, std::uint8_t blocking,
                              double skip_m) const noexcept {
  if (!a.allFinite() || !b.allFinite()) return false;
  const double res = config_.resolution_m;
  const double length = (b - a).norm();
  const auto steps = static_cast<std::size_t>(std::ceil(length / (0.5 * res)));
  octomap::OcTreeKey prev;
  bool have_prev = false;
  for (std::size_t i = 0; i <= steps; ++i) {
    const double t = steps == 0 ? 0.0 : static_cast<double>(i) / static_cast<double>(steps);
    const Eigen::Vector3d p = a + t * (b - a);
    octomap::OcTreeKey k;
    if (!detail::key_checked(*tree_, p.x(), p.y(), p.z(), k)) return false;
    if (have_prev && k == prev) continue;
    prev = k;
    have_prev = true;
    if (t * length < skip_m) continue;
    if ((sphere_flags(k) & blocking) != 0) return false;
  }
  return true;
}

std::uint8_t WorldModel::sphere_flags(const octomap::OcTreeKey& center) const noexcept {
  const std::uint64_t packed = pack_key(center);
  // Multiplicative hash of the packed key; the top 16 bits index the slots.
  const std::size_t slot = static_cast<std::size_t>((packed * 0x9E3779B97F4A7C15ULL) >> 48) & (kSphereMemoSlots - 1);
  SphereMemo& m = sphere_memo_[slot];
  if (m.key == packed && m.revision == revision_) return m.flags;
  std::uint8_t flags = 0;
  for (const auto& d : robot_offsets_) {
    const Occupancy s = state(offset_key(center, d));
    if (s == Occupancy::kOccupied) {
      flags |= kSphereOccupied;
      break;  // blocks every check: the rest does not matter
    }
    if (s == Occupancy::kUnknown) flags |= kSphereUnknown;
  }
  m = {packed, revision_, flags};
  return flags;
}

bool WorldModel::line_free(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept {
  if (!a.allFinite() || !b.allFinite()) return false;
  const double length = (b - a).norm();
  const auto steps = static_cast<std::size_t>(std::ceil(length / (0.5 * config_.resolution_m)));
  for (std::size_t i = 0; i <= steps; ++i) {
    const double t = steps == 0 ? 0.0 : static_cast<double>(i) / static_cast<double>(steps);
    const Eigen::Vector3d p = a + t * (b - a);
    octomap::OcTreeKey k;
    if (!detail::key_checked(*tree_, p.x(), p.y(), p.z(), k)) return false;
    const Occupancy o = state(k);
    // Within the robot's own radius of `a` (the robot is there) only an
    // occupied voxel blocks; beyond, the voxel must be known free.
    if (o == Occupancy::kOccupied) return false;
    if (o == Occupancy::kUnknown && t * length > config_.robot_radius_m) return false;
  }
  return true;
}

std::optional<double> WorldModel::ground_height(const Eigen::Vector3d& p) const noexcept {
  octomap::OcTreeKey k;
  if (!p.allFinite() || !detail::key_checked(*tree_, p.x(), p.y(), p.z(), k)) return std::nullopt;
  const auto steps = static_cast<int>(std::ceil(config_.ground_max_drop_m / config_.resolution_m));
  Occupancy above = state(octomap::OcTreeKey(k.k[0], k.k[1], static_cast<octomap::key_type>(k.k[2] + 1)));
  for (int i = 0; i <= steps; ++i) {
    if (static_cast<int>(k.k[2]) - i < 0) break;
    const octomap::OcTreeKey ki(k.k[0], k.k[1], static_cast<octomap::key_type>(k.k[2] - i));
    const Occupancy s = state(ki);
    if (s == Occupancy::kOccupied && above == Occupancy::kFree) {
      return tree_->keyToCoord(ki.k[2]) + 0.5 * config_.resolution_m;
    }
    above = s;
  }
  return std::nullopt;
}

VolumetricGain WorldModel::gain(const Eigen::Vector3d& center) const noexcept {
  VolumetricGain g;
  octomap::OcTreeKey k;
  if (!center.allFinite() || !detail::key_checked(*tree_, center.x(), center.y(), center.z(), k)) return g;
  const auto r = static_cast<std::int16_t>(gain_reach_);
  if (in_window(offset_key(k, {static_cast<std::int16_t>(-r), static_cast<std::int16_t>(-r), static_cast<std::int16_t>(-r)})) &&
      in_window(offset_key(k, {r, r, r}))) {
    // Fast path: the whole sphere is in M_L; walk it as z-runs of the grid.
    for (const auto& span : gain_spans_) {
      const auto kx = static_cast<std::uint16_t>(k.k[0] + span[0]);
      const auto ky = static_cast<std::uint16_t>(k.k[1] + span[1]);
      const std::uint32_t base = xoff_[kx] + yoff_[ky];
      for (int dz = -span[2]; dz <= span[2]; ++dz) {
        const auto kz = static_cast<std::uint16_t>(k.k[2] + dz);
        const std::uint32_t idx = base + zoff_[kz];
        if ((cells_[idx].flags & kLoaded) == 0) load(idx, octomap::OcTreeKey(kx, ky, kz));
        switch (classify_cell(idx)) {
          case Occupancy::kUnknown: ++g.unknown; break;
          case Occupancy::kFree: ++g.free; break;
          case Occupancy::kOccupied: ++g.occupied; break;
        }
      }
    }
    return g;
  }
  for (const auto& d : gain_offsets_) {
    switch (state(offset_key(k, d))) {
      case Occupancy::kUnknown: ++g.unknown; break;
      case Occupancy::kFree: ++g.free; break;
      case Occupancy::kOccupied: ++g.occupied; break;
    }
  }
  return g;
}

VolumetricGain WorldModel::ray_gain(const Eigen::Vector3d& origin, double yaw_rad, const GainRays& rays) const noexcept {
  VolumetricGain g;
  octomap::OcTreeKey ko;
  if (!origin.allFinite() || !std::isfinite(yaw_rad) ||
      !detail::key_checked(*tree_, origin.x(), origin.y(), origin.z(), ko)) {
    return g;
  }
  const double c = std::cos(yaw_rad);
  const double s = std::sin(yaw_rad);
  const double range = rays.range_m();
  const octomap::point3d o(static_cast<float>(origin.x()), static_cast<float>(origin.y()), static_cast<float>(origin.z()));
  // Returns false at the first occupied voxel (counted): the rest of the ray is occluded.
  const auto count = [&](const octomap::OcTreeKey& k) {
    switch (state(k)) {
      case Occupancy::kUnknown: ++g.unknown; return true;
      case Occupancy::kFree: ++g.free; return true;
      case Occupancy::kOccupied: ++g.occupied; return false;
    }
    return false;
  };
  for (const Eigen::Vector3d& d : rays.directions()) {
    const Eigen::Vector3d w(c * d.x() - s * d.y(), s * d.x() + c * d.y(), d.z());
    const Eigen::Vector3d end = origin + w * range;
    const octomap::point3d e(static_cast<float>(end.x()), static_cast<float>(end.y()), static_cast<float>(end.z()));
    octomap::OcTreeKey ke;
    if (!detail::key_checked(*tree_, e, ke)) continue;  // leaves the key range: not counted
    bool open = true;
    bool first = true;
    detail::walk_ray_keys(*tree_, o, ko, e, ke, [&](const octomap::OcTreeKey& k) {
      if (first) {  // the origin's own voxel
        first = false;
        return true;
      }
      open = count(k);
      return open;
    });
    // walk_ray_keys excludes the end voxel; count it unless the ray stopped.
    if (open && !(ke == ko)) count(ke);
  }
  return g;
}

std::size_t WorldModel::frontiers_in_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                         std::span<Eigen::Vector3f> out) const noexcept {
  if (!lo.allFinite() || !hi.allFinite()) return 0;
  // Clamp to the key range, then take the keys of the voxels whose centres are inside.
  const double res = config_.resolution_m;
  const double limit = res * 32767.0;
  const Eigen::Vector3d a = lo.cwiseMin(hi).cwiseMax(Eigen::Vector3d::Constant(-limit));
  const Eigen::Vector3d b = lo.cwiseMax(hi).cwiseMin(Eigen::Vector3d::Constant(limit));
  if ((a.array() > b.array()).any()) return 0;
  std::array<int, 3> klo{};
  std::array<int, 3> khi{};
  for (int i = 0; i < 3; ++i) {
    const auto u = static_cast<std::size_t>(i);
    // Key k's centre is (k - 32768 + 0.5) * res.
    klo[u] = static_cast<int>(std::ceil(a[i] / res - 0.5)) + 32768;
    khi[u] = static_cast<int>(std::floor(b[i] / res - 0.5)) + 32768;
    klo[u] = std::max(klo[u], 0);
    khi[u] = std::min(khi[u], 65535);
    if (klo[u] > khi[u]) return 0;
  }
  std::size_t found = 0;
  const auto emit = [&](const octomap::OcTreeKey& k) {
    if (found < out.size()) out[found] = key_center(k).cast<float>();
    ++found;
  };
  const double box_voxels = static_cast<double>(khi[0] - klo[0] + 1) * (khi[1] - klo[1] + 1) * (khi[2] - klo[2] + 1);
  if (box_voxels > static_cast<double>(frontiers_.slot_count())) {
    frontiers_.for_each([&](std::uint64_t packed) {
      const octomap::OcTreeKey k = unpack_key(packed);
      for (std::size_t i = 0; i < 3; ++i) {
        if (k.k[i] < klo[i] || k.k[i] > khi[i]) return;
      }
      emit(k);
    });
    return found;
  }
  for (int x = klo[0]; x <= khi[0]; ++x) {
    for (int y = klo[1]; y <= khi[1]; ++y) {
      for (int z = klo[2]; z <= khi[2]; ++z) {
        const octomap::OcTreeKey k(static_cast<octomap::key_type>(x), static_cast<octomap::key_type>(y),
                                   static_cast<octomap::key_type>(z));
        bool frontier = false;
        if (in_window(k)) {
          // Loaded M_L cells carry the set's membership in their flags; an
          // unloaded one is loaded now (a whole unseen 8x8x8 brick at once),
          // so the next iteration over the same box reads flags only.
          const std::uint32_t idx = index_of(k);
          if ((cells_[idx].flags & kLoaded) == 0) load(idx, k);
          frontier = (cells_[idx].flags & kFrontier) != 0;
        } else {
          frontier = frontiers_.contains(pack_key(k));
        }
        if (frontier) emit(k);
      }
    }
  }
  return found;
}

std::size_t WorldModel::frontier_clusters(std::span<FrontierCluster> out) const noexcept {
  if (out.empty()) return 0;
  cluster_visited_.clear();
  std::size_t written = 0;
  const auto better = [](const FrontierCluster& x, const FrontierCluster& y) { return x.size > y.size; };
  frontiers_.for_each([&](std::uint64_t seed) {
    if (cluster_visited_.contains(seed)) return;
    cluster_queue_.clear();
    cluster_queue_.push_back(seed);
    cluster_visited_.insert(seed);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (std::size_t head = 0; head < cluster_queue_.size(); ++head) {
      const octomap::OcTreeKey k = unpack_key(cluster_queue_[head]);
      sum += key_center(k);
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            if (dx == 0 && dy == 0 && dz == 0) continue;
            const std::uint64_t nb = pack_key(offset_key(
                k, {static_cast<std::int16_t>(dx), static_cast<std::int16_t>(dy), static_cast<std::int16_t>(dz)}));
            if (!frontiers_.contains(nb) || cluster_visited_.contains(nb)) continue;
            if (cluster_queue_.size() >= cluster_queue_.capacity()) continue;
            cluster_visited_.insert(nb);
            cluster_queue_.push_back(nb);
          }
    }
    FrontierCluster c;
    c.size = static_cast<std::uint32_t>(cluster_queue_.size());
    c.centroid = sum / static_cast<double>(c.size);
    if (written < out.size()) {
      out[written++] = c;
    } else {
      auto smallest = std::min_element(out.begin(), out.end(), [](const auto& x, const auto& y) { return x.size < y.size; });
      if (smallest->size < c.size) *smallest = c;
    }
  });
  std::sort(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(written), better);
  return written;
}

}  // namespace stage::map
