// NearestNeighboursLookup (docs/graph.md): PointIndex::count_within against
// a brute-force count on seeded random points at several radii, capacity
// overflow and non-finite input dropped and counted, rebuilds, bad queries.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "stage/graph/point_index.hpp"

namespace stage::graph {
namespace {

std::vector<Eigen::Vector3f> random_points(std::size_t n, std::uint32_t seed, float half_extent_m) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-half_extent_m, half_extent_m);
  std::vector<Eigen::Vector3f> p(n);
  for (auto& v : p) v = {u(rng), u(rng), u(rng)};
  return p;
}

// Independent of the library: the count in double, strictly inside.
std::size_t brute_force(const std::vector<Eigen::Vector3f>& pts, const Eigen::Vector3d& c, double r) {
  std::size_t n = 0;
  for (const auto& p : pts) n += (p.cast<double>() - c).squaredNorm() < r * r ? 1 : 0;
  return n;
}

TEST(PointIndex, CountWithinMatchesBruteForceOnSeededRandomPoints) {
  const auto pts = random_points(5000, 7, 6.0F);
  PointIndex index(5000);
  index.build(pts);
  ASSERT_EQ(index.size(), 5000U);
  EXPECT_EQ(index.dropped(), 0U);
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(-7.0, 7.0);
  std::size_t nonzero = 0;
  for (const double r : {0.05, 0.3, 1.0, 2.5, 8.0, 30.0}) {
    for (int q = 0; q < 100; ++q) {
      const Eigen::Vector3d c(u(rng), u(rng), u(rng));
      const std::size_t want = brute_force(pts, c, r);
      EXPECT_EQ(index.count_within(c, r), want) << "r=" << r << " q=" << q;
      EXPECT_EQ(index.count_within_linear(c, r), want) << "r=" << r << " q=" << q;
      nonzero += want > 0 ? 1 : 0;
    }
  }
  EXPECT_GT(nonzero, 300U) << "the radii must test real neighbourhoods";
  EXPECT_EQ(index.count_within(Eigen::Vector3d::Zero(), 100.0), 5000U);
}

TEST(PointIndex, QueryOnAPointCountsItAndStrictRadiusExcludesTheBoundary) {
  const std::vector<Eigen::Vector3f> pts{{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {0, 0, 4}};
  PointIndex index(8);
  index.build(pts);
  EXPECT_EQ(index.count_within({0, 0, 0}, 0.5), 1U);
  EXPECT_EQ(index.count_within({0, 0, 0}, 1.0), 1U) << "the point at exactly 1 m is not within";
  EXPECT_EQ(index.count_within({0, 0, 0}, 1.0001), 2U);
  EXPECT_EQ(index.count_within({0, 0, 0}, 2.5), 3U);
  EXPECT_EQ(index.count_within({0, 0, 0}, 4.5), 4U);
}

TEST(PointIndex, BuildBeyondMaxPointsDropsAndCountsTheRest) {
  const auto pts = random_points(1200, 3, 2.0F);
  PointIndex index(1000);
  EXPECT_EQ(index.max_points(), 1000U);
  index.build(pts);
  EXPECT_EQ(index.size(), 1000U);
  EXPECT_EQ(index.dropped(), 200U);
  const std::vector<Eigen::Vector3f> kept(pts.begin(), pts.begin() + 1000);
  EXPECT_EQ(index.count_within({0, 0, 0}, 1.0), brute_force(kept, {0, 0, 0}, 1.0));
  EXPECT_EQ(index.count_within({0, 0, 0}, 100.0), 1000U);
  // The counter accumulates over builds.
  index.build(pts);
  EXPECT_EQ(index.dropped(), 400U);
}

TEST(PointIndex, NonFinitePointsAreDroppedAndCounted) {
  const float nan = std::nanf("");
  const std::vector<Eigen::Vector3f> pts{{0, 0, 0}, {nan, 0, 0}, {0, INFINITY, 0}, {0.5F, 0, 0}};
  PointIndex index(10);
  index.build(pts);
  EXPECT_EQ(index.size(), 2U);
  EXPECT_EQ(index.dropped(), 2U);
  EXPECT_EQ(index.count_within({0, 0, 0}, 1.0), 2U);
}

TEST(PointIndex, RebuildReplacesThePoints) {
  PointIndex index(100);
  index.build(random_points(100, 1, 1.0F));
  EXPECT_EQ(index.count_within({0, 0, 0}, 10.0), 100U);
  const std::vector<Eigen::Vector3f> far{{50, 50, 50}, {51, 50, 50}};
  index.build(far);
  EXPECT_EQ(index.size(), 2U);
  EXPECT_EQ(index.count_within({0, 0, 0}, 10.0), 0U);
  EXPECT_EQ(index.count_within({50, 50, 50}, 1.5), 2U);
  index.build({});
  EXPECT_EQ(index.size(), 0U);
  EXPECT_EQ(index.count_within({50, 50, 50}, 1.5), 0U);
  EXPECT_EQ(index.build_failures(), 0U);
}

TEST(PointIndex, EmptyIndexAndBadQueriesCountNothing) {
  PointIndex index(10);
  EXPECT_EQ(index.size(), 0U);
  EXPECT_EQ(index.count_within({0, 0, 0}, 1.0), 0U) << "never built";
  const std::vector<Eigen::Vector3f> pts{{0, 0, 0}};
  index.build(pts);
  EXPECT_EQ(index.count_within({0, 0, 0}, 0.0), 0U);
  EXPECT_EQ(index.count_within({0, 0, 0}, -1.0), 0U);
  EXPECT_EQ(index.count_within({0, 0, 0}, std::nan("")), 0U);
  EXPECT_EQ(index.count_within({std::nan(""), 0, 0}, 1.0), 0U);
  EXPECT_EQ(index.count_within({0, 0, 0}, INFINITY), 0U);
  EXPECT_EQ(index.count_within_linear({0, 0, 0}, -1.0), 0U);
  PointIndex none(0);
  none.build(pts);
  EXPECT_EQ(none.size(), 0U);
  EXPECT_EQ(none.dropped(), 1U);
}

TEST(PointIndex, MovedIndexKeepsWorking) {
  PointIndex a(10);
  const std::vector<Eigen::Vector3f> pts{{0, 0, 0}, {0.2F, 0, 0}};
  a.build(pts);
  PointIndex b(std::move(a));
  EXPECT_EQ(b.count_within({0, 0, 0}, 1.0), 2U);
  b.build(pts);
  EXPECT_EQ(b.size(), 2U);
}

}  // namespace
}  // namespace stage::graph
