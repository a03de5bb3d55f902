// Per-point deskew with the pose history (docs/world_model.md, "Pose history and deskew").
#include "stage/map/deskew.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "scan_points.hpp"

namespace stage::map {
namespace {

/// Looks up the sweep's start and end; false (result.failed set) unless both are kOk.
bool covered(const ScanView& scan, const PoseHistory& history, DeskewResult& result) noexcept {
  for (const core::Time t : {scan.start, scan.end}) {
    const PoseLookup l = history.lookup(t);
    ++result.knots;
    if (!l.ok()) {
      result.failed = l;
      return false;
    }
  }
  return true;
}

}  // namespace

SweepDeskewer::SweepDeskewer(std::size_t max_knots, core::Duration step) : step_(step) {
  if (max_knots < 2) throw std::invalid_argument("SweepDeskewer: max_knots must be >= 2");
  if (step <= core::Duration::zero()) throw std::invalid_argument("SweepDeskewer: step must be > 0");
  knots_.resize(max_knots);
}

DeskewResult SweepDeskewer::convert(const ScanView& scan, const PoseHistory& history,
                                    const Eigen::Isometry3d& T_base_sensor, double min_range_m,
                                    std::span<WorldRay> out) noexcept {
  DeskewResult result;
  if (!covered(scan, history, result)) return result;
  const std::int64_t sweep_ns = std::max<std::int64_t>((scan.end - scan.start).count(), 0);
  const std::int64_t wanted = (sweep_ns + step_.count() - 1) / step_.count();
  const std::size_t intervals =
      static_cast<std::size_t>(std::clamp<std::int64_t>(wanted, 1, static_cast<std::int64_t>(knots_.size()) - 1));
  const double interval_ns = static_cast<double>(sweep_ns) / static_cast<double>(intervals);
  for (std::size_t k = 0; k <= intervals; ++k) {
    const auto at = scan.start + core::Duration{static_cast<std::int64_t>(std::llround(interval_ns * static_cast<double>(k)))};
    const PoseLookup l = history.lookup(std::min(at, scan.end));
    ++result.knots;
    if (!l.ok()) {  // a gap inside the sweep, or the writer lapped us
      result.failed = l;
      return result;
    }
    const Eigen::Isometry3d T = l.pose() * T_base_sensor;
    knots_[k].r = T.linear();
    knots_[k].t = T.translation();
  }
  for (std::size_t k = 0; k < intervals; ++k) {
    knots_[k].dr = knots_[k + 1].r - knots_[k].r;
    knots_[k].dt = knots_[k + 1].t - knots_[k].t;
  }
  const double inv_interval = interval_ns > 0.0 ? 1.0 / interval_ns : 0.0;
  const double last = static_cast<double>(intervals);
  const Knot* knots = knots_.data();
  result.conversion = detail::convert_points(
      scan, min_range_m, out, [&](const PointXYZT& p, const Eigen::Vector3d& ps, WorldRay& r) {
        const double u = std::clamp(static_cast<double>(p.offset_ns) * inv_interval, 0.0, last);
        const std::size_t k = std::min(static_cast<std::size_t>(u), intervals - 1);
        const double f = u - static_cast<double>(k);
        const Knot& n = knots[k];
        const Eigen::Matrix3d R = n.r + f * n.dr;
        const Eigen::Vector3d t = n.t + f * n.dt;
        r.origin = t.cast<float>();
        r.end = (R * ps + t).cast<float>();
      });
  result.ok = true;
  return result;
}

DeskewResult SweepDeskewer::convert_per_point(const ScanView& scan, const PoseHistory& history,
                                              const Eigen::Isometry3d& T_base_sensor, double min_range_m,
                                              std::span<WorldRay> out) noexcept {
  DeskewResult result;
  if (!covered(scan, history, result)) return result;
  bool ok = true;
  result.conversion = detail::convert_points(
      scan, min_range_m, out, [&](const PointXYZT& p, const Eigen::Vector3d& ps, WorldRay& r) {
        const core::Time t = std::min(scan.start + core::Duration{static_cast<std::int64_t>(p.offset_ns)}, scan.end);
        const PoseLookup l = history.lookup(t);
        ++result.knots;
        if (!l.ok()) {
          if (ok) result.failed = l;
          ok = false;
          return;
        }
        const Eigen::Isometry3d T = l.pose() * T_base_sensor;
        r.origin = T.translation().cast<float>();
        r.end = (T * ps).cast<float>();
      });
  result.ok = ok;
  return result;
}

}  // namespace stage::map
