// Test helpers: scratch folders and recording folders of test frames
// (docs/depth.md "Recording folder").
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "stage/depth/folder_source.hpp"
#include "test_frames.hpp"

namespace stage::depth::testing {

/// A fresh folder under the temp directory named after the running test,
/// removed at the end.
struct ScratchDir {
  ScratchDir()
      : path(std::filesystem::temp_directory_path() /
             ("stage_depth_folder_" + std::to_string(::getpid()) + "_" +
              ::testing::UnitTest::GetInstance()->current_test_info()->name())) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~ScratchDir() { std::filesystem::remove_all(path); }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  std::string operator/(const std::string& name) const { return (path / name).string(); }
  std::string str() const { return path.string(); }
  std::filesystem::path path;
};

/// Writes make_frame(width, height, 0 .. n-1) to `folder` (stamps 66.67 ms
/// apart); returns the frames.
inline std::vector<TestFrame> write_test_folder(const std::string& folder, std::uint32_t n,
                                                std::uint32_t width = 64,
                                                std::uint32_t height = 48) {
  std::vector<TestFrame> frames;
  DepthFolderWriter writer(folder, make_frame(width, height, 0).intrinsics);
  for (std::uint32_t i = 0; i < n; ++i) {
    frames.push_back(make_frame(width, height, i));
    writer.write(frames.back().view());
  }
  writer.close();
  return frames;
}

/// Two 64x48 frames an hour apart: a paced source holds the second back.
inline void write_hour_apart_folder(const std::string& folder) {
  const TestFrame frame = make_frame(64, 48, 0);
  DepthFolderWriter writer(folder, frame.intrinsics);
  writer.write(frame.pixels, 0.0);
  writer.write(frame.pixels, 3'600'000.0);
  writer.close();
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::trunc) << text;
}

}  // namespace stage::depth::testing
