// Depth frames replayed from a recording folder (stage/depth/source.hpp;
// docs/depth.md "Sources", "Recording folder"). The layout follows what
// RealSense users export: Z16 depth as 16-bit grayscale PNGs in depth units,
// with the intrinsics and a timestamp list beside them:
//
//   FOLDER/intrinsics.yaml   width, height, fx, fy, cx, cy, depth_unit_m
//                            (required), min_range_m, max_range_m (optional)
//   FOLDER/timestamps.txt    one line per frame: `FILE TIMESTAMP_MS`, FILE
//                            relative to FOLDER (no spaces), the camera's
//                            timestamp in ms, strictly increasing; blank
//                            lines and lines starting with '#' are skipped
//   FOLDER/FILE ...          16-bit grayscale PNG, width x height, not
//                            interlaced, 0 = no return
//
// FolderDepthSource: the constructor reads and checks the intrinsics and the
// list (every listed file must exist) and allocates everything: three frames
// of the image size, a file buffer of the largest listed file, the PNG
// decoder's arena (libpng with its allocator redirected there, reset per
// frame). After that poll(), acquire_latest(), release() and counters()
// allocate nothing and are noexcept. A file that cannot be read or is not a
// width x height 16-bit gray PNG is counted lost (and an error) and skipped.
//
// Stamps: replay starts at the first poll() (start, CLOCK_MONOTONIC); frame i
// of lap k is stamped start + k * lap + (t_i - t_0) / rate_scale, with
// lap = (t_last - t_0 + mean spacing) / rate_scale (100 ms for a one-frame
// list). Poses are invalid: the depth thread takes them from its pose history.
//
// DepthFolderWriter writes such a folder (tools, tests). Not real-time safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/depth/frame.hpp"
#include "stage/depth/source.hpp"

namespace stage::depth {

inline constexpr const char* kFolderIntrinsicsFile = "intrinsics.yaml";
inline constexpr const char* kFolderTimestampsFile = "timestamps.txt";

struct FolderSourceOptions {
  /// The recording folder (required).
  std::string path;
  /// Start again at the first frame after the last one (stamps keep rising).
  bool loop = false;
  /// true: frame i becomes ready when its stamp is reached on CLOCK_MONOTONIC
  /// (poll() sleeps up to then, never longer than its timeout); false: every
  /// poll() makes the next frame ready at once (tests, offline runs). The
  /// stamps are the same either way.
  bool realtime = true;
  /// Replay speed: 2 = twice as fast as recorded, in [0.001, 1000].
  double rate_scale = 1.0;
};

/// Keys: path (required), loop, realtime, rate_scale.
void read_config(core::config::Node& node, FolderSourceOptions& out);

class FolderDepthSource final : public DepthSource {
 public:
  /// Reads FOLDER/intrinsics.yaml and FOLDER/timestamps.txt and allocates.
  /// Throws std::invalid_argument (options) or std::runtime_error naming the
  /// file (and line) that is missing or wrong.
  explicit FolderDepthSource(const FolderSourceOptions& options);
  ~FolderDepthSource() override;
  FolderDepthSource(const FolderDepthSource&) = delete;
  FolderDepthSource& operator=(const FolderDepthSource&) = delete;

  std::string_view kind() const noexcept override { return "folder"; }
  std::string describe() const override;
  /// Realtime: waits up to `timeout` for the next frame's stamp, skips frames
  /// whose successor is already due (counted superseded, not decoded), then
  /// decodes one. Not realtime: decodes the next frame at once. Returns 1
  /// when a frame became ready, 0 when none did (timeout, a lost file,
  /// finished), -errno when a file could not be read.
  int poll(core::Duration timeout) noexcept override;
  const DepthFrame* acquire_latest() noexcept override;
  void release(const DepthFrame* frame) noexcept override;
  /// Every listed frame was produced and the source does not loop (the last
  /// one may still wait for acquire_latest()).
  bool finished() const noexcept override;
  DepthSourceCounters counters() const noexcept override;

  const DepthIntrinsics& intrinsics() const noexcept;
  /// Frames listed in timestamps.txt.
  std::size_t frame_count() const noexcept;
  /// "FILE: reason" of the last frame counted lost, "" when none was.
  const char* last_problem() const noexcept;
  /// Decoder arena: capacity and the most any frame so far used [bytes].
  std::size_t arena_capacity_bytes() const noexcept;
  std::size_t arena_high_water_bytes() const noexcept;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

/// Writes a recording folder FolderDepthSource reads: intrinsics.yaml, then
/// per frame depth_NNNNNN.png and a line of timestamps.txt. Not real-time safe.
class DepthFolderWriter {
 public:
  /// Creates the folder (and its parents) when missing, writes
  /// intrinsics.yaml and starts timestamps.txt (both truncated). Throws
  /// std::invalid_argument (intrinsics) or std::runtime_error (files).
  DepthFolderWriter(const std::string& path, const DepthIntrinsics& intrinsics);
  ~DepthFolderWriter();
  DepthFolderWriter(const DepthFolderWriter&) = delete;
  DepthFolderWriter& operator=(const DepthFolderWriter&) = delete;

  /// One frame of the folder's size, with its camera timestamp [ms] (above
  /// the previous one). Returns the file name written (relative to the
  /// folder). Throws std::invalid_argument (size, timestamp) or
  /// std::runtime_error (write failed).
  std::string write(std::span<const std::uint16_t> depth, double timestamp_ms);
  /// The frame's stamp as the timestamp; its intrinsics must be the folder's.
  std::string write(const DepthFrameView& frame);
  /// Flushes and closes timestamps.txt; throws std::runtime_error on
  /// failure. Idempotent.
  void close();

  std::uint64_t frames_written() const noexcept { return frames_; }
  const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
  DepthIntrinsics intrinsics_;
  std::FILE* timestamps_ = nullptr;
  std::uint64_t frames_ = 0;
  double last_timestamp_ms_ = 0.0;
};

}  // namespace stage::depth
