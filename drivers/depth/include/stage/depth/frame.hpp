// Depth frames of a RealSense D455 class stereo camera (DESIGN.md section 5,
// drivers/depth; docs/depth.md "D455 intrinsics"). The intrinsics follow the pinhole model of
// librealsense's rs2_intrinsics (pixel (u, v) at integer coordinates, principal
// point (cx, cy), focal lengths in pixels, no distortion: the D455 depth
// stream is rectified). Depth is 16-bit in `depth_unit_m` units along the
// optical axis (z, not ray length); 0 = no return.
//
// D455 defaults (Intel RealSense D400 Series Datasheet, doc. 337029, D455
// depth camera: depth FOV 87 x 58 deg (H x V, +-3 / +-1 deg), stereo baseline
// 95 mm, depth up to 1280x720, 848x480 the recommended depth resolution,
// ideal range 0.6 to 6 m; depth unit 1 mm as librealsense's default depth
// scale). Focal lengths come from the FOV: fx = (W/2) / tan(HFOV/2),
// fy = (H/2) / tan(VFOV/2); the principal point is the image centre
// ((W-1)/2, (H-1)/2). A real unit's calibration differs by a few pixels and
// should replace these when it is known (docs/depth.md).
//
// Camera frames: the pose carried with a frame is the camera BODY frame in
// the world (REP 103: x forward, y left, z up, as stage::sim::Pose). Pixels
// live in the OPTICAL frame (z forward, x right, y down); a point
// (x_o, y_o, z_o) in the optical frame is (z_o, -x_o, -y_o) in the body frame.
//
// Everything here is real-time safe except DepthFrame's constructor and
// DepthIntrinsics::validate (may throw).
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "stage/core/time.hpp"

namespace stage::depth {

/// Pinhole intrinsics of a depth image [pixels, m].
struct DepthIntrinsics {
  std::uint32_t width = 848;    ///< [pixels]
  std::uint32_t height = 480;   ///< [pixels]
  double fx = 446.80277311912806;  ///< focal length x [pixels] (D455 848x480: 424 / tan(43.5 deg))
  double fy = 432.97146126514167;  ///< focal length y [pixels] (D455 848x480: 240 / tan(29 deg))
  double cx = 423.5;            ///< principal point x [pixels]
  double cy = 239.5;            ///< principal point y [pixels]
  double depth_unit_m = 0.001;  ///< metres per depth count
  double min_range_m = 0.4;     ///< nearer surfaces give no return [m]
  double max_range_m = 6.0;     ///< farther surfaces give no return [m]

  /// Horizontal / vertical depth field of view of the D455 [deg].
  static constexpr double kD455HorizontalFovDeg = 87.0;
  static constexpr double kD455VerticalFovDeg = 58.0;
  /// Stereo baseline of the D455 [m].
  static constexpr double kD455BaselineM = 0.095;

  /// The D455 at 848x480 (focal lengths from the datasheet FOV): the defaults.
  static DepthIntrinsics d455() noexcept { return DepthIntrinsics{}; }
  /// The same field of view at another resolution: focal lengths and the
  /// principal point scale with the image size.
  DepthIntrinsics scaled(std::uint32_t new_width, std::uint32_t new_height) const noexcept;

  std::size_t pixel_count() const noexcept {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
  /// nullptr when usable, else what is wrong (static text). Real-time safe.
  const char* problem() const noexcept;
  /// Throws std::invalid_argument with problem() when not usable.
  void validate() const;

  friend bool operator==(const DepthIntrinsics&, const DepthIntrinsics&) = default;
};

/// The point seen by pixel (u, v) at depth z_m, in the optical frame
/// (z forward, x right, y down) [m]. Real-time safe.
inline std::array<double, 3> pixel_to_optical(const DepthIntrinsics& k, double u, double v,
                                              double z_m) noexcept {
  return {z_m * (u - k.cx) / k.fx, z_m * (v - k.cy) / k.fy, z_m};
}

/// An optical-frame vector in the camera body frame (x forward, y left, z up).
inline std::array<double, 3> optical_to_body(const std::array<double, 3>& p) noexcept {
  return {p[2], -p[0], -p[1]};
}

/// Pose of the camera body frame (x forward, y left, z up) in the world frame.
struct CameraPose {
  bool valid = false;                           ///< false: pose unknown
  std::array<double, 3> position_m{0, 0, 0};    ///< [m]
  std::array<double, 4> orientation_wxyz{1, 0, 0, 0};  ///< unit quaternion w, x, y, z
  friend bool operator==(const CameraPose&, const CameraPose&) = default;
};

/// True for an unknown pose, or a known one with finite values and a unit
/// quaternion (|q|^2 within 1e-3 of 1). Real-time safe.
bool is_well_formed(const CameraPose& pose) noexcept;

/// A frame that lives elsewhere (the simulator's buffer, a pool slot).
/// depth.size() must be intrinsics.pixel_count(), row-major, row 0 at the top.
struct DepthFrameView {
  std::uint32_t seq = 0;
  core::Time stamp{};  ///< time of exposure (mid-exposure) on the sender's clock
  DepthIntrinsics intrinsics{};
  CameraPose pose{};
  std::span<const std::uint16_t> depth{};
};

/// A frame with its own pixel buffer, sized once at construction for the
/// largest image it will hold.
struct DepthFrame {
  std::uint32_t seq = 0;
  core::Time stamp{};
  DepthIntrinsics intrinsics{};
  CameraPose pose{};
  std::vector<std::uint16_t> pixels;  ///< capacity: max pixels; the first pixel_count() are the image

  DepthFrame() = default;
  /// Allocates room for max_pixels. Not real-time safe.
  explicit DepthFrame(std::size_t max_pixels) : pixels(max_pixels, 0) {}

  /// The image: the first width * height pixels (fewer if the buffer is smaller).
  std::span<const std::uint16_t> depth() const noexcept {
    return {pixels.data(), std::min(pixels.size(), intrinsics.pixel_count())};
  }
  std::span<std::uint16_t> depth() noexcept {
    return {pixels.data(), std::min(pixels.size(), intrinsics.pixel_count())};
  }
  DepthFrameView view() const noexcept { return {seq, stamp, intrinsics, pose, depth()}; }
  /// Depth of pixel (u, v) [m]; 0 for no return or a pixel outside the image.
  double depth_m(std::uint32_t u, std::uint32_t v) const noexcept {
    const std::size_t i = static_cast<std::size_t>(v) * intrinsics.width + u;
    if (u >= intrinsics.width || i >= depth().size()) return 0.0;
    return static_cast<double>(pixels[i]) * intrinsics.depth_unit_m;
  }
};

}  // namespace stage::depth
