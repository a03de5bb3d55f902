// Simulator ground truth (docs/simulator.md "Worlds"):
// an OctoMap OcTree whose occupied voxels are solid rock / walls; every other
// cell (free or unknown) is free space. Metadata (start pose, named regions
// such as doors, bounds) lives in a sidecar YAML next to the .bt file
// (W.bt -> W.yaml, docs/simulator.md).
//
// Loading, saving, editing and the reachable-volume flood fill are not
// real-time safe. The queries (is_occupied, cast_ray, ground_height,
// sphere/cylinder collision) allocate nothing and are safe to call per cycle.
#pragma once

#include <octomap/OcTree.h>

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace stage::sim {

/// Axis-aligned box [m].
struct Box {
  Eigen::Vector3d min_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d centre() const { return 0.5 * (min_m + max_m); }
  bool contains(const Eigen::Vector3d& p) const {
    return (p.array() >= min_m.array()).all() && (p.array() <= max_m.array()).all();
  }
};

/// A named region of the world (e.g. kind "door": an opening that scene
/// changes may close).
struct Region {
  std::string name;
  std::string kind;
  Box box;
};

/// Start pose of the robot: base on the floor (z = floor surface) [m, rad].
struct StartPose {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
};

/// Sidecar metadata.
struct WorldMeta {
  std::string type = "octomap";      ///< cave, tunnel_network, corridor_door, mesh, octomap
  std::uint64_t seed = 0;
  double resolution_m = 0.0;
  StartPose start;
  bool has_start = false;            ///< false for a bare .bt without sidecar
  Box bounds;                        ///< region of interest (flood fill limit)
  bool has_bounds = false;
  std::vector<Region> regions;
  double total_length_m = 0.0;       ///< centreline length of generated worlds
  double narrowest_passage_m = 0.0;  ///< narrowest free width carved (generated worlds)
};

/// Result of a ray cast.
struct RayHit {
  double distance_m = 0.0;               ///< from the origin to the entry into the hit voxel
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< face normal of the entry face (unit)
};

/// Summary printed by `stage_world info`.
struct WorldInfo {
  std::size_t nodes = 0;
  std::size_t leaf_nodes = 0;
  std::size_t occupied_voxels = 0;  ///< occupied leaves counted at finest resolution
  Eigen::Vector3d min_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_m = Eigen::Vector3d::Zero();
  double resolution_m = 0.0;
  double reachable_free_volume_m3 = 0.0;
  Eigen::Vector3d flood_start_m = Eigen::Vector3d::Zero();
};

/// The free voxels a 6-connected flood fill reaches (World::reachable_voxels):
/// a dense grid over the world keys of a box, index (i, j, k) is the voxel
/// of key key_lo + (i, j, k), flattened as (k * dims[1] + j) * dims[0] + i.
struct ReachableVoxels {
  octomap::OcTreeKey key_lo{0, 0, 0};
  std::int64_t dims[3] = {0, 0, 0};
  std::vector<bool> reached;       ///< one flag per grid voxel
  std::vector<std::size_t> order;  ///< the reached voxels' indices, in fill order
  Eigen::Vector3d start_m = Eigen::Vector3d::Zero();  ///< voxel centre the fill started from
  bool has_start = false;          ///< false: no free start voxel, nothing reached
  /// True when the voxel of `key` was reached (false outside the grid).
  bool contains(const octomap::OcTreeKey& key) const noexcept;
};

/// Edge of the coarse cells the reachable free volume is counted on [m]
/// (as the CMU exploration environment counts explored volume).
inline constexpr double kVolumeCellM = 0.5;

class World {
 public:
  /// An empty world (all free) at `resolution_m`. Throws std::invalid_argument
  /// for a resolution outside [0.01, 1] m.
  explicit World(double resolution_m);
  World(std::unique_ptr<octomap::OcTree> tree, WorldMeta meta);
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  ~World();

  /// Loads W.bt and, when present, the sidecar W.yaml. Throws
  /// std::runtime_error with a one-line message for a missing / bad file.
  static World load(const std::string& bt_path);
  /// Writes W.bt and the sidecar W.yaml. Throws std::runtime_error.
  void save(const std::string& bt_path) const;
  /// Sidecar path for a .bt path (extension replaced by .yaml).
  static std::string sidecar_path(const std::string& bt_path);

  double resolution_m() const noexcept { return resolution_m_; }
  const WorldMeta& meta() const noexcept { return meta_; }
  WorldMeta& meta() noexcept { return meta_; }
  const octomap::OcTree& tree() const noexcept { return *tree_; }
  octomap::OcTree& tree() noexcept { return *tree_; }

  /// Marks one voxel solid / free. Not real-time safe (the tree may grow).
  void set_occupied(const Eigen::Vector3d& p, bool occupied);
  /// Marks every voxel whose centre lies inside the box. Returns the voxels
  /// changed; their keys are appended to `changed` when given.
  std::size_t set_box(const Box& box, bool occupied,
                      std::vector<octomap::OcTreeKey>* changed = nullptr);
  /// Marks the given voxels.
  void set_keys(const std::vector<octomap::OcTreeKey>& keys, bool occupied);
  /// Recomputes inner nodes and prunes (after lazy bulk edits).
  void finish_edits();

  /// True when the voxel containing p is occupied. Real-time safe.
  bool is_occupied(const Eigen::Vector3d& p) const noexcept;
  /// Casts a ray from `origin` along unit `dir` up to `max_range_m`.
  /// Real-time safe.
  std::optional<RayHit> cast_ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                                 double max_range_m) const noexcept;
  /// True when the segment a -> b crosses no occupied voxel. Real-time safe.
  bool line_of_sight(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept;
  /// Top surface z of the first occupied voxel found scanning down the
  /// column at (x, y) from z_from_m over at most max_drop_m. Real-time safe.
  std::optional<double> ground_height(double x_m, double y_m, double z_from_m,
                                      double max_drop_m) const noexcept;
  /// True when an occupied voxel intersects the sphere. Real-time safe.
  bool sphere_collides(const Eigen::Vector3d& centre, double radius_m) const noexcept;
  /// True when an occupied voxel intersects the vertical cylinder
  /// (axis at `base`, from base.z + z_low_m to base.z + z_high_m). Real-time safe.
  bool cylinder_collides(const Eigen::Vector3d& base, double radius_m, double z_low_m,
                         double z_high_m) const noexcept;

  /// Axis-aligned bounds of the occupied voxels [m].
  Box occupied_bounds() const;
  /// The region to flood fill: meta bounds, or the occupied bounds.
  Box effective_bounds() const;
  /// Reachable free volume [m^3] (docs/simulator.md "reachable free volume"):
  /// 6-connected flood fill of the free voxels inside `bounds` from the voxel
  /// of `start` (or the first free one up to 1 m above it); the volume is the
  /// number of kVolumeCellM cells holding at least one reached voxel centre,
  /// times the cell volume. `used_start` returns the voxel centre the fill
  /// started from.
  double reachable_free_volume_m3(const Eigen::Vector3d& start, const Box& bounds,
                                  Eigen::Vector3d* used_start = nullptr) const;
  /// The kVolumeCellM cells behind reachable_free_volume_m3 (same fill, same
  /// arguments; its volume is size() * kVolumeCellM^3): the indices (i, j, k)
  /// of the cells holding at least one reached voxel centre, in fill order.
  /// Cell (i, j, k) spans bounds.min_m + kVolumeCellM * [i, i + 1) x [j, j + 1)
  /// x [k, k + 1); the grid has ceil(extent / kVolumeCellM) + 1 cells per axis
  /// and voxel centres just outside it are clamped into its edge cells.
  /// Used by the run reports' coverage (sim/coverage.hpp). Not real-time safe.
  std::vector<Eigen::Vector3i> reachable_volume_cells(const Eigen::Vector3d& start, const Box& bounds,
                                                      Eigen::Vector3d* used_start = nullptr) const;
  /// The fill behind both (same arguments): the reached voxels at the
  /// world's resolution, on a grid over the world keys of `bounds` (used by
  /// the run reports' map accuracy, docs/sim_report.md). Not real-time safe.
  ReachableVoxels reachable_voxels(const Eigen::Vector3d& start, const Box& bounds) const;
  /// Size, bounds, resolution and reachable volume (from the start pose, or
  /// from the bounds' centre without one).
  WorldInfo info() const;
  /// The info as one JSON object (one line).
  static std::string to_json(const WorldInfo& info);

 private:
  std::unique_ptr<octomap::OcTree> tree_;
  WorldMeta meta_;
  double resolution_m_ = 0.1;
  float occupied_log_odds_ = 0.0F;
  float free_log_odds_ = 0.0F;
};

}  // namespace stage::sim
