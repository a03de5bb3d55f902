// Datagrams of the depth wire format (wire_format.hpp, docs/depth.md) ->
// complete depth frames, in a fixed set of frame buffers allocated at
// construction. One frame is assembled at a time (the sender sends frames one
// after the other); a chunk of a newer seq ends the frame in progress (counted
// incomplete). A frame is complete when every one of its rows arrived exactly
// once. Complete frames wait (oldest first) until the owner acquires them;
// when every buffer is busy the oldest waiting frame is overwritten (keep
// latest, counted).
//
// Seq order uses serial-number arithmetic (32-bit wrap). A chunk up to
// kRestartWindow seqs older than the current one is out of order (dropped);
// one further back means the sender restarted and starts a new frame.
//
// Thread contract: one owner thread calls add/acquire/release/flush.
// stats() may be read from any thread (relaxed counters).
// Construction allocates and may throw; everything else is real-time safe
// (noexcept, no allocation) and never reads outside the datagram.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "stage/core/counter.hpp"
#include "stage/depth/frame.hpp"
#include "stage/depth/wire_format.hpp"

namespace stage::depth {

struct AssemblerOptions {
  /// Largest image accepted [pixels]; larger frames are dropped (kTooLarge).
  std::uint32_t max_width = 1280;
  std::uint32_t max_height = 720;
  /// Frame buffers (one in assembly, the others complete or held), >= 2.
  std::uint32_t frame_buffers = 3;
};

enum class ChunkResult : std::uint8_t {
  kAccepted,       ///< part of the frame in progress
  kFrameComplete,  ///< this chunk completed a frame (acquire() returns it)
  kTooShort,       ///< shorter than the header or than its rows
  kBadMagic,
  kBadVersion,
  kBadGeometry,    ///< fields out of range or inconsistent with the length
  kTooLarge,       ///< valid, but larger than max_width x max_height
  kInconsistent,   ///< disagrees with earlier chunks of the same seq, or rows overlap
  kOutOfOrder,     ///< older seq than the frame in progress / last completed
  kDuplicate,      ///< chunk index already received (or of a completed frame)
  kNoBuffer,       ///< every buffer is held by the owner
};

const char* to_string(ChunkResult r) noexcept;

/// Snapshot of the assembler's counters.
struct AssemblerStats {
  std::uint64_t datagrams = 0;           ///< add() calls
  std::uint64_t chunks_accepted = 0;     ///< kAccepted + kFrameComplete
  std::uint64_t frames_completed = 0;
  std::uint64_t too_short = 0;
  std::uint64_t bad_magic = 0;
  std::uint64_t bad_version = 0;
  std::uint64_t bad_geometry = 0;
  std::uint64_t too_large = 0;
  std::uint64_t inconsistent = 0;
  std::uint64_t out_of_order = 0;
  std::uint64_t duplicate = 0;
  std::uint64_t no_buffer = 0;
  std::uint64_t frames_incomplete = 0;   ///< in progress when a newer seq started (or flushed)
  std::uint64_t frames_overwritten = 0;  ///< complete but never acquired, replaced by a newer one
  std::uint64_t frames_skipped = 0;      ///< dropped by acquire_latest() for a newer one
  /// Seqs never seen at all: the gap when a frame starts more than one seq
  /// after the previous one (every datagram of those frames was lost).
  std::uint64_t frames_missing = 0;
  /// Datagrams dropped for any reason.
  std::uint64_t dropped_chunks() const noexcept {
    return too_short + bad_magic + bad_version + bad_geometry + too_large + inconsistent +
           out_of_order + duplicate + no_buffer;
  }
};

class DepthFrameAssembler {
 public:
  /// Seqs further back than this mean the sender restarted.
  static constexpr std::uint32_t kRestartWindow = 1024;

  /// Allocates frame_buffers frames of max_width * max_height pixels. Throws
  /// std::invalid_argument for sizes outside [1, wire::kMaxSide] or fewer
  /// than 2 buffers.
  explicit DepthFrameAssembler(const AssemblerOptions& options = {});

  /// One datagram (any bytes). Real-time safe.
  ChunkResult add(std::span<const std::uint8_t> datagram) noexcept;

  /// The oldest complete frame not yet acquired, or nullptr. The frame stays
  /// valid (never overwritten) until release(). Real-time safe.
  const DepthFrame* acquire() noexcept;
  /// The newest complete frame, or nullptr; older frames still waiting are
  /// dropped (counted frames_skipped). For a consumer that wants only the
  /// latest view. Same validity as acquire(). Real-time safe.
  const DepthFrame* acquire_latest() noexcept;
  /// Gives a frame from acquire() back. Unknown pointers are ignored.
  void release(const DepthFrame* frame) noexcept;
  /// Abandons the frame in progress (counted incomplete). Real-time safe.
  void flush() noexcept;

  /// Complete frames waiting for acquire().
  std::size_t ready_count() const noexcept;
  /// Whether a frame is being assembled, and its seq.
  bool assembling() const noexcept { return active_ >= 0; }
  std::uint32_t assembling_seq() const noexcept { return active_header_.seq; }

  /// Any thread.
  AssemblerStats stats() const noexcept;
  const AssemblerOptions& options() const noexcept { return options_; }

 private:
  enum class SlotState : std::uint8_t { kFree, kAssembling, kReady, kHeld };
  struct Slot {
    DepthFrame frame;
    SlotState state = SlotState::kFree;
    std::uint64_t ready_order = 0;
  };
  struct Counters {
    core::RelaxedCounter datagrams, chunks_accepted, frames_completed, too_short, bad_magic,
        bad_version, bad_geometry, too_large, inconsistent, out_of_order, duplicate, no_buffer,
        frames_incomplete, frames_overwritten, frames_skipped, frames_missing;
  };

  ChunkResult start_frame(const wire::ChunkHeader& h) noexcept;
  bool same_frame(const wire::ChunkHeader& h) const noexcept;
  void drop_active() noexcept;

  AssemblerOptions options_;
  std::vector<Slot> slots_;
  std::vector<std::uint8_t> rows_seen_;    ///< per row of the frame in progress
  std::vector<std::uint8_t> chunks_seen_;  ///< per chunk index of the frame in progress
  int active_ = -1;                        ///< slot in assembly, -1 none
  wire::ChunkHeader active_header_{};
  std::uint32_t rows_received_ = 0;
  bool has_last_completed_ = false;
  std::uint32_t last_completed_seq_ = 0;
  std::uint64_t next_ready_order_ = 0;
  Counters counters_;
};

}  // namespace stage::depth
