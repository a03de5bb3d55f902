// The robot-centred 2.5D traversability grid (docs/traversability.md "The
// grid"): square, cell_m cells, world-aligned, scrolled with the robot by
// ring-buffer indexing (the storage never moves; cells that leave the window
// are cleared when new cells enter). Every cell holds the last measured
// ground height, slope, roughness, step height, class and cost; a cell that
// left the camera's view keeps them. Construction allocates; everything else
// is real-time safe (noexcept, no allocation). Single-threaded.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <vector>

namespace stage::traversability {

/// Classes of the ST image and grid (docs/traversability.md "Classes").
enum class TerrainClass : std::uint8_t {
  kUnknown = 0,   ///< no depth, out of range, not yet seen
  kFlat = 1,      ///< traversable (aerial: free)
  kRough = 2,     ///< traversable, roughness above rough_min_m
  kStep = 3,      ///< traversable, a height jump above step_min_m
  kObstacle = 4,  ///< not traversable
};
const char* to_string(TerrainClass c) noexcept;

/// Cost of a class image / grid cell: 0 (flat, level) .. 1 (obstacle,
/// unknown). Traversable classes stay below kObstacleCost.
inline constexpr float kObstacleCost = 1.0F;
inline constexpr float kUnknownCost = 1.0F;

inline bool traversable(TerrainClass c) noexcept {
  return c == TerrainClass::kFlat || c == TerrainClass::kRough || c == TerrainClass::kStep;
}

/// What one cell holds.
struct CellState {
  TerrainClass cls = TerrainClass::kUnknown;
  float cost = kUnknownCost;
  float height_m = std::numeric_limits<float>::quiet_NaN();  ///< mean ground height (world z)
  float slope_deg = 0.0F;
  float roughness_m = 0.0F;
  float step_m = 0.0F;
  std::uint32_t frame = 0;  ///< frame counter of the last measurement (0: never)
};

/// Integer world cell coordinates (floor(x / cell_m), floor(y / cell_m)).
struct CellKey {
  std::int32_t ix = 0;
  std::int32_t iy = 0;
  friend bool operator==(const CellKey&, const CellKey&) = default;
};

class TraversabilityGrid {
 public:
  /// cells_per_side >= 8, cell_m > 0; the window starts centred on the origin.
  /// Throws std::invalid_argument otherwise. Allocates.
  TraversabilityGrid(std::uint32_t cells_per_side, double cell_m);

  std::uint32_t cells_per_side() const noexcept { return n_; }
  double cell_m() const noexcept { return cell_m_; }

  /// Scrolls the window so that it is centred on (x, y) [m]. Cells that enter
  /// are cleared (unknown); the others keep their state. O(n * shifted rows
  /// and columns), no copying of the grid.
  void recenter(const Eigen::Vector2d& xy_m) noexcept;
  /// The world cell at the window's lower-left corner.
  CellKey origin() const noexcept { return origin_; }
  Eigen::Vector2d center_m() const noexcept;

  CellKey key_of(const Eigen::Vector2d& xy_m) const noexcept;
  Eigen::Vector2d center_of(CellKey k) const noexcept;
  bool contains(CellKey k) const noexcept;
  /// Storage index of a cell inside the window (ring indexing); -1 outside.
  std::int32_t index_of(CellKey k) const noexcept;

  /// The cell at a world position: unknown outside the window.
  TerrainClass class_at(const Eigen::Vector2d& xy_m) const noexcept;
  float cost_at(const Eigen::Vector2d& xy_m) const noexcept;
  /// nullptr outside the window.
  const CellState* cell_at(const Eigen::Vector2d& xy_m) const noexcept;
  const CellState* cell(CellKey k) const noexcept;

  /// Direct storage access (index from index_of()).
  CellState& at_index(std::int32_t i) noexcept { return cells_[static_cast<std::size_t>(i)]; }
  const CellState& at_index(std::int32_t i) const noexcept {
    return cells_[static_cast<std::size_t>(i)];
  }

  /// Clears every cell (unknown).
  void clear() noexcept;
  /// Makes this grid a copy of `other` (window position and every cell)
  /// without allocating; false (nothing copied) when the sizes differ. For
  /// the keep-latest hand-over from the depth thread to the planner.
  bool copy_from(const TraversabilityGrid& other) noexcept;
  /// Number of cells per class in the window (for telemetry and tests).
  std::uint32_t count(TerrainClass c) const noexcept;

 private:
  void clear_column(std::int32_t ix) noexcept;
  void clear_row(std::int32_t iy) noexcept;
  std::int32_t wrap(std::int32_t i) const noexcept {
    const std::int32_t m = i % ni_;
    return m < 0 ? m + ni_ : m;
  }

  std::uint32_t n_;
  std::int32_t ni_;
  double cell_m_;
  double inv_cell_;
  CellKey origin_{};
  std::vector<CellState> cells_;
};

}  // namespace stage::traversability
