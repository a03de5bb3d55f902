// Run-report map accuracy: the planner's map against the ground truth, voxel
// by voxel (map_accuracy.hpp, docs/sim_report.md "Map accuracy").
#include "stage/sim/map_accuracy.hpp"

#include <algorithm>
#include <cstdint>

namespace stage::sim {
namespace {

double share(std::size_t part, std::size_t whole) noexcept {
  return whole == 0 ? 0.0 : static_cast<double>(part) / static_cast<double>(whole);
}

// Overlap volumes come from float voxel centres: a voxel exactly half solid
// may read a hair above one half.
constexpr double kShareEps = 1e-6;

bool is_solid(double solid_share) noexcept { return solid_share > kSolidMajority + kShareEps; }

bool solid_at(const octomap::OcTree& tree, const octomap::OcTreeKey& key) noexcept {
  const octomap::OcTreeNode* n = tree.search(key);
  return n != nullptr && tree.isNodeOccupied(n);
}

octomap::OcTreeKey offset(const octomap::OcTreeKey& base, std::int64_t i, std::int64_t j,
                          std::int64_t k) noexcept {
  return {static_cast<octomap::key_type>(std::int64_t{base[0]} + i),
          static_cast<octomap::key_type>(std::int64_t{base[1]} + j),
          static_cast<octomap::key_type>(std::int64_t{base[2]} + k)};
}

}  // namespace

double MapAccuracy::false_free_share() const noexcept { return share(false_free_voxels, free_voxels); }
double MapAccuracy::unreachable_free_share() const noexcept {
  return share(unreachable_free_voxels, free_voxels);
}
double MapAccuracy::false_occupied_share() const noexcept {
  return share(false_occupied_voxels, occupied_voxels);
}
double MapAccuracy::surface_free_share() const noexcept {
  return share(surface_free_voxels, surface_voxels);
}
double MapAccuracy::surface_occupied_share() const noexcept {
  return share(surface_occupied_voxels, surface_voxels);
}

MapAccuracyCounter::MapAccuracyCounter(const World& truth, const Eigen::Vector3d& start,
                                       const Box& bounds)
    : truth_(truth), bounds_(bounds), reach_(truth.reachable_voxels(start, bounds)) {}

MapAccuracyCounter::Overlap MapAccuracyCounter::overlap(const Eigen::Vector3d& centre,
                                                        double half_m) const {
  // The ground-truth voxels the box [centre - half, centre + half] overlaps,
  // each weighted by the overlap's volume (exact for axis-aligned boxes).
  const octomap::OcTree& t = truth_.tree();
  const double gh = 0.5 * truth_.resolution_m();
  const double eps = 1e-6 * std::min(gh, half_m);
  octomap::OcTreeKey lo;
  octomap::OcTreeKey hi;
  Overlap o;
  if (!t.coordToKeyChecked(centre.x() - half_m + eps, centre.y() - half_m + eps,
                           centre.z() - half_m + eps, lo) ||
      !t.coordToKeyChecked(centre.x() + half_m - eps, centre.y() + half_m - eps,
                           centre.z() + half_m - eps, hi)) {
    return o;  // outside the representable world: free space, never reached
  }
  const auto len = [&](int axis, unsigned key) {
    const double g = t.keyToCoord(static_cast<octomap::key_type>(key));
    const double a = std::max(centre[axis] - half_m, g - gh);
    const double b = std::min(centre[axis] + half_m, g + gh);
    return std::max(0.0, b - a);
  };
  const double edge = 2.0 * half_m;
  double solid = 0.0;
  for (unsigned x = lo[0]; x <= hi[0]; ++x) {
    const double lx = len(0, x);
    for (unsigned y = lo[1]; y <= hi[1]; ++y) {
      const double ly = len(1, y);
      for (unsigned z = lo[2]; z <= hi[2]; ++z) {
        const octomap::OcTreeKey key(static_cast<octomap::key_type>(x),
                                     static_cast<octomap::key_type>(y),
                                     static_cast<octomap::key_type>(z));
        if (solid_at(t, key)) {
          solid += lx * ly * len(2, z);
        } else if (!o.reached && reach_.contains(key)) {
          o.reached = true;
        }
      }
    }
  }
  o.solid = solid / (edge * edge * edge);
  return o;
}

MapAccuracy MapAccuracyCounter::measure(const octomap::OcTree& map,
                                        MapAccuracyDetail* detail) const {
  MapAccuracy a;
  a.map_voxel_m = map.getResolution();
  a.truth_voxel_m = truth_.resolution_m();
  const double half = 0.5 * map.getResolution();
  const unsigned depth = map.getTreeDepth();

  // 1. Every known map voxel (pruned nodes expanded to the voxels they cover).
  for (auto it = map.begin_leafs(), end = map.end_leafs(); it != end; ++it) {
    const bool occupied = map.isNodeOccupied(*it);
    const auto side = static_cast<std::uint32_t>(1) << (depth - it.getDepth());
    const octomap::OcTreeKey key = it.getKey();
    octomap::OcTreeKey base;
    for (unsigned i = 0; i < 3; ++i) base[i] = static_cast<octomap::key_type>(key[i] & ~(side - 1));
    for (std::uint32_t dx = 0; dx < side; ++dx) {
      for (std::uint32_t dy = 0; dy < side; ++dy) {
        for (std::uint32_t dz = 0; dz < side; ++dz) {
          const octomap::point3d p = map.keyToCoord(offset(base, dx, dy, dz));
          const Eigen::Vector3d c(p.x(), p.y(), p.z());
          const Overlap o = overlap(c, half);
          if (occupied) {
            ++a.occupied_voxels;
            if (!is_solid(o.solid)) ++a.false_occupied_voxels;
            continue;
          }
          ++a.free_voxels;
          if (is_solid(o.solid)) {
            ++a.false_free_voxels;
            if (detail != nullptr) detail->false_free.push_back(c);
          } else if (!bounds_.contains(c)) {
            ++a.outside_bounds_free_voxels;
          } else if (!o.reached) {
            ++a.unreachable_free_voxels;
            if (detail != nullptr) detail->unreachable_free.push_back(c);
          }
        }
      }
    }
  }

  // 2. Surface voxels: solid now, face-adjacent to a voxel that was reachable
  //    at the start and is still free. Marked on the fill's grid grown by one
  //    voxel on every side.
  const octomap::OcTree& t = truth_.tree();
  const std::int64_t nx = reach_.dims[0];
  const std::int64_t ny = reach_.dims[1];
  const std::int64_t mx = nx + 2;
  const std::int64_t my = ny + 2;
  const std::int64_t mz = reach_.dims[2] + 2;
  std::vector<bool> marked(reach_.order.empty() ? 0 : static_cast<std::size_t>(mx * my * mz), false);
  for (const std::size_t id_u : reach_.order) {
    const auto id = static_cast<std::int64_t>(id_u);
    const std::int64_t k = id / (nx * ny);
    const std::int64_t j = (id % (nx * ny)) / nx;
    const std::int64_t i = id % nx;
    if (solid_at(t, offset(reach_.key_lo, i, j, k))) continue;  // closed by a scene change
    const std::int64_t nb[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k},
                                   {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
    for (const auto& n : nb) {
      const auto mid = static_cast<std::size_t>(((n[2] + 1) * my + n[1] + 1) * mx + n[0] + 1);
      if (marked[mid]) continue;
      const octomap::OcTreeKey nkey = offset(reach_.key_lo, n[0], n[1], n[2]);
      if (!solid_at(t, nkey)) continue;
      marked[mid] = true;
      ++a.surface_voxels;
      const octomap::point3d p = t.keyToCoord(nkey);
      const octomap::OcTreeNode* m = map.search(p);
      if (m == nullptr) {
        ++a.surface_unknown_voxels;
      } else if (map.isNodeOccupied(m)) {
        ++a.surface_occupied_voxels;
      } else {
        const octomap::point3d mc = map.keyToCoord(map.coordToKey(p));
        if (is_solid(overlap(Eigen::Vector3d(mc.x(), mc.y(), mc.z()), half).solid)) {
          ++a.surface_free_voxels;
        } else {
          ++a.surface_partial_voxels;
        }
      }
    }
  }
  return a;
}

}  // namespace stage::sim
