// fw_rx in stage_planner: see stage/app/firmware_component.hpp.
#include "stage/app/firmware_component.hpp"

#include <algorithm>
#include <sstream>
#include <utility>

#include "stage/fw/transport_factory.hpp"

namespace stage::app {

FirmwareComponent::FirmwareComponent(fw::FirmwareConfig config, const Logger& log,
                                     const map::PoseHistoryConfig& history)
    : config_(std::move(config)), log_(log), history_(history), feed_(history_) {}

FirmwareComponent::~FirmwareComponent() {
  request_stop();
  join();
}

void FirmwareComponent::start(ThreadLauncher& launcher) {
  transport_ = fw::make_transport(config_);
  link_ = std::make_unique<fw::BaseLink>(config_);
  rx_ = std::make_unique<fw::FwRx>(*transport_, *link_, config_.rx_batch_frames);
  rx_->set_frame_hook(&PoseFeed::hook, &feed_);
  // Wake often enough to apply the link timeouts and to report alive well
  // inside the thread's liveness deadline.
  const core::Duration poll =
      std::clamp(launcher.row("fw_rx").period, core::from_ms(1), core::from_ms(10));
  fw::FwRx* rx = rx_.get();
  thread_ = launcher.spawn("fw_rx", [rx, poll](std::stop_token stop, Heartbeat alive) {
    while (!stop.stop_requested()) {
      (void)rx->run_once(poll);
      alive(core::MonotonicClock::now());
    }
  });
  started_ = true;
  log_.info(std::string("firmware: ") +
            (config_.transport == fw::TransportKind::kSocketCan ? "SocketCAN " + config_.can_interface
                                                                : std::string("UDP CAN tunnel")) +
            ", fw_rx polling every " + std::to_string(poll.count() / 1000000) + " ms");
}

void FirmwareComponent::request_stop() noexcept { thread_.request_stop(); }

void FirmwareComponent::join() noexcept {
  if (!started_) return;
  try {
    thread_.join();
  } catch (...) {
  }
  started_ = false;
  fw::LinkStatus status{};
  fw::LinkCounters counters{};
  (void)link_->link_box().read(status);
  (void)link_->counters_box().read(counters);
  const map::PoseHistoryCounters h = history_.counters();
  log_.info("fw_rx stats: " + format_status(status, counters) + " poses_recorded=" +
            std::to_string(h.pushed) + " poses_not_finite=" + std::to_string(h.not_finite) +
            " poses_not_newer=" + std::to_string(h.not_newer) +
            " poses_invalid=" + std::to_string(feed_.pose_invalid()));
}

std::string FirmwareComponent::format_status(const fw::LinkStatus& s, const fw::LinkCounters& c) {
  std::uint64_t accepted = 0;
  std::uint64_t rejected = 0;
  for (const auto& k : c.kind) {
    accepted += k.accepted;
    rejected += k.rejected();
  }
  std::ostringstream os;
  os << "link_up=" << s.link_up << " state_fresh=" << s.state_fresh
     << " estop_active=" << s.estop_active << " estop_latched=" << s.estop_latched
     << " frames_accepted=" << accepted << " frames_rejected=" << rejected
     << " unknown_id=" << c.unknown_id << " states_published=" << c.states_published
     << " link_lost=" << c.link_lost << " bus_off_events=" << c.bus_off_events
     << " states_incomplete=" << c.states_incomplete
     << " states_missing_attitude=" << c.states_missing_attitude
     << " base_protocol=" << static_cast<unsigned>(s.base_protocol_version)
     << " protocol_mismatch=" << s.protocol_mismatch;
  // docs/firmware_protocol.md section 4.1: a version 1 base never yields a state.
  if (s.protocol_mismatch) {
    os << " (the base speaks protocol version " << static_cast<unsigned>(s.base_protocol_version)
       << ", this planner needs " << static_cast<unsigned>(fw::kProtocolVersion)
       << ": update the base firmware)";
  }
  return os.str();
}

}  // namespace stage::app
