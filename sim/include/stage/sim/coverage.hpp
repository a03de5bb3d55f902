// Run-report coverage (docs/sim_report.md "Coverage": report.json
// "coverage of the reachable free volume counted on 0.5 m voxels as in CMU's
// exploration development environment"). The reachable set is the ground
// truth's flood fill (World::reachable_volume_cells); the explored set is the
// kVolumeCellM cells of the planner's map that hold at least one KNOWN voxel
// (free or occupied: a node that exists in the OcTree). docs/sim_report.md
// explains the choice and the cost.
//
// Not real-time safe: the constructor floods the ground truth and allocates;
// measure() walks the map and grows the explored-cell set. Both run in the
// simulator's report path (about once per simulated second), never in a
// planner or controller loop. Single thread.
#pragma once

#include <octomap/OcTree.h>

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <unordered_set>
#include <vector>

#include "stage/sim/world.hpp"

namespace stage::map {
class WorldModel;
}

namespace stage::sim {

/// One measurement of the explored map against the ground truth.
struct CoverageSample {
  double explored_volume_m3 = 0.0;  ///< explored cells x kVolumeCellM^3, anywhere in the map [m^3]
  double coverage = 0.0;            ///< explored reachable cells / reachable cells, in [0, 1]
  double covered_volume_m3 = 0.0;   ///< explored reachable cells x kVolumeCellM^3 [m^3]
  std::size_t explored_cells = 0;   ///< kVolumeCellM cells holding a known map voxel
  std::size_t covered_cells = 0;    ///< of which in the reachable set
  std::size_t nodes_visited = 0;    ///< map nodes walked by this call (cost figure)
};

class CoverageCounter {
 public:
  /// Floods the free space of `truth` inside `bounds` from `start`
  /// (World::reachable_volume_cells) and keeps the reachable cells. The
  /// explored map must be in the world frame. Throws std::runtime_error when
  /// the bounds lie outside the representable tree. Not real-time safe.
  CoverageCounter(const World& truth, const Eigen::Vector3d& start, const Box& bounds);

  /// Reachable free volume [m^3] (equal to World::reachable_free_volume_m3).
  double reachable_volume_m3() const noexcept;
  std::size_t reachable_cells() const noexcept { return reachable_count_; }
  /// Voxel centre the flood fill started from [m].
  const Eigen::Vector3d& flood_start_m() const noexcept { return flood_start_m_; }
  const Box& bounds() const noexcept { return bounds_; }
  /// True when the kVolumeCellM cell holding `p` is in the reachable set.
  bool is_reachable(const Eigen::Vector3d& p) const noexcept;

  /// Counts the explored cells of `explored_map`. Incremental: cells found by
  /// earlier calls stay counted and a subtree whose cells are all counted is
  /// skipped, which is exact because OctoMap never forgets a known voxel.
  /// A different tree object than the last call's resets the counter; call
  /// reset() yourself when the same object was emptied or replaced in place
  /// (e.g. WorldModel::load_checkpoint). Not real-time safe (grows a hash set
  /// for cells outside the bounds' neighbourhood).
  CoverageSample measure(const octomap::OcTree& explored_map);
  /// Flushes the world model (WorldModel::flush: voxels still dirty in its
  /// local window M_L are written back to M_G) and measures M_G. Call it from
  /// the thread that owns the model (lockstep: the simulation thread).
  CoverageSample measure(map::WorldModel& model);

  /// Forgets every explored cell (the next measure() walks the whole map).
  void reset();

 private:
  std::int64_t compute_cell(int axis, std::uint32_t key) const noexcept;
  std::int64_t cell_of(int axis, std::uint32_t key) const noexcept { return key_cell_[axis][key]; }
  bool is_marked(std::int64_t i, std::int64_t j, std::int64_t k) const noexcept;
  void mark(std::int64_t i, std::int64_t j, std::int64_t k);
  bool all_marked(const std::int64_t lo[3], const std::int64_t hi[3]) const noexcept;
  void visit(const octomap::OcTree& tree, const octomap::OcTreeNode* node, std::uint32_t kx,
             std::uint32_t ky, std::uint32_t kz, unsigned depth);
  void mark_leaf(std::uint32_t kx, std::uint32_t ky, std::uint32_t kz, std::uint32_t side,
                 const std::int64_t lo[3], const std::int64_t hi[3]);

  Box bounds_;
  Eigen::Vector3d flood_start_m_ = Eigen::Vector3d::Zero();
  double world_resolution_m_ = 0.0;
  // World::reachable_volume_cells' grid: cells per axis, the world key of the
  // bounds' min corner and its voxel centre (as World computes them).
  std::int64_t dims_[3] = {0, 0, 0};
  std::uint32_t world_key_lo_[3] = {0, 0, 0};
  std::uint32_t world_key_hi_[3] = {0, 0, 0};
  double world_origin_m_[3] = {0.0, 0.0, 0.0};
  bool keys_valid_ = false;
  std::vector<std::uint64_t> reachable_;  // bitset over the dims_ grid
  std::size_t reachable_count_ = 0;

  // Explored cells: a dense bitset over the reachable grid grown by
  // kMarginCells on every side, a hash set of packed indices beyond it.
  static constexpr std::int64_t kMarginCells = 32;
  std::int64_t dense_lo_[3] = {0, 0, 0};
  std::int64_t dense_dims_[3] = {0, 0, 0};
  std::vector<std::uint64_t> dense_bits_;
  std::unordered_set<std::uint64_t> outside_;
  std::size_t explored_count_ = 0;
  std::size_t covered_count_ = 0;

  // The map the marks came from, and its geometry for this call.
  const octomap::OcTree* last_tree_ = nullptr;
  double map_resolution_m_ = 0.0;
  bool same_lattice_ = false;  // map keys are world keys (same resolution)
  std::size_t visited_ = 0;
  std::vector<std::int64_t> axis_cells_[3];  // leaf scratch for maps coarser than a cell
  std::vector<std::int32_t> key_cell_[3];    // map key -> cell index per axis (this map)
};

}  // namespace stage::sim
