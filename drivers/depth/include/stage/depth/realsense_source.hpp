// Depth frames from a RealSense camera through librealsense2 (stage/depth/
// source.hpp; docs/depth.md "Sources", "RealSense camera").
//
// librealsense2 is not a Debian 12 package: the source is compiled only when
// CMake finds it (STAGE_HAVE_REALSENSE, a PUBLIC definition of stage_depth).
// make_realsense_source() exists in every build, so a profile can name the
// source and fail clearly: without librealsense2 it throws
// std::runtime_error. The RealsenseDepthSource implementation has not been
// compiled or run on the development machine (no librealsense2 there).
//
// What it does: rs2::pipeline with one stream, depth Z16 width x height at
// fps (serial picks the camera, empty = the first one); the intrinsics from
// the stream profile and the depth unit from the depth sensor's depth scale;
// poll() takes the newest frame the pipeline has (waiting up to the timeout),
// older ones are counted superseded. Stamps: frames in the global time domain
// (host clock, CLOCK_REALTIME) are moved to CLOCK_MONOTONIC by an offset
// measured when the pipeline starts; frames in another domain are stamped at
// arrival on CLOCK_MONOTONIC (counted in errors once). Poses are invalid.
// Real-time: poll() copies into preallocated frames; librealsense's own
// threads allocate, and its error paths (exceptions, caught) do too.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "stage/core/config.hpp"
#include "stage/depth/source.hpp"

namespace stage::depth {

struct RealsenseSourceOptions {
  std::string serial;         ///< camera serial number; empty = the first camera
  std::uint32_t width = 848;  ///< depth stream [pixels] (D455: 848x480 recommended)
  std::uint32_t height = 480;
  std::uint32_t fps = 30;     ///< [Hz]
};

/// Keys: serial, width, height, fps.
void read_config(core::config::Node& node, RealsenseSourceOptions& out);

/// The realsense source; throws std::runtime_error when this build has no
/// librealsense2 (realsense_available() is false) or the camera cannot be
/// started.
std::unique_ptr<DepthSource> make_realsense_source(const RealsenseSourceOptions& options);

#ifdef STAGE_HAVE_REALSENSE
class RealsenseDepthSource final : public DepthSource {
 public:
  /// Starts the pipeline and allocates the frames. Throws std::runtime_error
  /// (no camera, profile not supported) or std::invalid_argument (options).
  explicit RealsenseDepthSource(const RealsenseSourceOptions& options);
  ~RealsenseDepthSource() override;
  RealsenseDepthSource(const RealsenseDepthSource&) = delete;
  RealsenseDepthSource& operator=(const RealsenseDepthSource&) = delete;

  std::string_view kind() const noexcept override { return "realsense"; }
  std::string describe() const override;
  int poll(core::Duration timeout) noexcept override;
  const DepthFrame* acquire_latest() noexcept override;
  void release(const DepthFrame* frame) noexcept override;
  DepthSourceCounters counters() const noexcept override;
  /// The stream's intrinsics and depth unit as the camera reports them.
  const DepthIntrinsics& intrinsics() const noexcept;

 private:
  struct State;
  std::unique_ptr<State> s_;
};
#endif

}  // namespace stage::depth
