// The depth thread of DESIGN.md section 3 inside stage_planner
// (docs/traversability.md "In stage_planner"): takes depth frames from a
// source (stage/depth/source.hpp: the UDP depth link, a recording folder or
// librealsense2 when built), asks fw_rx's base pose history for the camera
// pose at each frame's exposure and runs the traversability core
// (TerrainPipeline, terrain.hpp) on it; after each frame the fused grid is
// published keep-latest (core::TripleBuffer) for the planner thread, which
// reads it by world position. Present when the config has a `depth:`
// section (and `firmware:`, the pose source).
//
// Frames are taken keep-latest: when the thread falls behind, older complete
// frames are dropped and counted by the source (superseded), so every frame
// the source produced is taken or dropped (sent = taken + dropped for a
// numbered sender, DepthSourceCounters). A frame whose stamp is after the
// newest base pose is held and offered again at the next pass until the
// history covers it or depth.max_pose_wait_ms has passed (then counted
// no_pose). The thread body allocates nothing (tested with the allocation
// guard); everything is allocated in start(). At stop (join), the last
// frame's class image and the grid are written to depth.snapshot_dir when it
// is set (docs/traversability.md "Snapshots").
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <string_view>

#include "stage/app/component.hpp"
#include "stage/app/depth_options.hpp"
#include "stage/app/firmware_component.hpp"
#include "stage/app/log.hpp"
#include "stage/app/terrain.hpp"
#include "stage/core/rt_thread.hpp"
#include "stage/core/triple_buffer.hpp"
#include "stage/depth/source.hpp"
#include "stage/traversability/grid.hpp"
#include "stage/traversability/options.hpp"

namespace stage::app {

class DepthComponent final : public Component {
 public:
  /// `firmware`: the pose history's owner; added to the App before this.
  DepthComponent(DepthOptions options, traversability::TraversabilityOptions terrain,
                 const FirmwareComponent* firmware, const Logger& log);
  ~DepthComponent() override;

  std::string_view name() const noexcept override { return "depth"; }
  /// Opens the source (may throw with a message naming it), allocates the
  /// pipeline and the grid hand-over, starts "depth".
  void start(ThreadLauncher& launcher) override;
  void request_stop() noexcept override;
  /// Joins the thread, logs the counters, writes the snapshots.
  void join() noexcept override;

  /// The fused grid, keep-latest, for the planner thread (its one reader).
  /// Null before start().
  core::TripleBuffer<traversability::TraversabilityGrid>* grid_box() noexcept { return grid_box_.get(); }

  /// Runs the thread's loop body once (a poll of up to `timeout`, then the
  /// newest frame; `may_wait` false at stop: no waiting for a newer pose).
  /// True when a frame was taken. Real-time safe.
  bool run_once(core::Duration timeout, bool may_wait = true) noexcept;

  struct RunStats {
    std::string source;                 ///< "udp", "folder", "realsense"
    depth::DepthSourceCounters frames{};  ///< produced / taken / dropped by the source
    TerrainCounters terrain{};          ///< what became of the frames taken
    std::uint64_t grids_published = 0;
    std::uint32_t grid_cells_per_side = 0;
    double grid_cell_m = 0.0;
    /// The grid window's lower-left world cell at stop and the class counts.
    std::int32_t grid_origin_ix = 0;
    std::int32_t grid_origin_iy = 0;
    std::uint32_t cells_flat = 0, cells_rough = 0, cells_step = 0, cells_obstacle = 0;
    std::string class_image_path;  ///< written snapshots ("" when none)
    std::string grid_image_path;
    double cpu_s = 0.0;
  };
  /// After join().
  RunStats run_stats() const;

  const TerrainPipeline* pipeline() const noexcept { return pipeline_.get(); }
  const depth::DepthSource* source() const noexcept { return source_.get(); }

 private:
  void run(std::stop_token stop, Heartbeat alive) noexcept;
  void write_snapshots() noexcept;

  DepthOptions options_;
  traversability::TraversabilityOptions terrain_;
  const FirmwareComponent* firmware_;
  const Logger& log_;
  const map::PoseHistory* history_ = nullptr;
  std::unique_ptr<depth::DepthSource> source_;
  std::unique_ptr<TerrainPipeline> pipeline_;
  std::unique_ptr<core::TripleBuffer<traversability::TraversabilityGrid>> grid_box_;
  const depth::DepthFrame* held_ = nullptr;  ///< a frame waiting for a newer base pose
  core::RtThread thread_;
  bool started_ = false;
  std::string class_image_path_, grid_image_path_;
  std::atomic<std::int64_t> cpu_ns_{0};
};

}  // namespace stage::app
