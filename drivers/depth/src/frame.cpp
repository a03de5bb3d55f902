// DepthIntrinsics (frame.hpp): scaling and validation.
#include "stage/depth/frame.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "stage/depth/wire_format.hpp"

namespace stage::depth {

DepthIntrinsics DepthIntrinsics::scaled(std::uint32_t new_width,
                                        std::uint32_t new_height) const noexcept {
  DepthIntrinsics s = *this;
  if (width == 0 || height == 0) return s;
  const double kx = static_cast<double>(new_width) / static_cast<double>(width);
  const double ky = static_cast<double>(new_height) / static_cast<double>(height);
  s.width = new_width;
  s.height = new_height;
  s.fx = fx * kx;
  s.fy = fy * ky;
  // Pixel centres at integer coordinates: the edge of the image is at -0.5.
  s.cx = (cx + 0.5) * kx - 0.5;
  s.cy = (cy + 0.5) * ky - 0.5;
  return s;
}

const char* DepthIntrinsics::problem() const noexcept {
  if (width == 0 || height == 0) return "width and height must be > 0";
  if (width > wire::kMaxSide || height > wire::kMaxSide) return "width and height must be <= 8192";
  if (!(std::isfinite(fx) && fx > 0.0 && std::isfinite(fy) && fy > 0.0)) {
    return "fx and fy must be finite and > 0";
  }
  const double limit = 4.0 * wire::kMaxSide;
  if (!(std::isfinite(cx) && std::isfinite(cy) && std::abs(cx) <= limit && std::abs(cy) <= limit)) {
    return "cx and cy must be finite and within +-32768";
  }
  if (!(std::isfinite(depth_unit_m) && depth_unit_m > 0.0 && depth_unit_m <= 1.0)) {
    return "depth_unit_m must be in (0, 1]";
  }
  if (!(std::isfinite(min_range_m) && min_range_m >= 0.0 && std::isfinite(max_range_m) &&
        max_range_m > min_range_m && max_range_m <= 1000.0)) {
    return "need 0 <= min_range_m < max_range_m <= 1000";
  }
  return nullptr;
}

bool is_well_formed(const CameraPose& pose) noexcept {
  if (!pose.valid) return true;
  for (double v : pose.position_m) {
    if (!std::isfinite(v)) return false;
  }
  double n2 = 0.0;
  for (double v : pose.orientation_wxyz) {
    if (!std::isfinite(v)) return false;
    n2 += v * v;
  }
  return std::abs(n2 - 1.0) < 1e-3;
}

void DepthIntrinsics::validate() const {
  if (const char* p = problem()) throw std::invalid_argument(std::string("depth intrinsics: ") + p);
}

}  // namespace stage::depth
