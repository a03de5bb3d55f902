// The pose history of docs/world_model.md, "Pose history and deskew": a
// fixed-capacity ring of timestamped 6-DoF base poses (position + unit
// quaternion, in the planner's time base), written by one thread (fw_rx, with
// every complete base state) and read by any number of others (the planner
// thread; later the depth thread), with interpolation by time (position
// linear, orientation slerp) and an explicit answer outside the covered
// interval.
//
// Lives in the map library (not core) because it is a world-frame geometric
// type on Eigen like ScanView, and its first consumer is the map's per-point
// deskew (stage/map/deskew.hpp); stage_core has no Eigen dependency.
//
// Design: `capacity` slots allocated at construction, nothing after. Each
// slot is a seqlock whose sequence also names the sample it holds (2*i+1
// while sample i is written, 2*i+2 once written), so a reader can tell a
// torn slot and a slot that was overwritten by a newer sample (the ring
// wrapped) from the sample it asked for. The payload is std::atomic words
// stored with release and loaded with acquire, as in core::LatestValue
// (stage/core/latest_value.hpp): no data race, no fences, TSan-clean.
// push() is wait-free; lookup() is lock-free (it restarts only when the
// writer overwrote a slot it was reading, at most kMaxReadAttempts times).
//
// Bad input is counted and ignored: a non-finite position or orientation, a
// zero quaternion, a stamp not newer than the newest sample (time going
// backwards or a repeated sample).
//
// No extrapolation: a time after the newest sample is answered kAfterNewest
// with how far; the caller waits for newer poses (the planner holds a sweep
// until the history covers it, bounded by planner.max_state_age_ms) or gives
// up. A time between two samples further apart than max_gap is answered
// kGap (e.g. while the base's localisation was invalid).
#pragma once

#include <Eigen/Geometry>

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "stage/core/time.hpp"

namespace stage::map {

/// `planner.pose_history` section (docs/configuration.md).
struct PoseHistoryConfig {
  /// Samples kept; 512 at the base's 50 Hz state rate is 10 s.
  std::size_t capacity = 512;
  /// Two bracketing samples further apart than this answer kGap [ms].
  core::Duration max_gap = core::from_ms(100);
};

enum class PoseLookupStatus : std::uint8_t {
  kOk,           ///< interpolated between two samples (or exactly one)
  kEmpty,        ///< no sample yet
  kBeforeOldest, ///< t is older than the oldest sample kept (`by` = oldest - t)
  kAfterNewest,  ///< t is newer than the newest sample (`by` = t - newest)
  kGap,          ///< the bracketing samples are more than max_gap apart (`by` = their distance)
};

struct PoseLookup {
  PoseLookupStatus status = PoseLookupStatus::kEmpty;
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};                 ///< kOk only
  Eigen::Quaterniond orientation{Eigen::Quaterniond::Identity()};    ///< kOk only (unit)
  core::Duration by{};  ///< see PoseLookupStatus
  bool ok() const noexcept { return status == PoseLookupStatus::kOk; }
  Eigen::Isometry3d pose() const noexcept {
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.linear() = orientation.toRotationMatrix();
    t.translation() = position;
    return t;
  }
};

enum class PosePushResult : std::uint8_t { kOk, kNotFinite, kNotNewer };

/// Counters of the writer, readable from any thread.
struct PoseHistoryCounters {
  std::uint64_t pushed = 0;
  std::uint64_t not_finite = 0;  ///< NaN/inf position or orientation, zero quaternion
  std::uint64_t not_newer = 0;   ///< stamp <= the newest sample's (time going backwards)
};

class PoseHistory {
 public:
  static constexpr int kMaxReadAttempts = 16;

  /// Allocates `capacity` slots (throws std::invalid_argument when capacity < 2
  /// or max_gap <= 0).
  explicit PoseHistory(const PoseHistoryConfig& config);
  ~PoseHistory();
  PoseHistory(const PoseHistory&) = delete;
  PoseHistory& operator=(const PoseHistory&) = delete;

  const PoseHistoryConfig& config() const noexcept { return config_; }

  /// The single writer. Real-time safe, wait-free. The orientation is
  /// normalised.
  PosePushResult push(core::Time stamp, const Eigen::Vector3d& position,
                      const Eigen::Quaterniond& orientation) noexcept;
  PosePushResult push(core::Time stamp, const Eigen::Isometry3d& pose) noexcept;

  /// Any thread. Real-time safe, lock-free.
  PoseLookup lookup(core::Time t) const noexcept;

  /// Any thread: samples written so far (not all kept).
  std::uint64_t size_written() const noexcept { return head_.load(std::memory_order_acquire); }
  PoseHistoryCounters counters() const noexcept;

 private:
  static constexpr std::size_t kWords = 8;  // stamp, px, py, pz, qw, qx, qy, qz
  struct alignas(64) Slot {
    std::atomic<std::uint64_t> seq{0};
    std::array<std::atomic<std::uint64_t>, kWords> words{};
  };
  struct Sample {
    core::Time stamp{};
    Eigen::Vector3d position{Eigen::Vector3d::Zero()};
    Eigen::Quaterniond orientation{Eigen::Quaterniond::Identity()};
  };
  /// Sample `index` (a write count, not a slot number); false when it is
  /// being written or was overwritten.
  bool read(std::uint64_t index, Sample& out) const noexcept;
  /// One lookup attempt; false when the writer overwrote a slot it read.
  bool try_lookup(core::Time t, PoseLookup& out) const noexcept;

  PoseHistoryConfig config_;
  std::unique_ptr<Slot[]> slots_;
  alignas(64) std::atomic<std::uint64_t> head_{0};  // samples written
  // Writer-owned, atomics so that counters() may read them from any thread.
  std::atomic<std::uint64_t> not_finite_{0};
  std::atomic<std::uint64_t> not_newer_{0};
  core::Time newest_{};  // writer only
};

}  // namespace stage::map
