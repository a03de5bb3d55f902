// The controller thread in stage_planner: see stage/app/controller_component.hpp.
#include "stage/app/controller_component.hpp"
#include "stage/app/link_io.hpp"

#include <array>
#include <sstream>
#include <utility>

#include "stage/control/controller_thread.hpp"

namespace stage::app {
namespace {

// Controller-thread source: fw_rx's boxes converted to the control types, the
// segment box, and the thread's liveness report. Real-time safe.
class FirmwareSource {
 public:
  FirmwareSource(const fw::BaseLink& link, const core::LatestValue<control::PathSegment>& segments,
                 Heartbeat alive) noexcept
      : link_(link), segments_(segments), alive_(alive) {}

  control::LoopInputs read(core::Time now) noexcept {
    alive_(now);
    fw::RobotState s{};
    const bool state_new = link_.state_box().read(s);
    fw::LinkStatus ls{};
    if (link_.link_box().read(ls)) link_status_ = ls;
    if (segments_.read(segment_)) have_segment_ = true;
    return inputs_.read(state_new, s, link_status_, have_segment_ ? &segment_ : nullptr);
  }

 private:
  const fw::BaseLink& link_;
  const core::LatestValue<control::PathSegment>& segments_;
  Heartbeat alive_;
  LinkInputs inputs_;
  fw::LinkStatus link_status_{};
  control::PathSegment segment_{};
  bool have_segment_ = false;
};

// Controller-thread sink: the command and the planner heartbeat, on the
// firmware schedule (PlannerTx), through the transport. Real-time safe.
class FirmwareSink {
 public:
  FirmwareSink(fw::PlannerTx& tx, fw::CanTransport& transport, core::Time start,
               ControllerComponent::TxCounters& counters) noexcept
      : tx_(tx), transport_(transport), start_(start), counters_(counters) {}

  void write(core::Time now, const control::TickOutput& out) noexcept {
    std::array<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> frames{};
    const std::size_t n = tick_frames(tx_, now, start_, out, frames);
    for (std::size_t i = 0; i < n; ++i) {
      if (transport_.send(frames[i]) == fw::TxStatus::kOk) {
        counters_.frames_sent.fetch_add(1, std::memory_order_relaxed);
      } else {
        counters_.send_failures.fetch_add(1, std::memory_order_relaxed);
      }
    }
  }

 private:
  fw::PlannerTx& tx_;
  fw::CanTransport& transport_;
  core::Time start_;
  ControllerComponent::TxCounters& counters_;
};

}  // namespace

ControllerComponent::ControllerComponent(control::ControlConfig config,
                                         FirmwareComponent* firmware,
                                         const fw::FirmwareConfig& fw_config, const Logger& log)
    : config_(std::move(config)), firmware_(firmware), fw_config_(fw_config), log_(log) {}

ControllerComponent::~ControllerComponent() {
  request_stop();
  join();
}

void ControllerComponent::start(ThreadLauncher& launcher) {
  if (firmware_ == nullptr || firmware_->link() == nullptr || firmware_->transport() == nullptr) {
    throw std::runtime_error("controller: needs the firmware link (a firmware: section)");
  }
  loop_ = std::make_unique<control::ControllerLoop>(config_);
  tx_ = std::make_unique<fw::PlannerTx>(fw_config_);
  const fw::BaseLink* link = firmware_->link();
  fw::CanTransport* transport = firmware_->transport();
  thread_ = launcher.spawn("controller", [this, link, transport](std::stop_token, Heartbeat alive) {
    FirmwareSource source(*link, segment_box_, alive);
    const core::Time first = core::MonotonicClock::now() + loop_->period();
    FirmwareSink sink(*tx_, *transport, first, tx_counters_);
    (void)control::run_controller(*loop_, source, sink, stop_, 0, first);
  });
  started_ = true;
  log_.info("controller: " + std::to_string(static_cast<int>(config_.rate_hz)) +
            " Hz NMPC tracker, commands to the base through the firmware transport");
}

ControllerComponent::RunStats ControllerComponent::run_stats() const {
  RunStats r;
  if (loop_) {
    r.counters = loop_->counters();
    r.supervisor_mode = loop_->supervisor().mode();
    r.tick = loop_->latency().summary();
  }
  r.frames_sent = tx_counters_.frames_sent.load();
  r.send_failures = tx_counters_.send_failures.load();
  return r;
}

void ControllerComponent::request_stop() noexcept {
  stop_.store(true, std::memory_order_release);
  thread_.request_stop();
}

void ControllerComponent::join() noexcept {
  if (!started_) return;
  try {
    thread_.join();
  } catch (...) {
  }
  started_ = false;
  const control::LoopCounters c = loop_->counters();
  const auto lat = loop_->latency().summary();
  std::ostringstream os;
  os << "controller stats: ticks=" << c.ticks << " solves=" << c.solves
     << " solver_failures=" << c.solver_failures << " deadline_misses=" << c.deadline_misses
     << " overruns=" << c.overruns << " late_starts=" << c.late_starts
     << " segments_loaded=" << c.segments_loaded
     << " segments_rejected=" << c.segments_rejected
     << " supervisor_mode=" << control::to_string(loop_->supervisor().mode())
     << " frames_sent=" << tx_counters_.frames_sent.load()
     << " send_failures=" << tx_counters_.send_failures.load()
     << " tick_p50_us=" << core::to_us(lat.p50) << " tick_p99_us=" << core::to_us(lat.p99)
     << " tick_max_us=" << core::to_us(lat.max);
  log_.info(os.str());
}

}  // namespace stage::app
