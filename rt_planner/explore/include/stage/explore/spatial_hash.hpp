// Uniform grid hash of graph node positions for radius and box queries: the
// neighbour lookups of SampleNodes and FormConnections (paper, Algorithm 1;
// docs/local_exploration.md) and of the global graph G_G (Algorithm 2,
// InsertSubGraphs and FormConnections; docs/local_exploration.md, "Global
// graph").
//
// Layout: space is cut into cubic cells of cell_m; a fixed, open-addressed
// table of cells (linear probing, a power of two of at least 2 x max_nodes
// slots, so it is never more than half full) holds for each occupied cell
// the head of a chain through the node ids of that cell only (one next id
// per node). A lookup reads one table slot (rarely a few adjacent ones) per
// cell and then only the nodes of that cell: its cost does not grow with the
// nodes stored elsewhere. Nodes are never removed one by one (clear() empties
// everything).
//
// Real-time safety: the constructor allocates; every other member is
// noexcept and allocates nothing. clear() is O(table slots); insert() O(1)
// expected; a query O(cells overlapping its box + the nodes in them).
#pragma once

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "stage/graph/graph.hpp"

namespace stage::explore {

class SpatialHash {
 public:
  /// Room for node ids 0..max_nodes-1 (max_nodes <= 2^30); the cell table
  /// gets the next power of two of at least max(min_slots, 2 x max_nodes) slots.
  SpatialHash(std::uint32_t max_nodes, std::uint32_t min_slots);

  /// Removes every node and sets the cell size (at least 1e-6 m). O(slots).
  void clear(double cell_m) noexcept;
  /// Adds node `id` at `p`. Ignored for id >= max_nodes or a non-finite p.
  /// A node id must be inserted at most once between two clear() calls.
  void insert(graph::NodeId id, const Eigen::Vector3d& p) noexcept;

  double cell_m() const noexcept { return cell_m_; }
  std::uint32_t max_nodes() const noexcept { return static_cast<std::uint32_t>(next_.size()); }

  /// How many cells a query over the box [lo, hi] visits (a double: a huge
  /// box does not overflow); +inf for a non-finite or empty box.
  double cells_in(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) const noexcept;

  /// Calls fn(id) once for every node inserted in a cell that overlaps the
  /// box [lo, hi]: a superset of the nodes inside the box (fn filters).
  /// Nothing for a non-finite or empty box. Cost O(cells_in(lo, hi) + nodes
  /// in those cells): the caller bounds the box.
  template <class Fn>
  void for_each_in_cells(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, Fn&& fn) const noexcept;

  /// Calls fn(id) for every inserted node within radius_m of p (each once);
  /// positions[id] gives node id's position (a std::vector, or an adapter).
  template <class Positions, class Fn>
  void for_each_within(const Eigen::Vector3d& p, double radius_m, const Positions& positions, Fn&& fn) const noexcept;

 private:
  using Cell = std::array<std::int32_t, 3>;
  struct Slot {
    Cell cell{};
    std::uint32_t head = kNone;  ///< first node of the cell's chain; kNone: the slot is free
  };
  static constexpr std::uint32_t kNone = 0xFFFFFFFFu;

  /// Cell index along one axis, clamped so that any finite coordinate maps to an int.
  std::int32_t index_of(double v) const noexcept;
  Cell cell_of(const Eigen::Vector3d& p) const noexcept {
    return {index_of(p.x()), index_of(p.y()), index_of(p.z())};
  }
  std::uint32_t first_slot(const Cell& c) const noexcept;
  /// The head of cell c's chain; kNone when the cell holds no node.
  std::uint32_t head_of(const Cell& c) const noexcept;

  double cell_m_ = 1.0;
  std::vector<Slot> slots_;          // power of two
  std::uint32_t mask_ = 0;           // slots_.size() - 1
  std::vector<std::uint32_t> next_;  // per node: the next node of its cell
};

template <class Fn>
void SpatialHash::for_each_in_cells(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, Fn&& fn) const noexcept {
  if (!lo.allFinite() || !hi.allFinite() || (lo.array() > hi.array()).any()) return;
  const Cell a = cell_of(lo);
  const Cell b = cell_of(hi);
  for (std::int32_t x = a[0]; x <= b[0]; ++x)
    for (std::int32_t y = a[1]; y <= b[1]; ++y)
      for (std::int32_t z = a[2]; z <= b[2]; ++z)
        for (std::uint32_t id = head_of({x, y, z}); id != kNone; id = next_[id]) fn(static_cast<graph::NodeId>(id));
}

template <class Positions, class Fn>
void SpatialHash::for_each_within(const Eigen::Vector3d& p, double radius_m, const Positions& positions,
                                  Fn&& fn) const noexcept {
  if (!(radius_m >= 0.0)) return;
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(radius_m);
  const double r2 = radius_m * radius_m;
  for_each_in_cells(p - r, p + r, [&](graph::NodeId id) {
    if ((positions[id] - p).squaredNorm() <= r2) fn(id);
  });
}

}  // namespace stage::explore
