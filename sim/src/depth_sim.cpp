// Depth camera simulator (depth_sim.hpp): pinhole ray casting in the optical
// frame, depth along the optical axis, the D455 RMS error model
// sigma(z) = z^2 * subpixel / (fx * baseline) (Intel RealSense stereo depth
// tuning white paper) and dropouts.
#include "stage/sim/depth_sim.hpp"

#include "stage/depth/config.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace stage::sim {

void read_config(core::config::Node& node, DepthSimOptions& out) {
  using core::config::Range;
  // The stream's size and range keys (the camera's intrinsics, docs/depth.md).
  depth::read_config(node, out.intrinsics);
  if (out.intrinsics.width > 1280U || out.intrinsics.height > 720U) {
    node.error("width", "the D455 simulator renders at most 1280 x 720 (its largest depth mode)");
  }
  node.get("rate_hz", out.rate_hz, Range<double>{0.5, 90.0});
  node.get("subpixel", out.subpixel, Range<double>{0.0, 1.0});
  node.get("baseline_m", out.baseline_m, Range<double>{0.01, 1.0});
  node.get("noise_scale", out.noise_scale, Range<double>{0.0, 10.0});
  node.get("dropout_probability", out.dropout_probability, Range<double>{0.0, 1.0});
  node.get("left_invalid_band", out.left_invalid_band);
  node.get("pixel_stride", out.pixel_stride, Range<std::uint32_t>{1U, 16U});
  std::int64_t seed = static_cast<std::int64_t>(out.seed);
  node.get("seed", seed, Range<std::int64_t>{0, std::nullopt});
  out.seed = static_cast<std::uint64_t>(seed);
}

DepthCameraSimulator::DepthCameraSimulator(const World& world, const DepthSimOptions& options,
                                           core::Time start)
    : world_(world), options_(options), start_(start), next_due_(start), rng_(options.seed) {
  auto bad = [](const std::string& m) { throw std::invalid_argument("depth sim: " + m); };
  const depth::DepthIntrinsics& k = options.intrinsics;
  if (const char* p = k.problem()) bad(p);
  if (!(options.rate_hz >= 0.5 && options.rate_hz <= 90.0)) bad("rate_hz must be in [0.5, 90]");
  if (!(options.subpixel >= 0.0 && options.subpixel <= 1.0)) bad("subpixel must be in [0, 1]");
  if (!(options.baseline_m >= 0.01 && options.baseline_m <= 1.0)) bad("baseline_m must be in [0.01, 1]");
  if (!(options.noise_scale >= 0.0 && options.noise_scale <= 10.0)) bad("noise_scale must be in [0, 10]");
  if (!(options.dropout_probability >= 0.0 && options.dropout_probability <= 1.0)) {
    bad("dropout_probability must be in [0, 1]");
  }
  if (options.pixel_stride < 1 || options.pixel_stride > 16) bad("pixel_stride must be in [1, 16]");
  if (k.max_range_m / k.depth_unit_m > 65535.0) bad("max_range_m does not fit 16 bits of depth_unit_m");

  period_ = core::from_seconds(1.0 / options.rate_hz);
  sigma_per_z2_ = options.noise_scale * options.subpixel / (k.fx * options.baseline_m);
  band_disparity_ = options.left_invalid_band ? k.fx * options.baseline_m : 0.0;
  ray_body_.resize(k.pixel_count());
  z_per_m_.resize(k.pixel_count());
  for (std::uint32_t v = 0; v < k.height; ++v) {
    for (std::uint32_t u = 0; u < k.width; ++u) {
      const Eigen::Vector3d optical((static_cast<double>(u) - k.cx) / k.fx,
                                    (static_cast<double>(v) - k.cy) / k.fy, 1.0);
      const double n = optical.norm();
      const std::size_t i = std::size_t{v} * k.width + u;
      ray_body_[i] = optical_to_body(optical / n);
      z_per_m_[i] = 1.0 / n;
    }
  }
}

bool DepthCameraSimulator::render(core::Time now, const Pose& camera_pose_world,
                                  std::span<std::uint16_t> out) noexcept {
  const depth::DepthIntrinsics& k = options_.intrinsics;
  if (now < next_due_ || out.size() < k.pixel_count()) return false;
  const double qn = camera_pose_world.orientation.norm();
  if (!camera_pose_world.position_m.allFinite() || !std::isfinite(qn) || qn < 1e-9) {
    ++counters_.bad_poses;
    return false;
  }

  // Frame n's random numbers depend only on (seed, n).
  const std::uint32_t seq = next_seq_++;
  rng_ = SimRng(options_.seed ^ (0x9E3779B97F4A7C15ULL * (std::uint64_t{seq} + 1U)));
  const Eigen::Matrix3d rot = camera_pose_world.orientation.normalized().toRotationMatrix();
  const Eigen::Vector3d& origin = camera_pose_world.position_m;
  const double unit = k.depth_unit_m;
  const double p_drop = options_.dropout_probability;
  const bool noisy = sigma_per_z2_ > 0.0;
  const std::uint32_t stride = options_.pixel_stride;

  for (std::uint32_t v0 = 0; v0 < k.height; v0 += stride) {
    for (std::uint32_t u0 = 0; u0 < k.width; u0 += stride) {
      const std::size_t i0 = std::size_t{v0} * k.width + u0;
      const double z_per_m = z_per_m_[i0];
      ++counters_.rays;
      double z = 0.0;
      if (const auto hit = world_.cast_ray(origin, rot * ray_body_[i0], k.max_range_m / z_per_m)) {
        z = hit->distance_m * z_per_m;
      }
      const std::uint32_t v_end = std::min(k.height, v0 + stride);
      const std::uint32_t u_end = std::min(k.width, u0 + stride);
      for (std::uint32_t v = v0; v < v_end; ++v) {
        for (std::uint32_t u = u0; u < u_end; ++u) {
          std::uint16_t& px = out[std::size_t{v} * k.width + u];
          px = 0;
          if (z <= 0.0) continue;
          const double zn = noisy ? z + sigma_per_z2_ * z * z * rng_.gaussian() : z;
          if (p_drop > 0.0 && rng_.bernoulli(p_drop)) {
            ++counters_.dropouts;
            continue;
          }
          if (zn < k.min_range_m || zn > k.max_range_m) {
            ++counters_.out_of_range;
            continue;
          }
          if (band_disparity_ > 0.0 && static_cast<double>(u) * zn < band_disparity_) {
            ++counters_.no_match;  // u < fx * baseline / z: outside the right imager
            continue;
          }
          const double counts = std::round(zn / unit);
          if (counts < 1.0 || counts > 65535.0) {
            ++counters_.out_of_range;
            continue;
          }
          px = static_cast<std::uint16_t>(counts);
          ++counters_.returns;
        }
      }
    }
  }

  last_seq_ = seq;
  last_stamp_ = now;
  last_pose_ = camera_pose_world;
  ++counters_.frames;
  // Next slot strictly after now; the slots skipped are counted.
  const std::int64_t slot = (now - start_).count() / period_.count();
  const core::Time next = start_ + period_ * (slot + 1);
  const std::int64_t due_slot = (next_due_ - start_).count() / period_.count();
  if (slot > due_slot) counters_.skipped_slots += static_cast<std::uint64_t>(slot - due_slot);
  next_due_ = next;
  return true;
}

depth::DepthFrameView DepthCameraSimulator::last_frame_view(
    std::span<const std::uint16_t> depth) const noexcept {
  depth::DepthFrameView view;
  view.seq = last_seq_;
  view.stamp = last_stamp_;
  view.intrinsics = options_.intrinsics;
  view.pose.valid = true;
  const Eigen::Quaterniond q = last_pose_.orientation.normalized();
  view.pose.position_m = {last_pose_.position_m.x(), last_pose_.position_m.y(),
                          last_pose_.position_m.z()};
  view.pose.orientation_wxyz = {q.w(), q.x(), q.y(), q.z()};
  view.depth = depth.first(std::min(depth.size(), options_.intrinsics.pixel_count()));
  return view;
}

}  // namespace stage::sim
