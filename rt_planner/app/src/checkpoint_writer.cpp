// The map checkpoint writer: see stage/app/checkpoint_writer.hpp.
#include "stage/app/checkpoint_writer.hpp"

#include <utility>

#include "stage/map/world_model.hpp"

namespace stage::app {

CheckpointWriter::CheckpointWriter(std::string path)
    : path_(std::move(path)), thread_([this](std::stop_token stop) { run(stop); }) {}

CheckpointWriter::~CheckpointWriter() {
  drain();
  thread_.request_stop();
  wake_.notify_all();
}

bool CheckpointWriter::submit(std::string& bytes) noexcept {
  std::unique_lock lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || pending_ || writing_) {
    busy_skips_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  slot_.swap(bytes);
  pending_ = true;
  lock.unlock();
  wake_.notify_one();
  return true;
}

bool CheckpointWriter::idle() const noexcept {
  std::unique_lock lock(mutex_, std::try_to_lock);
  return lock.owns_lock() && !pending_ && !writing_;
}

void CheckpointWriter::drain() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [this] { return !pending_ && !writing_; });
}

CheckpointWriter::Stats CheckpointWriter::stats() const noexcept {
  return {written_.load(std::memory_order_relaxed), failures_.load(std::memory_order_relaxed),
          busy_skips_.load(std::memory_order_relaxed)};
}

std::string CheckpointWriter::take_failure() {
  std::lock_guard lock(mutex_);
  return std::exchange(failure_, std::string());
}

void CheckpointWriter::run(std::stop_token stop) {
  std::string bytes;
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      if (!wake_.wait(lock, stop, [this] { return pending_; })) return;  // stop, nothing pending
      bytes.swap(slot_);
      pending_ = false;
      writing_ = true;
    }
    const map::CheckpointResult r = map::WorldModel::write_checkpoint_file(path_, bytes);
    (r.ok ? written_ : failures_).fetch_add(1, std::memory_order_relaxed);
    {
      std::lock_guard lock(mutex_);
      if (!r.ok) failure_ = r.message;
      writing_ = false;
    }
    idle_.notify_all();
  }
}

}  // namespace stage::app
