// NearestNeighboursLookup of the STAGE paper (DESIGN.md section 2, local
// step 7; docs/graph.md): a kd-tree over 3D points, e.g. the frontier voxels
// near the planning space, answering "how many points within r of here"
// (the k_nn rule for frontier nodes). Backed by nanoflann
// (libnanoflann-dev, KDTreeSingleIndexAdaptor, L2 metric, float).
//
// Real-time safety:
//   constructor    allocates the point store (not real-time safe)
//   build()        noexcept; allocates inside nanoflann: the tree nodes come
//                  from nanoflann's pooled allocator, freed and re-taken at
//                  every build, in blocks of 8 KiB (docs/graph.md gives the
//                  measured count). Call it from the planner thread, not an
//                  RT loop. The index permutation is reserved up front.
//   count_within() noexcept, allocation-free (a counting result set).
//   count_within_linear() noexcept, allocation-free (the plain baseline).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>

namespace stage::graph {

class PointIndex {
 public:
  /// Allocates the point store for max_points points.
  explicit PointIndex(std::size_t max_points);
  ~PointIndex();
  PointIndex(PointIndex&&) noexcept;
  PointIndex& operator=(PointIndex&&) noexcept;
  PointIndex(const PointIndex&) = delete;
  PointIndex& operator=(const PointIndex&) = delete;

  /// Replaces the points (at most max_points; the rest is dropped and
  /// counted in dropped()) and rebuilds the tree. Points with a NaN or
  /// infinite coordinate are dropped and counted too. On an allocation
  /// failure inside nanoflann the index is left empty (size() == 0).
  void build(std::span<const Eigen::Vector3f> points) noexcept;
  std::size_t size() const noexcept;
  std::size_t max_points() const noexcept;
  /// Points strictly closer than radius_m to centre (squared distances in
  /// float). 0 for a non-finite centre or a radius that is not finite and > 0.
  std::size_t count_within(const Eigen::Vector3d& centre, double radius_m) const noexcept;
  /// Same result as count_within() by a linear scan over every point: the
  /// baseline (the authors' research code scans linearly) and a test oracle.
  std::size_t count_within_linear(const Eigen::Vector3d& centre, double radius_m) const noexcept;
  /// Points dropped by every build() so far (over capacity or non-finite).
  std::uint64_t dropped() const noexcept;
  /// The number of build() calls that failed inside nanoflann (index left empty).
  std::uint64_t build_failures() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stage::graph
