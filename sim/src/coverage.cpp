// Run-report coverage: reachable 0.5 m cells of the ground truth against the
// 0.5 m cells holding a known voxel of the explored map (coverage.hpp,
// docs/sim_report.md "Coverage").
#include "stage/sim/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "stage/map/world_model.hpp"

namespace stage::sim {
namespace {

constexpr std::uint64_t kPackOffset = std::uint64_t{1} << 20;
constexpr std::uint64_t kPackMask = (std::uint64_t{1} << 21) - 1;
// Above this many cells a node's "all counted" check costs more than it saves.
constexpr std::int64_t kSkipCheckMaxCells = 64;

std::uint64_t pack(std::int64_t i, std::int64_t j, std::int64_t k) noexcept {
  const auto p = [](std::int64_t v) {
    return (static_cast<std::uint64_t>(v) + kPackOffset) & kPackMask;
  };
  return (p(i) << 42) | (p(j) << 21) | p(k);
}

bool test_bit(const std::vector<std::uint64_t>& bits, std::size_t idx) noexcept {
  return ((bits[idx >> 6] >> (idx & 63)) & 1U) != 0;
}

}  // namespace

CoverageCounter::CoverageCounter(const World& truth, const Eigen::Vector3d& start,
                                 const Box& bounds)
    : bounds_(bounds), world_resolution_m_(truth.resolution_m()) {
  const std::vector<Eigen::Vector3i> cells =
      truth.reachable_volume_cells(start, bounds, &flood_start_m_);
  const Eigen::Vector3d extent = bounds.max_m - bounds.min_m;
  if ((extent.array() > 0.0).all()) {
    for (int a = 0; a < 3; ++a) {
      dims_[a] = static_cast<std::int64_t>(std::ceil(extent[a] / kVolumeCellM)) + 1;
    }
    // The world key of the bounds' min corner and its centre, computed as
    // World::reachable_volume_cells does, so equal-resolution maps land in
    // bit-identical cells.
    const octomap::OcTree& tree = truth.tree();
    octomap::OcTreeKey lo;
    octomap::OcTreeKey hi;
    const auto to_point = [](const Eigen::Vector3d& p) {
      return octomap::point3d(static_cast<float>(p.x()), static_cast<float>(p.y()),
                              static_cast<float>(p.z()));
    };
    if (tree.coordToKeyChecked(to_point(bounds.min_m), lo) &&
        tree.coordToKeyChecked(to_point(bounds.max_m), hi)) {
      const octomap::point3d o = tree.keyToCoord(lo);
      for (int a = 0; a < 3; ++a) {
        world_key_lo_[a] = lo[static_cast<unsigned>(a)];
        world_key_hi_[a] = hi[static_cast<unsigned>(a)];
        world_origin_m_[a] = static_cast<double>(o(static_cast<unsigned>(a)));
      }
      keys_valid_ = true;
    }
  }
  const std::size_t n = static_cast<std::size_t>(dims_[0] * dims_[1] * dims_[2]);
  reachable_.assign((n + 63) / 64, 0);
  for (const Eigen::Vector3i& c : cells) {
    const auto idx =
        static_cast<std::size_t>((std::int64_t{c.z()} * dims_[1] + c.y()) * dims_[0] + c.x());
    if (!test_bit(reachable_, idx)) {
      reachable_[idx >> 6] |= std::uint64_t{1} << (idx & 63);
      ++reachable_count_;
    }
  }
  for (int a = 0; a < 3; ++a) {
    dense_lo_[a] = -kMarginCells;
    dense_dims_[a] = dims_[a] + 2 * kMarginCells;
  }
  reset();
}

double CoverageCounter::reachable_volume_m3() const noexcept {
  return static_cast<double>(reachable_count_) * kVolumeCellM * kVolumeCellM * kVolumeCellM;
}

bool CoverageCounter::is_reachable(const Eigen::Vector3d& p) const noexcept {
  std::int64_t c[3];
  for (int a = 0; a < 3; ++a) {
    const double q = std::floor((p[a] - bounds_.min_m[a]) / kVolumeCellM);
    if (!(q >= 0.0) || q >= static_cast<double>(dims_[a])) return false;
    c[a] = static_cast<std::int64_t>(q);
  }
  const auto idx = static_cast<std::size_t>((c[2] * dims_[1] + c[1]) * dims_[0] + c[0]);
  return test_bit(reachable_, idx);
}

void CoverageCounter::reset() {
  const std::size_t n = static_cast<std::size_t>(dense_dims_[0] * dense_dims_[1] * dense_dims_[2]);
  dense_bits_.assign((n + 63) / 64, 0);
  outside_.clear();
  explored_count_ = 0;
  covered_count_ = 0;
  last_tree_ = nullptr;
}

std::int64_t CoverageCounter::compute_cell(int axis, std::uint32_t key) const noexcept {
  double centre = 0.0;
  const bool in_world_range =
      same_lattice_ && key >= world_key_lo_[axis] && key <= world_key_hi_[axis];
  if (same_lattice_) {
    // Same arithmetic as World::reachable_volume_cells (origin + res * i).
    const std::int64_t i = std::int64_t{key} - std::int64_t{world_key_lo_[axis]};
    centre = world_origin_m_[axis] + world_resolution_m_ * static_cast<double>(i);
  } else {
    centre = last_tree_->keyToCoord(static_cast<octomap::key_type>(key));
  }
  const double q = (centre - bounds_.min_m[axis]) / kVolumeCellM;
  auto c = static_cast<std::int64_t>(std::floor(q));
  if (in_world_range) c = std::clamp<std::int64_t>(c, 0, dims_[axis] - 1);
  return c;
}

bool CoverageCounter::is_marked(std::int64_t i, std::int64_t j, std::int64_t k) const noexcept {
  const std::int64_t di = i - dense_lo_[0];
  const std::int64_t dj = j - dense_lo_[1];
  const std::int64_t dk = k - dense_lo_[2];
  if (di >= 0 && dj >= 0 && dk >= 0 && di < dense_dims_[0] && dj < dense_dims_[1] &&
      dk < dense_dims_[2]) {
    return test_bit(dense_bits_,
                    static_cast<std::size_t>((dk * dense_dims_[1] + dj) * dense_dims_[0] + di));
  }
  return outside_.count(pack(i, j, k)) != 0;
}

void CoverageCounter::mark(std::int64_t i, std::int64_t j, std::int64_t k) {
  const std::int64_t di = i - dense_lo_[0];
  const std::int64_t dj = j - dense_lo_[1];
  const std::int64_t dk = k - dense_lo_[2];
  if (di >= 0 && dj >= 0 && dk >= 0 && di < dense_dims_[0] && dj < dense_dims_[1] &&
      dk < dense_dims_[2]) {
    const auto idx = static_cast<std::size_t>((dk * dense_dims_[1] + dj) * dense_dims_[0] + di);
    std::uint64_t& word = dense_bits_[idx >> 6];
    const std::uint64_t bit = std::uint64_t{1} << (idx & 63);
    if ((word & bit) != 0) return;
    word |= bit;
    ++explored_count_;
    if (i >= 0 && j >= 0 && k >= 0 && i < dims_[0] && j < dims_[1] && k < dims_[2] &&
        test_bit(reachable_, static_cast<std::size_t>((k * dims_[1] + j) * dims_[0] + i))) {
      ++covered_count_;
    }
    return;
  }
  if (outside_.insert(pack(i, j, k)).second) ++explored_count_;
}

bool CoverageCounter::all_marked(const std::int64_t lo[3],
                                 const std::int64_t hi[3]) const noexcept {
  for (std::int64_t k = lo[2]; k <= hi[2]; ++k) {
    for (std::int64_t j = lo[1]; j <= hi[1]; ++j) {
      for (std::int64_t i = lo[0]; i <= hi[0]; ++i) {
        if (!is_marked(i, j, k)) return false;
      }
    }
  }
  return true;
}

void CoverageCounter::mark_leaf(std::uint32_t kx, std::uint32_t ky, std::uint32_t kz,
                                std::uint32_t side, const std::int64_t lo[3],
                                const std::int64_t hi[3]) {
  if (map_resolution_m_ <= kVolumeCellM) {
    // Centres at most one cell apart: every cell of the box holds one.
    for (std::int64_t k = lo[2]; k <= hi[2]; ++k) {
      for (std::int64_t j = lo[1]; j <= hi[1]; ++j) {
        for (std::int64_t i = lo[0]; i <= hi[0]; ++i) mark(i, j, k);
      }
    }
    return;
  }
  // Voxels larger than a cell: only the cells that hold a voxel centre.
  const std::uint32_t first[3] = {kx, ky, kz};
  for (int a = 0; a < 3; ++a) {
    axis_cells_[a].clear();
    for (std::uint32_t s = 0; s < side; ++s) {
      const std::int64_t c = cell_of(a, first[a] + s);
      if (axis_cells_[a].empty() || axis_cells_[a].back() != c) axis_cells_[a].push_back(c);
    }
  }
  for (const std::int64_t k : axis_cells_[2]) {
    for (const std::int64_t j : axis_cells_[1]) {
      for (const std::int64_t i : axis_cells_[0]) mark(i, j, k);
    }
  }
}

void CoverageCounter::visit(const octomap::OcTree& tree, const octomap::OcTreeNode* node,
                            std::uint32_t kx, std::uint32_t ky, std::uint32_t kz, unsigned depth) {
  ++visited_;
  const std::uint32_t side = std::uint32_t{1} << (tree.getTreeDepth() - depth);
  const std::uint32_t first[3] = {kx, ky, kz};
  std::int64_t lo[3];
  std::int64_t hi[3];
  std::int64_t cells = 1;
  for (int a = 0; a < 3; ++a) {
    lo[a] = cell_of(a, first[a]);
    hi[a] = cell_of(a, first[a] + side - 1);
    cells *= hi[a] - lo[a] + 1;
  }
  // Every known voxel below this node lies in these cells: when all are
  // counted already, nothing below can add one.
  if (cells <= kSkipCheckMaxCells && all_marked(lo, hi)) return;
  if (!tree.nodeHasChildren(node)) {
    mark_leaf(kx, ky, kz, side, lo, hi);
    return;
  }
  const std::uint32_t half = side / 2;
  for (unsigned i = 0; i < 8; ++i) {
    if (!tree.nodeChildExists(node, i)) continue;
    visit(tree, tree.getNodeChild(node, i), kx + ((i & 1U) != 0 ? half : 0),
          ky + ((i & 2U) != 0 ? half : 0), kz + ((i & 4U) != 0 ? half : 0), depth + 1);
  }
}

CoverageSample CoverageCounter::measure(const octomap::OcTree& explored_map) {
  if (&explored_map != last_tree_ || explored_map.getResolution() != map_resolution_m_) {
    reset();
    last_tree_ = &explored_map;
    map_resolution_m_ = explored_map.getResolution();
    same_lattice_ = keys_valid_ && map_resolution_m_ == world_resolution_m_;
    // One table per axis: a node's cells are then six lookups.
    const std::size_t keys = std::size_t{1} << explored_map.getTreeDepth();
    for (int a = 0; a < 3; ++a) {
      key_cell_[a].resize(keys);
      for (std::size_t k = 0; k < keys; ++k) {
        key_cell_[a][k] = static_cast<std::int32_t>(compute_cell(a, static_cast<std::uint32_t>(k)));
      }
    }
  }
  visited_ = 0;
  const octomap::OcTreeNode* root = explored_map.getRoot();
  if (root != nullptr) visit(explored_map, root, 0, 0, 0, 0);

  CoverageSample s;
  s.explored_cells = explored_count_;
  s.covered_cells = covered_count_;
  s.nodes_visited = visited_;
  const double cell_m3 = kVolumeCellM * kVolumeCellM * kVolumeCellM;
  s.explored_volume_m3 = static_cast<double>(explored_count_) * cell_m3;
  s.covered_volume_m3 = static_cast<double>(covered_count_) * cell_m3;
  s.coverage = reachable_count_ == 0 ? 0.0
                                     : std::min(1.0, static_cast<double>(covered_count_) /
                                                         static_cast<double>(reachable_count_));
  return s;
}

CoverageSample CoverageCounter::measure(map::WorldModel& model) {
  model.flush();
  return measure(model.tree());
}

}  // namespace stage::sim
