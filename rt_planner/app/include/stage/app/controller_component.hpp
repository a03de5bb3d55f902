// The controller thread of DESIGN.md section 3 inside stage_planner: at the
// control rate, reads the base's latest state and link status (fw_rx's
// lock-free boxes) and the current path segment, runs the NMPC tracker and
// the safety supervisor (rt_planner/control), and sends the velocity command
// and the planner heartbeat to the base over the firmware transport
// (firmware_iface PlannerTx). Present when the config has `control:` (and
// `firmware:`). Until the planner produces segments, the segment box stays
// empty: the supervisor holds the robot still (zero command) while the base
// sees a live planner heartbeat. With a mission (planner.mission), the
// planner thread writes the mission's segments into segment_box().
// Not real-time safe itself (main thread); the thread body is.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <string_view>

#include "stage/app/component.hpp"
#include "stage/app/firmware_component.hpp"
#include "stage/app/log.hpp"
#include "stage/control/control_config.hpp"
#include "stage/control/controller_loop.hpp"
#include "stage/control/types.hpp"
#include "stage/core/latest_value.hpp"
#include "stage/core/rt_thread.hpp"
#include "stage/fw/planner_tx.hpp"

namespace stage::app {

class ControllerComponent final : public Component {
 public:
  /// `firmware` must be added to the App before this component.
  ControllerComponent(control::ControlConfig config, FirmwareComponent* firmware,
                      const fw::FirmwareConfig& fw_config, const Logger& log);
  ~ControllerComponent() override;

  std::string_view name() const noexcept override { return "controller"; }
  void start(ThreadLauncher& launcher) override;
  void request_stop() noexcept override;
  /// Joins the thread and logs the loop's counters and tick latency.
  void join() noexcept override;

  /// The planner writes the segment to follow here (any one thread).
  core::LatestValue<control::PathSegment>& segment_box() noexcept { return segment_box_; }

  /// Counters of the command path, written by the controller thread.
  struct TxCounters {
    std::atomic<std::uint64_t> frames_sent{0};
    std::atomic<std::uint64_t> send_failures{0};
  };

  /// What stage_planner --stats-out reports about this thread. Call after
  /// join() (the supervisor mode is the thread's own, not synchronised).
  struct RunStats {
    control::LoopCounters counters{};
    control::SupervisorMode supervisor_mode = control::SupervisorMode::kIdle;
    core::LatencyHistogram::Summary tick{};
    std::uint64_t frames_sent = 0;
    std::uint64_t send_failures = 0;
  };
  RunStats run_stats() const;

 private:
  control::ControlConfig config_;
  FirmwareComponent* firmware_;
  fw::FirmwareConfig fw_config_;
  const Logger& log_;
  std::unique_ptr<control::ControllerLoop> loop_;
  std::unique_ptr<fw::PlannerTx> tx_;
  core::LatestValue<control::PathSegment> segment_box_;
  TxCounters tx_counters_;
  std::atomic<bool> stop_{false};
  core::RtThread thread_;
  bool started_ = false;
};

}  // namespace stage::app
