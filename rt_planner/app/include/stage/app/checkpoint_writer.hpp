// The map checkpoint writer (docs/architecture.md "Threads",
// docs/world_model.md "Checkpoints"): a thread of normal priority that
// writes the checkpoint bytes the planner thread serialised
// (WorldModel::serialize_checkpoint) to disk, so that the file write and its
// fsyncs, whose time the disk decides, never hold up the planner thread and
// with it scan intake.
//
// One slot: submit() hands the bytes over with a try_lock and returns at once;
// while the previous checkpoint is still being written the new one is
// skipped (counted) and the planner keeps its bytes. The lock is held only to
// swap strings, never during I/O. drain() waits for the pending write (used
// at stop, before the final checkpoint is written in the caller's thread).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

namespace stage::app {

class CheckpointWriter {
 public:
  struct Stats {
    std::uint64_t written = 0;      ///< files written and renamed into place
    std::uint64_t failures = 0;     ///< writes that failed (the previous file stays)
    std::uint64_t busy_skips = 0;   ///< submits refused: the previous write was still running
  };

  /// Starts the writer thread (allocates). `path`: the checkpoint file.
  explicit CheckpointWriter(std::string path);
  /// Writes what is pending, then joins.
  ~CheckpointWriter();
  CheckpointWriter(const CheckpointWriter&) = delete;
  CheckpointWriter& operator=(const CheckpointWriter&) = delete;

  /// Swaps `bytes` into the slot (on success `bytes` holds the previous
  /// buffer, for reuse) and wakes the writer. False, `bytes` untouched, when
  /// a write is pending or running. Never blocks.
  bool submit(std::string& bytes) noexcept;
  /// True when a submit now would be taken (nothing pending or running).
  /// Never blocks (false when the lock is contended).
  bool idle() const noexcept;
  /// Blocks until no write is pending or running.
  void drain();
  Stats stats() const noexcept;
  /// The message of the last failure not yet taken (empty: none).
  std::string take_failure();
  const std::string& path() const noexcept { return path_; }

 private:
  void run(std::stop_token stop);

  std::string path_;
  mutable std::mutex mutex_;
  std::condition_variable_any wake_;
  std::condition_variable idle_;
  std::string slot_;           ///< the bytes to write (guarded by mutex_)
  bool pending_ = false;       ///< slot_ holds bytes not yet written (guarded)
  bool writing_ = false;       ///< the writer is writing (guarded)
  std::string failure_;        ///< last failure message (guarded)
  std::atomic<std::uint64_t> written_{0}, failures_{0}, busy_skips_{0};
  std::jthread thread_;        ///< last: started after the members above exist
};

}  // namespace stage::app
