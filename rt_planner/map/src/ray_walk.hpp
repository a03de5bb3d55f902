// 3D DDA (Amanatides & Woo) over OctoMap keys with the conventions of
// OcTree::computeRayKeys in OctoMap 1.9 (same float/double arithmetic, start
// key included, end key excluded, stop when the travelled length exceeds the
// ray length), so that the local grid sees exactly the voxels stock
// insertPointCloud updates. Private to stage_map.
#pragma once

#include <octomap/OcTree.h>

#include <cmath>
#include <limits>

namespace stage::map::detail {

/// OcTree::coordToKeyChecked, but also false for NaN and for values whose
/// scaled conversion to int would overflow (undefined behaviour inside OctoMap).
inline bool key_checked(const octomap::OcTree& tree, double x, double y, double z, octomap::OcTreeKey& key) noexcept {
  const double limit = tree.getResolution() * 32768.0;
  if (!(std::fabs(x) < limit && std::fabs(y) < limit && std::fabs(z) < limit)) return false;
  return tree.coordToKeyChecked(x, y, z, key);
}
inline bool key_checked(const octomap::OcTree& tree, const octomap::point3d& p, octomap::OcTreeKey& key) noexcept {
  return key_checked(tree, static_cast<double>(p.x()), static_cast<double>(p.y()), static_cast<double>(p.z()), key);
}

/// Calls visit(key) for every voxel from `origin` to `end` (end voxel
/// excluded); visit returns false to stop early. Returns false when either
/// point is outside the tree's key range. Real-time safe.
template <class Visit>
bool walk_ray(const octomap::OcTree& tree, const octomap::point3d& origin, const octomap::point3d& end,
              Visit&& visit) noexcept;

/// walk_ray with the keys of `origin` and `end` already computed by
/// key_checked (the scan integration reuses them: one origin per scan, the
/// end key is the hit voxel's).
template <class Visit>
void walk_ray_keys(const octomap::OcTree& tree, const octomap::point3d& origin, const octomap::OcTreeKey& key_origin,
                   const octomap::point3d& end, const octomap::OcTreeKey& key_end, Visit&& visit) noexcept {
  if (key_origin == key_end) return;
  if (!visit(key_origin)) return;

  octomap::point3d direction = end - origin;
  const float length = static_cast<float>(direction.norm());
  direction /= length;

  const double resolution = tree.getResolution();
  int step[3];
  double t_max[3];
  double t_delta[3];
  octomap::OcTreeKey key = key_origin;
  for (unsigned i = 0; i < 3; ++i) {
    const float d = direction(i);
    step[i] = d > 0.0f ? 1 : (d < 0.0f ? -1 : 0);
    if (step[i] != 0) {
      double border = tree.keyToCoord(key[i]);
      border += static_cast<double>(static_cast<float>(step[i] * resolution * 0.5));
      t_max[i] = (border - static_cast<double>(origin(i))) / static_cast<double>(d);
      t_delta[i] = resolution / std::fabs(static_cast<double>(d));
    } else {
      t_max[i] = std::numeric_limits<double>::max();
      t_delta[i] = std::numeric_limits<double>::max();
    }
  }

  const double length_d = static_cast<double>(length);
  // The loop keeps every value in registers and selects the axis without
  // branches (the axis order along a ray is unpredictable). Adding 0.0 to
  // the other axes leaves them bit-identical, so the voxel sequence is
  // exactly computeRayKeys'.
  double tx = t_max[0], ty = t_max[1], tz = t_max[2];
  const double dx = t_delta[0], dy = t_delta[1], dz = t_delta[2];
  int kx = key[0], ky = key[1], kz = key[2];
  const int ex = key_end[0], ey = key_end[1], ez = key_end[2];
  for (;;) {
    const bool x_lt_y = tx < ty;
    const bool pick_x = x_lt_y && tx < tz;
    const bool pick_y = !x_lt_y && ty < tz;
    const bool pick_z = !pick_x && !pick_y;
    kx += pick_x ? step[0] : 0;
    ky += pick_y ? step[1] : 0;
    kz += pick_z ? step[2] : 0;
    tx += pick_x ? dx : 0.0;
    ty += pick_y ? dy : 0.0;
    tz += pick_z ? dz : 0.0;
    // Keys are 16 bit; compare and emit them modulo 2^16 like OcTreeKey.
    kx &= 0xFFFF;
    ky &= 0xFFFF;
    kz &= 0xFFFF;
    if (kx == ex && ky == ey && kz == ez) break;
    const double travelled = std::min(std::min(tx, ty), tz);
    if (travelled > length_d) break;
    if (!visit(octomap::OcTreeKey(static_cast<octomap::key_type>(kx), static_cast<octomap::key_type>(ky),
                                  static_cast<octomap::key_type>(kz))))
      break;
  }
}

template <class Visit>
bool walk_ray(const octomap::OcTree& tree, const octomap::point3d& origin, const octomap::point3d& end,
              Visit&& visit) noexcept {
  octomap::OcTreeKey key_origin;
  octomap::OcTreeKey key_end;
  if (!key_checked(tree, origin, key_origin) || !key_checked(tree, end, key_end)) return false;
  walk_ray_keys(tree, origin, key_origin, end, key_end, visit);
  return true;
}

}  // namespace stage::map::detail
