// FirmwareConfig loading (docs/firmware_protocol.md section 6): defaults,
// every key, range and type errors, unknown keys, send periods against the
// base's timeouts.
#include <gtest/gtest.h>

#include <string>

#include "stage/core/config.hpp"
#include "stage/fw/firmware_config.hpp"

namespace stage::fw {
namespace {

FirmwareConfig load(const std::string& yaml) {
  FirmwareConfig c{};
  core::config::load_string(yaml, "test.yaml", [&](core::config::Node& n) { read_config(n, c); });
  return c;
}

std::string error_of(const std::string& yaml) {
  try {
    (void)load(yaml);
  } catch (const core::config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(FirmwareConfig, EmptyFileKeepsDefaults) {
  const FirmwareConfig c = load("{}");
  EXPECT_EQ(c.transport, TransportKind::kSocketCan);
  EXPECT_EQ(c.can_interface, "can0");
  EXPECT_EQ(c.heartbeat_timeout, core::from_ms(300));
  EXPECT_EQ(c.state_timeout, core::from_ms(100));
  EXPECT_EQ(c.command_period, core::from_ms(20));
}

TEST(FirmwareConfig, ReadsEveryKey) {
  const FirmwareConfig c = load(R"(
transport: udp_tunnel
can_interface: vcan0
udp: {bind_host: 127.0.0.1, bind_port: 0, peer_host: 127.0.0.2, peer_port: 5000}
heartbeat_timeout_ms: 250
state_timeout_ms: 60
estop_timeout_ms: 150
state_assembly_window_ms: 5
max_counter_jump: 2
command_period_ms: 10
planner_heartbeat_period_ms: 50
rx_batch_frames: 16
)");
  EXPECT_EQ(c.transport, TransportKind::kUdpTunnel);
  EXPECT_EQ(c.can_interface, "vcan0");
  EXPECT_EQ(c.udp_bind_port, 0);
  EXPECT_EQ(c.udp_peer_host, "127.0.0.2");
  EXPECT_EQ(c.udp_peer_port, 5000);
  EXPECT_EQ(c.heartbeat_timeout, core::from_ms(250));
  EXPECT_EQ(c.state_timeout, core::from_ms(60));
  EXPECT_EQ(c.estop_timeout, core::from_ms(150));
  EXPECT_EQ(c.state_assembly_window, core::from_ms(5));
  EXPECT_EQ(c.max_counter_jump, 2);
  EXPECT_EQ(c.command_period, core::from_ms(10));
  EXPECT_EQ(c.planner_heartbeat_period, core::from_ms(50));
  EXPECT_EQ(c.rx_batch_frames, 16u);
}

TEST(FirmwareConfig, ReportsBadValuesWithTheirKeys) {
  const std::string e = error_of(R"(
transport: canfd
heartbeat_timeout_ms: 0
max_counter_jump: 9
udp: {peer_host: robot.local, peer_port: 0}
can_interface: an_interface_name_too_long
state_timeout_ms: 20
state_assembly_window_ms: 30
bogus_key: 1
)");
  EXPECT_NE(e.find("transport"), std::string::npos) << e;
  EXPECT_NE(e.find("heartbeat_timeout_ms"), std::string::npos) << e;
  EXPECT_NE(e.find("max_counter_jump"), std::string::npos) << e;
  EXPECT_NE(e.find("peer_host"), std::string::npos) << e;
  EXPECT_NE(e.find("peer_port"), std::string::npos) << e;
  EXPECT_NE(e.find("can_interface"), std::string::npos) << e;
  EXPECT_NE(e.find("state_assembly_window_ms"), std::string::npos) << e;
  EXPECT_NE(e.find("bogus_key"), std::string::npos) << e;
}

TEST(FirmwareConfig, SendPeriodsLeaveTwoFramesPerBaseTimeout) {
  // The base stops 200 ms after the last command and makes a controlled stop
  // 300 ms after the last planner heartbeat (section 2).
  EXPECT_EQ(error_of("command_period_ms: 100\nplanner_heartbeat_period_ms: 150\n"), "");
  const std::string e = error_of("command_period_ms: 101\nplanner_heartbeat_period_ms: 151\n");
  EXPECT_NE(e.find("test.yaml: command_period_ms: value 101 is too long: the base stops after 200 ms"),
            std::string::npos) << e;
  EXPECT_NE(e.find("at most 100"), std::string::npos) << e;
  EXPECT_NE(e.find("test.yaml: planner_heartbeat_period_ms: value 151 is too long: the base makes a "
                   "controlled stop after 300 ms"),
            std::string::npos) << e;
  EXPECT_NE(e.find("at most 150"), std::string::npos) << e;
}

}  // namespace
}  // namespace stage::fw
