// Where stage_planner's depth thread takes its frames from (DESIGN.md
// section 5, drivers/depth: "simulator, recorded frames, librealsense";
// docs/depth.md "Sources"). One interface, three implementations:
//   - UdpDepthSource: the local UDP depth link (udp_link.hpp), as stage_sim
//     sends it in hil mode;
//   - FolderDepthSource: a recording folder of 16-bit PNG depth images with
//     a timestamp list and the intrinsics (folder_source.hpp);
//   - RealsenseDepthSource: a RealSense camera through librealsense2, built
//     only when the library is found at configure time
//     (STAGE_HAVE_REALSENSE; it is not a Debian 12 package).
//
// Contract: the constructor opens, allocates every buffer and may throw
// (std::runtime_error, std::system_error, std::invalid_argument) with a
// message that names what is wrong. After that poll(), acquire_latest(),
// release() and counters() are noexcept and allocate nothing; poll() blocks
// at most `timeout`. Frames are handed over keep-latest from a pool: the
// newest complete frame is returned, older complete ones not yet taken are
// dropped and counted. At most one frame is held at a time (release() before
// the next acquire_latest()). Single consumer thread.
//
// Stamps: DepthFrame::stamp is the time of exposure in the planner's time
// base (CLOCK_MONOTONIC of this machine, the base poses' clock), so that the
// depth thread can ask the pose history for the camera pose at exposure.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "stage/core/time.hpp"
#include "stage/depth/frame.hpp"

namespace stage::depth {

/// What a source did so far. `frames` complete frames were produced;
/// each one was either taken (acquire_latest returned it) or dropped.
struct DepthSourceCounters {
  std::uint64_t frames = 0;       ///< complete frames produced by the source
  std::uint64_t taken = 0;        ///< returned by acquire_latest()
  /// Complete frames never taken: superseded by a newer one (keep-latest) or
  /// overwritten while the pool was full.
  std::uint64_t superseded = 0;
  /// Frames the source knows it lost before they were complete: incomplete
  /// on the link, missing sequence numbers, unreadable files.
  std::uint64_t lost = 0;
  std::uint64_t errors = 0;       ///< socket / device / file errors
  /// Frames dropped for any reason (superseded + lost).
  std::uint64_t dropped() const noexcept { return superseded + lost; }
};

class DepthSource {
 public:
  virtual ~DepthSource() = default;
  /// "udp", "folder", "realsense".
  virtual std::string_view kind() const noexcept = 0;
  /// One line for the start-up log: where the frames come from.
  virtual std::string describe() const = 0;
  /// Waits up to `timeout` for new data and takes it in. Returns the frames
  /// that became complete (0 on timeout), or -errno on an error (counted).
  virtual int poll(core::Duration timeout) noexcept = 0;
  /// The newest complete frame not yet taken, or nullptr; valid until
  /// release(). Older complete frames are dropped (counted as superseded).
  virtual const DepthFrame* acquire_latest() noexcept = 0;
  virtual void release(const DepthFrame* frame) noexcept = 0;
  /// True once a finite source (a recording) has produced all its frames.
  virtual bool finished() const noexcept { return false; }
  virtual DepthSourceCounters counters() const noexcept = 0;
};

/// True when this build has the librealsense2 source.
bool realsense_available() noexcept;

}  // namespace stage::depth
