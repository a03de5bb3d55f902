// Options of the base firmware link (docs/firmware_protocol.md section 6):
// which transport, where, and the supervision timeouts and send rates.
// read_config is not real-time safe (start-up only).
#pragma once

#include <cstdint>
#include <string>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"

namespace stage::fw {

/// The base's own receive timeouts (docs/firmware_protocol.md section 2,
/// "base:" column; requirements on the base firmware, not settings): it stops
/// after this long without a valid PLANNER_VELOCITY_CMD...
inline constexpr core::Duration kBaseCommandTimeout = core::from_ms(200);
/// ...and makes a controlled stop after this long without a PLANNER_HEARTBEAT.
inline constexpr core::Duration kBasePlannerHeartbeatTimeout = core::from_ms(300);

enum class TransportKind : std::uint8_t {
  kSocketCan,  ///< Linux SocketCAN (can0, vcan0, ...)
  kUdpTunnel,  ///< CAN frames over UDP (simulator, hardware in the loop)
};

/// Who clears the planner's e-stop latch (docs/firmware_protocol.md section 5,
/// "E-stop recovery"). In both, the base must first report the e-stop
/// released: a fresh BASE_ESTOP with active = 0 and a heartbeat with
/// estop_active = 0.
enum class EStopResetPolicy : std::uint8_t {
  kOnRelease,  ///< the base's release, reported without a break for estop_release_hold
  kOperator,   ///< only an operator's reset request (SIGUSR1 to stage_planner)
};

struct FirmwareConfig {
  TransportKind transport = TransportKind::kSocketCan;
  std::string can_interface = "can0";      ///< SocketCAN interface name (<= 15 chars)

  std::string udp_bind_host = "127.0.0.1";  ///< IPv4 address the tunnel binds
  std::uint16_t udp_bind_port = 47800;      ///< 0 = any free port
  std::string udp_peer_host = "127.0.0.1";  ///< IPv4 address of the base/simulator
  std::uint16_t udp_peer_port = 47801;

  core::Duration heartbeat_timeout = core::from_ms(300);  ///< BASE_HEARTBEAT -> link lost
  core::Duration state_timeout = core::from_ms(100);      ///< complete RobotState -> stale
  core::Duration estop_timeout = core::from_ms(200);      ///< BASE_ESTOP -> not fresh
  /// Max spread of the receive times of the four STATE_* frames of one sample.
  core::Duration state_assembly_window = core::from_ms(10);
  /// Largest accepted forward jump of a rolling counter (1 = no frame may be
  /// lost); jumps of 8..15 are "stale" (older or repeated out of order).
  std::uint8_t max_counter_jump = 3;
  EStopResetPolicy estop_reset = EStopResetPolicy::kOnRelease;
  /// kOnRelease: how long the base must report the release (link up, e-stop
  /// fresh and inactive) before the latch clears and the robot may move.
  core::Duration estop_release_hold = core::from_ms(1000);

  core::Duration command_period = core::from_ms(20);            ///< PLANNER_VELOCITY_CMD, 50 Hz
  core::Duration planner_heartbeat_period = core::from_ms(100);  ///< PLANNER_HEARTBEAT, 10 Hz

  std::uint32_t rx_batch_frames = 32;  ///< frames read per FwRx::run_once at most
};

/// Keys: transport (socketcan|udp_tunnel), can_interface, udp.{bind_host,
/// bind_port, peer_host, peer_port}, heartbeat_timeout_ms, state_timeout_ms,
/// estop_timeout_ms, state_assembly_window_ms, max_counter_jump, estop_reset
/// (on_release|operator), estop_release_hold_ms,
/// command_period_ms, planner_heartbeat_period_ms, rx_batch_frames.
/// command_period_ms must be at most half of kBaseCommandTimeout and
/// planner_heartbeat_period_ms at most half of kBasePlannerHeartbeatTimeout,
/// so that one lost frame does not stop the base.
void read_config(core::config::Node& node, FirmwareConfig& out);

}  // namespace stage::fw
