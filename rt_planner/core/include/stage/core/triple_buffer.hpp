// Keep-latest hand-over of a large value between one writer thread and one
// reader thread (DESIGN.md section 3, "lock-free queues"): three
// preconstructed T, one owned by the writer (being filled), one by the
// reader (being read), one in the middle (the newest published). publish()
// swaps the writer's buffer into the middle; take() swaps the middle into
// the reader's side when it holds something newer. Neither side ever waits
// or copies more than the writer's own fill: for values too large for
// core::LatestValue's word-by-word seqlock, e.g. the traversability grid
// (docs/traversability.md "In stage_planner").
//
// Real-time safe after construction: write_buffer(), publish(), take() and
// read_buffer() are wait-free (one atomic exchange), allocate nothing.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <utility>

namespace stage::core {

template <class T>
class TripleBuffer {
 public:
  /// Constructs the three buffers, each from `args` (copied).
  template <class... Args>
  explicit TripleBuffer(const Args&... args) : buffers_{T(args...), T(args...), T(args...)} {}
  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;

  /// Writer: the buffer to fill (not seen by the reader until publish()).
  T& write_buffer() noexcept { return buffers_[back_]; }
  /// Writer: makes the filled buffer the newest; the writer gets another one.
  void publish() noexcept {
    const std::uint8_t old = middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh),
                                              std::memory_order_acq_rel);
    back_ = old & kIndexMask;
    published_.fetch_add(1, std::memory_order_relaxed);
  }

  /// Reader: takes the newest published buffer if there is one newer than
  /// the one it holds. Returns true when read_buffer() changed.
  bool take() noexcept {
    if ((middle_.load(std::memory_order_acquire) & kFresh) == 0) return false;
    const std::uint8_t old = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = old & kIndexMask;
    has_value_ = true;
    return true;
  }
  /// Reader: the buffer taken last (valid until the next take()).
  const T& read_buffer() const noexcept { return buffers_[front_]; }
  /// Reader: whether take() has ever returned a buffer.
  bool has_value() const noexcept { return has_value_; }

  /// Any thread: buffers published so far.
  std::uint64_t published() const noexcept { return published_.load(std::memory_order_relaxed); }

 private:
  static constexpr std::uint8_t kIndexMask = 0x3;
  static constexpr std::uint8_t kFresh = 0x4;
  std::array<T, 3> buffers_;
  std::uint8_t back_ = 0;                 // writer's
  std::atomic<std::uint8_t> middle_{1};   // shared: index | kFresh
  std::uint8_t front_ = 2;                // reader's
  bool has_value_ = false;
  std::atomic<std::uint64_t> published_{0};
};

}  // namespace stage::core
