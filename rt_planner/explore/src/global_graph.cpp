// The global graph G_G: InsertSubGraphs, DetectOverlap, FormConnections on
// the overlap (paper, Algorithm 2; docs/local_exploration.md, "Global graph").
#include "stage/explore/global_graph.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>

namespace stage::explore {

namespace {

using Report = std::function<void(const std::string& key, const std::string& message)>;

// Every range, once: read_config reports through the config node (file, key
// path), validate throws.
void check(const GlobalGraphOptions& o, const Report& report) {
  const auto range = [&](const char* key, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi)) report(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  };
  range("max_nodes", o.max_nodes, 1.0, 10000000.0);
  range("max_edges_per_node", o.max_edges_per_node, 2.0, 64.0);
  range("merge_distance_m", o.merge_distance_m, 0.0, 5.0);
  range("connect_radius_m", o.connect_radius_m, 0.1, 20.0);
  range("max_overlap_neighbours", o.max_overlap_neighbours, 1.0, 64.0);
}

// The hash's cell: a merge lookup (radius merge_distance_m) visits 2 x 2 x 2 cells.
double cell_size_m(const GlobalGraphOptions& o) noexcept {
  return o.merge_distance_m > 0.0 ? 2.0 * o.merge_distance_m : o.connect_radius_m;
}

}  // namespace

// Slab test on the segment's parameter t in [0, 1].
bool segment_meets_box(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& lo,
                       const Eigen::Vector3d& hi) noexcept {
  double t0 = 0.0;
  double t1 = 1.0;
  for (int i = 0; i < 3; ++i) {
    const double d = b[i] - a[i];
    if (d == 0.0) {
      if (a[i] < lo[i] || a[i] > hi[i]) return false;
      continue;
    }
    double near = (lo[i] - a[i]) / d;
    double far = (hi[i] - a[i]) / d;
    if (near > far) std::swap(near, far);
    t0 = std::max(t0, near);
    t1 = std::min(t1, far);
    if (t0 > t1) return false;
  }
  return true;
}


void validate(const GlobalGraphOptions& o) {
  check(o, [](const std::string& key, const std::string& message) {
    throw std::invalid_argument("GlobalGraphOptions: " + key + " " + message);
  });
}

void read_config(core::config::Node& node, GlobalGraphOptions& out) {
  node.get("max_nodes", out.max_nodes);
  node.get("max_edges_per_node", out.max_edges_per_node);
  node.get("merge_distance_m", out.merge_distance_m);
  node.get("connect_radius_m", out.connect_radius_m);
  node.get("max_overlap_neighbours", out.max_overlap_neighbours);
  check(out, [&](const std::string& key, const std::string& message) { node.error(key, message); });
}

namespace {
// Validates before any member is sized from the options.
const GlobalGraphOptions& validated(const GlobalGraphOptions& o) {
  validate(o);
  return o;
}
}  // namespace

GlobalGraph::GlobalGraph(const GlobalGraphOptions& options, std::uint32_t max_sub_graph_nodes)
    : options_(validated(options)),
      max_sub_nodes_(max_sub_graph_nodes),
      graph_(graph::GraphCapacity{options.max_nodes, options.max_edges_per_node}),
      hash_(options.max_nodes, 0),
      seen_(options.max_nodes, 0),
      ids_(max_sub_graph_nodes, graph::kNoNode),
      moved_(max_sub_graph_nodes, 0),
      previous_ids_(max_sub_graph_nodes, graph::kNoNode),
      previous_positions_(max_sub_graph_nodes, Eigen::Vector3d::Zero()),
      previous_hash_(max_sub_graph_nodes, 0),
      candidates_(max_sub_graph_nodes) {
  hash_.clear(cell_size_m(options_));
  previous_hash_.clear(options_.connect_radius_m);
}

bool GlobalGraph::first_visit(graph::NodeId n) noexcept {
  if (seen_[n] == pass_) return false;
  seen_[n] = pass_;
  return true;
}

graph::NodeId GlobalGraph::nearest(const Eigen::Vector3d& p, double max_distance_m) const noexcept {
  if (!p.allFinite() || !(max_distance_m >= 0.0) || graph_.node_count() == 0) return graph::kNoNode;
  graph::NodeId best = graph::kNoNode;
  double best_d2 = std::numeric_limits<double>::infinity();
  const auto consider = [&](graph::NodeId n) {
    const double d2 = (graph_.position(n) - p).squaredNorm();
    if (d2 < best_d2 || (d2 == best_d2 && n < best)) {
      best_d2 = d2;
      best = n;
    }
  };
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(max_distance_m);
  if (hash_.cells_in(p - r, p + r) > static_cast<double>(graph_.node_count())) {
    for (graph::NodeId n = 0; n < graph_.node_count(); ++n) consider(n);
  } else {
    hash_.for_each_in_cells(p - r, p + r, consider);
  }
  return best_d2 <= max_distance_m * max_distance_m ? best : graph::kNoNode;
}

bool GlobalGraph::add_edge(graph::NodeId a, graph::NodeId b) noexcept {
  const double length = (graph_.position(a) - graph_.position(b)).norm();
  if (!graph_.add_edge(a, b, static_cast<float>(length))) return false;
  max_edge_length_m_ = std::max(max_edge_length_m_, length);
  return true;
}

void GlobalGraph::insert_nodes(const graph::Graph& sub, GlobalUpdate& u) noexcept {
  const std::uint32_t total = sub.node_count();
  sub_count_ = std::min(total, max_sub_nodes_);
  u.nodes_dropped += total - sub_count_;
  for (graph::NodeId k = 0; k < sub_count_; ++k) {
    const Eigen::Vector3d& p = sub.position(k);
    graph::NodeId g = graph::kNoNode;
    bool moved = false;
    if (p.allFinite()) {
      g = nearest(p, options_.merge_distance_m);
      if (g != graph::kNoNode) {
        ++u.merged;
        moved = (graph_.position(g) - p).squaredNorm() > 1e-12;
      } else if ((g = graph_.add_node(p)) != graph::kNoNode) {
        hash_.insert(g, p);
        ++u.inserted;
      }
    }
    if (g == graph::kNoNode) ++u.nodes_dropped;
    ids_[k] = g;
    moved_[k] = moved ? 1 : 0;
  }
}

std::span<const GlobalGraph::Candidate> GlobalGraph::overlap_candidates(graph::NodeId g) noexcept {
  const Eigen::Vector3d& p = graph_.position(g);
  std::size_t n = 0;
  previous_hash_.for_each_within(p, options_.connect_radius_m, previous_positions_, [&](graph::NodeId i) {
    const graph::NodeId id = previous_ids_[i];
    if (id != g) candidates_[n++] = {(previous_positions_[i] - p).squaredNorm(), id};
  });
  const std::size_t k = std::min<std::size_t>(n, options_.max_overlap_neighbours);
  const auto first = candidates_.begin();
  std::partial_sort(first, first + static_cast<std::ptrdiff_t>(k), first + static_cast<std::ptrdiff_t>(n),
                    [](const Candidate& x, const Candidate& y) {
                      return x.distance_sq < y.distance_sq || (x.distance_sq == y.distance_sq && x.id < y.id);
                    });
  return {candidates_.data(), k};
}

void GlobalGraph::remember(const PlanningSpace& space) noexcept {
  previous_space_ = space;
  has_previous_ = true;
  previous_count_ = 0;
  previous_hash_.clear(options_.connect_radius_m);
  new_pass();
  for (std::uint32_t k = 0; k < sub_count_; ++k) {
    const graph::NodeId g = ids_[k];
    if (g == graph::kNoNode || !first_visit(g)) continue;
    previous_ids_[previous_count_] = g;
    previous_positions_[previous_count_] = graph_.position(g);
    previous_hash_.insert(previous_count_, graph_.position(g));
    ++previous_count_;
  }
}

std::size_t GlobalGraph::remove_edges_in_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) noexcept {
  std::size_t written = 0;
  return remove_edges_in_box(lo, hi, {}, written);
}

std::size_t GlobalGraph::remove_edges_in_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                             std::span<std::pair<Eigen::Vector3d, Eigen::Vector3d>> out,
                                             std::size_t& written) noexcept {
  // Every edge met fails.
  return remove_failing_edges_in_box(
      lo, hi, [](const Eigen::Vector3d&, const Eigen::Vector3d&) { return false; }, out, written);
}

void GlobalGraph::clear() noexcept {
  graph_.clear();
  hash_.clear(cell_size_m(options_));
  max_edge_length_m_ = 0.0;
  sub_count_ = 0;
  previous_count_ = 0;
  previous_hash_.clear(options_.connect_radius_m);
  has_previous_ = false;
  previous_space_ = PlanningSpace{};
}

}  // namespace stage::explore
