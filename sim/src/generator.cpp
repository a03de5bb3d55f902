// Procedural subterranean worlds (generator.hpp; docs/simulator.md
// "Generator"): grow a centreline graph with a seeded RNG, carve free space
// around it (passages, cavern, shafts, rooms), then store only a solid shell
// of voxels around the free space.
#include "stage/sim/generator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <unordered_set>

#include "stage/sim/random.hpp"

namespace stage::sim {
namespace {

constexpr double kPi = std::numbers::pi;

using KeySet = std::unordered_set<std::uint64_t>;

std::uint64_t pack(const octomap::OcTreeKey& k) {
  return (static_cast<std::uint64_t>(k[0]) << 32U) | (static_cast<std::uint64_t>(k[1]) << 16U) |
         static_cast<std::uint64_t>(k[2]);
}
octomap::OcTreeKey unpack(std::uint64_t v) {
  return {static_cast<octomap::key_type>((v >> 32U) & 0xFFFFU),
          static_cast<octomap::key_type>((v >> 16U) & 0xFFFFU),
          static_cast<octomap::key_type>(v & 0xFFFFU)};
}

double segment_param(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  if (len2 < 1e-12) return 0.0;
  return std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
}

double point_segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                              const Eigen::Vector2d& b) {
  const double t = segment_param(p, a, b);
  return (p - (a + t * (b - a))).norm();
}

double cross2(const Eigen::Vector2d& u, const Eigen::Vector2d& v) { return u.x() * v.y() - u.y() * v.x(); }

double segment_segment_distance(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                const Eigen::Vector2d& c, const Eigen::Vector2d& d) {
  const double d1 = cross2(b - a, c - a);
  const double d2 = cross2(b - a, d - a);
  const double d3 = cross2(d - c, a - c);
  const double d4 = cross2(d - c, b - c);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) {
    return 0.0;
  }
  return std::min({point_segment_distance(a, c, d), point_segment_distance(b, c, d),
                   point_segment_distance(c, a, b), point_segment_distance(d, a, b)});
}

/// Free space accumulated voxel by voxel, then turned into a solid shell.
class Carver {
 public:
  explicit Carver(octomap::OcTree& tree) : tree_(tree) {}

  /// Calls `inside(centre)` for every voxel centre in [lo, hi] and marks the
  /// voxel free (or solid when `solid`) where it returns true.
  template <class Fn>
  void carve(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, Fn inside, bool solid = false) {
    const octomap::OcTreeKey k0 = tree_.coordToKey(lo.x(), lo.y(), lo.z());
    const octomap::OcTreeKey k1 = tree_.coordToKey(hi.x(), hi.y(), hi.z());
    for (unsigned x = k0[0]; x <= k1[0]; ++x) {
      for (unsigned y = k0[1]; y <= k1[1]; ++y) {
        for (unsigned z = k0[2]; z <= k1[2]; ++z) {
          const octomap::OcTreeKey key(static_cast<octomap::key_type>(x),
                                       static_cast<octomap::key_type>(y),
                                       static_cast<octomap::key_type>(z));
          const octomap::point3d c = tree_.keyToCoord(key);
          if (!inside(Eigen::Vector3d(c.x(), c.y(), c.z()))) continue;
          if (solid) {
            free_.erase(pack(key));
          } else {
            free_.insert(pack(key));
          }
        }
      }
    }
  }

  void passage(const Passage& p) {
    const double hw = 0.5 * p.width_m;
    const Eigen::Vector2d lo2 = p.a.cwiseMin(p.b).array() - hw;
    const Eigen::Vector2d hi2 = p.a.cwiseMax(p.b).array() + hw;
    const double zlo = std::min(p.floor_a_m, p.floor_b_m);
    const double zhi = std::max(p.floor_a_m, p.floor_b_m) + p.height_m;
    carve(Eigen::Vector3d(lo2.x(), lo2.y(), zlo), Eigen::Vector3d(hi2.x(), hi2.y(), zhi),
          [&](const Eigen::Vector3d& c) {
            const Eigen::Vector2d q(c.x(), c.y());
            const double t = segment_param(q, p.a, p.b);
            const double d = (q - (p.a + t * (p.b - p.a))).norm();
            if (d > hw) return false;
            const double floor = p.floor_a_m + t * (p.floor_b_m - p.floor_a_m);
            double ceil = floor + p.height_m;
            if (p.arched) {
              const double s = d / hw;
              ceil = floor + p.height_m * (0.55 + 0.45 * std::sqrt(std::max(0.0, 1.0 - s * s)));
            }
            return c.z() >= floor && c.z() <= ceil;
          });
  }

  void cavern(const Eigen::Vector3d& centre, const Eigen::Vector3d& radii, double floor_z) {
    carve(centre - radii, centre + radii, [&](const Eigen::Vector3d& c) {
      const Eigen::Vector3d q = (c - centre).cwiseQuotient(radii);
      return q.squaredNorm() <= 1.0 && c.z() >= floor_z;
    });
  }

  void shaft(const Eigen::Vector2d& xy, double radius_m, double z0, double z1) {
    carve(Eigen::Vector3d(xy.x() - radius_m, xy.y() - radius_m, z0),
          Eigen::Vector3d(xy.x() + radius_m, xy.y() + radius_m, z1), [&](const Eigen::Vector3d& c) {
            return (Eigen::Vector2d(c.x(), c.y()) - xy).norm() <= radius_m;
          });
  }

  void box(const Box& b, bool solid = false) {
    carve(b.min_m, b.max_m, [&](const Eigen::Vector3d& c) { return b.contains(c); }, solid);
  }

  /// Writes the solid shell (voxels within shell_m of free space) into the tree.
  void emit_shell(double shell_m, float occupied_log_odds) {
    const double res = tree_.getResolution();
    const int s = std::max(1, static_cast<int>(std::ceil(shell_m / res - 1e-9)));
    KeySet solid;
    solid.reserve(free_.size());
    auto is_free = [&](int x, int y, int z) {
      return free_.count(pack(octomap::OcTreeKey(static_cast<octomap::key_type>(x),
                                                 static_cast<octomap::key_type>(y),
                                                 static_cast<octomap::key_type>(z)))) != 0;
    };
    // Chebyshev dilation of the free space by s voxels, one 26-neighbour ring
    // per pass, starting from the free voxels on the boundary.
    std::vector<std::uint64_t> frontier;
    for (const std::uint64_t v : free_) {
      const octomap::OcTreeKey k = unpack(v);
      const int x = k[0];
      const int y = k[1];
      const int z = k[2];
      if (!(is_free(x - 1, y, z) && is_free(x + 1, y, z) && is_free(x, y - 1, z) &&
            is_free(x, y + 1, z) && is_free(x, y, z - 1) && is_free(x, y, z + 1))) {
        frontier.push_back(v);
      }
    }
    std::vector<std::uint64_t> next;
    for (int pass = 0; pass < s; ++pass) {
      next.clear();
      for (const std::uint64_t v : frontier) {
        const octomap::OcTreeKey k = unpack(v);
        for (int dx = -1; dx <= 1; ++dx) {
          for (int dy = -1; dy <= 1; ++dy) {
            for (int dz = -1; dz <= 1; ++dz) {
              const int x = k[0] + dx;
              const int y = k[1] + dy;
              const int z = k[2] + dz;
              if (is_free(x, y, z)) continue;
              const std::uint64_t n = pack(octomap::OcTreeKey(static_cast<octomap::key_type>(x),
                                                              static_cast<octomap::key_type>(y),
                                                              static_cast<octomap::key_type>(z)));
              if (solid.insert(n).second) next.push_back(n);
            }
          }
        }
      }
      frontier.swap(next);
    }
    // Sorted insertion keeps the tree build independent of hash order.
    std::vector<std::uint64_t> keys(solid.begin(), solid.end());
    std::sort(keys.begin(), keys.end());
    for (const std::uint64_t v : keys) tree_.setNodeValue(unpack(v), occupied_log_odds, true);
    tree_.updateInnerOccupancy();
    tree_.prune();
  }

 private:
  octomap::OcTree& tree_;
  KeySet free_;
};

struct GraphGrower {
  SimRng& rng;
  const GeneratorOptions& opt;
  Layout& layout;
  double width_scale = 1.0;
  double floor_step_m = 0.3;   ///< largest floor change per passage [m]
  bool arched = false;
  std::vector<double> node_floor{};
  std::vector<double> node_heading{};
  std::vector<int> passage_of_node{};  ///< passage that created the node (-1: root)
  std::optional<std::pair<int, double>> keep_out{};  ///< node and radius (cavern)

  int add_node(const Eigen::Vector2d& p, double floor, double heading, int from_passage) {
    layout.nodes.push_back(p);
    layout.node_degree.push_back(0);
    node_floor.push_back(floor);
    node_heading.push_back(heading);
    passage_of_node.push_back(from_passage);
    return static_cast<int>(layout.nodes.size()) - 1;
  }

  bool clear(int from, const Eigen::Vector2d& a, const Eigen::Vector2d& b, double hw) const {
    const double margin = 2.0 * opt.shell_m + 1.0;
    for (std::size_t i = 0; i < layout.passages.size(); ++i) {
      const Passage& p = layout.passages[i];
      const bool shares = (p.a - a).norm() < 1e-9 || (p.b - a).norm() < 1e-9;
      const double need = hw + 0.5 * p.width_m + margin;
      if (shares) {
        // Only the far end must stay clear of the neighbour (no overlap along it).
        if (point_segment_distance(b, p.a, p.b) < need) return false;
        continue;
      }
      if (segment_segment_distance(a, b, p.a, p.b) < need) return false;
    }
    if (keep_out && keep_out->first != from) {
      const Eigen::Vector2d c = layout.nodes[static_cast<std::size_t>(keep_out->first)];
      if (point_segment_distance(c, a, b) < keep_out->second + hw + margin) return false;
    }
    return true;
  }

  /// Tries to add one passage from node `from` with heading `heading`.
  bool grow(int from, double heading, double length_m, bool narrow) {
    const Eigen::Vector2d a = layout.nodes[static_cast<std::size_t>(from)];
    const Eigen::Vector2d b = a + length_m * Eigen::Vector2d(std::cos(heading), std::sin(heading));
    const double width = narrow ? opt.narrow_width_m
                                : width_scale * rng.uniform(opt.min_width_m, opt.max_width_m);
    if (!clear(from, a, b, 0.5 * width)) return false;
    const double floor_a = node_floor[static_cast<std::size_t>(from)];
    const double floor_b = floor_a + rng.uniform(-floor_step_m, floor_step_m);
    Passage p;
    p.a = a;
    p.b = b;
    p.width_m = width;
    p.height_m = narrow ? std::min(opt.height_m, 2.2) : opt.height_m * rng.uniform(0.9, 1.3);
    p.floor_a_m = floor_a;
    p.floor_b_m = floor_b;
    p.narrow = narrow;
    p.arched = arched;
    layout.passages.push_back(p);
    const int to = add_node(b, floor_b, heading, static_cast<int>(layout.passages.size()) - 1);
    ++layout.node_degree[static_cast<std::size_t>(from)];
    ++layout.node_degree[static_cast<std::size_t>(to)];
    layout.total_length_m += length_m;
    return true;
  }

  void run(double target_m, double min_len_m, double max_len_m) {
    add_node(Eigen::Vector2d::Zero(), 0.0, 0.0, -1);
    // Seed: a straight start, then a junction at node 1 (so every world has
    // one), then a narrow passage.
    grow(0, 0.0, rng.uniform(min_len_m, max_len_m), false);
    grow(1, rng.uniform(-0.3, 0.3), rng.uniform(min_len_m, max_len_m), false);
    grow(1, (rng.bernoulli(0.5) ? 1.0 : -1.0) * rng.uniform(0.4 * kPi, 0.6 * kPi),
         rng.uniform(min_len_m, max_len_m), false);
    bool have_narrow = false;
    int last = static_cast<int>(layout.nodes.size()) - 1;
    int failures = 0;
    while (layout.total_length_m < target_m && failures < 4000) {
      const double remaining = target_m - layout.total_length_m;
      const double len = std::clamp(rng.uniform(min_len_m, max_len_m), 3.0, std::max(3.0, remaining));
      const bool narrow = !have_narrow || rng.bernoulli(opt.narrow_fraction);
      int from = last;
      double heading = 0.0;
      if (rng.bernoulli(0.65) && layout.node_degree[static_cast<std::size_t>(last)] == 1) {
        heading = node_heading[static_cast<std::size_t>(last)] + rng.uniform(-0.6, 0.6);
      } else {
        from = static_cast<int>(rng.uniform_int(0, static_cast<std::int64_t>(layout.nodes.size()) - 1));
        if (layout.node_degree[static_cast<std::size_t>(from)] >= 4) {
          ++failures;
          continue;
        }
        heading = node_heading[static_cast<std::size_t>(from)] +
                  (rng.bernoulli(0.5) ? 1.0 : -1.0) * rng.uniform(0.35 * kPi, 0.65 * kPi);
      }
      if (grow(from, heading, len, narrow)) {
        have_narrow = have_narrow || narrow;
        last = static_cast<int>(layout.nodes.size()) - 1;
      } else {
        ++failures;
        last = static_cast<int>(rng.uniform_int(0, static_cast<std::int64_t>(layout.nodes.size()) - 1));
      }
    }
  }
};

void validate(const GeneratorOptions& o) {
  auto bad = [](const std::string& m) { throw std::invalid_argument("generator: " + m); };
  if (!(o.resolution_m >= 0.05 && o.resolution_m <= 0.5)) bad("resolution_m must be in [0.05, 0.5]");
  if (!(o.length_m >= 0.0 && o.length_m <= 20'000.0)) bad("length_m must be in [0, 20000]");
  if (!(o.min_width_m >= 1.0 && o.max_width_m >= o.min_width_m && o.max_width_m <= 20.0)) {
    bad("widths must satisfy 1 <= min_width_m <= max_width_m <= 20");
  }
  if (!(o.narrow_width_m >= 0.6 && o.narrow_width_m <= o.max_width_m)) {
    bad("narrow_width_m must be in [0.6, max_width_m]");
  }
  if (!(o.narrow_fraction >= 0.0 && o.narrow_fraction <= 1.0)) bad("narrow_fraction must be in [0, 1]");
  if (!(o.height_m >= 1.5 && o.height_m <= 20.0)) bad("height_m must be in [1.5, 20]");
  if (!(o.shell_m >= o.resolution_m && o.shell_m <= 2.0)) bad("shell_m must be in [resolution_m, 2]");
  if (o.shafts < 0 || o.shafts > 10) bad("shafts must be in [0, 10]");
  if (!(o.cavern_radius_m >= 3.0 && o.cavern_radius_m <= 60.0)) bad("cavern_radius_m must be in [3, 60]");
  if (!(o.door_width_m >= 0.6 && o.door_width_m < o.corridor_width_m)) {
    bad("door_width_m must be in [0.6, corridor_width_m)");
  }
}

void finish_meta(World& world, const GeneratorOptions& opt, const Layout& layout,
                 const Eigen::Vector2d& start_xy, double start_floor, double yaw) {
  WorldMeta& m = world.meta();
  m.type = to_string(opt.type);
  m.seed = opt.seed;
  m.resolution_m = opt.resolution_m;
  m.has_start = true;
  const auto g = world.ground_height(start_xy.x(), start_xy.y(), start_floor + 1.0, 3.0);
  m.start.position_m = Eigen::Vector3d(start_xy.x(), start_xy.y(), g.value_or(start_floor));
  m.start.yaw_rad = yaw;
  m.bounds = world.occupied_bounds();
  m.has_bounds = true;
  m.total_length_m = layout.total_length_m;
  double narrowest = 0.0;
  for (const auto& p : layout.passages) {
    if (narrowest == 0.0 || p.width_m < narrowest) narrowest = p.width_m;
  }
  m.narrowest_passage_m = narrowest;
}

GeneratedWorld make_network(const GeneratorOptions& opt, bool cave) {
  SimRng rng(opt.seed);
  GeneratedWorld out{World(opt.resolution_m), Layout{}};
  GraphGrower g{rng, opt, out.layout};
  const double target = opt.length_m > 0.0 ? opt.length_m : 200.0;
  int cavern_node = -1;
  if (cave) {
    g.width_scale = 1.25;
    g.floor_step_m = 1.0;
    g.arched = true;
  }
  g.run(cave ? 0.35 * target : target, 8.0, 22.0);
  Eigen::Vector3d cavern_radii = Eigen::Vector3d::Zero();
  if (cave) {
    // The cavern hangs off a leaf of the first part of the graph; the rest of
    // the cave grows on around it.
    int leaf = -1;
    double far = -1.0;
    for (std::size_t i = 1; i < out.layout.nodes.size(); ++i) {
      if (out.layout.node_degree[i] == 1 && out.layout.nodes[i].norm() > far) {
        far = out.layout.nodes[i].norm();
        leaf = static_cast<int>(i);
      }
    }
    const double r = opt.cavern_radius_m;
    const Eigen::Vector2d dir = out.layout.nodes[static_cast<std::size_t>(leaf)].normalized();
    const double heading = std::atan2(dir.y(), dir.x());
    if (g.grow(leaf, heading, r + 4.0, false)) {
      cavern_node = static_cast<int>(out.layout.nodes.size()) - 1;
      g.keep_out = std::make_pair(cavern_node, r);
      cavern_radii = Eigen::Vector3d(r, 0.8 * r, std::max(4.0, 0.5 * r));
      // Exits from the far side of the cavern.
      for (double turn : {-0.5, 0.5}) {
        g.grow(cavern_node, heading + turn, rng.uniform(r + 6.0, r + 16.0), false);
      }
    }
    // Growth continues from anywhere.
    const double rest = target;
    int failures = 0;
    while (out.layout.total_length_m < rest && failures < 4000) {
      const auto from = static_cast<int>(
          rng.uniform_int(0, static_cast<std::int64_t>(out.layout.nodes.size()) - 1));
      if (from == cavern_node || out.layout.node_degree[static_cast<std::size_t>(from)] >= 4) {
        ++failures;
        continue;
      }
      const double heading2 = g.node_heading[static_cast<std::size_t>(from)] + rng.uniform(-1.8, 1.8);
      const bool narrow = rng.bernoulli(opt.narrow_fraction);
      if (!g.grow(from, heading2, rng.uniform(8.0, 22.0), narrow)) ++failures;
    }
  }

  Carver carver(out.world.tree());
  for (const auto& p : out.layout.passages) carver.passage(p);
  if (cavern_node >= 0) {
    const Eigen::Vector2d c = out.layout.nodes[static_cast<std::size_t>(cavern_node)];
    const double floor = g.node_floor[static_cast<std::size_t>(cavern_node)];
    carver.cavern(Eigen::Vector3d(c.x(), c.y(), floor + 0.25 * cavern_radii.z()), cavern_radii, floor);
    out.world.meta().regions.push_back(
        Region{"cavern", "cavern",
               Box{Eigen::Vector3d(c.x() - cavern_radii.x(), c.y() - cavern_radii.y(), floor),
                   Eigen::Vector3d(c.x() + cavern_radii.x(), c.y() + cavern_radii.y(),
                                   floor + 1.25 * cavern_radii.z())}});
  }
  if (cave) {
    // Shafts rise from junctions or dead ends away from the start; each ends in
    // a short upper gallery (aerial robots only).
    int made = 0;
    for (std::size_t i = out.layout.nodes.size(); i-- > 2 && made < opt.shafts;) {
      if (static_cast<int>(i) == cavern_node) continue;
      const Eigen::Vector2d c = out.layout.nodes[i];
      const double floor = g.node_floor[i];
      const double radius = 1.6;
      const double top = floor + opt.shaft_height_m;
      carver.shaft(c, radius, floor, top);
      const double h = rng.uniform(0.0, 2.0 * kPi);
      Passage gallery;
      gallery.a = c;
      gallery.b = c + 8.0 * Eigen::Vector2d(std::cos(h), std::sin(h));
      gallery.width_m = 3.0;
      gallery.height_m = 3.0;
      gallery.floor_a_m = top - 3.0;
      gallery.floor_b_m = top - 3.0;
      gallery.arched = true;
      carver.passage(gallery);
      out.world.meta().regions.push_back(
          Region{"shaft_" + std::to_string(made), "shaft",
                 Box{Eigen::Vector3d(c.x() - radius, c.y() - radius, floor),
                     Eigen::Vector3d(c.x() + radius, c.y() + radius, top)}});
      ++made;
      i = i > 6 ? i - 5 : 2;  // spread them out
    }
  }
  for (std::size_t i = 0; i < out.layout.passages.size(); ++i) {
    const auto& p = out.layout.passages[i];
    if (!p.narrow) continue;
    const Eigen::Vector2d lo = p.a.cwiseMin(p.b).array() - 0.5 * p.width_m;
    const Eigen::Vector2d hi = p.a.cwiseMax(p.b).array() + 0.5 * p.width_m;
    out.world.meta().regions.push_back(
        Region{"narrow_" + std::to_string(i), "narrow",
               Box{Eigen::Vector3d(lo.x(), lo.y(), std::min(p.floor_a_m, p.floor_b_m)),
                   Eigen::Vector3d(hi.x(), hi.y(), std::max(p.floor_a_m, p.floor_b_m) + p.height_m)}});
  }
  carver.emit_shell(opt.shell_m, out.world.tree().getClampingThresMaxLog());
  // Start 1.5 m into the first passage, facing along it.
  const Passage& first = out.layout.passages.front();
  const Eigen::Vector2d dir = (first.b - first.a).normalized();
  finish_meta(out.world, opt, out.layout, first.a + 1.5 * dir, first.floor_a_m,
              std::atan2(dir.y(), dir.x()));
  return out;
}

GeneratedWorld make_corridor_door(const GeneratorOptions& opt) {
  SimRng rng(opt.seed);
  GeneratedWorld out{World(opt.resolution_m), Layout{}};
  const double res = opt.resolution_m;
  auto snap = [res](double v) { return std::round(v / res) * res; };
  const double length = snap(opt.length_m > 0.0 ? opt.length_m : 30.0);
  const double hw = 0.5 * opt.corridor_width_m;
  const double corridor_h = 2.6;
  const double wall = snap(std::max(0.4, 2.0 * res));
  const double room_x = snap(rng.uniform(7.0, 10.0));
  const double room_y = snap(rng.uniform(7.0, 10.0));
  const double room_h = 3.0;
  const double door_offset = snap(rng.uniform(-(hw - 0.5 * opt.door_width_m), hw - 0.5 * opt.door_width_m));
  Carver carver(out.world.tree());
  const Box corridor{Eigen::Vector3d(0.0, -hw, 0.0), Eigen::Vector3d(length, hw, corridor_h)};
  const Box door{Eigen::Vector3d(length, door_offset - 0.5 * opt.door_width_m, 0.0),
                 Eigen::Vector3d(length + wall, door_offset + 0.5 * opt.door_width_m, opt.door_height_m)};
  const double rx0 = length + wall;
  const Box room{Eigen::Vector3d(rx0, -0.5 * room_y, 0.0), Eigen::Vector3d(rx0 + room_x, 0.5 * room_y, room_h)};
  carver.box(corridor);
  carver.box(door);
  carver.box(room);
  // A few pillars / crates in the room (solid), away from the door.
  const int clutter = static_cast<int>(rng.uniform_int(2, 4));
  for (int i = 0; i < clutter; ++i) {
    const double sx = rng.uniform(0.4, 1.0);
    const double sy = rng.uniform(0.4, 1.0);
    const double cx = rx0 + rng.uniform(2.5, room_x - 1.0);
    const double cy = rng.uniform(-0.5 * room_y + 1.0, 0.5 * room_y - 1.0);
    const double h = rng.bernoulli(0.5) ? room_h : rng.uniform(0.5, 1.2);
    carver.box(Box{Eigen::Vector3d(cx - 0.5 * sx, cy - 0.5 * sy, 0.0), Eigen::Vector3d(cx + 0.5 * sx, cy + 0.5 * sy, h)},
               true);
  }
  // The loop: a side corridor of the main one's width along its -y side
  // behind a wall of 3 voxels (at least 0.6 m), from the room's west wall to a
  // connector that joins the main corridor's west end behind the start.
  const double side_hi = -hw - std::max(0.6, 3.0 * res);
  const double side_lo = side_hi - opt.corridor_width_m;
  const double connector_x = -snap(opt.corridor_width_m);
  if (opt.loop_passage) {
    carver.box(Box{Eigen::Vector3d(connector_x, side_lo, 0.0), Eigen::Vector3d(rx0 + res, side_hi, corridor_h)});
    carver.box(Box{Eigen::Vector3d(connector_x, side_lo, 0.0), Eigen::Vector3d(0.0 + res, hw, corridor_h)});
  }
  carver.emit_shell(opt.shell_m, out.world.tree().getClampingThresMaxLog());
  Layout& l = out.layout;
  l.nodes = {Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(length, 0.0),
             Eigen::Vector2d(rx0 + 0.5 * room_x, 0.0)};
  l.node_degree = {1, 2, 1};
  Passage c;
  c.a = l.nodes[0];
  c.b = l.nodes[1];
  c.width_m = opt.corridor_width_m;
  c.height_m = corridor_h;
  l.passages.push_back(c);
  Passage d;
  d.a = Eigen::Vector2d(length, door_offset);
  d.b = Eigen::Vector2d(length + wall, door_offset);
  d.width_m = opt.door_width_m;
  d.height_m = opt.door_height_m;
  d.narrow = true;
  l.passages.push_back(d);
  l.total_length_m = length + wall;
  if (opt.loop_passage) {
    const double side_y = 0.5 * (side_lo + side_hi);
    const Eigen::Vector2d west(0.5 * connector_x, side_y);
    const Eigen::Vector2d east(rx0, side_y);
    l.nodes.push_back(west);
    l.nodes.push_back(east);
    l.node_degree = {2, 2, 2, 2, 2};
    Passage side;
    side.a = west;
    side.b = east;
    side.width_m = opt.corridor_width_m;
    side.height_m = corridor_h;
    l.passages.push_back(side);
    Passage connector;
    connector.a = west;
    connector.b = l.nodes[0];
    connector.width_m = opt.corridor_width_m;
    connector.height_m = corridor_h;
    l.passages.push_back(connector);
    l.total_length_m += (east - west).norm() + (l.nodes[0] - west).norm();
  }
  out.world.meta().regions.push_back(Region{"door", "door", door});
  out.world.meta().regions.push_back(Region{"room", "room", room});
  finish_meta(out.world, opt, l, Eigen::Vector2d(1.5, 0.0), 0.0, 0.0);
  return out;
}

}  // namespace

WorldType parse_world_type(const std::string& name) {
  if (name == "cave") return WorldType::kCave;
  if (name == "tunnel_network") return WorldType::kTunnelNetwork;
  if (name == "corridor_door") return WorldType::kCorridorDoor;
  throw std::invalid_argument("unknown world type '" + name +
                              "' (expected cave, tunnel_network or corridor_door)");
}

const char* to_string(WorldType type) noexcept {
  switch (type) {
    case WorldType::kCave: return "cave";
    case WorldType::kTunnelNetwork: return "tunnel_network";
    case WorldType::kCorridorDoor: return "corridor_door";
  }
  return "unknown";
}

void read_config(core::config::Node& node, GeneratorOptions& out) {
  node.get_enum("type", out.type,
                {{"cave", WorldType::kCave},
                 {"tunnel_network", WorldType::kTunnelNetwork},
                 {"corridor_door", WorldType::kCorridorDoor}});
  std::int64_t seed = static_cast<std::int64_t>(out.seed);
  node.get("seed", seed, {0, std::nullopt});
  out.seed = static_cast<std::uint64_t>(seed);
  node.get("resolution_m", out.resolution_m, {0.05, 0.5});
  node.get("length_m", out.length_m, {0.0, 20'000.0});
  node.get("min_width_m", out.min_width_m, {1.0, 20.0});
  node.get("max_width_m", out.max_width_m, {1.0, 20.0});
  node.get("narrow_width_m", out.narrow_width_m, {0.6, 20.0});
  node.get("narrow_fraction", out.narrow_fraction, {0.0, 1.0});
  node.get("height_m", out.height_m, {1.5, 20.0});
  node.get("shell_m", out.shell_m, {0.05, 2.0});
  node.get("shafts", out.shafts, {0, 10});
  node.get("shaft_height_m", out.shaft_height_m, {3.0, 100.0});
  node.get("cavern_radius_m", out.cavern_radius_m, {3.0, 60.0});
  node.get("corridor_width_m", out.corridor_width_m, {1.0, 10.0});
  node.get("door_width_m", out.door_width_m, {0.6, 10.0});
  node.get("door_height_m", out.door_height_m, {1.0, 5.0});
  node.get("loop_passage", out.loop_passage);
}

GeneratedWorld generate_world(const GeneratorOptions& options) {
  validate(options);
  switch (options.type) {
    case WorldType::kCave: return make_network(options, true);
    case WorldType::kTunnelNetwork: return make_network(options, false);
    case WorldType::kCorridorDoor: return make_corridor_door(options);
  }
  throw std::invalid_argument("generator: unknown world type");
}

}  // namespace stage::sim
