// Depth frame -> semantic traversability (the STAGE paper's ST image,
// docs/traversability.md "Per frame"). One call per depth frame:
//   1. every valid pixel (depth within range) is taken to the world with the
//      camera pose and binned into the grid cell under it; per cell the
//      count, mean and variance of the world heights are accumulated;
//   2. every cell measured in this frame (>= min_points_per_cell pixels)
//      writes its mean height into the fused grid;
//   3. each measured cell gets slope (least-squares plane through the 5x5
//      neighbourhood of fused cell heights, cells more than max_step_m
//      above or below left out: its normal against gravity), roughness (RMS
//      residual to that plane, or the in-cell height spread the plane and
//      the depth noise model do not explain, the larger), step height (the
//      largest second difference of the heights along x, y and the
//      diagonals, a jump beyond max_step_m to an 8-neighbour, or the in-cell
//      height range (a riser inside the cell) less four vertical noise
//      sigmas: the
//      largest)
//      and class and cost from the profile's thresholds;
//   4. the class image (CV_8U, TerrainClass values) and the cost image
//      (CV_32F, 0..1) of the frame: every pixel gets its cell's class and
//      cost, unknown where the depth is missing or out of range.
// The grid is recentred on the robot (world_from_camera * camera_from_base)
// before the frame is written. Construction allocates everything; process()
// is real-time safe (noexcept, no allocation, no threads). Single-threaded.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "stage/depth/frame.hpp"
#include "stage/traversability/grid.hpp"
#include "stage/traversability/options.hpp"

namespace stage::traversability {

enum class FrameResult : std::uint8_t {
  kOk = 0,
  kBadSize,        ///< the image is not the size of the intrinsics given at construction
  kBadPose,        ///< non-finite or non-rigid world_from_camera
  kBadIntrinsics,  ///< the frame's intrinsics differ from the processor's
};
const char* to_string(FrameResult r) noexcept;

struct FrameCounters {
  std::uint64_t frames = 0;          ///< frames processed (kOk)
  std::uint64_t dropped_size = 0;    ///< kBadSize
  std::uint64_t dropped_pose = 0;    ///< kBadPose
  std::uint64_t dropped_intrinsics = 0;
  std::uint64_t last_valid_pixels = 0;   ///< pixels with depth in range, last frame
  std::uint64_t last_cells_measured = 0; ///< cells measured, last frame
};

/// pose as stage::depth::CameraPose (camera body frame in the world).
Eigen::Isometry3d to_isometry(const depth::CameraPose& pose) noexcept;

class FrameProcessor {
 public:
  /// intrinsics: the frames' size and pinhole model (docs/depth.md). Throws
  /// std::invalid_argument on bad options or intrinsics. Allocates.
  FrameProcessor(const TraversabilityOptions& options, const depth::DepthIntrinsics& intrinsics);

  /// A 16-bit frame in intrinsics.depth_unit_m units (0 = no return),
  /// row-major, width * height pixels. world_from_camera: the camera body
  /// frame (x forward, y left, z up) in the world at exposure.
  FrameResult process(std::span<const std::uint16_t> depth,
                      const Eigen::Isometry3d& world_from_camera) noexcept;
  /// A float frame in metres (CV_32FC1, height x width; 0 or NaN = no return).
  FrameResult process(const cv::Mat& depth_m, const Eigen::Isometry3d& world_from_camera) noexcept;
  /// A frame of the depth link (its intrinsics must match; its pose is used
  /// when valid, else kBadPose).
  FrameResult process(const depth::DepthFrameView& frame) noexcept;

  /// The plain per-pixel implementation (the benchmark's baseline): the same
  /// outputs, each pixel through Eigen's Isometry3d and the grid's world
  /// position lookup, no hoisting. Real-time safe too.
  FrameResult process_baseline(std::span<const std::uint16_t> depth,
                               const Eigen::Isometry3d& world_from_camera) noexcept;

  /// Outputs of the last frame (valid until the next process()).
  const cv::Mat& class_image() const noexcept { return class_img_; }  ///< CV_8UC1
  const cv::Mat& cost_image() const noexcept { return cost_img_; }    ///< CV_32FC1
  const TraversabilityGrid& grid() const noexcept { return grid_; }
  TraversabilityGrid& grid() noexcept { return grid_; }
  const FrameCounters& counters() const noexcept { return counters_; }
  const TraversabilityOptions& options() const noexcept { return opt_; }
  const depth::DepthIntrinsics& intrinsics() const noexcept { return k_; }
  /// camera_from_base: the inverse of the mount (options.base_from_camera()).
  const Eigen::Isometry3d& camera_from_base() const noexcept { return camera_from_base_; }

 private:
  struct Accum {
    std::uint32_t n = 0;
    double sum_z = 0.0;   ///< relative to the camera height
    double sum_zz = 0.0;
    float min_z = 0.0F;   ///< relative to the camera height
    float max_z = 0.0F;
  };
  bool check_pose(const Eigen::Isometry3d& pose) noexcept;
  FrameResult begin_frame(bool size_ok, const Eigen::Isometry3d& world_from_camera) noexcept;
  template <class DepthAt>
  void bin_pixels(const DepthAt& depth_at, const Eigen::Isometry3d& pose) noexcept;
  void bin_one(std::size_t pixel, const Eigen::Vector3d& p, double z_ref) noexcept;
  void finish_frame(double z_ref) noexcept;
  void classify(std::int32_t index, CellKey key, const Accum& a) noexcept;
  void write_images() noexcept;

  TraversabilityOptions opt_;
  depth::DepthIntrinsics k_;
  Eigen::Isometry3d camera_from_base_;
  TraversabilityGrid grid_;
  double min_range_m_;
  double max_range_m_;
  double tan_max_slope_;
  std::vector<double> ray_y_;   ///< body-frame ray y per column: -(u - cx) / fx
  std::vector<float> ray_yf_;   ///< ray_y_ in float (the vectorised pass)
  std::vector<double> ray_z_;   ///< body-frame ray z per row: -(v - cy) / fy
  std::vector<Accum> accum_;    ///< per grid storage index, this frame
  std::vector<std::uint8_t> seen_;      ///< per storage index: in touched_ this frame
  std::vector<std::int32_t> touched_;  ///< storage indices with pixels this frame
  std::vector<CellKey> touched_keys_;
  std::vector<std::int32_t> pixel_cell_;  ///< per pixel: storage index or -1
  std::vector<float> pixel_z_;            ///< per pixel: height relative to the camera [m]
  cv::Mat class_img_;
  cv::Mat cost_img_;
  Eigen::Vector3d last_t_ = Eigen::Vector3d::Zero();  ///< camera position of the frame
  std::uint32_t frame_no_ = 0;
  FrameCounters counters_;
};

}  // namespace stage::traversability
