// The fixed ray set of ComputeVolumetricGain along rays (docs/local_exploration.md).
#include "stage/map/gain_rays.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace stage::map {

void validate(const GainRayOptions& o) {
  const auto fail = [](const std::string& m) { throw std::invalid_argument("GainRays: " + m); };
  if (!(o.range_m >= 0.2 && o.range_m <= 60.0)) fail("range_m must be in [0.2, 60]");
  if (!(o.horizontal_fov_deg >= 1.0 && o.horizontal_fov_deg <= 360.0)) fail("horizontal_fov_deg must be in [1, 360]");
  if (!(o.min_elevation_deg >= -90.0 && o.max_elevation_deg <= 90.0 && o.min_elevation_deg <= o.max_elevation_deg)) {
    fail("elevations must satisfy -90 <= min_elevation_deg <= max_elevation_deg <= 90");
  }
  if (o.azimuth_rays < 1 || o.azimuth_rays > 3600) fail("azimuth_rays must be in [1, 3600]");
  if (o.elevation_rays < 1 || o.elevation_rays > 180) fail("elevation_rays must be in [1, 180]");
}

GainRays::GainRays(const GainRayOptions& options) : options_(options) {
  validate(options_);
  constexpr double kDeg = std::numbers::pi / 180.0;
  const double fov = options_.horizontal_fov_deg * kDeg;
  const bool full_circle = options_.horizontal_fov_deg >= 360.0;
  directions_.reserve(std::size_t{options_.azimuth_rays} * options_.elevation_rays);
  for (std::uint32_t a = 0; a < options_.azimuth_rays; ++a) {
    // A full circle is split into equal sectors (no ray twice at +-180 deg);
    // a partial field of view includes both of its edges.
    double az = 0.0;
    if (full_circle) {
      az = -std::numbers::pi + 2.0 * std::numbers::pi * (a + 0.5) / options_.azimuth_rays;
    } else if (options_.azimuth_rays > 1) {
      az = -0.5 * fov + fov * a / (options_.azimuth_rays - 1);
    }
    for (std::uint32_t e = 0; e < options_.elevation_rays; ++e) {
      const double t = options_.elevation_rays > 1 ? static_cast<double>(e) / (options_.elevation_rays - 1) : 0.5;
      const double el = (options_.min_elevation_deg + t * (options_.max_elevation_deg - options_.min_elevation_deg)) * kDeg;
      directions_.emplace_back(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    }
  }
}

}  // namespace stage::map
