// The controller thread in stage_planner: see stage/app/controller_component.hpp.
#include "stage/app/controller_component.hpp"
#include "stage/app/link_io.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <utility>

#include "stage/control/controller_thread.hpp"

namespace stage::app {
namespace {

// Controller-thread source: fw_rx's boxes converted to the control types, the
// segment box, the process's stop and fault flags, and the thread's liveness
// report. Real-time safe.
class FirmwareSource {
 public:
  FirmwareSource(const fw::BaseLink& link, const core::LatestValue<control::PathSegment>& segments,
                 Heartbeat alive, const std::atomic<bool>& shutdown,
                 const std::atomic<bool>& planner_fault) noexcept
      : link_(link), segments_(segments), alive_(alive), shutdown_(shutdown), planner_fault_(planner_fault) {}

  control::LoopInputs read(core::Time now) noexcept {
    alive_(now);
    fw::RobotState s{};
    const bool state_new = link_.state_box().read(s);
    fw::LinkStatus ls{};
    if (link_.link_box().read(ls)) link_status_ = ls;
    if (segments_.read(segment_)) have_segment_ = true;
    const ProcessSignals process{planner_fault_.load(std::memory_order_acquire),
                                 shutdown_.load(std::memory_order_acquire)};
    return inputs_.read(state_new, s, link_status_, have_segment_ ? &segment_ : nullptr, process);
  }

 private:
  const fw::BaseLink& link_;
  const core::LatestValue<control::PathSegment>& segments_;
  Heartbeat alive_;
  const std::atomic<bool>& shutdown_;
  const std::atomic<bool>& planner_fault_;
  LinkInputs inputs_;
  fw::LinkStatus link_status_{};
  control::PathSegment segment_{};
  bool have_segment_ = false;
};

// Controller-thread sink: the command and the planner heartbeat, on the
// firmware schedule (PlannerTx), through the transport; the feedback box;
// the end of the orderly stop (robot at rest, or stop_bound passed) and the
// final frames. Real-time safe.
class FirmwareSink {
 public:
  struct Flags {
    const std::atomic<bool>& shutdown;
    const std::atomic<bool>& planner_fault;
    std::atomic<bool>& done;
  };
  FirmwareSink(fw::PlannerTx& tx, fw::CanTransport& transport, core::Time start,
               ControllerComponent::TxCounters& counters,
               core::LatestValue<ControllerFeedback>& feedback, Flags flags,
               core::Duration stop_bound) noexcept
      : tx_(tx), transport_(transport), start_(start), counters_(counters), feedback_(feedback),
        flags_(flags), stop_bound_(stop_bound) {}

  void write(core::Time now, const control::TickOutput& out) noexcept {
    std::array<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> frames{};
    const bool fault = flags_.planner_fault.load(std::memory_order_acquire);
    send(frames, tick_frames(tx_, now, start_, out, frames, fault));
    feedback_.write_from_rt(ControllerFeedback::from(now, out));
    if (!flags_.shutdown.load(std::memory_order_acquire)) return;
    if (!stopping_) {
      stopping_ = true;
      stop_since_ = now;
    }
    const control::VelocityCommand& c = out.command;
    const bool zero = c.vx_mps == 0.0 && c.vy_mps == 0.0 && c.vz_mps == 0.0 && c.yaw_rate_radps == 0.0;
    const bool at_rest = zero && (out.mode == control::SupervisorMode::kStopped ||
                                  out.mode == control::SupervisorMode::kEstop);
    if (at_rest) {
      counters_.stop_ramp_ns.store((now - stop_since_).count(), std::memory_order_relaxed);
      flags_.done.store(true, std::memory_order_release);
    } else if (now - stop_since_ > stop_bound_) {
      counters_.stop_timeouts.fetch_add(1, std::memory_order_relaxed);
      flags_.done.store(true, std::memory_order_release);
    }
  }

  /// After the loop: the zero command and the stopping heartbeat.
  void write_final(core::Time now) noexcept {
    std::array<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick> frames{};
    const bool fault = flags_.planner_fault.load(std::memory_order_acquire);
    const std::size_t ok = send(frames, final_frames(tx_, now, start_, fault, frames));
    counters_.final_frames_sent.fetch_add(ok, std::memory_order_relaxed);
  }

 private:
  std::size_t send(const std::array<fw::CanFrame, fw::PlannerTx::kMaxFramesPerTick>& frames,
                   std::size_t n) noexcept {
    std::size_t ok = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (transport_.send(frames[i]) == fw::TxStatus::kOk) {
        counters_.frames_sent.fetch_add(1, std::memory_order_relaxed);
        ++ok;
      } else {
        counters_.send_failures.fetch_add(1, std::memory_order_relaxed);
      }
    }
    return ok;
  }

  fw::PlannerTx& tx_;
  fw::CanTransport& transport_;
  core::Time start_;
  ControllerComponent::TxCounters& counters_;
  core::LatestValue<ControllerFeedback>& feedback_;
  Flags flags_;
  core::Duration stop_bound_;
  bool stopping_ = false;
  core::Time stop_since_{};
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
  const core::Duration bound = stop_bound();
  thread_ = launcher.spawn("controller", [this, link, transport, bound](std::stop_token, Heartbeat alive) {
    FirmwareSource source(*link, segment_box_, alive, shutdown_, planner_fault_);
    const core::Time first = core::MonotonicClock::now() + loop_->period();
    FirmwareSink sink(*tx_, *transport, first, tx_counters_, feedback_box_,
                      {shutdown_, planner_fault_, done_}, bound);
    (void)control::run_controller(*loop_, source, sink, done_, 0, first);
    sink.write_final(core::MonotonicClock::now());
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
  const std::int64_t ramp_ns = tx_counters_.stop_ramp_ns.load();
  r.stop_ramp_ms = ramp_ns < 0 ? -1.0 : static_cast<double>(ramp_ns) / 1e6;
  r.stop_timeouts = tx_counters_.stop_timeouts.load();
  r.final_frames_sent = tx_counters_.final_frames_sent.load();
  return r;
}

core::Duration ControllerComponent::stop_bound() const noexcept {
  const control::ControlLimits& l = config_.limits;
  const control::SupervisorOptions& s = config_.supervisor;
  // The fastest the limits allow (per axis: vx, vy and vz at their bounds).
  const double v = std::sqrt(2.0 * l.v_max_mps * l.v_max_mps + l.vz_max_mps * l.vz_max_mps);
  const double ramp_s = std::max(v / s.decel_mps2, l.yaw_rate_max_radps / s.yaw_decel_radps2);
  return core::from_seconds(ramp_s) + 10 * config_.period();
}

void ControllerComponent::request_stop() noexcept {
  shutdown_.store(true, std::memory_order_release);
  thread_.request_stop();
}

void ControllerComponent::on_process_fault() noexcept {
  planner_fault_.store(true, std::memory_order_release);
}

void ControllerComponent::join() noexcept {
  if (!started_) return;
  try {
    thread_.join();
  } catch (...) {
  }
  started_ = false;
  const std::int64_t ramp_ns = tx_counters_.stop_ramp_ns.load();
  if (ramp_ns >= 0) {
    log_.info("controller: robot at rest " + std::to_string(ramp_ns / 1'000'000) +
              " ms after the stop request; zero command and stopping heartbeat sent (" +
              std::to_string(tx_counters_.final_frames_sent.load()) + " frames)");
  } else if (tx_counters_.stop_timeouts.load() > 0) {
    log_.warn("controller: the robot did not come to rest within " +
              std::to_string(stop_bound().count() / 1'000'000) +
              " ms of the stop request (supervisor mode " +
              std::string(control::to_string(loop_->supervisor().mode())) +
              "); zero command and stopping heartbeat sent");
  }
  const control::LoopCounters c = loop_->counters();
  const auto lat = loop_->latency().summary();
  std::ostringstream os;
  os << "controller stats: ticks=" << c.ticks << " solves=" << c.solves
     << " solver_failures=" << c.solver_failures << " deadline_misses=" << c.deadline_misses
     << " overruns=" << c.overruns << " late_starts=" << c.late_starts
     << " segments_loaded=" << c.segments_loaded
     << " segments_rejected=" << c.segments_rejected << " reversal_brakes=" << c.reversal_brakes
     << " supervisor_mode=" << control::to_string(loop_->supervisor().mode())
     << " frames_sent=" << tx_counters_.frames_sent.load()
     << " send_failures=" << tx_counters_.send_failures.load()
     << " tick_p50_us=" << core::to_us(lat.p50) << " tick_p99_us=" << core::to_us(lat.p99)
     << " tick_max_us=" << core::to_us(lat.max);
  log_.info(os.str());
}

void ControllerComponent::on_supervise(core::Time /*now*/) noexcept {
  if (!loop_) return;
  control::SupervisorEvent e{};
  try {
    while (loop_->supervisor().pop_event_from_non_rt(e)) {
      ++events_logged_;
      const bool bad = e.to == control::SupervisorMode::kEstop || e.to == control::SupervisorMode::kStopping;
      log_.log(bad ? LogLevel::kWarn : LogLevel::kInfo,
               "controller: supervisor " + std::string(control::to_string(e.from)) + " -> " +
                   std::string(control::to_string(e.to)) + " (" + std::string(control::to_string(e.reason)) + ")");
    }
  } catch (...) {
    // Out of memory while logging: the events stay counted by the ring.
  }
}

}  // namespace stage::app
