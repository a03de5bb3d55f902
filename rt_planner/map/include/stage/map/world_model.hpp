// The world model of STAGE (docs/world_model.md): the global map
// M_G (an octomap::OcTree) and the local map M_L around the robot, a dense
// rolling voxel grid that scans are ray-cast into (3D DDA identical to
// OcTree::computeRayKeys) and that holds absolute clamped log-odds loaded from
// M_G on first touch and written back in batches (every flush_every_scans
// scans, before the window scrolls, before a checkpoint). Per scan the update
// set is stock insertPointCloud's (free and occupied de-duplicated, occupied
// wins), so classifications match stock.
// Also: the incremental frontier set (paper steps 1-2, DetectFrontiers /
// RegisterGlobalFrontiers), volumetric gain (step 7), collision checks by ray
// casting with the robot radius (step 5, FormConnections; global step 7,
// EvaluateSegmentTraversability), ground height for 2.5D sampling (step 4),
// a memory cap and checkpoints.
//
// Threading: single writer. The planner thread owns the WorldModel; no other
// thread may call any method, const or not (const queries fill the M_L cache
// from M_G on first read and use shared scratch). Other threads get copies
// (e.g. telemetry).
//
// Real-time notes: the constructor and load_checkpoint/save_checkpoint
// allocate and may throw or do file I/O (not real-time safe). insert_scan,
// update_frontiers, integrate, flush and all queries are noexcept and
// allocate nothing of their own; OctoMap allocates tree nodes during
// write-back, bounded by the node cap (DESIGN.md: "only inside OctoMap,
// capped"); tests/unit/map/no_alloc_test.cpp checks the per-scan path and the
// queries with a counting operator new.
#pragma once

#include <octomap/OcTree.h>

#include <Eigen/Geometry>

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "stage/map/deskew.hpp"
#include "stage/map/gain_rays.hpp"
#include "stage/map/key_set.hpp"
#include "stage/map/map_config.hpp"
#include "stage/map/pose_history.hpp"
#include "stage/map/scan_view.hpp"

namespace stage::map {

enum class Occupancy : std::uint8_t { kUnknown, kFree, kOccupied };

/// Result of one insert_scan / integrate call.
struct IntegrateStatus {
  bool ok = true;                       ///< false: the scan was refused (see counters)
  std::size_t rays = 0;                 ///< rays cast
  std::size_t dropped_points = 0;       ///< invalid, too close, truncated or out of the map bounds
  std::size_t updated_voxels = 0;       ///< voxels whose log-odds were updated (M_L and outside)
  std::size_t outside_voxels = 0;       ///< of which outside M_L (updated on M_G directly)
  std::size_t outside_overflow = 0;     ///< outside voxels dropped (buffer full)
  std::size_t refused_new_voxels = 0;   ///< unknown voxels not created because of the memory cap
  std::size_t changed_voxels = 0;       ///< voxels whose class changed (frontier candidates)
  std::size_t frontiers_added = 0;
  std::size_t frontiers_removed = 0;
  bool scrolled = false;                ///< the window moved (dirty voxels written back)
  bool flushed = false;                 ///< dirty voxels were written back to M_G
  bool no_pose = false;                 ///< refused: the pose history did not cover the sweep
  PoseLookup pose_lookup{};             ///< no_pose: the lookup that failed
};

/// Long-lived counters and flags, for telemetry.
struct MapStats {
  std::uint64_t scans = 0;
  std::uint64_t dropped_points = 0;
  std::uint64_t outside_overflow = 0;
  std::uint64_t refused_new_voxels = 0;
  std::uint64_t frontier_overflow = 0;  ///< frontiers not registered: set full
  std::uint64_t flushes = 0;
  std::uint64_t written_back = 0;       ///< voxels written to M_G
  std::uint64_t scrolls = 0;
  bool memory_cap_reached = false;      ///< M_G stopped growing
};

/// First voxel along a ray that is occupied or unknown.
struct RayHit {
  enum class Kind : std::uint8_t { kNone, kOccupied, kUnknown };
  Kind kind = Kind::kNone;
  Eigen::Vector3d voxel_center{Eigen::Vector3d::Zero()};  ///< [m] world
  double distance_m = 0.0;  ///< [m] from the origin to the voxel centre
};

/// Volumetric gain counts (v_u, v_f, v_o) in the gain sphere.
struct VolumetricGain {
  std::uint32_t unknown = 0;
  std::uint32_t free = 0;
  std::uint32_t occupied = 0;
};

/// A connected group of frontier voxels (26-connected).
struct FrontierCluster {
  Eigen::Vector3d centroid{Eigen::Vector3d::Zero()};  ///< [m] world
  std::uint32_t size = 0;                             ///< voxels
};

/// Result of save_checkpoint / load_checkpoint.
struct CheckpointResult {
  bool ok = false;
  std::string message;  ///< the reason when !ok
};

class WorldModel {
 public:
  /// Validates the config (throws std::invalid_argument) and allocates M_L.
  explicit WorldModel(const MapConfig& config);
  ~WorldModel();
  WorldModel(const WorldModel&) = delete;
  WorldModel& operator=(const WorldModel&) = delete;

  const MapConfig& config() const noexcept { return config_; }

  // --- writer API (planner thread) -----------------------------------------

  /// Integrates one sweep taken from a fixed sensor pose, then updates the
  /// frontiers. Real-time safe (see header comment).
  IntegrateStatus integrate(const ScanView& scan, const Eigen::Isometry3d& T_world_sensor) noexcept;
  /// Same, deskewing each point with the pose interpolated between the
  /// sweep's start and end poses (when config.deskew).
  IntegrateStatus integrate(const ScanView& scan, const Eigen::Isometry3d& T_world_sensor_start,
                            const Eigen::Isometry3d& T_world_sensor_end) noexcept;
  /// Same, every point placed with the sensor pose at its own time from the
  /// pose history, history(t) * T_base_sensor (SweepDeskewer; with
  /// config.deskew false, every point with the pose at the sweep's start).
  /// Refused (ok false, no_pose true) unless the history covers the sweep
  /// (docs/world_model.md, "Pose history and deskew").
  IntegrateStatus integrate(const ScanView& scan, const PoseHistory& history,
                            const Eigen::Isometry3d& T_base_sensor) noexcept;

  /// The two halves of integrate(), for timing: insert_scan updates M_L/M_G
  /// and records changed voxels; update_frontiers rechecks only those
  /// voxels and their neighbours. integrate() == insert_scan + update_frontiers.
  IntegrateStatus insert_scan(const ScanView& scan, const Eigen::Isometry3d& T_world_sensor_start,
                              const Eigen::Isometry3d& T_world_sensor_end) noexcept;
  /// The world-frame rays of the last sweep integrated by integrate() or
  /// insert_scan() (deskewed; valid until the next one): the returns the
  /// planner's TunePlanningSpace sizes the planning space from.
  std::span<const WorldRay> last_rays() const noexcept { return {rays_.data(), last_rays_}; }
  /// Integrates rays already in the world frame (the conversion is done by the caller).
  IntegrateStatus insert_rays(std::span<const WorldRay> rays) noexcept;
  void update_frontiers(IntegrateStatus& status) noexcept;

  /// Writes every dirty voxel of M_L back to M_G. Real-time safe (tree nodes
  /// are allocated by OctoMap, capped).
  void flush() noexcept;

  // --- queries (planner thread; const) -------------------------------------

  /// Occupied / free / unknown at a point. Out of the map bounds: unknown.
  Occupancy occupancy(const Eigen::Vector3d& p) const noexcept;
  /// Walks the voxels from `origin` along `direction` up to `max_range_m` and
  /// returns the first occupied (or unknown, when `stop_at_unknown`) voxel.
  RayHit cast_ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double max_range_m,
                  bool stop_at_unknown = true) const noexcept;
  /// True when a sphere of config.robot_radius_m swept from a to b touches no
  /// occupied voxel (and no unknown one unless config.unknown_traversable).
  /// The sphere's answer per centre voxel is memoised for the current map
  /// revision (docs/world_model.md, "Collision checks"): the edges of one
  /// sub-graph cross the same voxels many times.
  bool segment_free(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept;
  /// As segment_free, but only occupied voxels block (unknown ones pass,
  /// whatever config.unknown_traversable says): the check of the part of a
  /// path inside the lidar's blind zone around the robot, where the map
  /// cannot show the floor and the body's surroundings yet, but obstacles
  /// mapped from farther away must still keep the robot radius
  /// (docs/local_exploration.md, "FormConnections"). Points within
  /// `skip_m` of `a` are not checked: the robot already stands there, and a
  /// robot near a wall must still be able to move away from it.
  bool segment_clear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double skip_m = 0.0) const noexcept;
  /// True when every voxel the line a -> b passes through is known free (no
  /// robot radius; within robot_radius_m of `a`, where the robot is, unknown
  /// voxels pass too): the check of the part of an edge that lies in the
  /// lidar's blind zone around the robot (docs/local_exploration.md,
  /// "FormConnections").
  bool line_free(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept;
  /// Height [m] of the top face of the first occupied voxel with a free voxel
  /// above it, searching down from p by at most config.ground_max_drop_m.
  std::optional<double> ground_height(const Eigen::Vector3d& p) const noexcept;
  /// v_u, v_f, v_o in the sphere of config.gain_radius_m around `center`.
  VolumetricGain gain(const Eigen::Vector3d& center) const noexcept;
  /// ComputeVolumetricGain along rays (paper, Algorithm 1;
  /// docs/local_exploration.md): v_u, v_f, v_o counted along every ray of
  /// `rays` (directions turned by `yaw_rad` about z) from `origin` up to
  /// rays.range_m(). A ray stops at its first occupied voxel, which is
  /// counted (the surface it sees); voxels behind it are occluded and not
  /// counted. Unknown voxels do not stop a ray. Each voxel is counted once
  /// per ray; the origin's own voxel is not counted. A ray leaving the map's
  /// key range stops there. O(rays x range / resolution); no allocation.
  VolumetricGain ray_gain(const Eigen::Vector3d& origin, double yaw_rad, const GainRays& rays) const noexcept;

  // --- frontiers (M_G's global set) -----------------------------------------

  std::size_t frontier_count() const noexcept { return frontiers_.size(); }
  bool is_frontier(const Eigen::Vector3d& p) const noexcept;
  /// Calls fn(Eigen::Vector3d voxel_center) for every frontier voxel.
  template <class Fn>
  void for_each_frontier(Fn&& fn) const {
    frontiers_.for_each([&](std::uint64_t k) { fn(key_center(unpack_key(k))); });
  }
  /// Windowed frontier query (DetectFrontiers over M_L only; paper,
  /// Algorithm 1): the centres of the frontier voxels whose centres lie in
  /// the axis-aligned box [lo, hi] (world, any corner order). The first
  /// out.size() are written to `out`; returns how many the box holds (more
  /// than out.size(): the rest was not written). Cost: O(box voxels) with a
  /// flag read per M_L cell (an unloaded one is loaded from M_G first, a
  /// whole unseen brick at once) and a hash lookup outside M_L, or O(frontier
  /// set capacity) when the box holds more voxels than the set has slots
  /// (the cheaper of the two is taken; docs/local_exploration.md, "Windowed
  /// frontier query"). Order: key order (x, then y, then z) on the box path,
  /// table order on the set path. No allocation.
  std::size_t frontiers_in_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                               std::span<Eigen::Vector3f> out) const noexcept;
  /// Clusters the global frontier set (26-connected components) into `out`,
  /// largest first when more clusters exist than `out` holds. Returns the
  /// number written. O(frontier count); no allocation.
  std::size_t frontier_clusters(std::span<FrontierCluster> out) const noexcept;

  // --- checkpoints (not real-time safe: file I/O, allocation) ---------------

  /// Flushes, then writes M_G (.ot stream) and the frontier set atomically:
  /// serialize_checkpoint + write_checkpoint_file.
  CheckpointResult save_checkpoint(const std::string& path);
  /// Flushes and puts the checkpoint file's bytes into `out` (allocates; the
  /// cost grows with M_G). The planner thread serialises; a writer thread
  /// writes (docs/world_model.md, "Checkpoints").
  CheckpointResult serialize_checkpoint(std::string& out);
  /// Writes `bytes` (from serialize_checkpoint) to `path` atomically: a
  /// temporary file in the target's directory, fsync, rename, directory
  /// fsync. Touches no model: any thread may call it.
  static CheckpointResult write_checkpoint_file(const std::string& path, const std::string& bytes);
  /// The same for the region [lo, hi] (world, ordered corners) only: the
  /// voxels and frontiers inside it (map excerpts for benchmarks and bug
  /// reports; docs/world_model.md, "Checkpoints").
  CheckpointResult save_checkpoint_region(const std::string& path, const Eigen::Vector3d& lo,
                                          const Eigen::Vector3d& hi);
  /// Replaces M_G and the frontier set from a checkpoint; on any error
  /// (missing, truncated, CRC mismatch, other resolution) the current map
  /// stays as it was and the message says why.
  CheckpointResult load_checkpoint(const std::string& path);

  // --- introspection ---------------------------------------------------------

  /// M_G. Voxels still dirty in M_L are not in it until flush().
  const octomap::OcTree& tree() const noexcept { return *tree_; }
  const MapStats& stats() const noexcept { return stats_; }
  /// Changes with every integration and checkpoint load: two queries under
  /// the same revision see the same map.
  std::uint64_t revision() const noexcept { return revision_; }
  /// OcTree::memoryUsage() (walks the tree: not real-time safe).
  std::size_t memory_usage_bytes() const { return tree_->memoryUsage(); }
  /// The node cap derived from max_tree_nodes and max_memory_mb.
  std::size_t node_cap() const noexcept { return node_cap_; }
  std::size_t dirty_voxels() const noexcept { return dirty_.size(); }
  /// Window bounds [m] (min corner, max corner); empty until the first scan.
  std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> window_bounds() const noexcept;

 private:
  /// insert_rays of rays_[0, c.rays) plus the conversion's dropped points.
  IntegrateStatus insert_converted(const ScanConversion& c) noexcept;

  // Grid cell flags.
  static constexpr std::uint8_t kLoaded = 1;    // state copied from M_G
  static constexpr std::uint8_t kKnown = 2;     // observed (value valid)
  static constexpr std::uint8_t kDirty = 4;     // differs from M_G
  static constexpr std::uint8_t kHit = 8;       // endpoint in the current scan
  static constexpr std::uint8_t kFrontier = 16; // member of the frontier set
  static constexpr std::uint8_t kChecked = 32;  // frontier recheck done this scan

  bool in_window(const octomap::OcTreeKey& k) const noexcept {
    return placed_ && static_cast<std::uint32_t>(k.k[0] - origin_[0]) < dims_[0] &&
           static_cast<std::uint32_t>(k.k[1] - origin_[1]) < dims_[1] &&
           static_cast<std::uint32_t>(k.k[2] - origin_[2]) < dims_[2];
  }
  std::uint32_t index_of(const octomap::OcTreeKey& k) const noexcept {
    return xoff_[k.k[0]] + yoff_[k.k[1]] + zoff_[k.k[2]];
  }
  octomap::OcTreeKey key_of(std::uint32_t idx) const noexcept;
  Eigen::Vector3d key_center(const octomap::OcTreeKey& k) const noexcept;
  void load(std::uint32_t idx, const octomap::OcTreeKey& k) const noexcept;  // fills the M_L cache
  Occupancy classify_cell(std::uint32_t idx) const noexcept;
  Occupancy state(const octomap::OcTreeKey& k) const noexcept;       // caches M_G reads into M_L
  Occupancy state_loading(const octomap::OcTreeKey& k) noexcept;     // caches into M_L
  void place_window(const octomap::OcTreeKey& center) noexcept;
  void write_batch(octomap::OcTreeNode* node, bool just_created, int bit, std::size_t begin,
                   std::size_t end) noexcept;
  bool frontier_member(const octomap::OcTreeKey& k) const noexcept;
  void recheck_frontier(const octomap::OcTreeKey& k, IntegrateStatus& status) noexcept;
  void apply_outside(IntegrateStatus& status) noexcept;
  bool capped() noexcept;
  void reset_window() noexcept;
  void build_offsets();

  MapConfig config_;
  std::unique_ptr<octomap::OcTree> tree_;
  float hit_log_ = 0.0f, miss_log_ = 0.0f, clamp_min_log_ = 0.0f, clamp_max_log_ = 0.0f, occ_log_ = 0.0f;
  std::size_t node_cap_ = 0;

  // M_L: dense rolling grid, index = f(key mod dims) so scrolling moves no data.
  std::array<std::uint32_t, 3> dims_{};
  std::array<int, 3> origin_{};  // key of the window's min corner
  bool placed_ = false;
  struct Cell {
    float value = 0.0f;  // absolute clamped log-odds
    std::uint8_t flags = 0;
  };
  static constexpr std::uint32_t kBrick = 8;  // cells are stored in 8x8x8 bricks
  // Mutable: const queries fill the M_L cache from M_G on first read (single writer rule).
  mutable std::vector<Cell> cells_;
  std::vector<std::uint16_t> stamps_;  // scan id of the last touch (the ray walk reads only this)
  std::vector<std::uint32_t> xoff_, yoff_, zoff_;  // key -> index parts (65536 each)
  std::uint16_t scan_id_ = 0;
  std::uint32_t scans_since_flush_ = 0;
  std::size_t new_unflushed_ = 0;      // voxels created in M_L since the last flush

  std::vector<std::uint32_t> touched_;   // cells in this scan's update set
  std::vector<std::uint32_t> dirty_;     // cells differing from M_G
  std::vector<std::uint64_t> changed_;   // packed keys whose class changed this scan (| kBecameKnown)
  static constexpr std::uint64_t kBecameKnown = std::uint64_t{1} << 63;
  struct FlushEntry {
    std::uint64_t morton;  // tree order of the key
    std::uint32_t idx;
  };
  std::vector<FlushEntry> flush_buf_;
  std::vector<FlushEntry> flush_tmp_;           // radix sort scratch
  std::vector<std::uint32_t> radix_count_;      // 65536 buckets
  std::vector<std::uint32_t> checked_;   // cells rechecked this scan (kChecked to clear)
  std::vector<std::uint64_t> outside_free_, outside_hit_;  // packed keys outside M_L
  std::vector<WorldRay> rays_;
  std::size_t last_rays_ = 0;  ///< rays_[0, last_rays_): the last converted sweep
  SweepDeskewer deskewer_;

  FlatKeySet frontiers_;
  mutable FlatKeySet cluster_visited_;
  mutable std::vector<std::uint64_t> cluster_queue_;
  std::vector<std::array<std::int16_t, 3>> neighbours_;   // frontier connectivity
  std::vector<std::array<std::int16_t, 3>> gain_offsets_;  // sphere of gain_radius_m
  std::vector<std::array<std::int16_t, 3>> gain_spans_;    // the sphere as (dx, dy, half z-run)
  int gain_reach_ = 0;                                      // sphere radius [voxels]
  std::vector<std::array<std::int16_t, 3>> robot_offsets_; // sphere of robot_radius_m
  // Direct-mapped memo of the robot-sphere check per centre voxel, valid for
  // one revision (segment_free; mutable like the M_L cache).
  static constexpr std::uint8_t kSphereOccupied = 1;  // an occupied voxel in the sphere
  static constexpr std::uint8_t kSphereUnknown = 2;   // an unknown voxel in the sphere
  struct SphereMemo {
    std::uint64_t key = ~std::uint64_t{0};
    std::uint64_t revision = 0;
    std::uint8_t flags = 0;  // kSphereOccupied | kSphereUnknown
  };
  static constexpr std::size_t kSphereMemoSlots = std::size_t{1} << 16;
  mutable std::vector<SphereMemo> sphere_memo_;
  std::uint64_t revision_ = 1;
  std::uint8_t sphere_flags(const octomap::OcTreeKey& center) const noexcept;
  bool sweep_sphere(const Eigen::Vector3d& a, const Eigen::Vector3d& b, std::uint8_t blocking,
                    double skip_m) const noexcept;

  MapStats stats_;
};

/// Classification of a voxel in a plain OcTree (for comparisons with stock).
Occupancy classify(const octomap::OcTree& tree, const octomap::OcTreeKey& key) noexcept;

}  // namespace stage::map
