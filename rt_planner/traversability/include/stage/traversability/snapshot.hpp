// Terrain snapshots (docs/traversability.md "Snapshots"): the class image of
// a frame and the fused grid as 8-bit binary PGM files (netpbm P5: readable
// by every image tool and by OpenCV's imread; the product does not link an
// image codec). Pixel values are TerrainClass values (0 unknown .. 4
// obstacle); tools colour them with class_colour_bgr().
//
// Grid picture layout: one pixel per cell, column = x (west to east), row 0 =
// the window's northern edge (largest y), so the picture is a map seen from
// above. The window's world position is written beside it (the
// `terrain_grid` object of the run statistics, docs/mission.md).
//
// Not real-time safe (file I/O, allocation): main thread, at stop.
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "stage/traversability/grid.hpp"

namespace stage::traversability {

/// The grid as an image: CV_8UC1, cells_per_side square, layout above.
cv::Mat grid_class_image(const TraversabilityGrid& grid);

/// Writes a CV_8UC1 image as binary PGM (through a temporary file and
/// rename). Returns "" or the error.
std::string write_pgm(const cv::Mat& image, const std::string& path);

/// An 8-bit image read back from a binary PGM (P5, maxval <= 255, comments
/// allowed). Throws std::runtime_error naming the path and what is wrong.
struct PgmImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  ///< row-major
};
PgmImage read_pgm(const std::string& path);

/// The palette of docs/traversability.md "Classes" (blue, green, red).
std::array<std::uint8_t, 3> class_colour_bgr(TerrainClass c) noexcept;

}  // namespace stage::traversability
