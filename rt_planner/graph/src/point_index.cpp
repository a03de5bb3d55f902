// NearestNeighboursLookup: nanoflann kd-tree over a fixed point store, with a
// counting result set so that a query allocates nothing (docs/graph.md).
#include "stage/graph/point_index.hpp"

#include <nanoflann.hpp>

#include <cmath>
#include <new>
#include <vector>

namespace stage::graph {

namespace {

// The dataset interface nanoflann's KDTreeSingleIndexAdaptor reads.
struct PointStore {
  std::vector<Eigen::Vector3f> points;  ///< capacity max_points, never reallocated
  std::size_t count = 0;

  std::size_t kdtree_get_point_count() const { return count; }
  float kdtree_get_pt(std::size_t idx, std::size_t dim) const { return points[idx][static_cast<Eigen::Index>(dim)]; }
  template <class Bbox>
  bool kdtree_get_bbox(Bbox& /*bb*/) const {
    return false;  // nanoflann computes it
  }
};

using Metric = nanoflann::L2_Simple_Adaptor<float, PointStore, float, std::uint32_t>;
using Tree = nanoflann::KDTreeSingleIndexAdaptor<Metric, PointStore, 3, std::uint32_t>;

// A radius result set that only counts: nothing is stored, so a query never
// allocates (nanoflann's RadiusResultSet appends to a std::vector).
class CountingResultSet {
 public:
  using DistanceType = float;
  using IndexType = std::uint32_t;

  explicit CountingResultSet(float radius_sq) : radius_sq_(radius_sq) {}
  void init() {}
  void clear() { count_ = 0; }
  std::size_t size() const { return count_; }
  bool full() const { return true; }
  bool addPoint(float dist_sq, std::uint32_t /*index*/) {
    if (dist_sq < radius_sq_) ++count_;
    return true;
  }
  float worstDist() const { return radius_sq_; }

 private:
  float radius_sq_;
  std::size_t count_ = 0;
};

bool finite(const Eigen::Vector3f& p) { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }

// The query in the index's own precision; false for a query that matches nothing.
bool query(const Eigen::Vector3d& centre, double radius_m, Eigen::Vector3f& c, float& radius_sq) {
  if (!centre.allFinite() || !std::isfinite(radius_m) || !(radius_m > 0.0)) return false;
  c = centre.cast<float>();
  const float r = static_cast<float>(radius_m);
  radius_sq = r * r;
  return c.allFinite() && std::isfinite(radius_sq);
}

}  // namespace

struct PointIndex::Impl {
  explicit Impl(std::size_t max_points)
      : tree(3, store, nanoflann::KDTreeSingleIndexAdaptorParams(10, nanoflann::KDTreeSingleIndexAdaptorFlags::SkipInitialBuildIndex)) {
    store.points.resize(max_points, Eigen::Vector3f::Zero());
    // nanoflann's index permutation: reserved so that buildIndex() never grows it.
    tree.vAcc.reserve(max_points);
  }

  PointStore store;
  Tree tree;
  bool built = false;
  std::uint64_t dropped = 0;
  std::uint64_t build_failures = 0;
};

PointIndex::PointIndex(std::size_t max_points) : impl_(std::make_unique<Impl>(max_points)) {}
PointIndex::~PointIndex() = default;
PointIndex::PointIndex(PointIndex&&) noexcept = default;
PointIndex& PointIndex::operator=(PointIndex&&) noexcept = default;

void PointIndex::build(std::span<const Eigen::Vector3f> points) noexcept {
  if (!impl_) return;
  Impl& m = *impl_;
  const std::size_t cap = m.store.points.size();
  std::size_t n = 0;
  for (const Eigen::Vector3f& p : points) {
    if (n < cap && finite(p)) {
      m.store.points[n++] = p;
    } else {
      ++m.dropped;
    }
  }
  m.store.count = n;
  try {
    m.tree.buildIndex();
    m.built = true;
  } catch (...) {
    // Only std::bad_alloc from nanoflann's pool can come here.
    ++m.build_failures;
    m.store.count = 0;
    m.built = false;
  }
}

std::size_t PointIndex::size() const noexcept { return impl_ && impl_->built ? impl_->store.count : 0; }

std::size_t PointIndex::max_points() const noexcept { return impl_ ? impl_->store.points.size() : 0; }

std::size_t PointIndex::count_within(const Eigen::Vector3d& centre, double radius_m) const noexcept {
  Eigen::Vector3f c;
  float radius_sq = 0.0F;
  if (size() == 0 || !query(centre, radius_m, c, radius_sq)) return 0;
  CountingResultSet result(radius_sq);
  try {
    impl_->tree.findNeighbors(result, c.data(), nanoflann::SearchParams(0, 0.0F, false));
  } catch (...) {
    return 0;  // not reachable: the tree is built whenever size() > 0
  }
  return result.size();
}

std::size_t PointIndex::count_within_linear(const Eigen::Vector3d& centre, double radius_m) const noexcept {
  Eigen::Vector3f c;
  float radius_sq = 0.0F;
  if (size() == 0 || !query(centre, radius_m, c, radius_sq)) return 0;
  std::size_t count = 0;
  const Eigen::Vector3f* p = impl_->store.points.data();
  for (std::size_t i = 0; i < impl_->store.count; ++i) {
    // The same float arithmetic as nanoflann's L2_Simple_Adaptor.
    float d = 0.0F;
    for (int k = 0; k < 3; ++k) {
      const float diff = c[k] - p[i][k];
      d += diff * diff;
    }
    if (d < radius_sq) ++count;
  }
  return count;
}

std::uint64_t PointIndex::dropped() const noexcept { return impl_ ? impl_->dropped : 0; }

std::uint64_t PointIndex::build_failures() const noexcept { return impl_ ? impl_->build_failures : 0; }

}  // namespace stage::graph
