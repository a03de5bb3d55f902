// stage_planner runs a route mission end to end (docs/mission.md): the real binary
// with config/sim/planner.yaml and --route on a short route, no lidar
// packets at all (the mission update must not wait for a scan). The test
// plays the base over the UDP CAN tunnel (planner 127.0.0.1:47800, base
// :47801), as controller_link_test.cpp does: FakeKinematicBase integrates
// the velocity commands it receives (body-frame vx, vy, yaw rate of a legged
// base, applied at once) and reports its state at 50 Hz, heartbeats at
// 10 Hz and "e-stop released" at 20 Hz. The robot must reach the goal, the
// log must show the mission's state changes, and the --stats-out file must
// hold every documented key with mission_state "complete".
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <string>
#include <variant>

#include "child_process.hpp"
#include "fake_notify_socket.hpp"
#include "stage/fw/codec.hpp"
#include "stage/fw/command_encoder.hpp"
#include "stage/fw/udp_tunnel.hpp"

namespace {

using stage::app::test_support::ChildProcess;
using stage::app::test_support::FakeNotifySocket;
using stage::app::test_support::abstract_socket_name;
using stage::app::test_support::has_line;
using ::testing::HasSubstr;
namespace fw = stage::fw;
namespace core = stage::core;

const std::string kPlanner = std::string(STAGE_BINARY_DIR) + "/bin/stage_planner";
const std::string kSimConfig = std::string(STAGE_SOURCE_DIR) + "/config/sim/planner.yaml";

std::string temp_path(const std::string& name) {
  std::string dir = ::testing::TempDir();
  if (dir.empty() || dir.back() != '/') dir += '/';
  return dir + name;
}

// The base side of the tunnel with a kinematic body: legged (vx, vy, yaw
// rate) or aerial (also vz).
class FakeKinematicBase {
 public:
  explicit FakeKinematicBase(bool aerial = false) : aerial_(aerial) {}

  void run_until(ChildProcess& planner, const std::string& needle, core::Duration timeout) {
    const core::Time start = core::MonotonicClock::now();
    const core::Time deadline = start + timeout;
    core::Time last = start;
    core::Time next_state = start, next_heartbeat = start, next_estop = start;
    std::array<fw::CanFrame, 16> frames{};
    while (core::MonotonicClock::now() < deadline && planner.running() &&
           planner.err().find(needle) == std::string::npos) {
      const core::Time now = core::MonotonicClock::now();
      integrate(core::to_seconds(now - last));
      last = now;
      if (now >= next_state) {
        const fw::StateFrames f = encoder_.state({x_m_, y_m_, true}, {z_m_, yaw_rad_},
                                                 {cmd_.vx_mps, cmd_.vy_mps, cmd_.vz_mps, cmd_.yaw_rate_radps},
                                                 fw::StateAttitude{});
        for (const auto& frame : f.all()) (void)tunnel_.send(frame);
        next_state += core::from_ms(20);
      }
      if (now >= next_heartbeat) {
        fw::BaseHeartbeat hb{};
        hb.mode = fw::BaseMode::kStanding;
        hb.kind = aerial_ ? fw::BaseKind::kAerial : fw::BaseKind::kLegged;
        hb.ready = true;
        hb.motors_powered = true;
        (void)tunnel_.send(encoder_.heartbeat(hb));
        next_heartbeat += core::from_ms(100);
      }
      if (now >= next_estop) {
        (void)tunnel_.send(encoder_.estop(fw::EStop{}));
        next_estop += core::from_ms(50);
      }
      // Wait for the planner's frames until the next state is due (no sleep).
      const core::Duration wait = std::max(core::Duration::zero(), next_state - core::MonotonicClock::now());
      const fw::RxResult r = tunnel_.receive(frames, std::min(wait, core::from_ms(20)));
      for (std::size_t i = 0; i < r.count; ++i) {
        const fw::Decoded d = fw::decode(frames[i]);
        if (d.status != fw::DecodeStatus::kOk) {
          ++bad_frames;
        } else if (d.kind == fw::MessageKind::kPlannerVelocityCmd) {
          cmd_ = std::get<fw::VelocityCommand>(d.message);
          ++commands;
          if (cmd_.vx_mps != 0.0 || cmd_.vy_mps != 0.0 || cmd_.yaw_rate_radps != 0.0) ++moving_commands;
        }
      }
      planner.pump(0);
    }
  }

  double x_m() const { return x_m_; }
  double y_m() const { return y_m_; }
  double z_m() const { return z_m_; }
  int commands = 0;
  int moving_commands = 0;
  int bad_frames = 0;

 private:
  void integrate(double dt) {
    if (!(dt > 0.0) || dt > 0.1) return;  // clamp odd steps (first pass, stalls)
    const double c = std::cos(yaw_rad_), s = std::sin(yaw_rad_);
    x_m_ += (c * cmd_.vx_mps - s * cmd_.vy_mps) * dt;
    y_m_ += (s * cmd_.vx_mps + c * cmd_.vy_mps) * dt;
    if (aerial_) z_m_ += cmd_.vz_mps * dt;
    yaw_rad_ = std::remainder(yaw_rad_ + cmd_.yaw_rate_radps * dt, 2.0 * std::numbers::pi);
  }

  bool aerial_;
  fw::UdpCanTunnel tunnel_{"127.0.0.1", 47801, "127.0.0.1", 47800};
  fw::BaseFrameEncoder encoder_{};
  fw::VelocityCommand cmd_{};
  double x_m_ = 0.0, y_m_ = 0.0, z_m_ = 0.0, yaw_rad_ = 0.0;
};

TEST(StagePlannerRouteMission, RobotOnTheTunnelReachesTheGoalWithoutLidarAndStatsSayComplete) {
  const std::string route = temp_path("route_mission_route.yaml");
  const std::string stats = temp_path("route_mission_stats.json");
  const std::string ckpt = temp_path("route_mission_map.ckpt");
  std::remove(stats.c_str());
  {
    std::ofstream f(route);
    f << "waypoints:\n"
         "  - {x_m: 1.0, y_m: 0.0, z_m: 0.0}\n"
         "  - {x_m: 2.0, y_m: 0.6, z_m: 0.0}\n";
  }
  FakeKinematicBase base;
  FakeNotifySocket notify(abstract_socket_name("route_mission"));
  ChildProcess planner({kPlanner, "--config", kSimConfig, "--route", route, "--stats-out", stats,
                        "--set", "planner.checkpoint_path=" + ckpt, "--set",
                        "planner.resume_from_checkpoint=false", "--set", "logging.level=debug"},
                       {"NOTIFY_SOCKET=" + notify.name()});
  bool ready = false;
  for (int i = 0; i < 50 && !ready && planner.running(); ++i) {
    const auto msg = notify.receive(200);
    if (msg && has_line(*msg, "READY=1")) ready = true;
  }
  ASSERT_TRUE(ready) << planner.err();

  // About 2.2 m at the controller's 0.8 m/s cruise speed: a few seconds.
  base.run_until(planner, "-> complete", core::from_seconds(40.0));
  planner.signal(SIGTERM);
  const int code = planner.wait(10000).value_or(-1);
  const std::string& log = planner.err();
  ASSERT_EQ(code, 0) << log;

  EXPECT_THAT(log, HasSubstr("mission: idle -> running")) << log;
  EXPECT_THAT(log, HasSubstr("mission: running -> complete")) << log;
  EXPECT_THAT(log, HasSubstr("mission: 1/2 waypoints reached, robot at")) << log;  // debug level
  EXPECT_GT(base.moving_commands, 10) << log;
  EXPECT_EQ(base.bad_frames, 0);
  // The goal (2, 0.6) within the mission's default 0.3 m tolerance.
  EXPECT_LT(std::hypot(base.x_m() - 2.0, base.y_m() - 0.6), 0.35) << base.x_m() << " " << base.y_m();

  std::ifstream in(stats);
  ASSERT_TRUE(in.good()) << "no " << stats << "\n" << log;
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* key : {"planner_latency_ms", "planner_cpu_s", "scans_integrated", "scans_no_pose",
                          "mission_state", "waypoints_reached", "route_waypoints", "map_nodes",
                          "frontiers", "controller", "lidar"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  for (const char* key : {"p50", "p99", "max", "count"}) EXPECT_TRUE(j["planner_latency_ms"].contains(key)) << key;
  for (const char* key : {"ticks", "solves", "supervisor_mode"}) EXPECT_TRUE(j["controller"].contains(key)) << key;
  for (const char* key : {"packets", "scans", "drops"}) EXPECT_TRUE(j["lidar"].contains(key)) << key;
  EXPECT_EQ(j["mission_state"], "complete");
  EXPECT_EQ(j["waypoints_reached"], 2);
  EXPECT_EQ(j["route_waypoints"], 2);
  EXPECT_EQ(j["scans_integrated"], 0);  // no lidar: the mission ran anyway
  EXPECT_EQ(j["lidar"]["packets"], 0);
  EXPECT_GT(j["controller"]["ticks"].get<long>(), 0);
  EXPECT_GT(j["controller"]["solves"].get<long>(), 0);
  EXPECT_GT(j["controller"]["segments_loaded"].get<long>(), 0);
  EXPECT_EQ(j["controller"]["solver_failures"], 0);
  EXPECT_GT(j["planner_cpu_s"].get<double>(), 0.0);
  EXPECT_GT(j["planner_iterations"].get<long>(), 0);
}

// The aerial profile (config/sim/planner_aerial.yaml): 3D checks, and a
// first leg of 5 m that takes longer than the controller's 2 s stale-segment
// timeout, so only the mission's re-stamping keeps the robot moving on it.
TEST(StagePlannerRouteMission, AerialRobotFollowsA3DRouteAndReStampingOutlastsTheSegmentTimeout) {
  const std::string route = temp_path("route_mission_aerial.yaml");
  const std::string stats = temp_path("route_mission_aerial_stats.json");
  std::remove(stats.c_str());
  {
    std::ofstream f(route);
    f << "waypoints: [[5.0, 0.0, 1.0], [6.0, 1.0, 1.5, 90]]\n";
  }
  FakeKinematicBase base(true);
  FakeNotifySocket notify(abstract_socket_name("route_mission_aerial"));
  ChildProcess planner({kPlanner, "--config", std::string(STAGE_SOURCE_DIR) + "/config/sim/planner_aerial.yaml",
                        "--route", route, "--stats-out", stats, "--set", "planner.checkpoint_path=",
                        "--set", "planner.mission.goal_tolerance_m=0.25"},
                       {"NOTIFY_SOCKET=" + notify.name()});
  bool ready = false;
  for (int i = 0; i < 50 && !ready && planner.running(); ++i) {
    const auto msg = notify.receive(200);
    if (msg && has_line(*msg, "READY=1")) ready = true;
  }
  ASSERT_TRUE(ready) << planner.err();
  base.run_until(planner, "-> complete", core::from_seconds(60.0));
  planner.signal(SIGTERM);
  const int code = planner.wait(10000).value_or(-1);
  const std::string& log = planner.err();
  ASSERT_EQ(code, 0) << log;
  EXPECT_THAT(log, HasSubstr("mission: running -> complete")) << log;
  EXPECT_LT(std::sqrt(std::pow(base.x_m() - 6.0, 2) + std::pow(base.y_m() - 1.0, 2) +
                      std::pow(base.z_m() - 1.5, 2)),
            0.3)
      << base.x_m() << " " << base.y_m() << " " << base.z_m();
  std::ifstream in(stats);
  ASSERT_TRUE(in.good()) << log;
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["mission_state"], "complete");
  // Re-stamped while on the long leg: more segments written than issued.
  EXPECT_GT(j["segments_written"].get<long>(), j["segments_issued"].get<long>() + 5);
  EXPECT_EQ(j["controller"]["solver_failures"], 0);
}

TEST(StagePlannerRouteMission, BadRouteOrOverrideIsAConfigurationErrorNamingFileAndKey) {
  const std::string route = temp_path("route_mission_bad.yaml");
  {
    std::ofstream f(route);
    f << "waypoints:\n  - {x_m: 1.0, y_m: east, z_m: 0.0}\n";
  }
  ChildProcess check({kPlanner, "--config", kSimConfig, "--route", route, "--check"});
  ASSERT_EQ(check.wait(10000).value_or(-1), 2);
  EXPECT_THAT(check.err(), HasSubstr("route_mission_bad.yaml: waypoints[0].y_m"));

  // A mission without any route file, and a --set of an unknown key.
  ChildProcess no_route({kPlanner, "--config", kSimConfig, "--set", "planner.mission={type: route}", "--check"});
  ASSERT_EQ(no_route.wait(10000).value_or(-1), 2);
  EXPECT_THAT(no_route.err(), HasSubstr("planner.mission: no route_file; give one or --route FILE"));
  ChildProcess bad_set({kPlanner, "--config", kSimConfig, "--set", "planner.checkpoint_pth=/tmp/x", "--check"});
  ASSERT_EQ(bad_set.wait(10000).value_or(-1), 2);
  EXPECT_THAT(bad_set.err(), HasSubstr("planner.yaml: planner.checkpoint_pth: unknown key"));
}

TEST(StagePlannerRouteMission, CheckReportsTheRouteItLoaded) {
  const std::string route = temp_path("route_mission_check.yaml");
  {
    std::ofstream f(route);
    f << "waypoints: [[1, 0, 0], [4, 4, 0]]\n";
  }
  ChildProcess check({kPlanner, "--config", kSimConfig, "--route", route, "--check"});
  ASSERT_EQ(check.wait(10000).value_or(-1), 0) << check.err();
  EXPECT_THAT(check.out(), HasSubstr("route_mission_check.yaml: valid route (2 waypoints, 5.0 m in x, y)"));
}

}  // namespace
