// Loading of the firmware link options (docs/firmware_protocol.md section 6).
#include "stage/fw/firmware_config.hpp"

#include <arpa/inet.h>

#include <string>
#include <string_view>

namespace stage::fw {
namespace {

using core::config::ms_text;

void check_ipv4(core::config::Node& node, std::string_view key, const std::string& host) {
  in_addr addr{};
  if (inet_pton(AF_INET, host.c_str(), &addr) != 1) {
    node.error(key, "'" + host + "' is not an IPv4 address (dotted quad)");
  }
}

// A frame the base times out on must be sent at least twice per timeout, so
// that one lost (or rejected) frame is not a stop.
void check_send_period(core::config::Node& node, std::string_view key, core::Duration period,
                       core::Duration base_timeout, std::string_view what) {
  if (2 * period <= base_timeout) return;
  node.error(key, "value " + ms_text(period) + " is too long: the base " + std::string(what) +
                      " after " + ms_text(base_timeout) +
                      " ms without this frame (docs/firmware_protocol.md section 2), so it must be "
                      "sent at least twice in that time: at most " +
                      ms_text(base_timeout / 2));
}

}  // namespace

void read_config(core::config::Node& node, FirmwareConfig& out) {
  node.get_enum("transport", out.transport,
                {{"socketcan", TransportKind::kSocketCan}, {"udp_tunnel", TransportKind::kUdpTunnel}});
  node.get("can_interface", out.can_interface);
  if (out.can_interface.empty() || out.can_interface.size() > 15) {
    node.error("can_interface", "must be 1..15 characters (a Linux interface name)");
  }

  auto& udp = node.child("udp");
  udp.get("bind_host", out.udp_bind_host);
  udp.get("bind_port", out.udp_bind_port);
  udp.get("peer_host", out.udp_peer_host);
  udp.get("peer_port", out.udp_peer_port, {1, 65535});
  check_ipv4(udp, "bind_host", out.udp_bind_host);
  check_ipv4(udp, "peer_host", out.udp_peer_host);

  node.get_ms("heartbeat_timeout_ms", out.heartbeat_timeout, {10.0, 10000.0});
  node.get_ms("state_timeout_ms", out.state_timeout, {5.0, 10000.0});
  node.get_ms("estop_timeout_ms", out.estop_timeout, {10.0, 10000.0});
  node.get_ms("state_assembly_window_ms", out.state_assembly_window, {0.1, 100.0});
  node.get("max_counter_jump", out.max_counter_jump, {1, 7});
  node.get_enum("estop_reset", out.estop_reset,
                {{"on_release", EStopResetPolicy::kOnRelease}, {"operator", EStopResetPolicy::kOperator}});
  node.get_ms("estop_release_hold_ms", out.estop_release_hold, {0.0, 60000.0});
  node.get_ms("command_period_ms", out.command_period, {1.0, 1000.0});
  node.get_ms("planner_heartbeat_period_ms", out.planner_heartbeat_period, {10.0, 1000.0});
  node.get("rx_batch_frames", out.rx_batch_frames, {1, 256});

  check_send_period(node, "command_period_ms", out.command_period, kBaseCommandTimeout, "stops");
  check_send_period(node, "planner_heartbeat_period_ms", out.planner_heartbeat_period,
                    kBasePlannerHeartbeatTimeout, "makes a controlled stop");
  if (out.state_assembly_window >= out.state_timeout) {
    node.error("state_assembly_window_ms", "must be shorter than state_timeout_ms");
  }
}

}  // namespace stage::fw
