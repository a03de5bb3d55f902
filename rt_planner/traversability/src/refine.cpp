// RefinePathSegment on the fused grid (docs/traversability.md "Refinement").
#include "stage/traversability/refine.hpp"

#include <algorithm>
#include <cmath>

namespace stage::traversability {

SegmentEndRefiner::SegmentEndRefiner(std::uint32_t cells_per_side)
    : n_(cells_per_side),
      mark_(static_cast<std::size_t>(cells_per_side) * cells_per_side, 0U),
      queue_(static_cast<std::size_t>(cells_per_side) * cells_per_side) {}

RefineResult SegmentEndRefiner::refine(const TraversabilityGrid& grid, const Eigen::Vector2d& end_m,
                                       double search_radius_m,
                                       const std::optional<Eigen::Vector2d>& robot_m) noexcept {
  RefineResult out;
  out.end_m = end_m;
  if (grid.cells_per_side() != n_ || !end_m.allFinite() || !std::isfinite(search_radius_m) ||
      search_radius_m < 0.0) {
    return out;
  }
  if (++stamp_ == 0) {  // wrapped: forget every old mark
    std::fill(mark_.begin(), mark_.end(), 0U);
    stamp_ = 1;
  }
  const double cell = grid.cell_m();
  const CellKey end_key = grid.key_of(end_m);
  const auto reach = static_cast<std::int32_t>(std::ceil(search_radius_m / cell)) + 1;
  auto in_disc = [&](CellKey k) {
    return (grid.center_of(k) - end_m).norm() <= search_radius_m || k == end_key;
  };
  auto passable = [&](CellKey k) {
    const CellState* c = grid.cell(k);
    return c != nullptr && traversable(c->cls);
  };

  // The seed: the robot's cell (search over the whole window), else the
  // traversable candidate nearest the end point (search inside the disc).
  bool whole_window = false;
  CellKey seed{};
  bool have_seed = false;
  if (robot_m && robot_m->allFinite() && passable(grid.key_of(*robot_m))) {
    seed = grid.key_of(*robot_m);
    whole_window = true;
    have_seed = true;
  } else {
    double best = 0.0;
    for (std::int32_t dj = -reach; dj <= reach; ++dj) {
      for (std::int32_t di = -reach; di <= reach; ++di) {
        const CellKey k{end_key.ix + di, end_key.iy + dj};
        if (!in_disc(k) || !passable(k)) continue;
        const double d = (grid.center_of(k) - end_m).norm();
        if (!have_seed || d < best) {
          best = d;
          seed = k;
          have_seed = true;
        }
      }
    }
  }
  if (!have_seed) return out;

  // Breadth-first flood through traversable cells, 8-connected.
  std::size_t head = 0;
  std::size_t tail = 0;
  queue_[tail++] = seed;
  mark_[static_cast<std::size_t>(grid.index_of(seed))] = stamp_;
  while (head < tail) {
    const CellKey k = queue_[head++];
    for (std::int32_t dj = -1; dj <= 1; ++dj) {
      for (std::int32_t di = -1; di <= 1; ++di) {
        const CellKey nk{k.ix + di, k.iy + dj};
        const std::int32_t idx = grid.index_of(nk);
        if (idx < 0 || mark_[static_cast<std::size_t>(idx)] == stamp_ || !passable(nk)) continue;
        if (!whole_window && !in_disc(nk)) continue;
        mark_[static_cast<std::size_t>(idx)] = stamp_;
        queue_[tail++] = nk;
      }
    }
  }
  auto reached = [&](CellKey k) {
    const std::int32_t idx = grid.index_of(k);
    return idx >= 0 && mark_[static_cast<std::size_t>(idx)] == stamp_;
  };

  // An end point on flat, reachable ground stays where it is.
  if (const CellState* c = grid.cell(end_key); c != nullptr && c->cls == TerrainClass::kFlat && reached(end_key)) {
    out.found = true;
    out.cls = c->cls;
    out.cost = c->cost;
    return out;
  }
  bool found = false;
  float best_cost = 0.0F;
  double best_dist = 0.0;
  CellKey best{};
  for (std::int32_t dj = -reach; dj <= reach; ++dj) {
    for (std::int32_t di = -reach; di <= reach; ++di) {
      const CellKey k{end_key.ix + di, end_key.iy + dj};
      if (!in_disc(k) || !reached(k)) continue;
      const CellState* c = grid.cell(k);
      const double d = (grid.center_of(k) - end_m).norm();
      const bool better = !found || c->cost < best_cost - 1e-4F ||
                          (std::abs(c->cost - best_cost) <= 1e-4F && d < best_dist);
      if (better) {
        found = true;
        best_cost = c->cost;
        best_dist = d;
        best = k;
      }
    }
  }
  if (!found) return out;
  const CellState* c = grid.cell(best);
  out.found = true;
  out.cls = c->cls;
  out.cost = c->cost;
  if (best == end_key) return out;  // the end cell itself is the best: not moved
  out.moved = true;
  out.end_m = grid.center_of(best);
  out.distance_m = (out.end_m - end_m).norm();
  return out;
}

RefineResult refine_segment_end(const TraversabilityGrid& grid, const Eigen::Vector2d& end_m,
                                double search_radius_m, const std::optional<Eigen::Vector2d>& robot_m) {
  SegmentEndRefiner r(grid.cells_per_side());
  return r.refine(grid, end_m, search_radius_m, robot_m);
}

}  // namespace stage::traversability
