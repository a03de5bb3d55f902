// Planner -> base send schedule (docs/firmware_protocol.md section 2): a
// velocity command every command_period, a planner heartbeat every
// planner_heartbeat_period, and a requested mode change repeated 5 times at
// 10 Hz. For the controller thread, which calls tick() once per cycle with
// the time passed in and sends the frames it returns.
//
// Each frame kind keeps a deadline grid (period apart): a frame is due once
// `now` is within half a period of its deadline, so a controller ticking at
// the command rate with jitter (< period / 2) sends every tick, a faster
// controller is limited to the nominal rate, and after a stall the grid
// restarts at `now` instead of sending a burst. Construction may throw
// std::invalid_argument; every other method is real-time safe (noexcept, no
// allocation). One instance belongs to one thread.
#pragma once

#include <cstddef>
#include <span>

#include "stage/core/time.hpp"
#include "stage/fw/command_encoder.hpp"
#include "stage/fw/firmware_config.hpp"
#include "stage/fw/messages.hpp"

namespace stage::fw {

class PlannerTx {
 public:
  static constexpr int kModeRepeats = 5;
  static constexpr core::Duration kModeRepeatPeriod = core::from_ms(100);
  /// Most frames one tick returns (velocity, heartbeat, mode).
  static constexpr std::size_t kMaxFramesPerTick = 3;

  explicit PlannerTx(const FirmwareConfig& config);

  /// Queues a mode change; replaces a request still being repeated.
  void request_mode(ModeRequest mode) noexcept;

  /// Writes the frames due at `now` into `out` (in priority order) and
  /// returns how many. `cmd` is what the controller wants now; `hb` the
  /// planner's health.
  std::size_t tick(core::Time now, const VelocityCommand& cmd, const PlannerHeartbeat& hb,
                   std::span<CanFrame, kMaxFramesPerTick> out) noexcept;

  /// The last frames before the controller exits (docs/firmware_protocol.md
  /// section 2, "Orderly stop"): a zero velocity command and the heartbeat
  /// `hb` (its stop_request set by the caller), both now, whatever the
  /// schedule. Returns how many (2).
  std::size_t final_frames(core::Time now, const PlannerHeartbeat& hb,
                           std::span<CanFrame, kMaxFramesPerTick> out) noexcept;

  const EncoderCounters& counters() const noexcept { return encoder_.counters(); }

 private:
  struct Slot {
    bool started = false;
    core::Time deadline{};
    /// True (and advances the deadline) when a frame is due at `now`.
    bool take(core::Time now, core::Duration period) noexcept {
      if (!started) {
        started = true;
        deadline = now + period;
        return true;
      }
      if (now < deadline - period / 2) return false;
      deadline = now >= deadline + period ? now + period : deadline + period;
      return true;
    }
  };

  core::Duration command_period_;
  core::Duration heartbeat_period_;
  CommandEncoder encoder_;
  Slot command_{};
  Slot heartbeat_{};
  Slot mode_{};
  ModeRequest mode_request_ = ModeRequest::kNone;
  int mode_repeats_left_ = 0;
};

}  // namespace stage::fw
