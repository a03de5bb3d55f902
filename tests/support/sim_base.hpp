// Test helper shared by the integration tests that drive stage_planner's
// controller against a base: the base firmware simulator (stage::sim
// BaseFirmwareNode) on the UDP CAN tunnel and a kinematic body that moves
// with the command the simulated firmware applies. Records every accepted
// PLANNER_VELOCITY_CMD. Never sleeps: step() waits at most 5 ms for the
// planner's next frame on the tunnel's socket.
#pragma once

#include <poll.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "stage/core/time.hpp"
#include "stage/sim/base_firmware_sim.hpp"

namespace stage::test_support {

class SimBase {
 public:
  struct Command {
    core::Time t{};
    double speed_mps = 0.0;  ///< horizontal speed of the command
  };

  /// The base on `tunnel` (default: binds 47801, sends to stage_planner's 47800).
  explicit SimBase(const sim::BaseTunnelOptions& tunnel = {})
      : node_(sim::make_udp_base_firmware_node(sim::BaseFirmwareSimOptions{}, tunnel,
                                               core::MonotonicClock::now())) {}

  /// One pass: frames in, body moved, frames out; then waits at most 5 ms
  /// for the planner's next frame.
  void step() {
    const core::Time now = core::MonotonicClock::now();
    const double dt = have_last_ ? core::to_seconds(now - last_) : 0.0;
    have_last_ = true;
    last_ = now;
    const sim::VelocityCommand a = node_->applied_command(now);
    if (moving_body_ && dt > 0.0 && dt < 0.1) {
      const double c = std::cos(truth_.yaw_rad), s = std::sin(truth_.yaw_rad);
      truth_.position_m.x() += (c * a.vx_mps - s * a.vy_mps) * dt;
      truth_.position_m.y() += (s * a.vx_mps + c * a.vy_mps) * dt;
      truth_.yaw_rad += a.yaw_rate_rps * dt;
      truth_.body_velocity_mps = {a.vx_mps, a.vy_mps, 0.0};
      truth_.yaw_rate_rps = a.yaw_rate_rps;
    }
    (void)node_->step(now, truth_);
    const std::uint64_t accepted = node_->sim().counters().commands_accepted;
    if (accepted != seen_commands_) {
      seen_commands_ = accepted;
      commands.push_back({now, commanded_speed()});
    }
    pollfd p{node_->transport().poll_fd(), POLLIN, 0};
    (void)::poll(&p, 1, 5);
  }

  /// Steps until `done()` holds, `alive()` turns false or `timeout` passes;
  /// returns done().
  bool run_until(const std::function<bool()>& done, const std::function<bool()>& alive,
                 core::Duration timeout) {
    const core::Time deadline = core::MonotonicClock::now() + timeout;
    while (!done()) {
      if (!alive() || core::MonotonicClock::now() >= deadline) return done();
      step();
    }
    return true;
  }

  /// The body stays where it is (the robot held in place, only the link runs).
  void hold_body() { moving_body_ = false; }

  double commanded_speed() const {
    const fw::VelocityCommand& c = node_->sim().last_command();
    return std::hypot(c.vx_mps, c.vy_mps);
  }
  double applied_speed() const {
    const sim::VelocityCommand a = node_->applied_command(core::MonotonicClock::now());
    return std::hypot(a.vx_mps, a.vy_mps);
  }
  sim::BaseFirmwareSim& firmware() { return node_->sim(); }
  sim::BaseFirmwareNode& node() { return *node_; }
  const sim::RobotState& truth() const { return truth_; }

  std::vector<Command> commands;  ///< every accepted PLANNER_VELOCITY_CMD, in order

 private:
  std::unique_ptr<sim::BaseFirmwareNode> node_;
  sim::RobotState truth_{};
  bool moving_body_ = true;
  bool have_last_ = false;
  core::Time last_{};
  std::uint64_t seen_commands_ = 0;
};

/// Checks of an orderly stop on the commands from index `first` on: a ramp
/// (at least `min_ramp` commands between `v0` and rest, never faster than the
/// one before, no step larger than `max_drop`) that ends in a zero command.
struct StopRamp {
  std::size_t ramp_commands = 0;
  double max_drop_mps = 0.0;
  bool monotonic = true;
  bool ends_at_zero = false;
};

inline StopRamp stop_ramp(const std::vector<SimBase::Command>& commands, std::size_t first, double v0) {
  StopRamp r;
  double prev = v0;
  for (std::size_t i = first; i < commands.size(); ++i) {
    const double v = commands[i].speed_mps;
    if (v > 0.05 && v < v0 - 0.05) ++r.ramp_commands;
    r.max_drop_mps = std::max(r.max_drop_mps, prev - v);
    if (v > prev + 1e-9) r.monotonic = false;
    prev = v;
  }
  r.ends_at_zero = first < commands.size() && commands.back().speed_mps == 0.0;
  return r;
}

}  // namespace stage::test_support
