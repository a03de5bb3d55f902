// Side-by-side helpers: feed the same world rays to stock
// OcTree::insertPointCloud and measure the classification mismatch of our
// WorldModel against it on the touched voxels (the union of stock's per-scan
// update sets). Test-only code.
#pragma once

#include <octomap/OcTree.h>

#include <memory>
#include <span>

#include "stage/map/map_config.hpp"
#include "stage/map/scan_view.hpp"
#include "stage/map/world_model.hpp"

namespace stage::map::testing {

inline std::unique_ptr<octomap::OcTree> make_stock_tree(const MapConfig& c) {
  auto t = std::make_unique<octomap::OcTree>(c.resolution_m);
  t->setProbHit(c.prob_hit);
  t->setProbMiss(c.prob_miss);
  t->setClampingThresMin(c.clamp_min);
  t->setClampingThresMax(c.clamp_max);
  t->setOccupancyThres(c.occupancy_threshold);
  return t;
}

/// Rays of one single-origin scan as a stock point cloud.
inline octomap::Pointcloud to_cloud(std::span<const WorldRay> rays, octomap::point3d& origin) {
  octomap::Pointcloud cloud;
  cloud.reserve(rays.size());
  for (const WorldRay& r : rays) cloud.push_back(r.end.x(), r.end.y(), r.end.z());
  if (!rays.empty()) origin = octomap::point3d(rays[0].origin.x(), rays[0].origin.y(), rays[0].origin.z());
  return cloud;
}

/// Adds stock's update set of one scan to `touched`.
inline void add_touched(const octomap::OcTree& stock, const octomap::Pointcloud& cloud, const octomap::point3d& origin,
                        double max_range_m, octomap::KeySet& touched) {
  octomap::KeySet free_cells;
  octomap::KeySet occupied_cells;
  const_cast<octomap::OcTree&>(stock).computeUpdate(cloud, origin, free_cells, occupied_cells, max_range_m);
  touched.insert(free_cells.begin(), free_cells.end());
  touched.insert(occupied_cells.begin(), occupied_cells.end());
}

struct Mismatch {
  std::size_t touched = 0;
  std::size_t differing = 0;
  double percent() const { return touched == 0 ? 0.0 : 100.0 * static_cast<double>(differing) / static_cast<double>(touched); }
};

/// Compares the classifications of two trees on the touched voxels.
inline Mismatch compare(const octomap::OcTree& stock, const octomap::OcTree& other, const octomap::KeySet& touched) {
  Mismatch m;
  for (const octomap::OcTreeKey& k : touched) {
    ++m.touched;
    if (classify(stock, k) != classify(other, k)) ++m.differing;
  }
  return m;
}

/// Compares classifications (after model.flush()).
inline Mismatch compare(const octomap::OcTree& stock, const WorldModel& model, const octomap::KeySet& touched) {
  return compare(stock, model.tree(), touched);
}

}  // namespace stage::map::testing
