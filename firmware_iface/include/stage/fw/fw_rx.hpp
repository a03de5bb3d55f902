// The fw_rx thread's loop body (DESIGN.md section 3, docs/firmware_protocol.md
// section 5): receive a batch from the transport, feed BaseLink, report the
// bus state, apply the timeouts, publish. run_once() is what a test thread or
// the app's fw_rx thread calls in a loop.
//
// Construction allocates the receive buffer (not real-time safe); run_once()
// and run() are real-time safe: noexcept, no allocation, the only blocking is
// poll(2) inside the transport, bounded by the timeout. The clock is a plain
// function so lockstep runs can pass a simulated one. Two latency histograms
// (readable from any thread, e.g. telemetry): the age of each accepted frame
// when processed (receive timestamp to processing), and the processing time
// of each run_once after its wait.
#pragma once

#include <atomic>
#include <cstddef>
#include <vector>

#include "stage/core/latency_histogram.hpp"
#include "stage/core/time.hpp"
#include "stage/fw/base_link.hpp"
#include "stage/fw/can_transport.hpp"

namespace stage::fw {

class FwRx {
 public:
  using ClockFn = core::Time (*)() noexcept;
  /// Called on fw_rx's thread after each accepted frame, with the link that
  /// took it (e.g. to record every complete state: BaseLink::counters()
  /// .states_published moved). Must be real-time safe.
  using FrameHook = void (*)(void* context, const BaseLink& link) noexcept;

  struct RunResult {
    std::size_t frames = 0;    ///< frames received
    std::size_t accepted = 0;  ///< frames BaseLink accepted
    RxStatus status = RxStatus::kTimeout;
    LinkStatus link{};         ///< status after update(now)
  };

  /// `transport` and `link` must outlive the FwRx. batch_frames >= 1.
  FwRx(CanTransport& transport, BaseLink& link, std::size_t batch_frames = 32,
       ClockFn clock = &core::MonotonicClock::now);

  /// Before the thread runs: `hook(context, link)` after each accepted frame
  /// (null: none).
  void set_frame_hook(FrameHook hook, void* context) noexcept {
    hook_ = hook;
    hook_context_ = context;
  }

  /// Waits up to `timeout` for frames, processes them, then runs
  /// BaseLink::update(clock()). Real-time safe.
  RunResult run_once(core::Duration timeout) noexcept;

  /// Loops run_once(poll_timeout) until `stop` is set (checked after each
  /// call). Real-time safe; the thread layer wraps it.
  void run(const std::atomic<bool>& stop, core::Duration poll_timeout) noexcept;

  /// Any thread: receive timestamp -> processing, per accepted frame.
  const core::LatencyHistogram& frame_age() const noexcept { return frame_age_; }
  /// Any thread: run_once's work after the wait (decode, supervise, publish).
  const core::LatencyHistogram& processing_time() const noexcept { return processing_time_; }

 private:
  CanTransport& transport_;
  BaseLink& link_;
  ClockFn clock_;
  FrameHook hook_ = nullptr;
  void* hook_context_ = nullptr;
  std::vector<CanFrame> buffer_;
  core::LatencyHistogram frame_age_;
  core::LatencyHistogram processing_time_;
};

}  // namespace stage::fw
