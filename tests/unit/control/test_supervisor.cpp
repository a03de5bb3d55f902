// Safety supervisor: each stop cause ends in a controlled stop at the
// configured deceleration within v0/decel + one period, e-stop latches until
// reset, every transition is recorded, and no input (random, NaN, time jumps)
// makes an output exceed the limits.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "stage/control/supervisor.hpp"

namespace stage::control {
namespace {

using stage::core::from_ms;
using stage::core::time_from_ns;

class SupervisorTest : public ::testing::Test {
 protected:
  ControlConfig cfg_;
  Duration period_ = cfg_.period();
  Time now_ = time_from_ns(1'000'000'000);

  SupervisorInputs healthy(const VelocityCommand& cmd) const {
    SupervisorInputs in;
    in.has_state = true;
    in.state_stamp = now_;
    in.has_segment = true;
    in.segment_stamp = now_;
    in.base.link_ok = true;
    in.base.heartbeat_stamp = now_;
    in.requested = cmd;
    return in;
  }

  // Tracks `cmd` until the output has ramped up to it; returns the last output.
  SupervisorOutput cruise(Supervisor& s, const VelocityCommand& cmd) {
    SupervisorOutput out;
    for (int i = 0; i < 200; ++i) {
      now_ += period_;
      out = s.update(now_, healthy(cmd));
    }
    return out;
  }

  static double linear_speed(const VelocityCommand& c) {
    return std::sqrt(c.vx_mps * c.vx_mps + c.vy_mps * c.vy_mps + c.vz_mps * c.vz_mps);
  }

  // Applies `fault` to the healthy inputs each tick and checks the stop.
  void expect_controlled_stop(const std::function<void(SupervisorInputs&)>& fault,
                              TransitionReason expected) {
    Supervisor s(cfg_);
    const VelocityCommand cmd{0.8, 0.3, 0.0, 0.9};
    const SupervisorOutput cruising = cruise(s, cmd);
    ASSERT_EQ(cruising.mode, SupervisorMode::kTracking);
    ASSERT_NEAR(cruising.command.vx_mps, 0.8, 1e-12);
    SupervisorEvent ev;
    while (s.pop_event_from_non_rt(ev)) {
    }
    const double v0 = linear_speed(cruising.command);
    const double w0 = std::abs(cruising.command.yaw_rate_radps);
    const Time fault_time = now_ + period_;
    double v_prev = v0, w_prev = w0;
    int ticks = 0;
    bool saw_stopping = false;
    SupervisorOutput out;
    const double dt = stage::core::to_seconds(period_);
    do {
      now_ += period_;
      SupervisorInputs in = healthy(cmd);
      fault(in);
      out = s.update(now_, in);
      ++ticks;
      saw_stopping |= out.mode == SupervisorMode::kStopping;
      const double v = linear_speed(out.command), w = std::abs(out.command.yaw_rate_radps);
      EXPECT_LE(v, v_prev + 1e-12) << "speed must not increase while stopping";
      EXPECT_GE(v, v_prev - cfg_.supervisor.decel_mps2 * dt - 1e-12) << "deceleration too hard";
      EXPECT_LE(w, w_prev + 1e-12);
      EXPECT_GE(w, w_prev - cfg_.supervisor.yaw_decel_radps2 * dt - 1e-12);
      v_prev = v;
      w_prev = w;
    } while (out.mode != SupervisorMode::kStopped && ticks < 500);
    EXPECT_TRUE(saw_stopping);
    EXPECT_EQ(out.mode, SupervisorMode::kStopped);
    EXPECT_EQ(linear_speed(out.command), 0.0);
    EXPECT_EQ(out.command.yaw_rate_radps, 0.0);
    const double stop_time_s = ticks * dt;
    const double bound_s = std::max(v0 / cfg_.supervisor.decel_mps2, w0 / cfg_.supervisor.yaw_decel_radps2) + dt;
    EXPECT_LE(stop_time_s, bound_s + 1e-9);
    // Events: tracking -> stopping (reason) at the fault, stopping -> stopped.
    std::vector<SupervisorEvent> events;
    while (s.pop_event_from_non_rt(ev)) events.push_back(ev);
    ASSERT_EQ(events.size(), 2U);
    EXPECT_EQ(events[0].from, SupervisorMode::kTracking);
    EXPECT_EQ(events[0].to, SupervisorMode::kStopping);
    EXPECT_EQ(events[0].reason, expected) << to_string(events[0].reason);
    EXPECT_EQ(events[0].time, fault_time);
    EXPECT_EQ(events[1].to, SupervisorMode::kStopped);
    EXPECT_EQ(events[1].reason, TransitionReason::kStopComplete);
    // Holding: more faulty ticks keep zero.
    for (int i = 0; i < 5; ++i) {
      now_ += period_;
      SupervisorInputs in = healthy(cmd);
      fault(in);
      out = s.update(now_, in);
      EXPECT_EQ(out.mode, SupervisorMode::kStopped);
      EXPECT_EQ(linear_speed(out.command), 0.0);
    }
    // The fault clears: tracking resumes, rate limited from zero.
    now_ += period_;
    out = s.update(now_, healthy(cmd));
    EXPECT_EQ(out.mode, SupervisorMode::kTracking);
    EXPECT_EQ(out.reason, TransitionReason::kRecovered);
    EXPECT_NEAR(out.command.vx_mps, cfg_.limits.a_max_mps2 * dt, 1e-12);
  }
};

TEST_F(SupervisorTest, StaleSegmentStopsAtConfiguredDeceleration) {
  expect_controlled_stop([this](SupervisorInputs& in) { in.segment_stamp = now_ - cfg_.supervisor.segment_timeout - from_ms(1); },
                         TransitionReason::kStaleSegment);
}

TEST_F(SupervisorTest, LostHeartbeatStops) {
  expect_controlled_stop([this](SupervisorInputs& in) { in.base.heartbeat_stamp = now_ - cfg_.supervisor.heartbeat_timeout - from_ms(1); },
                         TransitionReason::kLinkLost);
}

TEST_F(SupervisorTest, LinkDownStops) {
  expect_controlled_stop([](SupervisorInputs& in) { in.base.link_ok = false; }, TransitionReason::kLinkLost);
}

TEST_F(SupervisorTest, StaleStateStops) {
  expect_controlled_stop([this](SupervisorInputs& in) { in.state_stamp = now_ - cfg_.supervisor.state_timeout - from_ms(1); },
                         TransitionReason::kStaleState);
}

TEST_F(SupervisorTest, PlannerFaultStops) {
  expect_controlled_stop([](SupervisorInputs& in) { in.base.planner_fault = true; }, TransitionReason::kPlannerFault);
}

TEST_F(SupervisorTest, SolverFailureStops) {
  expect_controlled_stop([](SupervisorInputs& in) { in.solver_ok = false; }, TransitionReason::kSolverFailure);
}

TEST_F(SupervisorTest, NonFiniteCommandStops) {
  expect_controlled_stop([](SupervisorInputs& in) { in.requested.vy_mps = std::numeric_limits<double>::quiet_NaN(); },
                         TransitionReason::kNonFiniteCommand);
}

TEST_F(SupervisorTest, ShutdownStopsAtConfiguredDeceleration) {
  expect_controlled_stop([](SupervisorInputs& in) { in.shutdown = true; }, TransitionReason::kShutdown);
}

TEST_F(SupervisorTest, ShutdownNeverRecovers) {
  Supervisor s(cfg_);
  const VelocityCommand cmd{0.8, 0.0, 0.0, 0.5};
  ASSERT_GT(cruise(s, cmd).command.vx_mps, 0.7);
  SupervisorOutput out{};
  for (int i = 0; i < 500; ++i) {  // 10 s of healthy inputs, still shutting down
    now_ += period_;
    SupervisorInputs in = healthy(cmd);
    in.shutdown = true;
    out = s.update(now_, in);
  }
  EXPECT_EQ(out.mode, SupervisorMode::kStopped);
  EXPECT_EQ(linear_speed(out.command), 0.0);
  EXPECT_EQ(out.command.yaw_rate_radps, 0.0);
}

TEST_F(SupervisorTest, EstopZeroesAtOnceAndLatchesUntilReset) {
  Supervisor s(cfg_);
  const VelocityCommand cmd{0.8, 0.0, 0.0, 0.5};
  ASSERT_GT(cruise(s, cmd).command.vx_mps, 0.7);
  now_ += period_;
  SupervisorInputs in = healthy(cmd);
  in.base.estop = true;
  SupervisorOutput out = s.update(now_, in);
  EXPECT_EQ(out.mode, SupervisorMode::kEstop);
  EXPECT_EQ(out.command.vx_mps, 0.0);
  EXPECT_EQ(out.command.yaw_rate_radps, 0.0);
  // E-stop released but not reset: still latched.
  for (int i = 0; i < 10; ++i) {
    now_ += period_;
    out = s.update(now_, healthy(cmd));
    EXPECT_EQ(out.mode, SupervisorMode::kEstop);
    EXPECT_EQ(out.command.vx_mps, 0.0);
  }
  // Reset while the e-stop is still asserted: ignored.
  now_ += period_;
  in = healthy(cmd);
  in.base.estop = true;
  in.base.estop_reset = true;
  EXPECT_EQ(s.update(now_, in).mode, SupervisorMode::kEstop);
  // Reset with the e-stop released: stopped, then tracking again from zero.
  now_ += period_;
  in = healthy(cmd);
  in.base.estop_reset = true;
  out = s.update(now_, in);
  EXPECT_EQ(out.mode, SupervisorMode::kStopped);
  EXPECT_EQ(out.command.vx_mps, 0.0);
  now_ += period_;
  out = s.update(now_, healthy(cmd));
  EXPECT_EQ(out.mode, SupervisorMode::kTracking);
  EXPECT_NEAR(out.command.vx_mps, cfg_.limits.a_max_mps2 * stage::core::to_seconds(period_), 1e-12);
  std::vector<TransitionReason> reasons;
  SupervisorEvent ev;
  while (s.pop_event_from_non_rt(ev)) reasons.push_back(ev.reason);
  const std::vector<TransitionReason> expected{TransitionReason::kSegmentStarted, TransitionReason::kEstop,
                                               TransitionReason::kEstopReset, TransitionReason::kRecovered};
  EXPECT_EQ(reasons, expected);
}

TEST_F(SupervisorTest, StopRunsToCompletionEvenWhenTheFaultClears) {
  Supervisor s(cfg_);
  const VelocityCommand cmd{0.8, 0.0, 0.0, 0.0};
  cruise(s, cmd);
  now_ += period_;
  SupervisorInputs in = healthy(cmd);
  in.base.planner_fault = true;
  SupervisorOutput out = s.update(now_, in);
  ASSERT_EQ(out.mode, SupervisorMode::kStopping);
  double v_prev = out.command.vx_mps;
  int ticks = 1;
  while (out.mode == SupervisorMode::kStopping && ticks < 200) {
    now_ += period_;
    out = s.update(now_, healthy(cmd));  // fault gone
    ++ticks;
    EXPECT_LE(out.command.vx_mps, v_prev);
    v_prev = out.command.vx_mps;
  }
  EXPECT_EQ(out.mode, SupervisorMode::kStopped);
  EXPECT_EQ(out.command.vx_mps, 0.0);
  EXPECT_GE(ticks, 40);  // 0.8 m/s at 1 m/s^2 in 20 ms ticks: 0.8 s, plus at most one period
  EXPECT_LE(ticks, 41);
}

TEST_F(SupervisorTest, StartsStoppedWithoutLinkAndStaysAtZero) {
  Supervisor s(cfg_);
  now_ += period_;
  SupervisorInputs in;  // nothing yet: no link, no state, no segment
  in.requested = VelocityCommand{0.5, 0.0, 0.0, 0.0};
  SupervisorOutput out = s.update(now_, in);
  EXPECT_EQ(out.command.vx_mps, 0.0);
  now_ += period_;
  out = s.update(now_, in);
  EXPECT_EQ(out.mode, SupervisorMode::kStopped);
  EXPECT_EQ(out.reason, TransitionReason::kStopComplete);
  EXPECT_EQ(out.command.vx_mps, 0.0);
}

TEST_F(SupervisorTest, SegmentCompleteGoesIdleAndRampsDown) {
  Supervisor s(cfg_);
  cruise(s, VelocityCommand{0.5, 0.0, 0.0, 0.0});
  now_ += period_;
  SupervisorInputs in = healthy(VelocityCommand{0.5, 0.0, 0.0, 0.0});
  in.segment_complete = true;
  SupervisorOutput out = s.update(now_, in);
  EXPECT_EQ(out.mode, SupervisorMode::kIdle);
  EXPECT_EQ(out.reason, TransitionReason::kSegmentComplete);
  EXPECT_NEAR(out.command.vx_mps, 0.5 - cfg_.supervisor.decel_mps2 * 0.02, 1e-12);
}

TEST_F(SupervisorTest, OutputsStayWithinLimitsUnderAdversarialInputs) {
  Supervisor s(cfg_);
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> big(-50.0, 50.0);
  std::uniform_int_distribution<int> pick(0, 19);
  std::bernoulli_distribution coin(0.5), rare(0.05);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  auto weird = [&]() {
    switch (pick(rng)) {
      case 0: return nan;
      case 1: return inf;
      case 2: return -inf;
      case 3: return 1e300;
      default: return big(rng);
    }
  };
  const auto& l = cfg_.limits;
  VelocityCommand prev{};
  Time prev_time = now_;
  for (int i = 0; i < 20000; ++i) {
    // Mostly regular ticks, sometimes jumps forward or backward in time.
    const int jump = pick(rng);
    now_ += jump == 0 ? -period_ * 3 : (jump == 1 ? period_ * 50 : period_);
    SupervisorInputs in = healthy(VelocityCommand{weird(), weird(), weird(), weird()});
    in.has_state = !rare(rng);
    in.has_segment = !rare(rng);
    in.segment_complete = rare(rng);
    in.base.link_ok = !rare(rng);
    in.base.estop = rare(rng) && coin(rng);
    in.base.estop_reset = coin(rng);
    in.base.planner_fault = rare(rng);
    in.solver_ok = !rare(rng);
    if (rare(rng)) in.state_stamp = now_ - from_ms(1000);
    const SupervisorOutput out = s.update(now_, in);
    const VelocityCommand& c = out.command;
    ASSERT_TRUE(std::isfinite(c.vx_mps) && std::isfinite(c.vy_mps) && std::isfinite(c.vz_mps) &&
                std::isfinite(c.yaw_rate_radps));
    ASSERT_LE(std::abs(c.vx_mps), l.v_max_mps);
    ASSERT_LE(std::abs(c.vy_mps), l.v_max_mps);
    ASSERT_LE(std::abs(c.vz_mps), l.vz_max_mps);
    ASSERT_LE(std::abs(c.yaw_rate_radps), l.yaw_rate_max_radps);
    if (out.mode != SupervisorMode::kEstop) {
      const double dt = std::clamp(stage::core::to_seconds(now_ - prev_time), 0.0,
                                   4.0 * stage::core::to_seconds(period_));
      const double dv = std::max(l.a_max_mps2, cfg_.supervisor.decel_mps2) * dt + 1e-12;
      const double dw = std::max(l.yaw_acc_max_radps2, cfg_.supervisor.yaw_decel_radps2) * dt + 1e-12;
      ASSERT_LE(std::abs(c.vx_mps - prev.vx_mps), dv) << i;
      ASSERT_LE(std::abs(c.vy_mps - prev.vy_mps), dv) << i;
      ASSERT_LE(std::abs(c.vz_mps - prev.vz_mps), dv) << i;
      ASSERT_LE(std::abs(c.yaw_rate_radps - prev.yaw_rate_radps), dw) << i;
    }
    prev = c;
    prev_time = now_;
  }
  EXPECT_GT(s.transitions(), 100U);
  EXPECT_GT(s.events_dropped(), 0U);  // nobody drained the ring: the oldest were dropped, counted
}

}  // namespace
}  // namespace stage::control
