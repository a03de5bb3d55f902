// Firmware link <-> planner cores (link_io.hpp).
#include "stage/app/link_io.hpp"

namespace stage::app {

Eigen::Isometry3d base_pose(const fw::RobotState& s) noexcept {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(s.x_m, s.y_m, s.z_m);
  // Z-Y-X (yaw, pitch, roll) as in messages.hpp: a body vector is rolled
  // about x, pitched about y, then turned about z.
  t.linear() = (Eigen::AngleAxisd(s.yaw_rad, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(s.pitch_rad, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(s.roll_rad, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return t;
}

std::size_t to_map_points(const velodyne::Scan& scan, std::span<map::PointXYZT> out) noexcept {
  std::size_t n = 0;
  for (const velodyne::Point& p : scan.points()) {
    if (n == out.size()) break;
    out[n++] = {p.x_m, p.y_m, p.z_m, p.time_offset_ns};
  }
  return n;
}

void PoseFeed::observe(const fw::BaseLink& link) noexcept {
  const std::uint64_t published = link.counters().states_published;
  if (published == seen_) return;
  seen_ = published;
  const fw::RobotState& s = link.latest_state();
  if (!s.pose_valid) {
    pose_invalid_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  (void)history_.push(s.stamp, base_pose(s));
}

SweepOutcome integrate_sweep(map::WorldModel& world, const map::ScanView& scan,
                             const map::PoseHistory& history, const Eigen::Isometry3d& T_base_sensor,
                             core::Time now, core::Duration max_wait, bool may_wait) noexcept {
  const map::PoseLookupStatus end = history.lookup(scan.end).status;
  if (end == map::PoseLookupStatus::kAfterNewest || end == map::PoseLookupStatus::kEmpty) {
    return may_wait && now - scan.end <= max_wait ? SweepOutcome::kWait : SweepOutcome::kNoPose;
  }
  const map::IntegrateStatus st = world.integrate(scan, history, T_base_sensor);
  if (st.ok) return SweepOutcome::kIntegrated;
  return st.no_pose ? SweepOutcome::kNoPose : SweepOutcome::kRefused;
}

control::LoopInputs LinkInputs::read(bool state_new, const fw::RobotState& s,
                                     const fw::LinkStatus& status,
                                     const control::PathSegment* segment,
                                     ProcessSignals process) noexcept {
  if (state_new && s.valid && s.pose_valid) {
    // Planar on purpose: the NMPC uses the heading; roll and pitch only
    // place sensor data (base_pose).
    state_ = {s.stamp, s.x_m, s.y_m, s.z_m, s.yaw_rad};
    have_state_ = true;
  }
  control::LoopInputs in;
  in.has_state = have_state_;
  in.state = state_;
  in.base.link_ok = status.ok();
  in.base.heartbeat_stamp = status.last_heartbeat;
  in.base.estop = status.estop_active || status.estop_latched;
  in.base.estop_reset = !status.estop_latched && !status.estop_active;
  in.base.planner_fault = process.planner_fault;
  in.shutdown = process.shutdown;
  in.segment = segment;
  return in;
}

namespace {

std::uint16_t uptime_s(core::Time now, core::Time start) noexcept {
  const auto up_s = (now - start).count() / 1'000'000'000;
  return static_cast<std::uint16_t>(up_s > 65535 ? 65535 : (up_s < 0 ? 0 : up_s));
}

}  // namespace

fw::PlannerHeartbeat tick_heartbeat(core::Time now, core::Time start, const control::TickOutput& out,
                                    bool planner_fault) noexcept {
  fw::PlannerHeartbeat hb{};
  hb.state = out.mode == control::SupervisorMode::kEstop || planner_fault ? fw::PlannerState::kDegraded
                                                                          : fw::PlannerState::kRunning;
  hb.uptime_s = uptime_s(now, start);
  return hb;
}

std::size_t tick_frames(fw::PlannerTx& tx, core::Time now, core::Time start,
                        const control::TickOutput& out,
                        std::span<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> frames,
                        bool planner_fault) noexcept {
  const fw::VelocityCommand cmd{out.command.vx_mps, out.command.vy_mps, out.command.vz_mps,
                                out.command.yaw_rate_radps};
  return tx.tick(now, cmd, tick_heartbeat(now, start, out, planner_fault), frames);
}

std::size_t final_frames(fw::PlannerTx& tx, core::Time now, core::Time start, bool planner_fault,
                         std::span<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> frames) noexcept {
  fw::PlannerHeartbeat hb{};
  hb.state = planner_fault ? fw::PlannerState::kFault : fw::PlannerState::kRunning;
  hb.stop_request = true;
  hb.uptime_s = uptime_s(now, start);
  return tx.final_frames(now, hb, frames);
}

}  // namespace stage::app
