// The global graph G_G of the STAGE paper's global re-positioning
// (Algorithm 2, UpdateGlobalGraph: InsertSubGraphs, DetectOverlap and
// FormConnections; DESIGN.md section 2, "Global graph and re-positioning",
// steps 1-3; docs/local_exploration.md, "Global graph"). Each planning
// iteration hands its sub-graph S_G^i and its planning space P_vP_s to
// insert_sub_graph():
//
// 1. InsertSubGraphs. Every node of S_G^i is mapped to a global node: the
//    nearest existing global node within merge_distance_m (ties: the lower
//    id), nodes added earlier in the same call included, or else a new one
//    at the node's position. So G_G stays sparse where sub-graphs overlap
//    and one place is one node. The sub-graph's own edges are added between
//    the mapped global nodes without a collision check (FormConnections
//    checked them when S_G^i was built) where neither end moved; an edge
//    whose two ends merged into one node is left out. A merged end moves
//    the edge by up to merge_distance_m from the segment that was checked,
//    into a table's leg or a wall the checked one passed: such an edge,
//    when G_G does not have it yet, is checked with moved_ok where G_G puts
//    it and left out when that fails (merged_checks, merged_rejected). The
//    planner's moved_ok looks for occupied voxels only: the sphere that a
//    merge moved towards a wall sweeps voxels the lidar has not seen, which
//    is no obstacle (the segment check before execution has the last word).
//    The cost stays in the sub-graph: at most one check per sub-graph edge.
//    Cost of an edge = the distance between the global nodes.
// 2. DetectOverlap. The overlap is the nodes of S_G^i whose global node
//    lies inside the previous call's planning space (S_G^(i-1)'s P_vP_s);
//    the first call, and the first after clear(), has none. A global node
//    that several sub-graph nodes merged into counts once.
// 3. FormConnections, on the overlap only. Each overlap node is tried
//    against its max_overlap_neighbours nearest global nodes of S_G^(i-1)
//    within connect_radius_m (ties: the lower id; itself excluded). A pair
//    that is already an edge is kept without a check; a pair with a full
//    adjacency row is dropped without a check (edges_dropped); every other
//    pair is checked with edge_free(a, b) (collision_checks) and added when
//    it holds (edges_added), else counted in edges_rejected. This is the
//    paper's efficiency claim: collision checks happen only in the overlap.
//
// Storage: a graph::Graph of max_nodes nodes and max_edges_per_node edges a
// node (docs/graph.md), and a SpatialHash (stage/explore/spatial_hash.hpp)
// of the global node positions with cells of 2 x merge_distance_m (a merge
// lookup visits 2 x 2 x 2 cells; connect_radius_m when merge_distance_m is
// 0). The previous sub-graph is kept as its distinct global ids, their
// positions and a small SpatialHash of them (cells of connect_radius_m),
// in buffers of max_sub_graph_nodes.
//
// Cost of insert_sub_graph: O(sub-graph nodes x (8 cells + the global nodes
// in them) + sub-graph edges x (max_edges_per_node + at most one edge_free))
// for step 1, O(sub-graph
// nodes) point-in-box tests for step 2, O(overlap nodes x (the previous
// sub-graph's nodes within connect_radius_m + max_overlap_neighbours x
// (max_edges_per_node + one edge_free))) for step 3, and O(previous
// sub-graph's hash slots) to remember the sub-graph. Nothing in it walks
// G_G: the cost depends on the sub-graph and the overlap, not on the size of
// G_G (benchmark: docs/perf/global_graph.md).
//
// Overflow: when G_G is full, a new node is dropped and counted
// (nodes_dropped); the sub-graph node gets kNoNode and its edges are skipped
// (edges_dropped). A sub-graph with more than max_sub_graph_nodes nodes:
// the rest are dropped the same way. A sub-graph node with a non-finite
// position is dropped too. A full adjacency row drops the edge
// (edges_dropped). Never a crash.
//
// Real-time safety: the constructor allocates everything (and validates the
// options: std::invalid_argument); every other member is noexcept and
// allocates nothing. edge_free must not throw or allocate (in the planner it
// is WorldModel::segment_free). A copy allocates (the benchmark restores a
// pre-filled graph by copy-assignment, which reuses the storage).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/explore/planning_space.hpp"
#include "stage/explore/spatial_hash.hpp"
#include "stage/graph/graph.hpp"

namespace stage::explore {

/// Options of G_G (a `read_config` mapping; docs/local_exploration.md,
/// "Global graph", for the keys and ranges).
struct GlobalGraphOptions {
  /// Global nodes (fixed storage; a full graph drops new nodes, counted).
  std::uint32_t max_nodes = 100000;
  /// Adjacency row of a global node (full rows drop edges, counted).
  std::uint32_t max_edges_per_node = 16;
  /// A sub-graph node within this of a global node is merged into it [m].
  double merge_distance_m = 0.5;
  /// FormConnections on the overlap: candidates within this [m] (authors: 2 m edges).
  double connect_radius_m = 2.0;
  /// FormConnections on the overlap: candidates per overlap node.
  std::uint32_t max_overlap_neighbours = 8;
};

/// Does the segment a-b meet the closed axis-aligned box [lo, hi]?
bool segment_meets_box(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& lo,
                       const Eigen::Vector3d& hi) noexcept;

/// Throws std::invalid_argument naming the key when `o` is out of range.
void validate(const GlobalGraphOptions& o);
/// Reads every key (names as the fields); ranges as validate(). Not real-time safe.
void read_config(core::config::Node& node, GlobalGraphOptions& out);

/// What one insert_sub_graph() did.
struct GlobalUpdate {
  std::uint32_t inserted = 0;          ///< sub-graph nodes that became new global nodes
  std::uint32_t merged = 0;            ///< sub-graph nodes mapped to an existing global node
  std::uint32_t overlap_nodes = 0;     ///< distinct global nodes of the overlap (DetectOverlap)
  std::uint32_t collision_checks = 0;  ///< edge_free calls (FormConnections on the overlap)
  std::uint32_t edges_reused = 0;      ///< sub-graph edges now in G_G (added or already there)
  std::uint32_t merged_checks = 0;     ///< moved_ok calls on new sub-graph edges with a merged end (step 1)
  std::uint32_t merged_rejected = 0;   ///< of those, refused: the edge stays out of G_G
  std::uint32_t edges_added = 0;       ///< overlap edges added after a passing check
  std::uint32_t edges_rejected = 0;    ///< overlap candidates edge_free refused
  std::uint32_t nodes_dropped = 0;     ///< G_G (or the sub-graph buffer) full, or a non-finite position
  std::uint32_t edges_dropped = 0;     ///< a full adjacency row, or an end that was dropped
};

class GlobalGraph {
 public:
  /// Validates the options and allocates everything; max_sub_graph_nodes is
  /// the largest sub-graph remembered (planner.explore.max_nodes).
  GlobalGraph(const GlobalGraphOptions& options, std::uint32_t max_sub_graph_nodes);

  /// UpdateGlobalGraph with the sub-graph `sub` built in `space` (see the
  /// file comment); edge_free(const Eigen::Vector3d& a, const Eigen::Vector3d& b)
  /// -> bool is the collision check of a candidate overlap edge, moved_ok
  /// (same signature) that of a sub-graph edge a merge moved.
  template <class EdgeFree, class MovedOk>
  GlobalUpdate insert_sub_graph(const graph::Graph& sub, const PlanningSpace& space, EdgeFree&& edge_free,
                                MovedOk&& moved_ok) noexcept;
  /// The same with edge_free for both checks.
  template <class EdgeFree>
  GlobalUpdate insert_sub_graph(const graph::Graph& sub, const PlanningSpace& space, EdgeFree&& edge_free) noexcept {
    return insert_sub_graph(sub, space, edge_free, edge_free);
  }

  const graph::Graph& graph() const noexcept { return graph_; }
  /// The nearest global node within max_distance_m of p (ties: the lower
  /// id); kNoNode if none, for a non-finite p or a negative distance. Cost
  /// O(min(cells of the cube of side 2 x max_distance_m, nodes) + the nodes
  /// in those cells); beyond G_G's node count in cells, a linear scan.
  graph::NodeId nearest(const Eigen::Vector3d& p, double max_distance_m) const noexcept;
  /// The global id of each node of the last inserted sub-graph (kNoNode:
  /// dropped); empty before the first call and after clear().
  std::span<const graph::NodeId> last_sub_graph_ids() const noexcept { return {ids_.data(), sub_count_}; }
  /// Removes every global edge whose segment meets the closed axis-aligned
  /// box [lo, hi] (RemovePathWay and the zone it blocks, Algorithm 2); the
  /// number removed. 0 for a non-finite or empty box. Such an edge has both
  /// ends within the longest edge added since clear() of the box, so the
  /// cells of the box grown by that length are walked: cost O(min(those
  /// cells, nodes) + the nodes in them x max_edges_per_node x a
  /// segment-box test); a box larger in cells than G_G has nodes walks the
  /// nodes instead.
  std::size_t remove_edges_in_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) noexcept;
  /// The same, and each removed edge's two end positions into `removed`
  /// (the first removed.size(); the pictures draw them); `written` gets how
  /// many were written.
  std::size_t remove_edges_in_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                  std::span<std::pair<Eigen::Vector3d, Eigen::Vector3d>> removed,
                                  std::size_t& written) noexcept;
  /// UpdateGraph after a blockage: every edge whose segment meets the box
  /// [lo, hi] and for which edge_ok(a, b) is false now is removed (its end
  /// positions into `removed`, `written` of them); the number removed. The
  /// same walk as remove_edges_in_box, with a check per edge met.
  template <class EdgeOk>
  std::size_t remove_failing_edges_in_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, EdgeOk&& edge_ok,
                                          std::span<std::pair<Eigen::Vector3d, Eigen::Vector3d>> removed,
                                          std::size_t& written) noexcept;
  /// Calls fn(id) for every global node within radius_m of p (each once).
  /// Cost as nearest().
  template <class Fn>
  void for_each_node_within(const Eigen::Vector3d& p, double radius_m, Fn&& fn) const noexcept;
  /// Empties G_G and forgets the previous sub-graph; keeps the storage and
  /// the graph's counters. O(nodes in use + hash slots).
  void clear() noexcept;

  const GlobalGraphOptions& options() const noexcept { return options_; }
  std::uint32_t max_sub_graph_nodes() const noexcept { return max_sub_nodes_; }
  /// True once a sub-graph was inserted (since construction or clear()):
  /// the next call has a previous planning space to overlap.
  bool has_previous() const noexcept { return has_previous_; }
  /// The planning space of the last inserted sub-graph.
  const PlanningSpace& previous_space() const noexcept { return previous_space_; }
  /// The longest edge added since clear() [m] (the margin of remove_edges_in_box).
  double max_edge_length_m() const noexcept { return max_edge_length_m_; }

 private:
  struct Candidate {
    double distance_sq;
    graph::NodeId id;
  };

  /// Step 1 (InsertSubGraphs), the nodes: fills ids_, moved_ and sub_count_.
  void insert_nodes(const graph::Graph& sub, GlobalUpdate& u) noexcept;
  /// Step 1, the edges (see the file comment).
  template <class MovedOk>
  void insert_edges(const graph::Graph& sub, GlobalUpdate& u, MovedOk& moved_ok) noexcept;
  /// A fresh mark for a pass over nodes (first_visit).
  void new_pass() noexcept { ++pass_; }
  /// True the first time n is seen in this pass.
  bool first_visit(graph::NodeId n) noexcept;
  /// Step 3's candidates for global node g: its nearest previous sub-graph
  /// nodes within connect_radius_m, nearest first (into candidates_).
  std::span<const Candidate> overlap_candidates(graph::NodeId g) noexcept;
  /// Adds a-b with cost = the distance; false when a row is full.
  bool add_edge(graph::NodeId a, graph::NodeId b) noexcept;
  bool row_full(graph::NodeId n) const noexcept {
    return graph_.neighbours(n).size() >= options_.max_edges_per_node;
  }
  /// Keeps this sub-graph (ids_) and its space as the previous ones.
  void remember(const PlanningSpace& space) noexcept;

  GlobalGraphOptions options_;
  std::uint32_t max_sub_nodes_;
  graph::Graph graph_;
  SpatialHash hash_;
  double max_edge_length_m_ = 0.0;
  std::vector<std::uint64_t> seen_;   // per global node: the last pass that visited it
  std::uint64_t pass_ = 0;
  // The last inserted sub-graph: a global id per node.
  std::vector<graph::NodeId> ids_;
  std::vector<std::uint8_t> moved_;  // per sub-graph node: merged into a global node elsewhere
  std::uint32_t sub_count_ = 0;
  // The previous sub-graph for FormConnections: distinct global ids, their
  // positions, and a hash of them by index.
  std::vector<graph::NodeId> previous_ids_;
  std::vector<Eigen::Vector3d> previous_positions_;
  std::uint32_t previous_count_ = 0;
  SpatialHash previous_hash_;
  PlanningSpace previous_space_;
  bool has_previous_ = false;
  std::vector<Candidate> candidates_;
};

template <class Fn>
void GlobalGraph::for_each_node_within(const Eigen::Vector3d& p, double radius_m, Fn&& fn) const noexcept {
  if (!p.allFinite() || !(radius_m >= 0.0) || graph_.node_count() == 0) return;
  const double r2 = radius_m * radius_m;
  const auto visit = [&](graph::NodeId n) {
    if ((graph_.position(n) - p).squaredNorm() <= r2) fn(n);
  };
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(radius_m);
  if (hash_.cells_in(p - r, p + r) > static_cast<double>(graph_.node_count())) {
    for (graph::NodeId n = 0; n < graph_.node_count(); ++n) visit(n);
  } else {
    hash_.for_each_in_cells(p - r, p + r, visit);
  }
}

template <class EdgeOk>
std::size_t GlobalGraph::remove_failing_edges_in_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                                     EdgeOk&& edge_ok,
                                                     std::span<std::pair<Eigen::Vector3d, Eigen::Vector3d>> out,
                                                     std::size_t& written) noexcept {
  written = 0;
  if (!lo.allFinite() || !hi.allFinite() || (lo.array() > hi.array()).any()) return 0;
  std::size_t removed = 0;
  const auto visit = [&](graph::NodeId a) {
    const Eigen::Vector3d pa = graph_.position(a);
    for (std::size_t i = 0; i < graph_.neighbours(a).size();) {
      const graph::NodeId b = graph_.neighbours(a)[i].to;
      const Eigen::Vector3d pb = graph_.position(b);
      if (b > a && segment_meets_box(pa, pb, lo, hi) && !edge_ok(pa, pb) && graph_.remove_edge(a, b)) {
        ++removed;
        if (written < out.size()) out[written++] = {pa, pb};
      } else {
        ++i;
      }
    }
  };
  const Eigen::Vector3d margin = Eigen::Vector3d::Constant(max_edge_length_m_);
  if (hash_.cells_in(lo - margin, hi + margin) > static_cast<double>(graph_.node_count())) {
    for (graph::NodeId n = 0; n < graph_.node_count(); ++n) visit(n);
  } else {
    hash_.for_each_in_cells(lo - margin, hi + margin, visit);
  }
  return removed;
}

template <class MovedOk>
void GlobalGraph::insert_edges(const graph::Graph& sub, GlobalUpdate& u, MovedOk& moved_ok) noexcept {
  const std::uint32_t total = sub.node_count();
  // Each undirected edge once, from its lower sub-graph id.
  for (graph::NodeId k = 0; k < total; ++k) {
    for (const graph::Edge& e : sub.neighbours(k)) {
      if (e.to <= k) continue;
      const graph::NodeId a = k < sub_count_ ? ids_[k] : graph::kNoNode;
      const graph::NodeId b = e.to < sub_count_ ? ids_[e.to] : graph::kNoNode;
      if (a == graph::kNoNode || b == graph::kNoNode) {
        ++u.edges_dropped;
        continue;
      }
      if (a == b) continue;  // both ends merged into one global node
      if (graph_.has_edge(a, b)) {
        ++u.edges_reused;
        continue;
      }
      if (moved_[k] != 0 || moved_[e.to] != 0) {
        // Not the segment FormConnections checked: check it where it lies
        // (not when a full row would drop it anyway).
        if (row_full(a) || row_full(b)) {
          ++u.edges_dropped;
          continue;
        }
        ++u.merged_checks;
        if (!moved_ok(graph_.position(a), graph_.position(b))) {
          ++u.merged_rejected;
          continue;
        }
      }
      if (add_edge(a, b)) {
        ++u.edges_reused;
      } else {
        ++u.edges_dropped;
      }
    }
  }
}

template <class EdgeFree, class MovedOk>
GlobalUpdate GlobalGraph::insert_sub_graph(const graph::Graph& sub, const PlanningSpace& space, EdgeFree&& edge_free,
                                           MovedOk&& moved_ok) noexcept {
  GlobalUpdate u;
  insert_nodes(sub, u);  // InsertSubGraphs
  insert_edges(sub, u, moved_ok);
  if (has_previous_) {
    new_pass();
    for (std::uint32_t k = 0; k < sub_count_; ++k) {
      const graph::NodeId g = ids_[k];
      // DetectOverlap: in the previous planning space, each global node once.
      if (g == graph::kNoNode || !previous_space_.contains(graph_.position(g)) || !first_visit(g)) continue;
      ++u.overlap_nodes;
      // FormConnections on the overlap only.
      for (const Candidate& c : overlap_candidates(g)) {
        if (graph_.has_edge(g, c.id)) continue;
        if (row_full(g) || row_full(c.id)) {
          ++u.edges_dropped;
          continue;
        }
        ++u.collision_checks;
        if (!edge_free(graph_.position(g), graph_.position(c.id))) {
          ++u.edges_rejected;
          continue;
        }
        if (add_edge(g, c.id)) {
          ++u.edges_added;
        } else {
          ++u.edges_dropped;
        }
      }
    }
  }
  remember(space);
  return u;
}

}  // namespace stage::explore
