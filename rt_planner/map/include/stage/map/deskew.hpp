// Per-point deskew of a sweep with the pose history (docs/world_model.md,
// "Pose history and deskew"): every point is placed with the sensor pose at
// its own time (scan start + offset_ns), base pose(t) * T_base_sensor.
//
// SweepDeskewer::convert looks the base pose up at knots every `step` (1 ms
// by default; wider for a sweep longer than (max_knots - 1) steps) over the
// sweep, exactly (history interpolation: position linear, slerp), and blends
// the two knot transforms around each point linearly. Between two knots 1 ms
// apart the blend differs from slerp by about angle^2 / 8 of the range
// (1 rad/s: 1.25e-7 rad, 4 um at 30 m). convert_per_point is the plain
// version (one history lookup per point), the baseline of the benchmark
// (tests/perf/deskew) and the reference of the tests.
//
// Both refuse the sweep (ok = false, nothing written) unless the history
// covers [start, end]: `failed` holds the first lookup that was not kOk.
// Construction allocates the knot table; convert is real-time safe (noexcept,
// no allocation).
#pragma once

#include <Eigen/Geometry>

#include <cstddef>
#include <span>
#include <vector>

#include "stage/core/time.hpp"
#include "stage/map/pose_history.hpp"
#include "stage/map/scan_view.hpp"

namespace stage::map {

struct DeskewResult {
  bool ok = false;
  ScanConversion conversion{};
  PoseLookup failed{};     ///< !ok: the first lookup that was not kOk
  std::size_t knots = 0;   ///< poses looked up
};

class SweepDeskewer {
 public:
  static constexpr core::Duration kDefaultStep = core::from_ms(1);

  /// Throws std::invalid_argument when max_knots < 2 or step <= 0.
  explicit SweepDeskewer(std::size_t max_knots = 512, core::Duration step = kDefaultStep);

  DeskewResult convert(const ScanView& scan, const PoseHistory& history,
                       const Eigen::Isometry3d& T_base_sensor, double min_range_m,
                       std::span<WorldRay> out) noexcept;

  /// Baseline: one lookup per point (and one for the start and the end).
  static DeskewResult convert_per_point(const ScanView& scan, const PoseHistory& history,
                                        const Eigen::Isometry3d& T_base_sensor, double min_range_m,
                                        std::span<WorldRay> out) noexcept;

 private:
  struct Knot {
    Eigen::Matrix3d r;   // sensor rotation at the knot
    Eigen::Matrix3d dr;  // to the next knot
    Eigen::Vector3d t;
    Eigen::Vector3d dt;
  };
  core::Duration step_;
  std::vector<Knot> knots_;
};

}  // namespace stage::map
