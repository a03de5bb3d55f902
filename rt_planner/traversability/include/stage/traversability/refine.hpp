// RefinePathSegment of the STAGE paper (Algorithm 1 and 2: "the end point of
// path segment is shifted to the most traversable pixel in the ST image"),
// on the fused grid (docs/traversability.md "Refinement").
//
// Candidates: the cells whose centres lie within search_radius_m of the end
// point. Reachable: a candidate is reachable when it is connected to the
// seed through traversable cells (flat, rough, step; 8-connected). The seed
// is the robot's cell when a robot position is given and that cell is
// traversable (the search then runs over the whole grid window); otherwise
// the traversable candidate nearest the end point (the search then stays
// inside the disc): "reachable from the end point's neighbourhood".
// Choice: the reachable candidate of lowest cost, ties (within 1e-4) broken
// by distance to the end point. An end point whose cell is flat and
// reachable stays exactly where it is. No reachable traversable candidate:
// found = false ("no traversable alternative").
//
// SegmentEndRefiner preallocates its search buffers for one grid size;
// refine() is real-time safe (noexcept, no allocation).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "stage/traversability/grid.hpp"

namespace stage::traversability {

struct RefineResult {
  bool found = false;            ///< false: no traversable alternative
  bool moved = false;            ///< the end point was moved
  Eigen::Vector2d end_m{0, 0};   ///< the refined end point (the input when not found)
  TerrainClass cls = TerrainClass::kUnknown;
  float cost = kUnknownCost;
  double distance_m = 0.0;       ///< from the input end point
};

class SegmentEndRefiner {
 public:
  explicit SegmentEndRefiner(std::uint32_t cells_per_side);
  RefineResult refine(const TraversabilityGrid& grid, const Eigen::Vector2d& end_m,
                      double search_radius_m,
                      const std::optional<Eigen::Vector2d>& robot_m = std::nullopt) noexcept;

 private:
  std::uint32_t n_;
  std::vector<std::uint32_t> mark_;   ///< visit stamp per storage index
  std::vector<CellKey> queue_;
  std::uint32_t stamp_ = 0;
};

/// Convenience: allocates a SegmentEndRefiner per call (not real-time safe).
RefineResult refine_segment_end(const TraversabilityGrid& grid, const Eigen::Vector2d& end_m,
                                double search_radius_m,
                                const std::optional<Eigen::Vector2d>& robot_m = std::nullopt);

}  // namespace stage::traversability
