// The fw_rx thread of DESIGN.md section 3 inside stage_planner: the base
// firmware link (firmware_iface: transport, BaseLink supervision, FwRx loop)
// on the thread-table row "fw_rx". Present when the config has a `firmware:`
// section. The latest robot state and link status are published lock-free
// (link().state_box(), link().link_box()) for the planner and the controller,
// and every complete state with a valid pose goes into the base pose history
// (pose_history(), docs/world_model.md "Pose history and deskew") from
// fw_rx's thread (FwRx frame hook, PoseFeed: no allocation, no lock).
// Not real-time safe itself (main thread); the thread body is.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "stage/app/component.hpp"
#include "stage/app/link_io.hpp"
#include "stage/app/log.hpp"
#include "stage/core/rt_thread.hpp"
#include "stage/fw/base_link.hpp"
#include "stage/fw/can_transport.hpp"
#include "stage/fw/firmware_config.hpp"
#include "stage/fw/fw_rx.hpp"
#include "stage/map/pose_history.hpp"

namespace stage::app {

class FirmwareComponent final : public Component {
 public:
  /// `history`: planner.pose_history (the ring is allocated here).
  FirmwareComponent(fw::FirmwareConfig config, const Logger& log,
                    const map::PoseHistoryConfig& history = {});
  ~FirmwareComponent() override;

  std::string_view name() const noexcept override { return "firmware"; }
  /// Opens the transport (may throw: e.g. no AF_CAN, unknown interface) and
  /// starts fw_rx.
  void start(ThreadLauncher& launcher) override;
  void request_stop() noexcept override;
  /// Joins fw_rx and logs the link's final status and counters.
  void join() noexcept override;
  /// SIGUSR1: asks the link to clear a latched e-stop at fw_rx's next update
  /// (refused and counted while the base still reports it active or stale).
  void on_operator_estop_reset() noexcept override {
    if (link_) link_->request_estop_reset_from_any_thread();
  }

  /// Null before start().
  const fw::BaseLink* link() const noexcept { return link_.get(); }
  /// Null before start(); the controller sends its frames through it.
  fw::CanTransport* transport() noexcept { return transport_.get(); }

  /// The base poses fw_rx records (any thread reads; never null).
  const map::PoseHistory* pose_history() const noexcept { return &history_; }

  static std::string format_status(const fw::LinkStatus& s, const fw::LinkCounters& c);

 private:
  fw::FirmwareConfig config_;
  const Logger& log_;
  std::unique_ptr<fw::CanTransport> transport_;
  std::unique_ptr<fw::BaseLink> link_;
  std::unique_ptr<fw::FwRx> rx_;
  map::PoseHistory history_;
  app::PoseFeed feed_;
  core::RtThread thread_;
  bool started_ = false;
};

}  // namespace stage::app
