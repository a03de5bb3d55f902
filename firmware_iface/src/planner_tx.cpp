// Planner -> base send schedule (docs/firmware_protocol.md section 2).
#include "stage/fw/planner_tx.hpp"

#include <stdexcept>

namespace stage::fw {

PlannerTx::PlannerTx(const FirmwareConfig& config)
    : command_period_(config.command_period), heartbeat_period_(config.planner_heartbeat_period) {
  if (command_period_ <= core::Duration::zero() || heartbeat_period_ <= core::Duration::zero()) {
    throw std::invalid_argument("PlannerTx: command and heartbeat periods must be > 0");
  }
}

void PlannerTx::request_mode(ModeRequest mode) noexcept {
  mode_request_ = mode;
  mode_repeats_left_ = kModeRepeats;
  mode_ = Slot{};  // send at the next tick
}

std::size_t PlannerTx::tick(core::Time now, const VelocityCommand& cmd, const PlannerHeartbeat& hb,
                            std::span<CanFrame, kMaxFramesPerTick> out) noexcept {
  std::size_t n = 0;
  // ID order = bus priority order: velocity 0x080, mode 0x090, heartbeat 0x0A0.
  if (command_.take(now, command_period_)) out[n++] = encoder_.velocity(cmd, now);
  if (mode_repeats_left_ > 0 && mode_.take(now, kModeRepeatPeriod)) {
    out[n++] = encoder_.mode(mode_request_, now);
    --mode_repeats_left_;
  }
  if (heartbeat_.take(now, heartbeat_period_)) out[n++] = encoder_.heartbeat(hb, now);
  return n;
}

std::size_t PlannerTx::final_frames(core::Time now, const PlannerHeartbeat& hb,
                                    std::span<CanFrame, kMaxFramesPerTick> out) noexcept {
  out[0] = encoder_.velocity(VelocityCommand{}, now);
  out[1] = encoder_.heartbeat(hb, now);
  return 2;
}

}  // namespace stage::fw
