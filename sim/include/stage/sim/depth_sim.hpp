// Depth camera simulator (docs/depth.md "Simulator": a
// RealSense D455 class camera, resolution and rate from config, noise,
// 16-bit depth frames). Ray-casts the ground truth (World::cast_ray) once per
// pixel (or per stride x stride block) from the camera pose and writes depth
// along the optical axis in the intrinsics' depth units (0 = no return).
//
// Frames (docs/depth.md): the pose passed to render() is the camera BODY
// frame in the world (x forward, y left, z up, as every stage::sim::Pose;
// compose() a mount pose onto the robot pose to get it). Pixels live in the
// OPTICAL frame (z forward, x right, y down): the optical ray of pixel (u, v)
// is ((u - cx) / fx, (v - cy) / fy, 1), which is (1, -(u - cx) / fx,
// -(v - cy) / fy) in the body frame.
//
// Noise: the D455 depth RMS error model of Intel's stereo depth tuning
// white paper, sigma(z) = z^2 * subpixel / (fx * baseline), fx in pixels at
// the rendered resolution, baseline 95 mm, subpixel ~0.08 (a textured scene;
// Intel quotes 0.05..0.1), Gaussian per pixel; plus a per-pixel dropout
// probability, and the stereo invalid band on the left edge. Deterministic:
// frame n's noise depends only on the seed and n.
//
// Pure: no threads, sockets or clocks; the caller passes the time and pose.
// Construction allocates and may throw std::invalid_argument; render() is
// real-time safe (noexcept, no allocation; OctoMap ray casts only read).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/depth/frame.hpp"
#include "stage/sim/lidar_sim.hpp"
#include "stage/sim/random.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim {

struct DepthSimOptions {
  /// D455 intrinsics at the simulated resolution (width, height, ranges).
  /// 424x240 (with pixel_stride 2) is the recommended sim default
  /// (docs/depth.md, render times).
  depth::DepthIntrinsics intrinsics = depth::DepthIntrinsics::d455().scaled(424, 240);
  /// Frame rate [Hz] (the D455 streams depth at 5..90 Hz).
  double rate_hz = 15.0;
  /// Stereo matching subpixel accuracy [pixels] and baseline [m] of the noise model.
  double subpixel = 0.08;
  double baseline_m = depth::DepthIntrinsics::kD455BaselineM;
  /// Multiplies sigma(z); 0 = noise-free depth.
  double noise_scale = 1.0;
  /// Probability that a pixel with a surface in range reads 0.
  double dropout_probability = 0.0;
  /// The D4xx invalid depth band: depth is in the left imager's frame, so a
  /// pixel u whose disparity fx * baseline / z exceeds u has no match in the
  /// right imager and reads 0 (a band on the left edge, wider for near
  /// surfaces: ~11 px at 4 m, 848x480). Occlusions of the right imager are
  /// not modelled.
  bool left_invalid_band = true;
  /// One ray per stride x stride block of pixels (1 = every pixel); the block
  /// shares the ray's depth, each pixel gets its own noise and dropout.
  /// 2 by default: 424x240 then costs ~21 ms of CPU per frame on the cave
  /// benchmark (docs/depth.md), ~30 % of a core at 15 Hz.
  std::uint32_t pixel_stride = 2;
  std::uint64_t seed = 1;
};

/// Keys: width, height (the D455 field of view rescaled to them), rate_hz,
/// min_range_m, max_range_m, depth_unit_m, subpixel, baseline_m, noise_scale,
/// dropout_probability, left_invalid_band, pixel_stride, seed.
void read_config(core::config::Node& node, DepthSimOptions& out);

struct DepthSimCounters {
  std::uint64_t frames = 0;
  std::uint64_t rays = 0;
  std::uint64_t returns = 0;        ///< pixels with a depth written
  std::uint64_t dropouts = 0;       ///< pixels zeroed by the dropout model
  std::uint64_t out_of_range = 0;   ///< pixels whose depth fell outside [min, max] range
  std::uint64_t skipped_slots = 0;  ///< frame slots that passed without a render
  std::uint64_t bad_poses = 0;      ///< render() calls refused: non-finite pose or zero quaternion
  std::uint64_t no_match = 0;       ///< pixels in the left invalid band
};

class DepthCameraSimulator {
 public:
  /// The first frame is due at `start`; then one every 1 / rate_hz. `world`
  /// must outlive the simulator. Throws std::invalid_argument for bad options.
  DepthCameraSimulator(const World& world, const DepthSimOptions& options, core::Time start);

  /// When the next frame is due.
  core::Time next_frame_due() const noexcept { return next_due_; }

  /// Renders a frame stamped `now` seen from `camera_pose_world` into `out`
  /// (row-major, at least width * height values) when now >= next_frame_due();
  /// returns false (out untouched) when it is not due, `out` is too small or
  /// the pose is not finite / has a zero quaternion (counted bad_poses).
  /// The next frame is then due at the first slot after now. Real-time safe.
  bool render(core::Time now, const Pose& camera_pose_world, std::span<std::uint16_t> out) noexcept;

  /// The last rendered frame as a view for depth::DepthFrameEncoder / DepthSender
  /// (seq, stamp, intrinsics, the pose given to render()). Real-time safe.
  depth::DepthFrameView last_frame_view(std::span<const std::uint16_t> depth) const noexcept;

  /// The RMS depth error of the noise model at depth z [m] (noise_scale applied).
  double sigma_m(double z_m) const noexcept { return sigma_per_z2_ * z_m * z_m; }

  /// Optical-frame vector (z forward, x right, y down) in the body frame
  /// (x forward, y left, z up).
  static Eigen::Vector3d optical_to_body(const Eigen::Vector3d& v_optical) noexcept {
    return {v_optical.z(), -v_optical.x(), -v_optical.y()};
  }

  const depth::DepthIntrinsics& intrinsics() const noexcept { return options_.intrinsics; }
  const DepthSimOptions& options() const noexcept { return options_; }
  const DepthSimCounters& counters() const noexcept { return counters_; }
  std::uint32_t last_seq() const noexcept { return last_seq_; }
  core::Time last_stamp() const noexcept { return last_stamp_; }

 private:
  const World& world_;
  DepthSimOptions options_;
  core::Time start_;
  core::Duration period_{};
  core::Time next_due_;
  double sigma_per_z2_ = 0.0;
  double band_disparity_ = 0.0;  ///< fx * baseline [pixel m], 0 = no invalid band
  std::uint32_t next_seq_ = 0;
  std::uint32_t last_seq_ = 0;
  core::Time last_stamp_{};
  Pose last_pose_{};
  /// Per pixel: unit ray in the body frame, and optical z per metre of ray.
  std::vector<Eigen::Vector3d> ray_body_;
  std::vector<double> z_per_m_;
  SimRng rng_;
  DepthSimCounters counters_{};
};

}  // namespace stage::sim
