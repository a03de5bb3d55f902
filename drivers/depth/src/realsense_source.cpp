// RealSense depth source: see stage/depth/realsense_source.hpp and
// docs/depth.md "RealSense camera". The class is compiled only with
// librealsense2 (STAGE_HAVE_REALSENSE); it has not been compiled or run on
// the development machine, which has no librealsense2.
#include "stage/depth/realsense_source.hpp"

#include <stdexcept>

#include "stage/depth/wire_format.hpp"

#ifdef STAGE_HAVE_REALSENSE
#include <librealsense2/rs.hpp>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <sstream>

#include "frame_pool.hpp"
#endif

namespace stage::depth {

using core::config::Node;
using core::config::Range;

void read_config(Node& node, RealsenseSourceOptions& out) {
  node.get("serial", out.serial);
  node.get("width", out.width, Range<std::uint32_t>{1U, wire::kMaxSide});
  node.get("height", out.height, Range<std::uint32_t>{1U, wire::kMaxSide});
  node.get("fps", out.fps, Range<std::uint32_t>{1U, 300U});
}

#ifndef STAGE_HAVE_REALSENSE

std::unique_ptr<DepthSource> make_realsense_source(const RealsenseSourceOptions&) {
  throw std::runtime_error(
      "this build has no librealsense2: the realsense depth source is not built "
      "(install librealsense2 and reconfigure, or use the udp or folder source)");
}

#else

namespace {

using core::Duration;

std::int64_t ns_of(const timespec& ts) noexcept {
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

/// CLOCK_MONOTONIC - CLOCK_REALTIME: the monotonic read bracketed by two
/// realtime reads, the tightest of a few tries.
Duration monotonic_minus_realtime() noexcept {
  std::int64_t best_width = INT64_MAX;
  std::int64_t offset = 0;
  for (int i = 0; i < 5; ++i) {
    timespec r0{};
    timespec m{};
    timespec r1{};
    clock_gettime(CLOCK_REALTIME, &r0);
    clock_gettime(CLOCK_MONOTONIC, &m);
    clock_gettime(CLOCK_REALTIME, &r1);
    const std::int64_t width = ns_of(r1) - ns_of(r0);
    if (width < best_width) {
      best_width = width;
      offset = ns_of(m) - (ns_of(r0) + width / 2);
    }
  }
  return Duration{offset};
}

std::runtime_error start_error(const RealsenseSourceOptions& o, const std::string& what) {
  std::ostringstream os;
  os << "realsense depth " << o.width << "x" << o.height << " Z16 at " << o.fps << " Hz"
     << (o.serial.empty() ? "" : " on serial " + o.serial) << ": " << what;
  return std::runtime_error(os.str());
}

}  // namespace

struct RealsenseDepthSource::State {
  RealsenseSourceOptions options;
  rs2::pipeline pipe;
  rs2::pipeline_profile profile;
  DepthIntrinsics intrinsics;
  std::string name;
  std::string serial;
  Duration realtime_to_monotonic{};
  std::unique_ptr<detail::KeepLatestPool> pool;
  bool other_domain_counted = false;

  core::Time stamp_of(const rs2::frame& f) noexcept;
  int take(const rs2::depth_frame& depth) noexcept;
};

core::Time RealsenseDepthSource::State::stamp_of(const rs2::frame& f) noexcept {
  const rs2_timestamp_domain domain = f.get_frame_timestamp_domain();
  if (domain == RS2_TIMESTAMP_DOMAIN_GLOBAL_TIME || domain == RS2_TIMESTAMP_DOMAIN_SYSTEM_TIME) {
    // Both are the host's system clock (CLOCK_REALTIME) in ms.
    const auto realtime_ns = static_cast<std::int64_t>(std::llround(f.get_timestamp() * 1e6));
    return core::time_from_ns(realtime_ns) + realtime_to_monotonic;
  }
  // The device clock cannot be mapped here: stamp at arrival.
  if (!other_domain_counted) {
    other_domain_counted = true;
    pool->count_error();
  }
  return core::MonotonicClock::now();
}

int RealsenseDepthSource::State::take(const rs2::depth_frame& depth) noexcept {
  DepthFrame* out = pool->begin_fill();
  const auto w = static_cast<std::uint32_t>(depth.get_width());
  const auto h = static_cast<std::uint32_t>(depth.get_height());
  if (out == nullptr || w != intrinsics.width || h != intrinsics.height ||
      depth.get_bytes_per_pixel() != 2) {
    pool->count_lost();
    return 0;
  }
  const auto* src = static_cast<const std::uint8_t*>(depth.get_data());
  const auto stride = static_cast<std::size_t>(depth.get_stride_in_bytes());
  for (std::uint32_t y = 0; y < h; ++y) {
    std::memcpy(out->pixels.data() + std::size_t{y} * w, src + y * stride, std::size_t{w} * 2);
  }
  out->seq = static_cast<std::uint32_t>(depth.get_frame_number());
  out->stamp = stamp_of(depth);
  out->intrinsics = intrinsics;
  out->pose = CameraPose{};
  pool->publish(out);
  return 1;
}

RealsenseDepthSource::RealsenseDepthSource(const RealsenseSourceOptions& options)
    : s_(std::make_unique<State>()) {
  if (options.width == 0 || options.height == 0 || options.fps == 0 ||
      options.width > wire::kMaxSide || options.height > wire::kMaxSide) {
    throw std::invalid_argument("RealsenseDepthSource: width, height and fps must be > 0");
  }
  State& s = *s_;
  s.options = options;
  try {
    rs2::config cfg;
    if (!options.serial.empty()) cfg.enable_device(options.serial);
    cfg.enable_stream(RS2_STREAM_DEPTH, static_cast<int>(options.width),
                      static_cast<int>(options.height), RS2_FORMAT_Z16,
                      static_cast<int>(options.fps));
    if (!cfg.can_resolve(s.pipe)) {
      throw start_error(options, "no connected camera offers this stream");
    }
    rs2::device device = cfg.resolve(s.pipe).get_device();
    auto sensor = device.first<rs2::depth_sensor>();
    // Host-clock timestamps (global time domain) so that stamps can be
    // mapped to CLOCK_MONOTONIC.
    if (sensor.supports(RS2_OPTION_GLOBAL_TIME_ENABLED)) {
      sensor.set_option(RS2_OPTION_GLOBAL_TIME_ENABLED, 1.0F);
    }
    const double depth_unit_m = sensor.get_depth_scale();
    s.name = device.get_info(RS2_CAMERA_INFO_NAME);
    s.serial = device.get_info(RS2_CAMERA_INFO_SERIAL_NUMBER);
    s.profile = s.pipe.start(cfg);
    s.realtime_to_monotonic = monotonic_minus_realtime();
    const rs2_intrinsics k =
        s.profile.get_stream(RS2_STREAM_DEPTH).as<rs2::video_stream_profile>().get_intrinsics();
    s.intrinsics.width = static_cast<std::uint32_t>(k.width);
    s.intrinsics.height = static_cast<std::uint32_t>(k.height);
    s.intrinsics.fx = k.fx;
    s.intrinsics.fy = k.fy;
    s.intrinsics.cx = k.ppx;
    s.intrinsics.cy = k.ppy;
    s.intrinsics.depth_unit_m = depth_unit_m;
    // min_range_m / max_range_m keep the D455 defaults (frame.hpp): the
    // camera does not report them.
    if (const char* problem = s.intrinsics.problem()) {
      s.pipe.stop();
      throw start_error(options, std::string("camera reports unusable intrinsics: ") + problem);
    }
  } catch (const rs2::error& e) {
    throw start_error(options, e.get_failed_function() + "(" + e.get_failed_args() + "): " + e.what());
  }
  s.pool = std::make_unique<detail::KeepLatestPool>(s.intrinsics.pixel_count());
}

RealsenseDepthSource::~RealsenseDepthSource() {
  try {
    s_->pipe.stop();
  } catch (...) {  // already stopped or unplugged: nothing to do
  }
}

std::string RealsenseDepthSource::describe() const {
  std::ostringstream os;
  os << "realsense " << s_->name << " serial " << s_->serial << ": depth Z16 "
     << s_->intrinsics.width << "x" << s_->intrinsics.height << " at " << s_->options.fps
     << " Hz, depth unit " << s_->intrinsics.depth_unit_m << " m, fx " << s_->intrinsics.fx;
  return os.str();
}

int RealsenseDepthSource::poll(core::Duration timeout) noexcept {
  State& s = *s_;
  try {
    rs2::frameset frames;
    if (!s.pipe.poll_for_frames(&frames)) {
      const auto wait_ms = std::chrono::ceil<std::chrono::milliseconds>(timeout).count();
      if (wait_ms <= 0 ||
          !s.pipe.try_wait_for_frames(&frames, static_cast<unsigned int>(wait_ms))) {
        return 0;
      }
    }
    // Keep the newest: older framesets still queued are superseded.
    std::uint64_t older = 0;
    rs2::frameset newer;
    while (s.pipe.poll_for_frames(&newer)) {
      frames = newer;
      ++older;
    }
    s.pool->skip(older);
    const rs2::depth_frame depth = frames.get_depth_frame();
    if (!depth) {
      s.pool->count_lost();
      return 0;
    }
    return s.take(depth);
  } catch (...) {  // rs2::error (device lost, ...): counted, the caller retries
    s.pool->count_error();
    return -EIO;
  }
}

const DepthFrame* RealsenseDepthSource::acquire_latest() noexcept {
  return s_->pool->acquire_latest();
}
void RealsenseDepthSource::release(const DepthFrame* frame) noexcept { s_->pool->release(frame); }
DepthSourceCounters RealsenseDepthSource::counters() const noexcept { return s_->pool->counters(); }
const DepthIntrinsics& RealsenseDepthSource::intrinsics() const noexcept { return s_->intrinsics; }

std::unique_ptr<DepthSource> make_realsense_source(const RealsenseSourceOptions& options) {
  return std::make_unique<RealsenseDepthSource>(options);
}

#endif  // STAGE_HAVE_REALSENSE

}  // namespace stage::depth
