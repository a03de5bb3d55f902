// The keep-latest hand-over of the depth sources that fill their own frames
// (folder, realsense; stage/depth/source.hpp "Contract", docs/depth.md
// "Sources"). Three preallocated frames: at most one held by the consumer,
// at most one complete and waiting, one being filled. Publishing a frame
// drops the one still waiting (counted superseded). Private to stage_depth.
//
// One thread fills and consumes; counters() may be read from any thread.
// Construction allocates; everything else is noexcept and allocates nothing.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "stage/core/counter.hpp"
#include "stage/depth/frame.hpp"
#include "stage/depth/source.hpp"

namespace stage::depth::detail {

class KeepLatestPool {
 public:
  explicit KeepLatestPool(std::size_t max_pixels) {
    for (Slot& s : slots_) s.frame = DepthFrame(max_pixels);
  }
  KeepLatestPool(const KeepLatestPool&) = delete;
  KeepLatestPool& operator=(const KeepLatestPool&) = delete;

  std::size_t max_pixels() const noexcept { return slots_[0].frame.pixels.size(); }

  /// A frame to fill (neither held nor waiting), or nullptr when the consumer
  /// holds more than one frame (a broken contract: the caller counts it lost).
  DepthFrame* begin_fill() noexcept {
    for (Slot& s : slots_) {
      if (s.state == State::kFree) return &s.frame;
    }
    return nullptr;
  }
  /// The frame from begin_fill() is complete: it becomes the waiting one and
  /// the one waiting before is dropped (superseded).
  void publish(DepthFrame* frame) noexcept {
    for (Slot& s : slots_) {
      if (s.state == State::kReady) {
        s.state = State::kFree;
        superseded_.add();
      }
    }
    if (Slot* s = find(frame)) s->state = State::kReady;
    frames_.add();
  }
  /// Frames the source skipped because newer ones were already due: produced
  /// and never taken.
  void skip(std::uint64_t n) noexcept {
    frames_.add(n);
    superseded_.add(n);
  }

  const DepthFrame* acquire_latest() noexcept {
    for (Slot& s : slots_) {
      if (s.state == State::kReady) {
        s.state = State::kHeld;
        taken_.add();
        return &s.frame;
      }
    }
    return nullptr;
  }
  void release(const DepthFrame* frame) noexcept {
    Slot* s = find(frame);
    if (s != nullptr && s->state == State::kHeld) s->state = State::kFree;
  }
  bool ready() const noexcept {
    for (const Slot& s : slots_) {
      if (s.state == State::kReady) return true;
    }
    return false;
  }

  void count_lost() noexcept { lost_.add(); }
  void count_error() noexcept { errors_.add(); }

  DepthSourceCounters counters() const noexcept {
    DepthSourceCounters c;
    c.frames = frames_.get();
    c.taken = taken_.get();
    c.superseded = superseded_.get();
    c.lost = lost_.get();
    c.errors = errors_.get();
    return c;
  }

 private:
  enum class State : std::uint8_t { kFree, kReady, kHeld };
  struct Slot {
    DepthFrame frame;
    State state = State::kFree;
  };
  Slot* find(const DepthFrame* frame) noexcept {
    for (Slot& s : slots_) {
      if (&s.frame == frame) return &s;
    }
    return nullptr;
  }

  std::array<Slot, 3> slots_;
  core::RelaxedCounter frames_, taken_, superseded_, lost_, errors_;
};

}  // namespace stage::depth::detail
