// Base firmware simulator: the base side of docs/firmware_protocol.md
// (sections 2-5) over any CAN transport. See stage/sim/base_firmware_sim.hpp.
#include "stage/sim/base_firmware_sim.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>

#include "stage/fw/codec.hpp"

namespace stage::sim {
namespace {

double wrap_pi(double a) noexcept {
  if (!std::isfinite(a)) return a;
  a = std::remainder(a, 2.0 * std::numbers::pi);
  return a;
}

bool is_planner_to_base(fw::MessageKind k) noexcept {
  return k == fw::MessageKind::kPlannerVelocityCmd || k == fw::MessageKind::kPlannerModeRequest ||
         k == fw::MessageKind::kPlannerHeartbeat;
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("base firmware sim: " + what);
}

bool positive(core::Duration d) noexcept { return d > core::Duration::zero(); }

fw::BaseMode initial_mode(fw::BaseKind kind, BaseInitialMode mode) noexcept {
  const bool legged = kind == fw::BaseKind::kLegged;
  if (mode == BaseInitialMode::kAutonomous) return legged ? fw::BaseMode::kStanding : fw::BaseMode::kFlying;
  return legged ? fw::BaseMode::kSitting : fw::BaseMode::kDisarmed;
}

}  // namespace

void read_config(core::config::Node& node, BaseFirmwareSimOptions& out) {
  node.get_enum("base_kind", out.kind,
                {{"legged", fw::BaseKind::kLegged}, {"aerial", fw::BaseKind::kAerial}});
  node.get_enum("initial_mode", out.initial_mode,
                {{"autonomous", BaseInitialMode::kAutonomous}, {"idle", BaseInitialMode::kIdle}});
  node.get_ms("state_period_ms", out.state_period, {1.0, 1000.0});
  node.get_ms("heartbeat_period_ms", out.heartbeat_period, {1.0, 10000.0});
  node.get_ms("estop_period_ms", out.estop_period, {1.0, 10000.0});
  node.get_ms("fault_period_ms", out.fault_period, {1.0, 60000.0});
  node.get_ms("battery_period_ms", out.battery_period, {1.0, 60000.0});
  node.get_ms("command_timeout_ms", out.command_timeout, {1.0, 10000.0});
  node.get_ms("planner_heartbeat_timeout_ms", out.planner_heartbeat_timeout, {1.0, 10000.0});
  node.get_ms("mode_transition_ms", out.mode_transition, {0.0, 60000.0});
  node.get("max_counter_jump", out.max_counter_jump, {1, 7});
  node.get("protocol_version", out.protocol_version, {1, fw::kProtocolVersion});
  auto& limits = node.child("limits");
  limits.get("horizontal_speed_mps", out.max_horizontal_speed_mps, {0.0, 8.19});
  limits.get("vertical_speed_mps", out.max_vertical_speed_mps, {0.0, 8.19});
  limits.get("yaw_rate_radps", out.max_yaw_rate_radps, {0.0, 4.09});

  auto& drift = node.child("drift");
  drift.get("xy_sigma_m_per_sqrt_s", out.drift_xy_sigma_m_per_sqrt_s, {0.0, 10.0});
  drift.get("z_sigma_m_per_sqrt_s", out.drift_z_sigma_m_per_sqrt_s, {0.0, 10.0});
  drift.get("yaw_rate_radps", out.yaw_drift_rate_radps, {-1.0, 1.0});
  auto seed = static_cast<std::int64_t>(out.drift_seed & 0x7FFFFFFFFFFFFFFFULL);
  drift.get("seed", seed, {0, std::nullopt});
  out.drift_seed = static_cast<std::uint64_t>(seed);

  auto& battery = node.child("battery");
  battery.get("full_v", out.battery_full_v, {0.1, 655.0});
  battery.get("empty_v", out.battery_empty_v, {0.0, 655.0});
  battery.get("initial_pct", out.battery_initial_pct, {0.0, 100.0});
  battery.get("drain_pct_per_min", out.battery_drain_pct_per_min, {0.0, 100.0});
  battery.get("current_a", out.battery_current_a, {-327.0, 327.0});
  battery.get("temperature_c", out.battery_temperature_c, {-128.0, 127.0});
  battery.get("low_pct", out.low_battery_pct, {0.0, 100.0});
  if (out.battery_empty_v >= out.battery_full_v) {
    battery.error("empty_v", "must be below full_v");
  }

  node.for_each("estops", [&](core::config::Node& e, std::size_t) {
    ScheduledEStop s;
    e.require("at_s");
    e.get_s("at_s", s.at, {0.0, 1e6});
    e.get_s("duration_s", s.duration, {0.0, 1e6});
    e.get_enum("source", s.source,
               {{"button", EStopSource::kButton}, {"remote", EStopSource::kRemote},
                {"base", EStopSource::kBase}});
    out.estops.push_back(s);
  });
  node.for_each("faults", [&](core::config::Node& f, std::size_t) {
    ScheduledFault s;
    f.require("at_s");
    f.require("code");
    f.get_s("at_s", s.at, {0.0, 1e6});
    f.get_s("duration_s", s.duration, {0.0, 1e6});
    f.get("code", s.code, {1, 65535});
    f.get("subsystem", s.subsystem);
    f.get_enum("severity", s.severity,
               {{"info", fw::FaultSeverity::kInfo}, {"warning", fw::FaultSeverity::kWarning},
                {"error", fw::FaultSeverity::kError}, {"critical", fw::FaultSeverity::kCritical}});
    out.faults.push_back(s);
  });
  node.for_each("outages", [&](core::config::Node& o, std::size_t) {
    ScheduledOutage s;
    o.require("at_s");
    o.require("duration_s");
    o.get_s("at_s", s.at, {0.0, 1e6});
    o.get_s("duration_s", s.duration, {0.001, 1e6});
    o.get_enum("what", s.kind,
               {{"pose_invalid", OutageKind::kPoseInvalid}, {"state", OutageKind::kState},
                {"heartbeat", OutageKind::kHeartbeat}, {"estop", OutageKind::kEStop},
                {"all", OutageKind::kAll}});
    out.outages.push_back(s);
  });
  auto& errors = node.child("link_errors");
  errors.get("drop_probability", out.tx_drop_probability, {0.0, 1.0});
  errors.get("corrupt_probability", out.tx_corrupt_probability, {0.0, 1.0});
  auto link_seed = static_cast<std::int64_t>(out.link_error_seed & 0x7FFFFFFFFFFFFFFFULL);
  errors.get("seed", link_seed, {0, std::nullopt});
  out.link_error_seed = static_cast<std::uint64_t>(link_seed);
}

void read_config(core::config::Node& node, BaseTunnelOptions& out) {
  node.get("bind_host", out.bind_host);
  node.get("bind_port", out.bind_port);
  node.get("peer_host", out.peer_host);
  node.get("peer_port", out.peer_port, {1, 65535});
}

// ---------------------------------------------------------------- Slot
// A deadline grid like PlannerTx's: due within half a period of the
// deadline; after a stall the grid restarts at `now` (no burst).
bool BaseFirmwareSim::Slot::due(core::Time now, core::Duration period) const noexcept {
  return !started || now >= deadline - period / 2;
}

void BaseFirmwareSim::Slot::take(core::Time now, core::Duration period) noexcept {
  if (!started) {
    started = true;
    deadline = now + period;
    return;
  }
  deadline = now >= deadline + period ? now + period : deadline + period;
}

// ---------------------------------------------------------------- BaseFirmwareSim
BaseFirmwareSim::BaseFirmwareSim(const BaseFirmwareSimOptions& options, core::Time start)
    : options_(options), start_(start), rng_(options.drift_seed), link_rng_(options.link_error_seed) {
  const auto& o = options_;
  require(o.kind == fw::BaseKind::kLegged || o.kind == fw::BaseKind::kAerial,
          "base_kind must be legged or aerial");
  require(positive(o.state_period) && positive(o.heartbeat_period) && positive(o.estop_period) &&
              positive(o.fault_period) && positive(o.battery_period),
          "every send period must be > 0");
  require(positive(o.command_timeout) && positive(o.planner_heartbeat_timeout),
          "command and planner heartbeat timeouts must be > 0");
  require(o.mode_transition >= core::Duration::zero(), "mode_transition must be >= 0");
  require(o.max_counter_jump >= 1 && o.max_counter_jump <= 7, "max_counter_jump must be 1..7");
  require(o.protocol_version >= 1 && o.protocol_version <= fw::kProtocolVersion,
          "protocol_version must be 1 or 2");
  require(std::isfinite(o.drift_xy_sigma_m_per_sqrt_s) && o.drift_xy_sigma_m_per_sqrt_s >= 0.0 &&
              std::isfinite(o.drift_z_sigma_m_per_sqrt_s) && o.drift_z_sigma_m_per_sqrt_s >= 0.0 &&
              std::isfinite(o.yaw_drift_rate_radps),
          "drift sigmas must be finite and >= 0, the yaw drift rate finite");
  require(std::isfinite(o.battery_full_v) && std::isfinite(o.battery_empty_v) &&
              o.battery_empty_v >= 0.0 && o.battery_empty_v < o.battery_full_v,
          "battery: 0 <= empty_v < full_v");
  require(o.battery_initial_pct >= 0.0 && o.battery_initial_pct <= 100.0 &&
              o.battery_drain_pct_per_min >= 0.0 && o.low_battery_pct >= 0.0 &&
              o.low_battery_pct <= 100.0 && std::isfinite(o.battery_current_a) &&
              std::isfinite(o.battery_temperature_c),
          "battery: percentages in 0..100, drain >= 0, current and temperature finite");
  require(std::isfinite(o.max_horizontal_speed_mps) && o.max_horizontal_speed_mps >= 0.0 &&
              std::isfinite(o.max_vertical_speed_mps) && o.max_vertical_speed_mps >= 0.0 &&
              std::isfinite(o.max_yaw_rate_radps) && o.max_yaw_rate_radps >= 0.0,
          "command limits must be finite and >= 0 (0 = no limit)");
  for (const auto& e : o.estops) {
    require(e.at >= core::Duration::zero() && e.duration >= core::Duration::zero(),
            "scheduled e-stop times must be >= 0");
  }
  for (const auto& f : o.faults) {
    require(f.at >= core::Duration::zero() && f.duration >= core::Duration::zero(),
            "scheduled fault times must be >= 0");
    require(f.code != 0, "scheduled fault code must not be 0 (0 means no fault)");
    require(f.code != kPlannerHeartbeatLostFault, "fault code 0xF001 is the simulator's own");
  }
  for (const auto& u : o.outages) {
    require(u.at >= core::Duration::zero() && u.duration > core::Duration::zero(),
            "scheduled outages need at >= 0 and duration > 0");
  }
  require(o.tx_drop_probability >= 0.0 && o.tx_drop_probability <= 1.0 &&
              o.tx_corrupt_probability >= 0.0 && o.tx_corrupt_probability <= 1.0,
          "link error probabilities must be in 0..1");
  estop_states_.assign(o.estops.size(), EventState::kPending);
  fault_states_.assign(o.faults.size(), EventState::kPending);
  base_mode_ = initial_mode(o.kind, o.initial_mode);
  mode_ = base_mode_;
  battery_pct_ = o.battery_initial_pct;
  last_sample_ = start;
}

bool BaseFirmwareSim::check_counter(fw::MessageKind kind, std::uint8_t counter,
                                    core::Time now) noexcept {
  CounterTrack& tr = tracks_[static_cast<std::size_t>(kind)];
  // After a silence longer than the planner heartbeat timeout (planner
  // restart) the counter is learned afresh.
  if (!tr.have || now - tr.last_time > options_.planner_heartbeat_timeout) {
    if (tr.have) ++counters_.counter_resyncs;
    tr = {true, counter, now};
    return true;
  }
  const auto delta = static_cast<std::uint8_t>((counter - tr.last) & (fw::kCounterModulo - 1));
  if (delta == 0) {
    ++counters_.repeated_counter;
    return false;
  }
  if (delta > options_.max_counter_jump) {
    ++counters_.stale_counter;
    return false;
  }
  counters_.lost_by_counter += delta - 1U;
  tr.last = counter;
  tr.last_time = now;
  return true;
}

bool BaseFirmwareSim::on_frame(core::Time now, const fw::CanFrame& frame) noexcept {
  ++counters_.frames_in;
  advance(now);
  const fw::Decoded d = fw::decode(frame);
  switch (d.status) {
    case fw::DecodeStatus::kOk: break;
    case fw::DecodeStatus::kNotDataFrame: ++counters_.not_data_frame; return false;
    case fw::DecodeStatus::kUnknownId: ++counters_.unknown_id; return false;
    case fw::DecodeStatus::kBadDlc: ++counters_.bad_dlc; return false;
    case fw::DecodeStatus::kBadCrc: ++counters_.bad_crc; return false;
    case fw::DecodeStatus::kBadValue: ++counters_.bad_value; return false;
  }
  if (!is_planner_to_base(d.kind)) {
    ++counters_.wrong_direction;
    return false;
  }
  if (!check_counter(d.kind, d.counter, now)) return false;
  ++counters_.frames_accepted;
  if (const auto* cmd = std::get_if<fw::VelocityCommand>(&d.message)) {
    command_ = limit(*cmd);
    have_command_ = true;
    last_command_ = now;
    ++counters_.commands_accepted;
  } else if (const auto* hb = std::get_if<fw::PlannerHeartbeat>(&d.message)) {
    have_heartbeat_ = true;
    last_heartbeat_ = now;
    ++counters_.planner_heartbeats;
    const bool stop = hb->stop_request || hb->state == fw::PlannerState::kFault;
    if (stop && !planner_stop_) ++counters_.planner_stop_requests;
    planner_stop_ = stop;
  } else if (const auto* mr = std::get_if<fw::ModeRequestMsg>(&d.message)) {
    on_mode_request(now, mr->mode);
  }
  advance(now);
  return true;
}

void BaseFirmwareSim::on_mode_request(core::Time now, fw::ModeRequest request) noexcept {
  using fw::BaseMode;
  using fw::ModeRequest;
  if (request == ModeRequest::kNone) {
    ++counters_.mode_requests_accepted;
    return;
  }
  // The mode the base is in or heading for.
  const BaseMode current = in_transition_ ? transition_target_ : base_mode_;
  const bool legged = options_.kind == fw::BaseKind::kLegged;
  bool ok = false;
  if (critical_fault()) {
    ok = false;
  } else if (legged) {
    switch (request) {
      case ModeRequest::kStand:
      case ModeRequest::kWalk:
        if (current == BaseMode::kStanding) {
          ok = true;
        } else if (current == BaseMode::kSitting && request == ModeRequest::kStand) {
          in_transition_ = true;
          transition_target_ = BaseMode::kStanding;
          transition_end_ = now + options_.mode_transition;
          ok = true;
        }
        break;
      case ModeRequest::kSit:
        in_transition_ = false;
        set_mode(BaseMode::kSitting);
        ok = true;
        break;
      default: break;
    }
  } else {
    switch (request) {
      case ModeRequest::kArm:
        ok = current == BaseMode::kArmed || current == BaseMode::kDisarmed;
        if (ok && !in_transition_) set_mode(BaseMode::kArmed);
        break;
      case ModeRequest::kDisarm:
        ok = current == BaseMode::kDisarmed || (current == BaseMode::kArmed && !in_transition_);
        if (ok) set_mode(BaseMode::kDisarmed);
        break;
      case ModeRequest::kTakeOff:
        if (current == BaseMode::kFlying) {
          ok = true;
        } else if (current == BaseMode::kArmed && !in_transition_) {
          set_mode(BaseMode::kTakingOff);
          in_transition_ = true;
          transition_target_ = BaseMode::kFlying;
          transition_end_ = now + options_.mode_transition;
          ok = true;
        }
        break;
      case ModeRequest::kLand:
        if (current == BaseMode::kArmed || current == BaseMode::kDisarmed) {
          ok = true;
        } else if (current == BaseMode::kFlying) {
          set_mode(BaseMode::kLanding);
          in_transition_ = true;
          transition_target_ = BaseMode::kArmed;
          transition_end_ = now + options_.mode_transition;
          ok = true;
        }
        break;
      default: break;
    }
  }
  if (ok) {
    ++counters_.mode_requests_accepted;
  } else {
    ++counters_.mode_requests_refused;
  }
}

void BaseFirmwareSim::set_mode(fw::BaseMode mode) noexcept { base_mode_ = mode; }

fw::VelocityCommand BaseFirmwareSim::limit(fw::VelocityCommand c) noexcept {
  bool limited = false;
  const double h = std::hypot(c.vx_mps, c.vy_mps);
  if (options_.max_horizontal_speed_mps > 0.0 && h > options_.max_horizontal_speed_mps) {
    const double k = options_.max_horizontal_speed_mps / h;
    c.vx_mps *= k;
    c.vy_mps *= k;
    limited = true;
  }
  if (options_.max_vertical_speed_mps > 0.0 && std::abs(c.vz_mps) > options_.max_vertical_speed_mps) {
    c.vz_mps = std::copysign(options_.max_vertical_speed_mps, c.vz_mps);
    limited = options_.kind == fw::BaseKind::kAerial || limited;
  }
  if (options_.max_yaw_rate_radps > 0.0 && std::abs(c.yaw_rate_radps) > options_.max_yaw_rate_radps) {
    c.yaw_rate_radps = std::copysign(options_.max_yaw_rate_radps, c.yaw_rate_radps);
    limited = true;
  }
  if (limited) ++counters_.commands_limited;
  return c;
}

bool BaseFirmwareSim::blocking_fault() const noexcept {
  for (std::size_t i = 0; i < fault_count_; ++i) {
    if (faults_[i].severity >= fw::FaultSeverity::kError) return true;
  }
  return false;
}

bool BaseFirmwareSim::critical_fault() const noexcept {
  for (std::size_t i = 0; i < fault_count_; ++i) {
    if (faults_[i].severity == fw::FaultSeverity::kCritical) return true;
  }
  return false;
}

bool BaseFirmwareSim::command_fresh(core::Time now) const noexcept {
  return have_command_ && now - last_command_ <= options_.command_timeout;
}

bool BaseFirmwareSim::heartbeat_fresh(core::Time now) const noexcept {
  return have_heartbeat_ && now - last_heartbeat_ <= options_.planner_heartbeat_timeout;
}

bool BaseFirmwareSim::motion_mode() const noexcept {
  return !in_transition_ && (base_mode_ == fw::BaseMode::kStanding ||
                             base_mode_ == fw::BaseMode::kWalking ||
                             base_mode_ == fw::BaseMode::kFlying);
}

bool BaseFirmwareSim::ready(core::Time now) const noexcept {
  return motion_mode() && !estop_active_ && !blocking_fault() && heartbeat_fresh(now) &&
         !planner_stop_;
}

VelocityCommand BaseFirmwareSim::applied_command(core::Time now) const noexcept {
  if (!ready(now) || !command_fresh(now)) return VelocityCommand{};
  VelocityCommand c{command_.vx_mps, command_.vy_mps, command_.vz_mps, command_.yaw_rate_radps};
  if (options_.kind == fw::BaseKind::kLegged) c.vz_mps = 0.0;
  return c;
}

void BaseFirmwareSim::update_estop() noexcept {
  fw::EStop e{};
  e.source_remote = manual_estop_;
  for (std::size_t i = 0; i < estop_states_.size(); ++i) {
    if (estop_states_[i] != EventState::kActive) continue;
    switch (options_.estops[i].source) {
      case EStopSource::kButton: e.source_button = true; break;
      case EStopSource::kRemote: e.source_remote = true; break;
      case EStopSource::kBase: e.source_base = true; break;
    }
  }
  e.active = e.source_button || e.source_remote || e.source_base;
  if (e.active != estop_.active || e.source_button != estop_.source_button ||
      e.source_remote != estop_.source_remote || e.source_base != estop_.source_base) {
    estop_changed_ = true;
  }
  if (e.active && !estop_active_) ++counters_.estop_activations;
  estop_ = e;
  estop_active_ = e.active;
}

void BaseFirmwareSim::update_mode(core::Time now) noexcept {
  if (in_transition_ && now >= transition_end_) {
    in_transition_ = false;
    set_mode(transition_target_);
  }
  fw::BaseMode reported = base_mode_;
  if (critical_fault()) {
    reported = fw::BaseMode::kFault;
  } else if (options_.kind == fw::BaseKind::kLegged && base_mode_ == fw::BaseMode::kStanding) {
    const VelocityCommand c = applied_command(now);
    if (c.vx_mps != 0.0 || c.vy_mps != 0.0 || c.yaw_rate_rps != 0.0) {
      reported = fw::BaseMode::kWalking;
    }
  }
  if (reported != mode_) {
    ++counters_.mode_changes;
    mode_ = reported;
  }
}

void BaseFirmwareSim::advance(core::Time now) noexcept {
  const core::Duration since = now - start_;
  for (std::size_t i = 0; i < estop_states_.size(); ++i) {
    const ScheduledEStop& s = options_.estops[i];
    if (estop_states_[i] == EventState::kPending && since >= s.at) {
      estop_states_[i] = EventState::kActive;
    }
    if (estop_states_[i] == EventState::kActive && s.duration > core::Duration::zero() &&
        since >= s.at + s.duration) {
      estop_states_[i] = EventState::kDone;
    }
  }
  update_estop();
  for (std::size_t i = 0; i < fault_states_.size(); ++i) {
    const ScheduledFault& f = options_.faults[i];
    if (fault_states_[i] == EventState::kPending && since >= f.at) {
      fault_states_[i] = EventState::kActive;
      (void)inject_fault(now, f.code, f.severity, f.subsystem);
    }
    if (fault_states_[i] == EventState::kActive && f.duration > core::Duration::zero() &&
        since >= f.at + f.duration) {
      fault_states_[i] = EventState::kDone;
      (void)clear_fault(now, f.code);
    }
  }

  // The base's own timeouts.
  const bool hb_fresh = heartbeat_fresh(now);
  if (have_heartbeat_ && !hb_fresh && !heartbeat_lost_) {
    heartbeat_lost_ = true;
    planner_stop_ = false;
    ++counters_.planner_heartbeat_losses;
    (void)inject_fault(now, kPlannerHeartbeatLostFault, fw::FaultSeverity::kError,
                       kPlannerLinkSubsystem);
  } else if (hb_fresh && heartbeat_lost_) {
    heartbeat_lost_ = false;
    (void)clear_fault(now, kPlannerHeartbeatLostFault);
  }
  const bool cmd_fresh = command_fresh(now);
  if (cmd_fresh) {
    command_seen_fresh_ = true;
    command_timed_out_ = false;
  } else if (!command_timed_out_) {
    command_timed_out_ = true;
    if (command_seen_fresh_) ++counters_.command_timeouts;
  }
  update_mode(now);
}

void BaseFirmwareSim::set_estop(core::Time now, bool active) noexcept {
  advance(now);
  manual_estop_ = active;
  if (!active) {
    for (auto& s : estop_states_) {
      if (s == EventState::kActive) s = EventState::kDone;
    }
  }
  update_estop();
  update_mode(now);
}

bool BaseFirmwareSim::inject_fault(core::Time now, std::uint16_t code, fw::FaultSeverity severity,
                                   std::uint8_t subsystem) noexcept {
  if (code == 0) return false;
  for (std::size_t i = 0; i < fault_count_; ++i) {
    if (faults_[i].code == code) {
      if (faults_[i].severity != severity || faults_[i].subsystem != subsystem) {
        faults_[i].severity = severity;
        faults_[i].subsystem = subsystem;
        fault_changed_ = true;
      }
      update_mode(now);
      return true;
    }
  }
  if (fault_count_ == faults_.size()) {
    ++counters_.faults_dropped;
    return false;
  }
  faults_[fault_count_++] = ActiveFault{code, subsystem, severity};
  ++counters_.faults_raised;
  fault_changed_ = true;
  update_mode(now);
  return true;
}

bool BaseFirmwareSim::clear_fault(core::Time now, std::uint16_t code) noexcept {
  for (std::size_t i = 0; i < fault_count_; ++i) {
    if (faults_[i].code != code) continue;
    faults_[i] = faults_[fault_count_ - 1];
    --fault_count_;
    fault_changed_ = true;
    update_mode(now);
    return true;
  }
  return false;
}

fw::FaultReport BaseFirmwareSim::fault_report() const noexcept {
  fw::FaultReport r{};
  r.active_count = static_cast<std::uint8_t>(std::min<std::size_t>(fault_count_, 255));
  r.active = fault_count_ > 0;
  for (std::size_t i = 0; i < fault_count_; ++i) {
    const ActiveFault& f = faults_[i];
    if (i == 0 || f.severity > r.severity) {
      r.code = f.code;
      r.subsystem = f.subsystem;
      r.severity = f.severity;
    }
  }
  return r;
}

void BaseFirmwareSim::state_sample(core::Time now, const RobotState& truth, fw::StatePoseXy& xy,
                                   fw::StatePoseZYaw& zyaw, fw::StateVel& vel,
                                   fw::StateAttitude& attitude) noexcept {
  const double x = truth.position_m.x();
  const double y = truth.position_m.y();
  const double z = truth.position_m.z();
  const bool finite = std::isfinite(x) && std::isfinite(y) && std::isfinite(z) &&
                      std::isfinite(truth.yaw_rad) && std::isfinite(truth.roll_rad) &&
                      std::isfinite(truth.pitch_rad);
  if (!have_pivot_ && finite) {
    have_pivot_ = true;
    pivot_x_m_ = x;
    pivot_y_m_ = y;
  }
  // Odometry drift: a random walk in position (sigma * sqrt(dt) per sample)
  // and a heading error growing at a constant rate, which rotates the
  // reported track about the first reported position.
  const double dt_s = std::clamp(core::to_seconds(now - last_sample_), 0.0, 1.0);
  last_sample_ = now;
  if (options_.drift_xy_sigma_m_per_sqrt_s > 0.0) {
    const double s = options_.drift_xy_sigma_m_per_sqrt_s * std::sqrt(dt_s);
    drift_.dx_m += s * rng_.gaussian();
    drift_.dy_m += s * rng_.gaussian();
  }
  if (options_.drift_z_sigma_m_per_sqrt_s > 0.0) {
    drift_.dz_m += options_.drift_z_sigma_m_per_sqrt_s * std::sqrt(dt_s) * rng_.gaussian();
  }
  drift_.dyaw_rad = wrap_pi(options_.yaw_drift_rate_radps * core::to_seconds(now - start_));
  const double c = std::cos(drift_.dyaw_rad);
  const double s = std::sin(drift_.dyaw_rad);
  const double rx = x - pivot_x_m_;
  const double ry = y - pivot_y_m_;
  xy.x_m = pivot_x_m_ + c * rx - s * ry + drift_.dx_m;
  xy.y_m = pivot_y_m_ + s * rx + c * ry + drift_.dy_m;
  xy.pose_valid = finite;
  zyaw.z_m = z + drift_.dz_m;
  zyaw.yaw_rad = wrap_pi(truth.yaw_rad + drift_.dyaw_rad);
  vel.vx_mps = truth.body_velocity_mps.x();
  vel.vy_mps = truth.body_velocity_mps.y();
  vel.vz_mps = options_.kind == fw::BaseKind::kLegged ? 0.0 : truth.body_velocity_mps.z();
  vel.yaw_rate_radps = truth.yaw_rate_rps;
  // Roll and pitch as the base's IMU sees them: against gravity, so the
  // odometry's heading drift does not enter (docs/base_firmware_sim.md).
  attitude.roll_rad = truth.roll_rad;
  attitude.pitch_rad = truth.pitch_rad;
}

std::size_t BaseFirmwareSim::poll(core::Time now, const RobotState& truth,
                                  std::span<fw::CanFrame> out) noexcept {
  advance(now);
  std::size_t n = 0;
  const unsigned outage = active_outages(now);
  auto silenced = [&](OutageKind k) {
    const unsigned mask =
        (1U << static_cast<unsigned>(k)) | (1U << static_cast<unsigned>(OutageKind::kAll));
    return (outage & mask) != 0;
  };
  // A due frame is produced when it fits and no outage silences it; a
  // silenced one still takes its slot (the grid goes on, nothing bursts).
  auto produce = [&](Slot& slot, core::Duration period, std::size_t k, bool silent) {
    if (silent) {
      if (slot.due(now, period)) {
        counters_.frames_suppressed += k;
        slot.take(now, period);
      }
      return false;
    }
    if (out.size() - n < k) {
      counters_.frames_dropped_no_space += k;
      return false;
    }
    slot.take(now, period);
    return true;
  };

  if ((estop_changed_ || estop_slot_.due(now, options_.estop_period)) &&
      produce(estop_slot_, options_.estop_period, 1, silenced(OutageKind::kEStop))) {
    out[n++] = encoder_.estop(estop_, now);
    estop_changed_ = false;
  }
  if (heartbeat_slot_.due(now, options_.heartbeat_period) &&
      produce(heartbeat_slot_, options_.heartbeat_period, 1, silenced(OutageKind::kHeartbeat))) {
    fw::BaseHeartbeat hb{};
    hb.mode = mode_;
    hb.kind = options_.kind;
    hb.ready = ready(now);
    hb.fault_present = fault_count_ > 0;
    hb.estop_active = estop_active_;
    hb.motors_powered = !estop_active_ && mode_ != fw::BaseMode::kSitting &&
                        mode_ != fw::BaseMode::kDisarmed && mode_ != fw::BaseMode::kFault;
    hb.low_battery = battery_pct_ < options_.low_battery_pct;
    hb.command_timeout = command_timed_out_;
    // A version 1 base had no protocol_version signal: reserved bits, 0.
    hb.protocol_version = options_.protocol_version >= 2 ? options_.protocol_version : 0;
    out[n++] = encoder_.heartbeat(hb, now);
  }
  const std::size_t state_frame_count =
      options_.protocol_version >= 2 ? fw::StateFrames::kCount : fw::StateFrames::kCount - 1;
  if (state_slot_.due(now, options_.state_period) &&
      produce(state_slot_, options_.state_period, state_frame_count,
              silenced(OutageKind::kState))) {
    fw::StatePoseXy xy{};
    fw::StatePoseZYaw zyaw{};
    fw::StateVel vel{};
    fw::StateAttitude attitude{};
    state_sample(now, truth, xy, zyaw, vel, attitude);
    if ((outage & (1U << static_cast<unsigned>(OutageKind::kPoseInvalid))) != 0) xy.pose_valid = false;
    // Version 1: the first three frames only (no BASE_STATE_ATTITUDE).
    const auto frames = encoder_.state(xy, zyaw, vel, attitude, now).all();
    for (std::size_t i = 0; i < state_frame_count; ++i) out[n++] = frames[i];
  }
  const bool fault_due = fault_count_ > 0 && fault_slot_.due(now, options_.fault_period);
  if ((fault_changed_ || fault_due) &&
      produce(fault_slot_, options_.fault_period, 1, silenced(OutageKind::kAll))) {
    out[n++] = encoder_.fault(fault_report(), now);
    fault_changed_ = false;
  }
  if (battery_slot_.due(now, options_.battery_period) &&
      produce(battery_slot_, options_.battery_period, 1, silenced(OutageKind::kAll))) {
    const double minutes = core::to_seconds(now - start_) / 60.0;
    battery_pct_ = std::clamp(
        options_.battery_initial_pct - options_.battery_drain_pct_per_min * std::max(0.0, minutes),
        0.0, 100.0);
    fw::Battery b{};
    b.charge_pct = battery_pct_;
    b.voltage_v = options_.battery_empty_v +
                  (options_.battery_full_v - options_.battery_empty_v) * battery_pct_ / 100.0;
    b.current_a = options_.battery_current_a;
    b.temperature_c = options_.battery_temperature_c;
    out[n++] = encoder_.battery(b, now);
  }
  n = apply_link_errors(out, n);
  counters_.frames_out += n;
  return n;
}

unsigned BaseFirmwareSim::active_outages(core::Time now) const noexcept {
  const core::Duration since = now - start_;
  unsigned bits = 0;
  for (const ScheduledOutage& u : options_.outages) {
    if (since >= u.at && since < u.at + u.duration) bits |= 1U << static_cast<unsigned>(u.kind);
  }
  return bits;
}

std::size_t BaseFirmwareSim::apply_link_errors(std::span<fw::CanFrame> out, std::size_t n) noexcept {
  if (options_.tx_drop_probability <= 0.0 && options_.tx_corrupt_probability <= 0.0) return n;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (options_.tx_drop_probability > 0.0 && link_rng_.bernoulli(options_.tx_drop_probability)) {
      ++counters_.frames_lost_injected;
      continue;
    }
    fw::CanFrame f = out[i];
    if (options_.tx_corrupt_probability > 0.0 &&
        link_rng_.bernoulli(options_.tx_corrupt_probability)) {
      const auto bit = static_cast<unsigned>(link_rng_.uniform_int(0, 63));
      f.data[bit / 8U] = static_cast<std::uint8_t>(f.data[bit / 8U] ^ (1U << (bit % 8U)));
      ++counters_.frames_corrupted_injected;
    }
    out[kept++] = f;
  }
  return kept;
}

// ---------------------------------------------------------------- BaseFirmwareNode
BaseFirmwareNode::BaseFirmwareNode(const BaseFirmwareSimOptions& options, core::Time start,
                                   std::unique_ptr<fw::CanTransport> transport)
    : sim_(options, start), owned_(std::move(transport)), transport_(owned_.get()) {
  if (transport_ == nullptr) throw std::invalid_argument("base firmware node: no transport");
  udp_ = dynamic_cast<fw::UdpCanTunnel*>(transport_);
}

BaseFirmwareNode::BaseFirmwareNode(const BaseFirmwareSimOptions& options, core::Time start,
                                   fw::CanTransport& transport)
    : sim_(options, start), transport_(&transport) {
  udp_ = dynamic_cast<fw::UdpCanTunnel*>(transport_);
}

BaseStepResult BaseFirmwareNode::step(core::Time now, const RobotState& truth) noexcept {
  BaseStepResult r{};
  ++counters_.steps;
  bool drained = false;
  for (std::size_t batch = 0; batch < kMaxRxBatchesPerStep; ++batch) {
    const fw::RxResult rx = transport_->receive(rx_, core::Duration::zero());
    if (rx.status == fw::RxStatus::kError) ++counters_.receive_errors;
    for (std::size_t i = 0; i < rx.count; ++i) {
      if (sim_.on_frame(now, rx_[i])) ++r.accepted;
    }
    r.received += rx.count;
    if (rx.status != fw::RxStatus::kOk || rx.count == 0) {
      drained = true;
      break;
    }
  }
  if (!drained) ++counters_.receive_budget_exhausted;
  counters_.frames_received += r.received;

  const std::size_t n = sim_.poll(now, truth, tx_);
  if (n > 0) {
    if (udp_ != nullptr) {
      if (udp_->send_batch(std::span<const fw::CanFrame>(tx_.data(), n)) == fw::TxStatus::kOk) {
        r.sent = n;
      } else {
        r.send_failures = n;
      }
    } else {
      for (std::size_t i = 0; i < n; ++i) {
        if (transport_->send(tx_[i]) == fw::TxStatus::kOk) {
          ++r.sent;
        } else {
          ++r.send_failures;
        }
      }
    }
  }
  counters_.frames_sent += r.sent;
  counters_.send_failures += r.send_failures;
  return r;
}

std::unique_ptr<BaseFirmwareNode> make_udp_base_firmware_node(const BaseFirmwareSimOptions& options,
                                                              const BaseTunnelOptions& tunnel,
                                                              core::Time start) {
  auto transport = std::make_unique<fw::UdpCanTunnel>(tunnel.bind_host, tunnel.bind_port,
                                                      tunnel.peer_host, tunnel.peer_port);
  return std::make_unique<BaseFirmwareNode>(options, start, std::move(transport));
}

}  // namespace stage::sim
