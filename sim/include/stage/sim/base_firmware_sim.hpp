// Base firmware simulator (docs/base_firmware_sim.md): the
// base side of the CAN protocol of docs/firmware_protocol.md. It receives
// the planner's frames (section 3: PLANNER_VELOCITY_CMD, PLANNER_MODE_REQUEST,
// PLANNER_HEARTBEAT), checks them like real firmware (frame type, ID, DLC,
// CRC, direction, rolling counter; section 5's rules applied to the planner's
// IDs), keeps the base's own timeouts (section 2: stop 200 ms after the last
// valid command, controlled stop 300 ms after the last planner heartbeat),
// a mode machine per base kind, the e-stop chain and a fault list, and
// produces the base's frames at the protocol's rates (BASE_ESTOP 20 Hz + on
// change, BASE_HEARTBEAT 10 Hz, the four STATE_* frames at 50 Hz with one counter
// per sample (section 4), BASE_FAULT on change + 1 Hz while a fault is
// active, BASE_BATTERY 1 Hz) with the state taken from the simulator's ground
// truth plus optional odometry drift. Scenario events (e-stops, faults,
// outages of the base's frames, a seeded lossy bus) exercise the planner's
// supervisor. docs/base_firmware_sim.md describes it.
//
// BaseFirmwareSim is a pure core: no thread, socket or clock; time is passed
// in. Construction validates the options, allocates and may throw
// std::invalid_argument. on_frame, poll, applied_command, set_estop,
// inject_fault, clear_fault and every accessor are real-time safe (noexcept,
// no allocation). One instance belongs to one thread.
//
// BaseFirmwareNode is the thin wrapper that owns (or borrows) a
// fw::CanTransport and pumps it once per simulator step. Construction (and
// make_udp_base_firmware_node) is not real-time safe; step() is real-time
// safe (the transport is read with timeout 0, so it never waits).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/fw/can_frame.hpp"
#include "stage/fw/can_transport.hpp"
#include "stage/fw/command_encoder.hpp"
#include "stage/fw/firmware_config.hpp"
#include "stage/fw/messages.hpp"
#include "stage/fw/udp_tunnel.hpp"
#include "stage/sim/random.hpp"
#include "stage/sim/robot.hpp"

namespace stage::sim {

/// Mode the simulated base starts in. A real base starts idle (legged:
/// sitting, aerial: disarmed) and the operator enables autonomy on the
/// pendant; the simulator starts `autonomous` by default (legged: standing,
/// aerial: flying) so that a run needs no operator.
enum class BaseInitialMode : std::uint8_t { kAutonomous, kIdle };

/// Which e-stop source a scheduled e-stop presses (BASE_ESTOP.source_*).
enum class EStopSource : std::uint8_t { kButton, kRemote, kBase };

/// An e-stop pressed at start + at for `duration` (0: held until
/// set_estop(now, false)).
struct ScheduledEStop {
  core::Duration at{};        ///< [s in config] after the simulator's start
  core::Duration duration{};  ///< [s in config] 0 = until released by set_estop
  EStopSource source = EStopSource::kRemote;
};

/// A fault raised at start + at for `duration` (0: active until clear_fault).
struct ScheduledFault {
  core::Duration at{};
  core::Duration duration{};
  std::uint16_t code = 1;        ///< base-specific fault code, 1..65535
  std::uint8_t subsystem = 0;    ///< base-specific subsystem id
  fw::FaultSeverity severity = fw::FaultSeverity::kError;
};

/// What a scheduled outage silences or spoils.
enum class OutageKind : std::uint8_t {
  kPoseInvalid,  ///< STATE_* still sent, with pose_valid = 0 (localisation lost)
  kState,        ///< no STATE_* frames (the planner's state goes stale)
  kHeartbeat,    ///< no BASE_HEARTBEAT (the planner sees the link lost)
  kEStop,        ///< no BASE_ESTOP (the planner's e-stop state goes stale)
  kAll,          ///< the base sends nothing (cable pulled, base rebooting)
};

/// An outage from start + at for `duration` (> 0). Frames not sent during an
/// outage are not produced at all (their rolling counters do not advance);
/// the periodic grid continues, so nothing bursts afterwards.
struct ScheduledOutage {
  core::Duration at{};
  core::Duration duration{};
  OutageKind kind = OutageKind::kAll;
};

/// Fault the simulator raises itself while the planner heartbeat is lost
/// (severity error, subsystem kPlannerLinkSubsystem).
inline constexpr std::uint16_t kPlannerHeartbeatLostFault = 0xF001;
inline constexpr std::uint8_t kPlannerLinkSubsystem = 0xF0;

struct BaseFirmwareSimOptions {
  fw::BaseKind kind = fw::BaseKind::kLegged;  ///< legged or aerial (config: base_kind)
  BaseInitialMode initial_mode = BaseInitialMode::kAutonomous;

  core::Duration state_period = core::from_ms(20);       ///< the four STATE_* frames, 50 Hz
  core::Duration heartbeat_period = core::from_ms(100);  ///< BASE_HEARTBEAT, 10 Hz
  core::Duration estop_period = core::from_ms(50);       ///< BASE_ESTOP, 20 Hz (+ on change)
  core::Duration fault_period = core::from_ms(1000);     ///< BASE_FAULT while active (+ on change)
  core::Duration battery_period = core::from_ms(1000);   ///< BASE_BATTERY, 1 Hz

  /// No valid PLANNER_VELOCITY_CMD for this long: the base stops by itself.
  core::Duration command_timeout = fw::kBaseCommandTimeout;
  /// No valid PLANNER_HEARTBEAT for this long: controlled stop, fault reported.
  core::Duration planner_heartbeat_timeout = fw::kBasePlannerHeartbeatTimeout;
  /// Legged stand-up, aerial take-off and landing take this long.
  core::Duration mode_transition = core::from_ms(1000);
  /// Largest accepted forward jump of a planner frame's rolling counter (1..7).
  std::uint8_t max_counter_jump = 3;
  /// Protocol version the simulated base speaks (docs/firmware_protocol.md
  /// section 4.1): 2, or 1 to stand in for an old base (no
  /// BASE_STATE_ATTITUDE, protocol_version bits 0).
  std::uint8_t protocol_version = fw::kProtocolVersion;

  /// The base's own limits on a command (0 = none beyond the wire format);
  /// a command beyond them is scaled down, direction kept (counted).
  double max_horizontal_speed_mps = 0.0;  ///< [m/s] norm of (vx, vy)
  double max_vertical_speed_mps = 0.0;    ///< [m/s] |vz|, aerial
  double max_yaw_rate_radps = 0.0;        ///< [rad/s] |yaw rate|

  /// Odometry drift (all zero: the reported state is the ground truth).
  double drift_xy_sigma_m_per_sqrt_s = 0.0;  ///< [m/sqrt(s)] x, y random walk
  double drift_z_sigma_m_per_sqrt_s = 0.0;   ///< [m/sqrt(s)] z random walk
  double yaw_drift_rate_radps = 0.0;         ///< [rad/s] heading error growth; rotates the
                                             ///< reported track about the first position
  std::uint64_t drift_seed = 1;

  /// Battery model: charge falls linearly, voltage is linear in charge.
  double battery_full_v = 50.4;            ///< [V] at 100 %
  double battery_empty_v = 42.0;           ///< [V] at 0 %
  double battery_initial_pct = 100.0;      ///< [%]
  double battery_drain_pct_per_min = 0.0;  ///< [%/min]
  double battery_current_a = 5.0;          ///< [A] reported discharge current
  double battery_temperature_c = 30.0;     ///< [degC]
  double low_battery_pct = 15.0;           ///< [%] BASE_HEARTBEAT.low_battery below this

  std::vector<ScheduledEStop> estops;     ///< scenario e-stops
  std::vector<ScheduledFault> faults;     ///< scenario faults
  std::vector<ScheduledOutage> outages;   ///< scenario outages of the base's frames

  /// A lossy bus, seeded: each produced frame is lost with this probability
  /// (its counter has advanced: the planner counts it lost) ...
  double tx_drop_probability = 0.0;
  /// ... or gets one random bit flipped (the planner rejects it: bad CRC).
  double tx_corrupt_probability = 0.0;
  std::uint64_t link_error_seed = 1;
};

/// Keys: base_kind (legged|aerial), initial_mode (autonomous|idle),
/// state_period_ms, heartbeat_period_ms, estop_period_ms, fault_period_ms,
/// battery_period_ms, command_timeout_ms, planner_heartbeat_timeout_ms,
/// mode_transition_ms, max_counter_jump, limits.{horizontal_speed_mps,
/// vertical_speed_mps, yaw_rate_radps}, drift.{xy_sigma_m_per_sqrt_s,
/// z_sigma_m_per_sqrt_s, yaw_rate_radps, seed}, battery.{full_v, empty_v,
/// initial_pct, drain_pct_per_min, current_a, temperature_c, low_pct},
/// estops: [{at_s, duration_s, source: button|remote|base}],
/// faults: [{at_s, duration_s, code, subsystem, severity:
/// info|warning|error|critical}], outages: [{at_s, duration_s, what:
/// pose_invalid|state|heartbeat|estop|all}], link_errors.{drop_probability,
/// corrupt_probability, seed}. Not real-time safe.
void read_config(core::config::Node& node, BaseFirmwareSimOptions& out);

/// Why a received frame was rejected, and what the simulator did.
struct BaseFirmwareCounters {
  std::uint64_t frames_in = 0;        ///< frames given to on_frame
  std::uint64_t frames_accepted = 0;
  std::uint64_t not_data_frame = 0;   ///< extended, remote or error frame
  std::uint64_t unknown_id = 0;
  std::uint64_t bad_dlc = 0;
  std::uint64_t bad_crc = 0;
  std::uint64_t bad_value = 0;        ///< undefined enumeration value
  std::uint64_t wrong_direction = 0;  ///< a base -> planner frame
  std::uint64_t repeated_counter = 0;
  std::uint64_t stale_counter = 0;
  std::uint64_t lost_by_counter = 0;  ///< frames missing per accepted counter jumps
  std::uint64_t counter_resyncs = 0;  ///< counter re-learned after a silence

  std::uint64_t commands_accepted = 0;
  std::uint64_t commands_limited = 0;        ///< accepted commands beyond the base's limits
  std::uint64_t planner_heartbeats = 0;
  std::uint64_t mode_requests_accepted = 0;  ///< acted on, or already in that mode
  std::uint64_t mode_requests_refused = 0;   ///< not allowed for this kind / mode now
  std::uint64_t planner_stop_requests = 0;   ///< heartbeats with stop_request or state FAULT

  std::uint64_t frames_out = 0;               ///< frames written by poll
  std::uint64_t frames_dropped_no_space = 0;  ///< due frames that did not fit poll's buffer
  std::uint64_t frames_suppressed = 0;        ///< due frames not produced during an outage
  std::uint64_t frames_lost_injected = 0;     ///< produced, then lost (tx_drop_probability)
  std::uint64_t frames_corrupted_injected = 0;///< sent with a flipped bit (tx_corrupt_probability)

  std::uint64_t command_timeouts = 0;          ///< fresh -> stale transitions
  std::uint64_t planner_heartbeat_losses = 0;  ///< fresh -> lost transitions
  std::uint64_t mode_changes = 0;
  std::uint64_t estop_activations = 0;         ///< inactive -> active transitions
  std::uint64_t faults_raised = 0;
  std::uint64_t faults_dropped = 0;            ///< fault list full

  std::uint64_t rejected() const noexcept {
    return not_data_frame + unknown_id + bad_dlc + bad_crc + bad_value + wrong_direction +
           repeated_counter + stale_counter;
  }
};

/// Odometry error the simulator currently adds to the ground truth.
struct DriftState {
  double dx_m = 0.0;     ///< [m] random-walk part
  double dy_m = 0.0;     ///< [m]
  double dz_m = 0.0;     ///< [m]
  double dyaw_rad = 0.0; ///< [rad] heading error
};

class BaseFirmwareSim {
 public:
  /// Most frames one poll() writes (e-stop, heartbeat, the 4 state frames,
  /// fault, battery).
  static constexpr std::size_t kMaxFramesPerPoll = 4 + fw::StateFrames::kCount;
  /// Active faults held at once (scheduled, injected, planner-link).
  static constexpr std::size_t kMaxActiveFaults = 16;

  /// Validates the options (throws std::invalid_argument with the reason).
  /// `start` is the time scheduled events count from.
  BaseFirmwareSim(const BaseFirmwareSimOptions& options, core::Time start);

  /// Real-time safe. One frame from the planner, received at `now`.
  /// Returns true when it was accepted (otherwise counted by reason).
  bool on_frame(core::Time now, const fw::CanFrame& frame) noexcept;

  /// Real-time safe. Applies the timeouts and scheduled events up to `now`
  /// and writes the frames due at `now` into `out` (in ID order); returns how
  /// many. `truth` is the simulated robot's ground truth. A frame that does
  /// not fit `out` is not sent (counted); kMaxFramesPerPoll always fits.
  std::size_t poll(core::Time now, const RobotState& truth, std::span<fw::CanFrame> out) noexcept;

  /// Real-time safe. What the base's motors track at `now`: the planner's
  /// latest command while the mode allows motion, the command and the planner
  /// heartbeat are fresh, the planner asks for no stop, no e-stop is active and
  /// no error/critical fault is; zero otherwise. Legged bases ignore vz.
  /// E-stops and faults count as of the last on_frame/poll/set_estop/inject_fault.
  VelocityCommand applied_command(core::Time now) const noexcept;

  /// Real-time safe. Operator e-stop (the remote source): `true` presses it,
  /// `false` releases it and every held scheduled e-stop. The next poll sends
  /// BASE_ESTOP at once.
  void set_estop(core::Time now, bool active) noexcept;
  /// Real-time safe. Raises a fault (subsystem 0 unless given); error and
  /// critical faults stop the base, critical ones also switch it to mode
  /// FAULT while active. Returns false when the list is full (counted).
  /// Raising an active code again updates its severity.
  bool inject_fault(core::Time now, std::uint16_t code, fw::FaultSeverity severity,
                    std::uint8_t subsystem = 0) noexcept;
  /// Real-time safe. Clears an active fault; false when `code` is not active.
  bool clear_fault(core::Time now, std::uint16_t code) noexcept;

  /// As of the last on_frame/poll/set_estop/inject_fault/clear_fault.
  fw::BaseMode mode() const noexcept { return mode_; }
  /// The planner's latest accepted PLANNER_VELOCITY_CMD (zero before the first).
  const fw::VelocityCommand& last_command() const noexcept { return command_; }
  /// The latest PLANNER_HEARTBEAT asks for a stop (stop_request or state FAULT).
  bool planner_stop_requested() const noexcept { return planner_stop_; }
  bool estop_active() const noexcept { return estop_active_; }
  std::size_t active_fault_count() const noexcept { return fault_count_; }
  /// True when the planner heartbeat was seen and has since timed out.
  bool planner_heartbeat_lost() const noexcept { return heartbeat_lost_; }
  /// True when no valid command arrived within command_timeout (as of the last poll).
  bool command_timed_out() const noexcept { return command_timed_out_; }
  const DriftState& drift() const noexcept { return drift_; }
  /// Battery charge at the last poll [%].
  double battery_pct() const noexcept { return battery_pct_; }
  const BaseFirmwareCounters& counters() const noexcept { return counters_; }
  const fw::EncoderCounters& encoder_counters() const noexcept { return encoder_.counters(); }
  const BaseFirmwareSimOptions& options() const noexcept { return options_; }

 private:
  struct Slot {
    bool started = false;
    core::Time deadline{};
    bool due(core::Time now, core::Duration period) const noexcept;
    void take(core::Time now, core::Duration period) noexcept;
  };
  struct CounterTrack {
    bool have = false;
    std::uint8_t last = 0;
    core::Time last_time{};
  };
  struct ActiveFault {
    std::uint16_t code = 0;
    std::uint8_t subsystem = 0;
    fw::FaultSeverity severity = fw::FaultSeverity::kInfo;
  };
  enum class EventState : std::uint8_t { kPending, kActive, kDone };

  bool check_counter(fw::MessageKind kind, std::uint8_t counter, core::Time now) noexcept;
  void on_mode_request(core::Time now, fw::ModeRequest request) noexcept;
  /// Applies the base's command limits (counts commands_limited).
  fw::VelocityCommand limit(fw::VelocityCommand c) noexcept;
  void advance(core::Time now) noexcept;
  void update_estop() noexcept;
  void update_mode(core::Time now) noexcept;
  void set_mode(fw::BaseMode mode) noexcept;
  bool blocking_fault() const noexcept;
  bool critical_fault() const noexcept;
  bool command_fresh(core::Time now) const noexcept;
  bool heartbeat_fresh(core::Time now) const noexcept;
  bool motion_mode() const noexcept;
  bool ready(core::Time now) const noexcept;
  fw::FaultReport fault_report() const noexcept;
  /// Bit set of the outages active at `now` (1 << OutageKind).
  unsigned active_outages(core::Time now) const noexcept;
  /// Applies tx_drop/tx_corrupt_probability to out[0, n); returns the new n.
  std::size_t apply_link_errors(std::span<fw::CanFrame> out, std::size_t n) noexcept;
  void state_sample(core::Time now, const RobotState& truth, fw::StatePoseXy& xy,
                    fw::StatePoseZYaw& zyaw, fw::StateVel& vel,
                    fw::StateAttitude& attitude) noexcept;

  BaseFirmwareSimOptions options_;
  core::Time start_{};
  fw::BaseFrameEncoder encoder_{};
  BaseFirmwareCounters counters_{};
  std::array<CounterTrack, fw::kMessageKindCount> tracks_{};

  // Planner inputs.
  fw::VelocityCommand command_{};
  bool have_command_ = false;
  core::Time last_command_{};
  bool have_heartbeat_ = false;
  core::Time last_heartbeat_{};
  bool planner_stop_ = false;
  bool heartbeat_lost_ = false;
  bool command_timed_out_ = false;
  bool command_seen_fresh_ = false;

  // Mode machine: base_mode_ is the mode without the fault override and the
  // legged standing/walking distinction; mode_ is what is reported.
  fw::BaseMode base_mode_ = fw::BaseMode::kUnknown;
  fw::BaseMode mode_ = fw::BaseMode::kUnknown;
  bool in_transition_ = false;
  fw::BaseMode transition_target_ = fw::BaseMode::kUnknown;
  core::Time transition_end_{};

  // E-stop chain.
  bool manual_estop_ = false;
  bool estop_active_ = false;
  fw::EStop estop_{};
  bool estop_changed_ = false;
  std::vector<EventState> estop_states_;

  // Faults.
  std::array<ActiveFault, kMaxActiveFaults> faults_{};
  std::size_t fault_count_ = 0;
  bool fault_changed_ = false;
  std::vector<EventState> fault_states_;

  // Drift and link errors (separate streams: one does not shift the other).
  SimRng rng_;
  SimRng link_rng_;
  DriftState drift_{};
  bool have_pivot_ = false;
  double pivot_x_m_ = 0.0;
  double pivot_y_m_ = 0.0;
  core::Time last_sample_{};

  double battery_pct_ = 100.0;

  Slot estop_slot_{};
  Slot heartbeat_slot_{};
  Slot state_slot_{};
  Slot fault_slot_{};
  Slot battery_slot_{};
};

/// What one BaseFirmwareNode::step did.
struct BaseStepResult {
  std::size_t received = 0;       ///< frames read from the transport
  std::size_t accepted = 0;       ///< of those, accepted by the simulator
  std::size_t sent = 0;           ///< frames handed to the transport
  std::size_t send_failures = 0;  ///< frames the transport refused
};

/// Counters of the node (the transport keeps its own: transport().counters()).
struct BaseNodeCounters {
  std::uint64_t steps = 0;
  std::uint64_t frames_received = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t send_failures = 0;
  std::uint64_t receive_errors = 0;
  std::uint64_t receive_budget_exhausted = 0;  ///< steps that left frames in the transport
};

/// The base firmware simulator on a CAN transport: in hil mode the UDP
/// tunnel to stage_planner, in lockstep one end of an InProcessCanBus.
class BaseFirmwareNode {
 public:
  static constexpr std::size_t kRxBatchFrames = 32;
  /// Receive batches per step at most (a flooding peer cannot stall a step).
  static constexpr std::size_t kMaxRxBatchesPerStep = 16;

  /// Owns the transport. Throws std::invalid_argument (options, null transport).
  BaseFirmwareNode(const BaseFirmwareSimOptions& options, core::Time start,
                   std::unique_ptr<fw::CanTransport> transport);
  /// Borrows the transport, which must outlive the node (e.g. InProcessCanBus::b()).
  BaseFirmwareNode(const BaseFirmwareSimOptions& options, core::Time start,
                   fw::CanTransport& transport);

  /// Real-time safe. Receives every pending frame without waiting, gives each
  /// to the simulator at `now`, polls it with `truth` and sends the due
  /// frames (on the UDP tunnel as one datagram, so a state sample arrives
  /// together).
  BaseStepResult step(core::Time now, const RobotState& truth) noexcept;

  /// Real-time safe: the command the simulated robot should track at `now`.
  VelocityCommand applied_command(core::Time now) const noexcept {
    return sim_.applied_command(now);
  }

  BaseFirmwareSim& sim() noexcept { return sim_; }
  const BaseFirmwareSim& sim() const noexcept { return sim_; }
  fw::CanTransport& transport() noexcept { return *transport_; }
  /// The UDP tunnel when the transport is one (bound_port(), set_peer()), else nullptr.
  fw::UdpCanTunnel* udp_tunnel() noexcept { return udp_; }
  const BaseNodeCounters& counters() const noexcept { return counters_; }

 private:
  BaseFirmwareSim sim_;
  std::unique_ptr<fw::CanTransport> owned_;
  fw::CanTransport* transport_ = nullptr;
  fw::UdpCanTunnel* udp_ = nullptr;
  std::array<fw::CanFrame, kRxBatchFrames> rx_{};
  std::array<fw::CanFrame, BaseFirmwareSim::kMaxFramesPerPoll> tx_{};
  BaseNodeCounters counters_{};
};

/// The base side of the UDP CAN tunnel (config/sim/planner.yaml's firmware
/// section seen from the base: it binds 47801 and sends to the planner's 47800).
struct BaseTunnelOptions {
  std::string bind_host = "127.0.0.1";  ///< IPv4 address the base binds
  std::uint16_t bind_port = 47801;      ///< 0 = any free port (tests)
  std::string peer_host = "127.0.0.1";  ///< stage_planner's address
  std::uint16_t peer_port = 47800;
};

/// Keys: bind_host, bind_port, peer_host, peer_port. Not real-time safe.
void read_config(core::config::Node& node, BaseTunnelOptions& out);

/// A node on a new UdpCanTunnel. Throws std::system_error (socket, bind) or
/// std::invalid_argument (address, options). Not real-time safe.
std::unique_ptr<BaseFirmwareNode> make_udp_base_firmware_node(const BaseFirmwareSimOptions& options,
                                                              const BaseTunnelOptions& tunnel,
                                                              core::Time start);

}  // namespace stage::sim
