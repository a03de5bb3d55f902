// The ring-indexed traversability grid (docs/traversability.md "The grid").
#include "stage/traversability/grid.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>

namespace stage::traversability {

const char* to_string(TerrainClass c) noexcept {
  switch (c) {
    case TerrainClass::kUnknown: return "unknown";
    case TerrainClass::kFlat: return "flat";
    case TerrainClass::kRough: return "rough";
    case TerrainClass::kStep: return "step";
    case TerrainClass::kObstacle: return "obstacle";
  }
  return "?";
}

TraversabilityGrid::TraversabilityGrid(std::uint32_t cells_per_side, double cell_m)
    : n_(cells_per_side), ni_(static_cast<std::int32_t>(cells_per_side)), cell_m_(cell_m),
      inv_cell_(1.0 / cell_m) {
  if (cells_per_side < 8 || cells_per_side > 4096) {
    throw std::invalid_argument("TraversabilityGrid: cells_per_side must be in 8..4096");
  }
  if (!(cell_m > 0.0) || !std::isfinite(cell_m)) {
    throw std::invalid_argument("TraversabilityGrid: cell_m must be > 0");
  }
  cells_.assign(static_cast<std::size_t>(n_) * n_, CellState{});
  origin_ = {-ni_ / 2, -ni_ / 2};
}

bool TraversabilityGrid::copy_from(const TraversabilityGrid& other) noexcept {
  if (other.n_ != n_ || other.cell_m_ != cell_m_) return false;
  origin_ = other.origin_;
  std::copy(other.cells_.begin(), other.cells_.end(), cells_.begin());
  return true;
}

Eigen::Vector2d TraversabilityGrid::center_m() const noexcept {
  return {(origin_.ix + 0.5 * ni_) * cell_m_, (origin_.iy + 0.5 * ni_) * cell_m_};
}

CellKey TraversabilityGrid::key_of(const Eigen::Vector2d& xy) const noexcept {
  // Clamped so that a far-away (or non-finite) position is a key outside the window.
  const double fx = std::clamp(std::floor(xy.x() * inv_cell_), -1.0e9, 1.0e9);
  const double fy = std::clamp(std::floor(xy.y() * inv_cell_), -1.0e9, 1.0e9);
  if (!std::isfinite(fx) || !std::isfinite(fy)) return {INT32_MIN / 2, INT32_MIN / 2};
  return {static_cast<std::int32_t>(fx), static_cast<std::int32_t>(fy)};
}

Eigen::Vector2d TraversabilityGrid::center_of(CellKey k) const noexcept {
  return {(k.ix + 0.5) * cell_m_, (k.iy + 0.5) * cell_m_};
}

bool TraversabilityGrid::contains(CellKey k) const noexcept {
  return k.ix >= origin_.ix && k.ix < origin_.ix + ni_ && k.iy >= origin_.iy && k.iy < origin_.iy + ni_;
}

std::int32_t TraversabilityGrid::index_of(CellKey k) const noexcept {
  if (!contains(k)) return -1;
  return wrap(k.iy) * ni_ + wrap(k.ix);
}

const CellState* TraversabilityGrid::cell(CellKey k) const noexcept {
  const std::int32_t i = index_of(k);
  return i < 0 ? nullptr : &cells_[static_cast<std::size_t>(i)];
}

const CellState* TraversabilityGrid::cell_at(const Eigen::Vector2d& xy) const noexcept {
  return cell(key_of(xy));
}

TerrainClass TraversabilityGrid::class_at(const Eigen::Vector2d& xy) const noexcept {
  const CellState* c = cell_at(xy);
  return c ? c->cls : TerrainClass::kUnknown;
}

float TraversabilityGrid::cost_at(const Eigen::Vector2d& xy) const noexcept {
  const CellState* c = cell_at(xy);
  return c ? c->cost : kUnknownCost;
}

void TraversabilityGrid::clear() noexcept {
  for (CellState& c : cells_) c = CellState{};
}

std::uint32_t TraversabilityGrid::count(TerrainClass cls) const noexcept {
  std::uint32_t k = 0;
  for (const CellState& c : cells_) k += c.cls == cls ? 1U : 0U;
  return k;
}

void TraversabilityGrid::clear_column(std::int32_t ix) noexcept {
  const std::int32_t x = wrap(ix);
  for (std::int32_t y = 0; y < ni_; ++y) cells_[static_cast<std::size_t>(y * ni_ + x)] = CellState{};
}

void TraversabilityGrid::clear_row(std::int32_t iy) noexcept {
  const std::int32_t y = wrap(iy);
  for (std::int32_t x = 0; x < ni_; ++x) cells_[static_cast<std::size_t>(y * ni_ + x)] = CellState{};
}

void TraversabilityGrid::recenter(const Eigen::Vector2d& xy) noexcept {
  const CellKey c = key_of(xy);
  const CellKey o{c.ix - ni_ / 2, c.iy - ni_ / 2};
  const std::int64_t dx = static_cast<std::int64_t>(o.ix) - origin_.ix;
  const std::int64_t dy = static_cast<std::int64_t>(o.iy) - origin_.iy;
  if (dx == 0 && dy == 0) return;
  if (std::llabs(dx) >= ni_ || std::llabs(dy) >= ni_) {
    clear();
    origin_ = o;
    return;
  }
  // Columns that enter the window (the storage of those that left), then rows.
  if (dx > 0) {
    for (std::int32_t ix = origin_.ix + ni_; ix < o.ix + ni_; ++ix) clear_column(ix);
  } else {
    for (std::int32_t ix = o.ix; ix < origin_.ix; ++ix) clear_column(ix);
  }
  if (dy > 0) {
    for (std::int32_t iy = origin_.iy + ni_; iy < o.iy + ni_; ++iy) clear_row(iy);
  } else {
    for (std::int32_t iy = o.iy; iy < origin_.iy; ++iy) clear_row(iy);
  }
  origin_ = o;
}

}  // namespace stage::traversability
