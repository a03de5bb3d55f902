// The fw_rx loop body (docs/firmware_protocol.md section 5).
#include "stage/fw/fw_rx.hpp"

#include <stdexcept>

namespace stage::fw {

FwRx::FwRx(CanTransport& transport, BaseLink& link, std::size_t batch_frames, ClockFn clock)
    : transport_(transport), link_(link), clock_(clock) {
  if (batch_frames == 0) throw std::invalid_argument("FwRx: batch_frames must be >= 1");
  if (clock_ == nullptr) throw std::invalid_argument("FwRx: clock must not be null");
  buffer_.resize(batch_frames);
}

FwRx::RunResult FwRx::run_once(core::Duration timeout) noexcept {
  RunResult r{};
  const RxResult rx = transport_.receive(buffer_, timeout);
  const core::Time now = clock_();
  r.status = rx.status;
  r.frames = rx.count;
  for (std::size_t i = 0; i < rx.count; ++i) {
    if (link_.on_frame(buffer_[i]) == FrameVerdict::kAccepted) {
      ++r.accepted;
      frame_age_.record(now - buffer_[i].timestamp);
      if (hook_ != nullptr) hook_(hook_context_, link_);
    }
  }
  link_.on_bus_state(transport_.bus_state());
  r.link = link_.update(now);
  processing_time_.record(clock_() - now);
  return r;
}

void FwRx::run(const std::atomic<bool>& stop, core::Duration poll_timeout) noexcept {
  while (!stop.load(std::memory_order_acquire)) (void)run_once(poll_timeout);
}

}  // namespace stage::fw
