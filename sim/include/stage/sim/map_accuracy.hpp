// Run-report map accuracy (docs/sim_report.md "Map accuracy"): the
// planner's map against the ground truth, voxel by voxel. False free: map
// free voxels that are solid in the ground truth (the planner could walk
// into a wall); unreachable free: map free voxels in ground-truth free space
// that no robot-reachable voxel touches (space behind a wall, which no ray
// from the robot can have crossed); surface mapped free: the ground truth's
// surface voxels (solid, face-adjacent to reachable free space) that lie in a
// false free map voxel.
//
// Not real-time safe: the constructor floods the ground truth and allocates;
// measure() walks the whole map. Both run in the simulator's report path
// (once at the end of a run), never in a planner or controller loop.
#pragma once

#include <octomap/OcTree.h>

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "stage/sim/world.hpp"

namespace stage::sim {

/// A map voxel is solid in the ground truth when more than this share of
/// its volume is (docs/sim_report.md "Map accuracy": the majority rule; for a
/// map on the world's lattice a voxel is all solid or all free).
inline constexpr double kSolidMajority = 0.5;

/// One comparison of a map with the ground truth. Map voxels are counted at
/// the map's resolution (a pruned node counts every voxel it covers),
/// ground-truth surface voxels at the world's resolution.
struct MapAccuracy {
  double map_voxel_m = 0.0;    ///< map resolution [m]
  double truth_voxel_m = 0.0;  ///< ground-truth resolution [m]
  std::size_t free_voxels = 0;               ///< known free map voxels
  std::size_t false_free_voxels = 0;         ///< of which solid in the ground truth (majority)
  std::size_t unreachable_free_voxels = 0;   ///< of which ground-truth free, inside the bounds, touching no reachable voxel
  std::size_t outside_bounds_free_voxels = 0;  ///< of which centred outside the bounds (not judged unreachable)
  std::size_t occupied_voxels = 0;           ///< known occupied map voxels
  std::size_t false_occupied_voxels = 0;     ///< of which mostly free in the ground truth
  std::size_t surface_voxels = 0;            ///< ground-truth surface voxels
  std::size_t surface_occupied_voxels = 0;   ///< of which the map holds occupied
  std::size_t surface_free_voxels = 0;       ///< of which in a false free map voxel (a wall mapped free)
  std::size_t surface_partial_voxels = 0;    ///< of which in a free map voxel that is mostly free (below the map's resolution)
  std::size_t surface_unknown_voxels = 0;    ///< of which the map does not know

  /// false_free_voxels / free_voxels (0 without free voxels).
  double false_free_share() const noexcept;
  /// unreachable_free_voxels / free_voxels (0 without free voxels).
  double unreachable_free_share() const noexcept;
  /// false_occupied_voxels / occupied_voxels (0 without occupied voxels).
  double false_occupied_share() const noexcept;
  /// surface_free_voxels / surface_voxels (0 without surface voxels).
  double surface_free_share() const noexcept;
  /// surface_occupied_voxels / surface_voxels (0 without surface voxels).
  double surface_occupied_share() const noexcept;
};

/// Where the wrong free voxels are (voxel centres, world frame [m]).
struct MapAccuracyDetail {
  std::vector<Eigen::Vector3d> false_free;
  std::vector<Eigen::Vector3d> unreachable_free;
};

class MapAccuracyCounter {
 public:
  /// Floods the free space of `truth` inside `bounds` from `start`
  /// (World::reachable_voxels) once: the reachable space is the one at the
  /// start of the run, before any scene change. Keeps a reference to
  /// `truth`, which must outlive the counter; measure() compares with its
  /// state at that time (scene changes included). Throws std::runtime_error
  /// when the bounds lie outside the representable tree.
  MapAccuracyCounter(const World& truth, const Eigen::Vector3d& start, const Box& bounds);

  /// Compares `map` (world frame) with the ground truth. `detail`, when
  /// given, receives the centres of the false and unreachable free voxels.
  MapAccuracy measure(const octomap::OcTree& map, MapAccuracyDetail* detail = nullptr) const;

  std::size_t reachable_voxels() const noexcept { return reach_.order.size(); }

 private:
  struct Overlap {
    double solid = 0.0;    ///< solid share of the map voxel's volume
    bool reached = false;  ///< a reachable, still free ground-truth voxel overlaps it
  };
  Overlap overlap(const Eigen::Vector3d& centre, double half_m) const;

  const World& truth_;
  Box bounds_;
  ReachableVoxels reach_;
};

}  // namespace stage::sim
