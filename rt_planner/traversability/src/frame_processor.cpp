// Depth frame -> class / cost images and the fused grid
// (docs/traversability.md "Per frame"; the STAGE paper's ST image).
#include "stage/traversability/frame_processor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace stage::traversability {

namespace {
/// The plane of slope and roughness is fitted through the (2 r + 1)^2 cells
/// around a cell (5 x 5: 0.5 m at 0.1 m cells), the step looks at the 8
/// neighbours only.
constexpr int kPlaneRadius = 2;
}  // namespace

const char* to_string(FrameResult r) noexcept {
  switch (r) {
    case FrameResult::kOk: return "ok";
    case FrameResult::kBadSize: return "bad size";
    case FrameResult::kBadPose: return "bad pose";
    case FrameResult::kBadIntrinsics: return "bad intrinsics";
  }
  return "?";
}

Eigen::Isometry3d to_isometry(const depth::CameraPose& pose) noexcept {
  const auto& q = pose.orientation_wxyz;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  t.translation() = Eigen::Vector3d(pose.position_m[0], pose.position_m[1], pose.position_m[2]);
  return t;
}

FrameProcessor::FrameProcessor(const TraversabilityOptions& options,
                               const depth::DepthIntrinsics& intrinsics)
    : opt_((validate(options), options)),
      k_((intrinsics.validate(), intrinsics)),
      camera_from_base_(options.base_from_camera().inverse()),
      grid_(options.cells_per_side(), options.cell_m),
      min_range_m_(std::max(options.min_range_m, intrinsics.min_range_m)),
      max_range_m_(std::min(options.max_range_m, intrinsics.max_range_m)),
      tan_max_slope_(std::tan(options.max_slope_deg * std::numbers::pi / 180.0)) {
  ray_y_.resize(k_.width);
  ray_z_.resize(k_.height);
  ray_yf_.resize(k_.width);
  for (std::uint32_t u = 0; u < k_.width; ++u) {
    ray_y_[u] = -(u - k_.cx) / k_.fx;
    ray_yf_[u] = static_cast<float>(ray_y_[u]);
  }
  for (std::uint32_t v = 0; v < k_.height; ++v) ray_z_[v] = -(v - k_.cy) / k_.fy;
  const std::size_t cells = static_cast<std::size_t>(grid_.cells_per_side()) * grid_.cells_per_side();
  accum_.assign(cells, Accum{});
  seen_.assign(cells, 0);
  touched_.reserve(cells);
  touched_keys_.reserve(cells);
  pixel_cell_.assign(k_.pixel_count(), -1);
  pixel_z_.assign(k_.pixel_count(), 0.0F);
  class_img_ = cv::Mat(static_cast<int>(k_.height), static_cast<int>(k_.width), CV_8UC1, cv::Scalar(0));
  cost_img_ = cv::Mat(static_cast<int>(k_.height), static_cast<int>(k_.width), CV_32FC1,
                      cv::Scalar(kUnknownCost));
}

bool FrameProcessor::check_pose(const Eigen::Isometry3d& pose) noexcept {
  const bool finite = pose.matrix().allFinite();
  const Eigen::Matrix3d r = pose.linear();
  if (!finite || (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      r.determinant() < 0.0) {
    ++counters_.dropped_pose;
    return false;
  }
  return true;
}

// Step 1 of "Per frame": one pixel's world point into its cell.
inline void FrameProcessor::bin_one(std::size_t pixel, const Eigen::Vector3d& p, double z_ref) noexcept {
  const std::int32_t i = grid_.index_of(grid_.key_of(p.head<2>()));
  pixel_cell_[pixel] = i;
  if (i < 0) return;
  Accum& a = accum_[static_cast<std::size_t>(i)];
  const double z = p.z() - z_ref;
  if (a.n == 0) {
    seen_[static_cast<std::size_t>(i)] = 1;
    touched_.push_back(i);
    touched_keys_.push_back(grid_.key_of(p.head<2>()));
    a.min_z = a.max_z = static_cast<float>(z);
  }
  a.min_z = std::min(a.min_z, static_cast<float>(z));
  a.max_z = std::max(a.max_z, static_cast<float>(z));
  ++a.n;
  a.sum_z += z;
  a.sum_zz += z * z;
}

template <class DepthAt>
void FrameProcessor::bin_pixels(const DepthAt& depth_at, const Eigen::Isometry3d& pose) noexcept {
  // The camera body ray of pixel (u, v) is (1, ray_y[u], ray_z[v]); its world
  // direction R * ray = c0 + ray_z[v] c2 + ray_y[u] c1, hoisted per row.
  const Eigen::Matrix3d r = pose.linear();
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Vector3d c1 = r.col(1);
  const double inv_cell = 1.0 / grid_.cell_m();
  const CellKey o = grid_.origin();
  const auto n = static_cast<std::int32_t>(grid_.cells_per_side());
  const std::int32_t wrap_x = ((o.ix % n) + n) % n;
  const std::int32_t wrap_y = ((o.iy % n) + n) % n;
  // Neighbouring pixels mostly fall into the same cell: its sums are kept in
  // registers (run) and written back when the cell changes.
  std::int32_t run_idx = -1;
  Accum run;
  auto flush = [&]() {
    if (run_idx < 0) return;
    Accum& a = accum_[static_cast<std::size_t>(run_idx)];
    if (a.n == 0) {
      a = run;
    } else {
      a.n += run.n;
      a.sum_z += run.sum_z;
      a.sum_zz += run.sum_zz;
      a.min_z = std::min(a.min_z, run.min_z);
      a.max_z = std::max(a.max_z, run.max_z);
    }
  };
  const auto w = static_cast<std::size_t>(k_.width);
  const auto lo = static_cast<float>(min_range_m_);
  const auto hi = static_cast<float>(max_range_m_);
  const auto nf = static_cast<float>(n);
  // Window-relative origin of the camera (float keeps its precision there).
  const auto tx = static_cast<float>(t.x() * inv_cell - o.ix);
  const auto ty = static_cast<float>(t.y() * inv_cell - o.iy);
  const auto c1x = static_cast<float>(c1.x() * inv_cell);
  const auto c1y = static_cast<float>(c1.y() * inv_cell);
  const auto c1z = static_cast<float>(c1.z());
  float* zs = pixel_z_.data();
  for (std::uint32_t v = 0; v < k_.height; ++v) {
    const Eigen::Vector3d row = r.col(0) + ray_z_[v] * r.col(2);
    const auto rx = static_cast<float>(row.x() * inv_cell);
    const auto ry = static_cast<float>(row.y() * inv_cell);
    const auto rz = static_cast<float>(row.z());
    const std::size_t i0 = v * w;
    // Pass 1, branch-free (vectorisable): cell and height of every pixel.
    for (std::size_t u = 0; u < w; ++u) {
      const auto d = static_cast<float>(depth_at(i0 + u));
      const float fx = tx + d * (rx + ray_yf_[u] * c1x);
      const float fy = ty + d * (ry + ray_yf_[u] * c1y);
      // Bitwise & and clamped conversions: no control flow in this loop.
      const bool ok = (d >= lo) & (d <= hi) & (fx >= 0.0F) & (fx < nf) & (fy >= 0.0F) & (fy < nf);
      const std::int32_t cx = static_cast<std::int32_t>(std::min(fx > 0.0F ? fx : 0.0F, nf - 1.0F));
      const std::int32_t cy = static_cast<std::int32_t>(std::min(fy > 0.0F ? fy : 0.0F, nf - 1.0F));
      std::int32_t lx = cx + wrap_x;
      std::int32_t ly = cy + wrap_y;
      lx -= lx >= n ? n : 0;
      ly -= ly >= n ? n : 0;
      pixel_cell_[i0 + u] = ok ? ly * n + lx : -1;
      zs[i0 + u] = d * (rz + ray_yf_[u] * c1z);  // height relative to the camera
    }
    // Pass 2: the sums, a run of pixels in one cell at a time.
    for (std::size_t u = 0; u < w; ++u) {
      const std::int32_t idx = pixel_cell_[i0 + u];
      if (idx < 0) continue;
      const float zf = zs[i0 + u];
      if (idx != run_idx) {
        flush();
        run_idx = idx;
        run = Accum{0, 0.0, 0.0, zf, zf};
        if (!seen_[static_cast<std::size_t>(idx)]) {
          seen_[static_cast<std::size_t>(idx)] = 1;
          touched_.push_back(idx);
          // The world key from the storage index (inverse of the ring wrap).
          std::int32_t kx = idx % n - wrap_x;
          std::int32_t ky = idx / n - wrap_y;
          kx += kx < 0 ? n : 0;
          ky += ky < 0 ? n : 0;
          touched_keys_.push_back({kx + o.ix, ky + o.iy});
        }
      }
      const auto z = static_cast<double>(zf);
      ++run.n;
      run.sum_z += z;
      run.sum_zz += z * z;
      run.min_z = std::min(run.min_z, zf);
      run.max_z = std::max(run.max_z, zf);
    }
  }
  flush();
}

// Step 3 of "Per frame": slope, roughness, step, class and cost of one
// measured cell from the fused heights of its 3x3 neighbourhood.
void FrameProcessor::classify(std::int32_t index, CellKey key, const Accum& a) noexcept {
  CellState& c = grid_.at_index(index);
  const double cell = grid_.cell_m();
  const double hc = c.height_m;
  constexpr int kR = kPlaneRadius;
  constexpr int kW = 2 * kR + 1;
  // The fused heights of the (2 kR + 1)^2 neighbourhood relative to this
  // cell (NaN: outside the window or never measured), by ring index.
  const auto n = static_cast<std::int32_t>(grid_.cells_per_side());
  const CellKey o = grid_.origin();
  const std::int32_t lx0 = key.ix - o.ix;
  const std::int32_t ly0 = key.iy - o.iy;
  const std::int32_t wrap_x = ((o.ix % n) + n) % n;
  const std::int32_t wrap_y = ((o.iy % n) + n) % n;
  double nh[kW][kW];
  for (int dj = -kR; dj <= kR; ++dj) {
    const std::int32_t ly = ly0 + dj;
    for (int di = -kR; di <= kR; ++di) {
      const std::int32_t lx = lx0 + di;
      double h = std::numeric_limits<double>::quiet_NaN();
      if (lx >= 0 && lx < n && ly >= 0 && ly < n) {
        std::int32_t rx = lx + wrap_x;
        std::int32_t ry = ly + wrap_y;
        rx -= rx >= n ? n : 0;
        ry -= ry >= n ? n : 0;
        h = static_cast<double>(grid_.at_index(ry * n + rx).height_m) - hc;
      }
      nh[dj + kR][di + kR] = h;
    }
  }
  double hs[kW * kW];
  double xs[kW * kW];
  double ys[kW * kW];
  int m = 0;
  double step = 0.0;
  for (int dj = -kR; dj <= kR; ++dj) {
    for (int di = -kR; di <= kR; ++di) {
      const double dh = nh[dj + kR][di + kR];
      if (!std::isfinite(dh)) continue;
      if (std::abs(dh) > opt_.max_step_m) {  // another surface (a wall, a ledge): not in the plane
        if (std::abs(di) <= 1 && std::abs(dj) <= 1) step = std::max(step, std::abs(dh));
        continue;
      }
      hs[m] = dh;
      xs[m] = di * cell;
      ys[m] = dj * cell;
      ++m;
    }
  }
  // Step: the second difference of the heights along x, y and both
  // diagonals (zero on any plane, the step height next to an edge).
  constexpr int kDirs[4][2] = {{1, 0}, {0, 1}, {1, 1}, {1, -1}};
  for (const auto& d : kDirs) {
    const double ha = nh[kR + d[1]][kR + d[0]];
    const double hb = nh[kR - d[1]][kR - d[0]];
    if (std::isfinite(ha) && std::isfinite(hb)) step = std::max(step, std::abs(ha + hb));
  }
  // Least-squares plane h = h0 + gx x + gy y through the neighbourhood.
  double gx = 0.0;
  double gy = 0.0;
  double residual = 0.0;
  if (m >= 3) {
    // Normal equations from the sums; the residual sum of squares is
    // h'h - b' A^-1 b for the least-squares solution (no second pass).
    double sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0, syy = 0.0, sh = 0.0, sxh = 0.0, syh = 0.0, shh = 0.0;
    for (int j = 0; j < m; ++j) {
      sx += xs[j];
      sy += ys[j];
      sxx += xs[j] * xs[j];
      sxy += xs[j] * ys[j];
      syy += ys[j] * ys[j];
      sh += hs[j];
      sxh += xs[j] * hs[j];
      syh += ys[j] * hs[j];
      shh += hs[j] * hs[j];
    }
    Eigen::Matrix3d ata;
    ata << m, sx, sy, sx, sxx, sxy, sy, sxy, syy;
    const Eigen::Vector3d atb(sh, sxh, syh);
    if (std::abs(ata.determinant()) > 1e-12 * cell * cell * cell * cell) {
      const Eigen::Vector3d sol = ata.inverse() * atb;  // closed form for 3x3
      gx = sol[1];
      gy = sol[2];
      residual = std::sqrt(std::max(0.0, shh - sol.dot(atb)) / m);
    }
  }
  const double g2 = gx * gx + gy * gy;
  // In-cell height spread beyond what the plane (a uniform square cell:
  // g^2 cell^2 / 12) and the depth noise model explain.
  const double mean = a.sum_z / a.n;
  double var_in = std::max(0.0, a.sum_zz / a.n - mean * mean) - g2 * cell * cell / 12.0;
  double sigma = 0.0;
  if (opt_.noise_subpixel > 0.0) {
    const Eigen::Vector2d centre = grid_.center_of(key);
    const Eigen::Vector3d ray(centre.x() - last_t_.x(), centre.y() - last_t_.y(), hc - last_t_.z());
    const double range = ray.norm();
    // The noise is along the ray: its vertical part scales with the
    // ray's vertical component (small on ground seen at a grazing angle).
    const double vertical = std::abs(hc - last_t_.z()) / std::max(range, 1e-3);
    sigma = vertical * range * range * opt_.noise_subpixel / (k_.fx * depth::DepthIntrinsics::kD455BaselineM);
    var_in -= sigma * sigma;
  }
  const double in_cell_sd = std::sqrt(std::max(0.0, var_in));
  const double roughness = std::max(residual, in_cell_sd);
  // A riser inside the cell: the in-cell height range beyond four vertical
  // noise sigmas (a plane at max_slope_deg spans cell * tan(slope) * sqrt(2)
  // at most: below step_min_m for the default thresholds).
  step = std::max(step, static_cast<double>(a.max_z - a.min_z) - 4.0 * sigma);
  const double slope_deg = std::atan(std::sqrt(g2)) * 180.0 / std::numbers::pi;

  TerrainClass cls = TerrainClass::kFlat;
  double cost = 0.0;
  if (step > opt_.max_step_m) {
    cls = TerrainClass::kObstacle;
  } else if (step > opt_.step_min_m) {
    // A height jump: the plane through it is no slope measurement.
    cls = TerrainClass::kStep;
    cost = 0.6 + 0.3 * (step - opt_.step_min_m) / (opt_.max_step_m - opt_.step_min_m);
  } else if (g2 > tan_max_slope_ * tan_max_slope_ || roughness > opt_.max_roughness_m) {
    cls = TerrainClass::kObstacle;
  } else if (roughness > opt_.rough_min_m) {
    cls = TerrainClass::kRough;
    cost = 0.3 + 0.3 * (roughness - opt_.rough_min_m) / (opt_.max_roughness_m - opt_.rough_min_m);
  } else {
    cost = 0.3 * std::max({slope_deg / opt_.max_slope_deg, roughness / opt_.rough_min_m, step / opt_.step_min_m});
  }
  if (cls == TerrainClass::kObstacle) cost = kObstacleCost;
  // Aerial: obstacle against free only (docs/traversability.md "Classes").
  if (opt_.profile == Profile::kAerial && traversable(cls)) cls = TerrainClass::kFlat;
  c.cls = cls;
  c.cost = static_cast<float>(std::min(cost, 0.99));
  if (cls == TerrainClass::kObstacle) c.cost = kObstacleCost;
  c.slope_deg = static_cast<float>(slope_deg);
  c.roughness_m = static_cast<float>(roughness);
  c.step_m = static_cast<float>(step);
}

void FrameProcessor::finish_frame(double z_ref) noexcept {
  ++frame_no_;
  const std::size_t touched = touched_.size();
  std::uint64_t measured = 0;
  // Step 2: the measured cells' heights into the fused grid first, so that
  // step 3 sees this frame's neighbours.
  for (std::size_t j = 0; j < touched; ++j) {
    const Accum& a = accum_[static_cast<std::size_t>(touched_[j])];
    if (a.n < opt_.min_points_per_cell) continue;
    CellState& c = grid_.at_index(touched_[j]);
    c.height_m = static_cast<float>(z_ref + a.sum_z / a.n);
    c.frame = frame_no_;
    ++measured;
  }
  for (std::size_t j = 0; j < touched; ++j) {
    Accum& a = accum_[static_cast<std::size_t>(touched_[j])];
    if (a.n >= opt_.min_points_per_cell) classify(touched_[j], touched_keys_[j], a);
  }
  for (std::size_t j = 0; j < touched; ++j) {
    accum_[static_cast<std::size_t>(touched_[j])] = Accum{};
    seen_[static_cast<std::size_t>(touched_[j])] = 0;
  }
  touched_.clear();
  touched_keys_.clear();
  counters_.last_cells_measured = measured;
}

// Step 4: every pixel gets its cell's class and cost.
void FrameProcessor::write_images() noexcept {
  auto* cls = class_img_.ptr<std::uint8_t>(0);
  auto* cost = cost_img_.ptr<float>(0);
  const std::size_t pixels = k_.pixel_count();
  std::uint64_t valid = 0;
  for (std::size_t i = 0; i < pixels; ++i) {
    const std::int32_t idx = pixel_cell_[i];
    if (idx < 0) {
      cls[i] = static_cast<std::uint8_t>(TerrainClass::kUnknown);
      cost[i] = kUnknownCost;
      continue;
    }
    ++valid;
    const CellState& c = grid_.at_index(idx);
    cls[i] = static_cast<std::uint8_t>(c.cls);
    cost[i] = c.cost;
  }
  counters_.last_valid_pixels = valid;
}

// The checks of every frame, then the grid recentred on the robot.
FrameResult FrameProcessor::begin_frame(bool size_ok, const Eigen::Isometry3d& world_from_camera) noexcept {
  if (!size_ok) {
    ++counters_.dropped_size;
    return FrameResult::kBadSize;
  }
  if (!check_pose(world_from_camera)) return FrameResult::kBadPose;
  grid_.recenter((world_from_camera * camera_from_base_).translation().head<2>());
  last_t_ = world_from_camera.translation();
  return FrameResult::kOk;
}

FrameResult FrameProcessor::process(std::span<const std::uint16_t> depth,
                                    const Eigen::Isometry3d& world_from_camera) noexcept {
  if (const FrameResult r = begin_frame(depth.size() == k_.pixel_count(), world_from_camera);
      r != FrameResult::kOk) {
    return r;
  }
  const double unit = k_.depth_unit_m;
  const std::uint16_t* px = depth.data();
  bin_pixels([px, unit](std::size_t i) { return px[i] * unit; }, world_from_camera);
  finish_frame(last_t_.z());
  write_images();
  ++counters_.frames;
  return FrameResult::kOk;
}

FrameResult FrameProcessor::process(const cv::Mat& depth_m, const Eigen::Isometry3d& world_from_camera) noexcept {
  const bool size_ok = depth_m.type() == CV_32FC1 && depth_m.rows == static_cast<int>(k_.height) &&
                       depth_m.cols == static_cast<int>(k_.width) && depth_m.isContinuous();
  if (const FrameResult r = begin_frame(size_ok, world_from_camera); r != FrameResult::kOk) return r;
  const float* px = depth_m.ptr<float>(0);
  bin_pixels([px](std::size_t i) { return static_cast<double>(px[i]); }, world_from_camera);
  finish_frame(last_t_.z());
  write_images();
  ++counters_.frames;
  return FrameResult::kOk;
}

FrameResult FrameProcessor::process(const depth::DepthFrameView& frame) noexcept {
  const depth::DepthIntrinsics& f = frame.intrinsics;
  if (f.width != k_.width || f.height != k_.height || f.fx != k_.fx || f.fy != k_.fy || f.cx != k_.cx ||
      f.cy != k_.cy || f.depth_unit_m != k_.depth_unit_m) {
    ++counters_.dropped_intrinsics;
    return FrameResult::kBadIntrinsics;
  }
  if (!frame.pose.valid || !depth::is_well_formed(frame.pose)) {
    ++counters_.dropped_pose;
    return FrameResult::kBadPose;
  }
  return process(frame.depth, to_isometry(frame.pose));
}

FrameResult FrameProcessor::process_baseline(std::span<const std::uint16_t> depth,
                                             const Eigen::Isometry3d& world_from_camera) noexcept {
  if (const FrameResult r = begin_frame(depth.size() == k_.pixel_count(), world_from_camera);
      r != FrameResult::kOk) {
    return r;
  }
  const double z_ref = last_t_.z();
  auto point = [&](std::uint32_t u, std::uint32_t v, double d) {
    const auto o = depth::pixel_to_optical(k_, u, v, d);
    const auto b = depth::optical_to_body(o);
    return Eigen::Vector3d(world_from_camera * Eigen::Vector3d(b[0], b[1], b[2]));
  };
  std::size_t i = 0;
  for (std::uint32_t v = 0; v < k_.height; ++v) {
    for (std::uint32_t u = 0; u < k_.width; ++u, ++i) {
      const double d = depth[i] * k_.depth_unit_m;
      pixel_cell_[i] = -1;
      if (d >= min_range_m_ && d <= max_range_m_) bin_one(i, point(u, v, d), z_ref);
    }
  }
  finish_frame(z_ref);
  // Images by world position lookups, pixel by pixel.
  i = 0;
  std::uint64_t valid = 0;
  for (std::uint32_t v = 0; v < k_.height; ++v) {
    for (std::uint32_t u = 0; u < k_.width; ++u, ++i) {
      const double d = depth[i] * k_.depth_unit_m;
      TerrainClass cls = TerrainClass::kUnknown;
      float cost = kUnknownCost;
      if (d >= min_range_m_ && d <= max_range_m_) {
        const CellState* c = grid_.cell_at(point(u, v, d).head<2>());
        if (c != nullptr) {
          cls = c->cls;
          cost = c->cost;
          ++valid;
        }
      }
      class_img_.at<std::uint8_t>(static_cast<int>(v), static_cast<int>(u)) = static_cast<std::uint8_t>(cls);
      cost_img_.at<float>(static_cast<int>(v), static_cast<int>(u)) = cost;
    }
  }
  counters_.last_valid_pixels = valid;
  ++counters_.frames;
  return FrameResult::kOk;
}

}  // namespace stage::traversability
