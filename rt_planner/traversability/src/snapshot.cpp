// Terrain snapshots: see stage/traversability/snapshot.hpp.
#include "stage/traversability/snapshot.hpp"

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace stage::traversability {

cv::Mat grid_class_image(const TraversabilityGrid& grid) {
  const auto n = static_cast<int>(grid.cells_per_side());
  cv::Mat img(n, n, CV_8UC1, cv::Scalar(0));
  const CellKey o = grid.origin();
  for (int row = 0; row < n; ++row) {
    const CellKey k0{o.ix, o.iy + n - 1 - row};
    auto* dst = img.ptr<std::uint8_t>(row);
    for (int col = 0; col < n; ++col) {
      const CellState* c = grid.cell({k0.ix + col, k0.iy});
      dst[col] = static_cast<std::uint8_t>(c != nullptr ? c->cls : TerrainClass::kUnknown);
    }
  }
  return img;
}

std::string write_pgm(const cv::Mat& image, const std::string& path) {
  if (image.type() != CV_8UC1 || image.empty()) return path + ": not an 8-bit single-channel image";
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) return tmp + ": " + std::strerror(errno);
  bool ok = std::fprintf(f, "P5\n%d %d\n255\n", image.cols, image.rows) > 0;
  for (int r = 0; ok && r < image.rows; ++r) {
    ok = std::fwrite(image.ptr<std::uint8_t>(r), 1, static_cast<std::size_t>(image.cols), f) ==
         static_cast<std::size_t>(image.cols);
  }
  const int err = ok ? 0 : errno;
  if (std::fclose(f) != 0 && ok) return tmp + ": " + std::strerror(errno);
  if (!ok) {
    std::remove(tmp.c_str());
    return tmp + ": write failed: " + std::strerror(err);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return path + ": " + std::strerror(errno);
  return {};
}

PgmImage read_pgm(const std::string& path) {
  std::string bytes;
  {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (f == nullptr) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
    char buf[65536];
    std::size_t n = 0;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) bytes.append(buf, n);
    const bool failed = std::ferror(f) != 0;
    std::fclose(f);
    if (failed) throw std::runtime_error(path + ": read failed");
  }
  std::size_t pos = 0;
  // Header: magic, width, height, maxval, separated by whitespace and comments.
  const auto token = [&]() -> std::string {
    for (;;) {
      while (pos < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[pos])) != 0) ++pos;
      if (pos < bytes.size() && bytes[pos] == '#') {
        while (pos < bytes.size() && bytes[pos] != '\n') ++pos;
        continue;
      }
      break;
    }
    const std::size_t start = pos;
    while (pos < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[pos])) == 0) ++pos;
    return bytes.substr(start, pos - start);
  };
  const auto number = [&](const char* what) {
    const std::string t = token();
    if (t.empty() || t.size() > 6 || t.find_first_not_of("0123456789") != std::string::npos) {
      throw std::runtime_error(path + ": not a binary PGM (bad " + what + ")");
    }
    return std::stoi(t);
  };
  if (token() != "P5") throw std::runtime_error(path + ": not a binary PGM (no P5 magic)");
  PgmImage img;
  img.width = number("width");
  img.height = number("height");
  const int maxval = number("maxval");
  if (img.width <= 0 || img.height <= 0 || maxval <= 0 || maxval > 255) {
    throw std::runtime_error(path + ": unsupported PGM (size or maxval)");
  }
  ++pos;  // the single whitespace after maxval
  const std::size_t n = static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height);
  if (pos > bytes.size() || bytes.size() - pos < n) throw std::runtime_error(path + ": truncated PGM");
  img.pixels.assign(bytes.begin() + static_cast<std::ptrdiff_t>(pos),
                    bytes.begin() + static_cast<std::ptrdiff_t>(pos + n));
  return img;
}

std::array<std::uint8_t, 3> class_colour_bgr(TerrainClass c) noexcept {
  switch (c) {
    case TerrainClass::kUnknown: return {60, 60, 60};     // dark grey
    case TerrainClass::kFlat: return {80, 200, 80};       // green
    case TerrainClass::kRough: return {40, 200, 230};     // yellow
    case TerrainClass::kStep: return {0, 140, 255};       // orange
    case TerrainClass::kObstacle: return {40, 40, 220};   // red
  }
  return {255, 0, 255};
}

}  // namespace stage::traversability
