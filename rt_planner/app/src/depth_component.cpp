// The depth thread in stage_planner: see stage/app/depth_component.hpp.
#include "stage/app/depth_component.hpp"

#include <sys/stat.h>
#include <time.h>

#include <sstream>
#include <stdexcept>
#include <utility>

#include "stage/depth/udp_source.hpp"
#include "stage/traversability/snapshot.hpp"

namespace stage::app {

std::string_view to_string(DepthSourceKind kind) noexcept {
  switch (kind) {
    case DepthSourceKind::kUdp: return "udp";
    case DepthSourceKind::kFolder: return "folder";
    case DepthSourceKind::kRealsense: return "realsense";
  }
  return "?";
}

void read_config(core::config::Node& node, DepthOptions& out) {
  node.get_enum("source", out.source,
                {{"udp", DepthSourceKind::kUdp},
                 {"folder", DepthSourceKind::kFolder},
                 {"realsense", DepthSourceKind::kRealsense}});
  if (node.has("link")) depth::read_config(node.child("link"), out.link);
  if (node.has("camera")) depth::read_config(node.child("camera"), out.camera);
  if (out.source == DepthSourceKind::kFolder) {
    if (!node.has("folder")) {
      node.error("folder", "source folder needs folder: {path: DIR} (docs/depth.md, \"Sources\")");
    } else {
      depth::read_config(node.child("folder"), out.folder);
    }
  } else if (node.has("folder")) {
    depth::read_config(node.child("folder"), out.folder);  // checked, unused
  }
  if (node.has("realsense")) {
    core::config::Node& rs = node.child("realsense");
    if (rs.has("width") || rs.has("height")) {
      rs.error("width", "the stream's size is depth.camera.width x height");
    }
    depth::read_config(rs, out.realsense);
  }
  out.realsense.width = out.camera.width;
  out.realsense.height = out.camera.height;
  node.get_ms("max_pose_wait_ms", out.max_pose_wait, {1.0, 2000.0});
  node.get("snapshot_dir", out.snapshot_dir);
  if (out.source == DepthSourceKind::kUdp &&
      (out.camera.width > out.link.frames.max_width || out.camera.height > out.link.frames.max_height)) {
    node.error("camera", "is larger than link.max_width x link.max_height (" +
                             std::to_string(out.link.frames.max_width) + "x" +
                             std::to_string(out.link.frames.max_height) + ")");
  }
  if (out.source == DepthSourceKind::kRealsense && !depth::realsense_available()) {
    node.error("source", "realsense: this build has no librealsense2 (not a Debian 12 package; "
                         "rebuild with librealsense2 installed, or use source udp or folder)");
  }
}

namespace {

std::unique_ptr<depth::DepthSource> make_source(const DepthOptions& o) {
  switch (o.source) {
    case DepthSourceKind::kUdp: return std::make_unique<depth::UdpDepthSource>(o.link);
    case DepthSourceKind::kFolder: return std::make_unique<depth::FolderDepthSource>(o.folder);
    case DepthSourceKind::kRealsense: return depth::make_realsense_source(o.realsense);
  }
  throw std::runtime_error("depth: unknown source");
}

}  // namespace

DepthComponent::DepthComponent(DepthOptions options, traversability::TraversabilityOptions terrain,
                               const FirmwareComponent* firmware, const Logger& log)
    : options_(std::move(options)), terrain_(std::move(terrain)), firmware_(firmware), log_(log) {}

DepthComponent::~DepthComponent() {
  request_stop();
  join();
}

void DepthComponent::start(ThreadLauncher& launcher) {
  history_ = firmware_ != nullptr ? firmware_->pose_history() : nullptr;
  if (history_ == nullptr) {
    throw std::runtime_error("depth: needs the firmware link's pose history (a firmware: section)");
  }
  source_ = make_source(options_);
  if (const auto* folder = dynamic_cast<const depth::FolderDepthSource*>(source_.get())) {
    options_.camera = folder->intrinsics();  // the recording's intrinsics.yaml
  }
  pipeline_ = std::make_unique<TerrainPipeline>(terrain_, options_.camera);
  const auto& g = pipeline_->grid();
  grid_box_ = std::make_unique<core::TripleBuffer<traversability::TraversabilityGrid>>(g.cells_per_side(),
                                                                                     g.cell_m());
  log_.info("depth: " + source_->describe() + "; camera " + std::to_string(options_.camera.width) + "x" +
            std::to_string(options_.camera.height) + ", grid " + std::to_string(g.cells_per_side()) + "x" +
            std::to_string(g.cells_per_side()) + " cells of " +
            std::to_string(static_cast<int>(g.cell_m() * 1000.0 + 0.5)) + " mm, " +
            (terrain_.profile == traversability::Profile::kAerial ? "aerial" : "legged") + " thresholds");
  thread_ = launcher.spawn("depth", [this](std::stop_token stop, Heartbeat alive) { run(stop, alive); });
  started_ = true;
}

bool DepthComponent::run_once(core::Duration timeout, bool may_wait) noexcept {
  // A held frame waits for the base pose at its exposure: offer it first,
  // without blocking, so that a newer pose from fw_rx lets it through.
  (void)source_->poll(held_ != nullptr ? core::Duration::zero() : timeout);
  bool took = false;
  for (int pass = 0; pass < 2; ++pass) {
    if (held_ == nullptr) held_ = source_->acquire_latest();
    if (held_ == nullptr) return took;
    took = true;
    const FrameOutcome o = pipeline_->offer(held_->view(), *history_, core::MonotonicClock::now(),
                                            options_.max_pose_wait, may_wait);
    if (o == FrameOutcome::kWait) return took;
    source_->release(held_);
    held_ = nullptr;
    if (o == FrameOutcome::kProcessed) {
      (void)grid_box_->write_buffer().copy_from(pipeline_->grid());
      grid_box_->publish();
    }
  }
  return took;
}

void DepthComponent::run(std::stop_token stop, Heartbeat alive) noexcept {
  const core::Duration timeout = core::from_ms(options_.link.poll_timeout_ms);
  // While a frame waits for its pose, poll often (fw_rx records a state every
  // 20 ms); else wait for frames up to the poll timeout.
  const timespec held_poll{0, 2'000'000};
  while (!stop.stop_requested()) {
    (void)run_once(timeout);
    alive(core::MonotonicClock::now());
    if (held_ != nullptr) ::clock_nanosleep(CLOCK_MONOTONIC, 0, &held_poll, nullptr);
  }
  cpu_ns_.store(core::thread_cpu_time().count(), std::memory_order_release);
}

void DepthComponent::request_stop() noexcept { thread_.request_stop(); }

void DepthComponent::join() noexcept {
  if (!started_) return;
  try {
    thread_.join();
  } catch (...) {
  }
  started_ = false;
  // The thread is gone: take what is left without waiting for poses (fw_rx
  // has stopped), so that every frame that arrived is taken or counted.
  for (int i = 0; i < 4 && run_once(core::Duration::zero(), false); ++i) {
  }
  write_snapshots();
  const RunStats s = run_stats();
  std::ostringstream os;
  os << "depth stats: source=" << s.source << " frames=" << s.frames.frames << " taken=" << s.frames.taken
     << " superseded=" << s.frames.superseded << " lost=" << s.frames.lost << " errors=" << s.frames.errors
     << " processed=" << s.terrain.processed << " no_pose=" << s.terrain.no_pose
     << " rejected=" << s.terrain.rejected << " pose_waits=" << s.terrain.waits
     << " grids_published=" << s.grids_published << " cells_flat=" << s.cells_flat
     << " cells_rough=" << s.cells_rough << " cells_step=" << s.cells_step
     << " cells_obstacle=" << s.cells_obstacle;
  log_.info(os.str());
}

void DepthComponent::write_snapshots() noexcept {
  if (options_.snapshot_dir.empty() || !pipeline_) return;
  try {
    ::mkdir(options_.snapshot_dir.c_str(), 0755);
    const std::string cls = options_.snapshot_dir + "/class_image.pgm";
    const std::string grid = options_.snapshot_dir + "/terrain_grid.pgm";
    std::string e;
    if (pipeline_->counters().processed > 0) {
      e = traversability::write_pgm(pipeline_->processor().class_image(), cls);
      if (e.empty()) class_image_path_ = cls;
    }
    std::string e2 = traversability::write_pgm(traversability::grid_class_image(pipeline_->grid()), grid);
    if (e2.empty()) grid_image_path_ = grid;
    if (!e.empty()) log_.warn("depth: snapshot " + e);
    if (!e2.empty()) log_.warn("depth: snapshot " + e2);
  } catch (const std::exception& ex) {
    log_.warn(std::string("depth: snapshots not written: ") + ex.what());
  }
}

DepthComponent::RunStats DepthComponent::run_stats() const {
  RunStats r;
  r.source = std::string(to_string(options_.source));
  if (source_) r.frames = source_->counters();
  if (pipeline_) {
    const auto& g = pipeline_->grid();
    r.terrain = pipeline_->counters();
    r.grid_cells_per_side = g.cells_per_side();
    r.grid_cell_m = g.cell_m();
    r.grid_origin_ix = g.origin().ix;
    r.grid_origin_iy = g.origin().iy;
    r.cells_flat = g.count(traversability::TerrainClass::kFlat);
    r.cells_rough = g.count(traversability::TerrainClass::kRough);
    r.cells_step = g.count(traversability::TerrainClass::kStep);
    r.cells_obstacle = g.count(traversability::TerrainClass::kObstacle);
  }
  if (grid_box_) r.grids_published = grid_box_->published();
  r.class_image_path = class_image_path_;
  r.grid_image_path = grid_image_path_;
  r.cpu_s = static_cast<double>(cpu_ns_.load(std::memory_order_acquire)) * 1e-9;
  return r;
}

}  // namespace stage::app
