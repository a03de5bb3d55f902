// Recording folder replay and writer: see stage/depth/folder_source.hpp and
// docs/depth.md "Recording folder".
#include "stage/depth/folder_source.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "frame_pool.hpp"
#include "png16.hpp"
#include "stage/depth/wire_format.hpp"

namespace stage::depth {

using core::Duration;
using core::Time;
using core::config::Node;
using core::config::Range;

namespace {

/// Lap of a one-frame list in loop mode (before rate_scale).
constexpr Duration kOneFrameLap = std::chrono::milliseconds(100);
/// Largest depth PNG accepted in a list [bytes] (an uncompressed 8192 x 8192
/// Z16 image is 128 MiB).
constexpr std::size_t kMaxFileBytes = std::size_t{256} << 20U;

std::string join(const std::string& folder, const std::string& name) {
  return (std::filesystem::path(folder) / name).string();
}

/// The shortest text that reads back as the same double.
std::string shortest(double v) {
  char text[32];
  const auto result = std::to_chars(text, text + sizeof text, v);
  return {text, result.ptr};
}

void sleep_until(Time wake) noexcept {
  const timespec ts = core::to_timespec(wake);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

const char* errno_text(int e) noexcept {
  const char* text = strerrordesc_np(e);  // static text, no allocation
  return text != nullptr ? text : "I/O error";
}

void read_intrinsics_keys(Node& n, DepthIntrinsics& k) {
  for (const char* key : {"width", "height", "fx", "fy", "cx", "cy", "depth_unit_m"}) n.require(key);
  n.get("width", k.width, Range<std::uint32_t>{1U, wire::kMaxSide});
  n.get("height", k.height, Range<std::uint32_t>{1U, wire::kMaxSide});
  n.get("fx", k.fx);
  n.get("fy", k.fy);
  n.get("cx", k.cx);
  n.get("cy", k.cy);
  n.get("depth_unit_m", k.depth_unit_m);
  n.get("min_range_m", k.min_range_m);
  n.get("max_range_m", k.max_range_m);
  if (const char* problem = k.problem()) n.error(problem);
}

struct Entry {
  std::string path;    // FOLDER/FILE
  double timestamp_ms;  // camera clock
  Duration offset{};    // (t_i - t_0) / rate_scale
};

/// Parses FOLDER/timestamps.txt; throws std::runtime_error "FILE:LINE: ...".
std::vector<Entry> read_timestamps(const std::string& folder, std::size_t& largest_file) {
  const std::string list = join(folder, kFolderTimestampsFile);
  std::ifstream in(list);
  if (!in) throw std::runtime_error(list + ": cannot open: " + std::strerror(errno));
  std::vector<Entry> entries;
  largest_file = 0;
  std::string line;
  for (std::size_t number = 1; std::getline(in, line); ++number) {
    const auto fail = [&](const std::string& what) {
      throw std::runtime_error(list + ":" + std::to_string(number) + ": " + what);
    };
    std::istringstream fields(line);
    std::string name;
    std::string stamp;
    std::string extra;
    if (!(fields >> name) || name[0] == '#') continue;  // blank or comment
    if (!(fields >> stamp) || (fields >> extra)) {
      fail("want `FILE TIMESTAMP_MS`, got '" + line + "'");
    }
    double t = 0.0;
    const auto [end, ec] = std::from_chars(stamp.data(), stamp.data() + stamp.size(), t);
    if (ec != std::errc{} || end != stamp.data() + stamp.size() || !std::isfinite(t)) {
      fail("'" + stamp + "' is not a timestamp in ms");
    }
    if (!entries.empty() && !(t > entries.back().timestamp_ms)) {
      fail("timestamp " + stamp + " ms is not after the previous frame's");
    }
    Entry e{join(folder, name), t, {}};
    struct ::stat st{};
    if (::stat(e.path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) {
      fail(e.path + " does not exist (or is not a file)");
    }
    if (static_cast<std::size_t>(st.st_size) > kMaxFileBytes) fail(e.path + " is larger than 256 MiB");
    largest_file = std::max(largest_file, static_cast<std::size_t>(st.st_size));
    entries.push_back(std::move(e));
  }
  if (in.bad()) throw std::runtime_error(list + ": read error");
  if (entries.empty()) throw std::runtime_error(list + ": lists no frames");
  return entries;
}

}  // namespace

void read_config(Node& node, FolderSourceOptions& out) {
  node.require("path");
  node.get("path", out.path);
  node.get("loop", out.loop);
  node.get("realtime", out.realtime);
  node.get("rate_scale", out.rate_scale, Range<double>{0.001, 1000.0});
  if (node.has("path") && out.path.empty()) node.error("path", "must not be empty");
}

// ---- FolderDepthSource --------------------------------------------------------

struct FolderDepthSource::State {
  State(const FolderSourceOptions& o, DepthIntrinsics k, std::vector<Entry> list,
        std::size_t largest_file)
      : options(o),
        intrinsics(k),
        entries(std::move(list)),
        pool(k.pixel_count()),
        file(std::max<std::size_t>(largest_file, 1)),
        decoder(k.width) {}

  FolderSourceOptions options;
  DepthIntrinsics intrinsics;
  std::vector<Entry> entries;
  Duration lap{};
  detail::KeepLatestPool pool;
  std::vector<std::uint8_t> file;
  detail::Png16Decoder decoder;

  bool started = false;
  bool finished = false;
  Time start{};
  std::size_t next = 0;    // index of the next frame to produce
  std::uint64_t lap_index = 0;
  char problem[320] = {};

  Time due(std::size_t index, std::uint64_t lap_of) const noexcept {
    return start + lap * static_cast<std::int64_t>(lap_of) + entries[index].offset;
  }
  /// Whether a frame follows `next` (in this lap or the next one).
  bool has_successor() const noexcept { return options.loop || next + 1 < entries.size(); }
  Time successor_due() const noexcept {
    return next + 1 < entries.size() ? due(next + 1, lap_index) : due(0, lap_index + 1);
  }
  void advance() noexcept {
    if (++next < entries.size()) return;
    if (options.loop) {
      next = 0;
      ++lap_index;
    } else {
      finished = true;
    }
  }
  void set_problem(const std::string& path, const char* what) noexcept {
    std::snprintf(problem, sizeof problem, "%s: %s", path.c_str(), what);
  }
  /// Reads `path` into `file`; the byte count or -errno.
  long read_file(const std::string& path) noexcept;
  int produce() noexcept;
};

long FolderDepthSource::State::read_file(const std::string& path) noexcept {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return -errno;
  struct ::stat st{};
  long result = 0;
  if (::fstat(fd, &st) != 0) {
    result = -errno;
  } else if (static_cast<std::size_t>(st.st_size) > file.size()) {
    result = -EFBIG;  // grew after the constructor sized the buffer
  } else {
    const auto want = static_cast<std::size_t>(st.st_size);
    std::size_t got = 0;
    while (got < want) {
      const ssize_t n = ::read(fd, file.data() + got, want - got);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        result = -errno;
        break;
      }
      if (n == 0) break;  // shrank: the decoder sees a truncated file
      got += static_cast<std::size_t>(n);
    }
    if (result == 0) result = static_cast<long>(got);
  }
  ::close(fd);
  return result;
}

int FolderDepthSource::State::produce() noexcept {
  const Entry& entry = entries[next];
  const Time stamp = due(next, lap_index);
  const auto seq = static_cast<std::uint32_t>(lap_index * entries.size() + next);
  advance();
  DepthFrame* frame = pool.begin_fill();
  if (frame == nullptr) {
    pool.count_lost();
    set_problem(entry.path, "no free frame buffer (more than one frame held)");
    return 0;
  }
  const long bytes = read_file(entry.path);
  if (bytes < 0) {
    pool.count_lost();
    pool.count_error();
    set_problem(entry.path, errno_text(static_cast<int>(-bytes)));
    return static_cast<int>(bytes);
  }
  if (const char* what = decoder.decode({file.data(), static_cast<std::size_t>(bytes)},
                                        intrinsics.width, intrinsics.height, frame->pixels)) {
    pool.count_lost();
    pool.count_error();
    set_problem(entry.path, what);
    return 0;
  }
  frame->seq = seq;
  frame->stamp = stamp;
  frame->intrinsics = intrinsics;
  frame->pose = CameraPose{};
  pool.publish(frame);
  return 1;
}

FolderDepthSource::FolderDepthSource(const FolderSourceOptions& options) {
  if (options.path.empty()) throw std::invalid_argument("FolderDepthSource: path is empty");
  if (!(options.rate_scale >= 0.001 && options.rate_scale <= 1000.0)) {
    throw std::invalid_argument("FolderDepthSource: rate_scale must be in [0.001, 1000]");
  }
  struct ::stat st{};
  if (::stat(options.path.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    throw std::runtime_error("FolderDepthSource: " + options.path +
                             " is not a folder (no such directory)");
  }
  DepthIntrinsics k;
  core::config::load_file(join(options.path, kFolderIntrinsicsFile),
                          [&](Node& root) { read_intrinsics_keys(root, k); });
  std::size_t largest_file = 0;
  std::vector<Entry> entries = read_timestamps(options.path, largest_file);
  const double t0 = entries.front().timestamp_ms;
  for (Entry& e : entries) {
    e.offset = Duration{std::llround((e.timestamp_ms - t0) * 1e6 / options.rate_scale)};
  }
  s_ = std::make_unique<State>(options, k, std::move(entries), largest_file);
  const std::size_t n = s_->entries.size();
  const Duration last = s_->entries.back().offset;
  s_->lap = n > 1 ? last + last / static_cast<std::int64_t>(n - 1)
                  : Duration{std::llround(static_cast<double>(kOneFrameLap.count()) /
                                          options.rate_scale)};
}

FolderDepthSource::~FolderDepthSource() = default;

std::string FolderDepthSource::describe() const {
  const std::size_t n = s_->entries.size();
  std::ostringstream os;
  os << "folder " << s_->options.path << ": " << n << " frames " << s_->intrinsics.width << "x"
     << s_->intrinsics.height;
  if (n > 1) {
    const double span_s = (s_->entries.back().timestamp_ms - s_->entries.front().timestamp_ms) * 1e-3;
    os << " over " << span_s << " s (" << static_cast<double>(n - 1) / span_s << " Hz)";
  }
  os << (s_->options.realtime ? ", real time" : ", as fast as polled") << " x"
     << s_->options.rate_scale << (s_->options.loop ? ", looping" : "");
  return os.str();
}

int FolderDepthSource::poll(Duration timeout) noexcept {
  State& s = *s_;
  timeout = std::max(timeout, Duration::zero());
  Time now = core::MonotonicClock::now();
  if (s.finished) {
    // Nothing more will come: wait out the timeout so a caller's loop does not spin.
    if (s.options.realtime && timeout > Duration::zero()) sleep_until(now + timeout);
    return 0;
  }
  if (!s.started) {
    s.started = true;
    s.start = now;
  }
  if (s.options.realtime) {
    const Time due = s.due(s.next, s.lap_index);
    if (now < due) {
      if (timeout == Duration::zero()) return 0;
      sleep_until(std::min(due, now + timeout));
      now = core::MonotonicClock::now();
      if (now < due) return 0;
    }
    // Late consumer: frames whose successor is already due would be
    // superseded at once; skip them without decoding (at most one lap).
    std::uint64_t skipped = 0;
    while (skipped < s.entries.size() && s.has_successor() && s.successor_due() <= now) {
      s.advance();
      ++skipped;
    }
    s.pool.skip(skipped);
  }
  return s.produce();
}

const DepthFrame* FolderDepthSource::acquire_latest() noexcept { return s_->pool.acquire_latest(); }
void FolderDepthSource::release(const DepthFrame* frame) noexcept { s_->pool.release(frame); }
bool FolderDepthSource::finished() const noexcept { return s_->finished; }
DepthSourceCounters FolderDepthSource::counters() const noexcept { return s_->pool.counters(); }
const DepthIntrinsics& FolderDepthSource::intrinsics() const noexcept { return s_->intrinsics; }
std::size_t FolderDepthSource::frame_count() const noexcept { return s_->entries.size(); }
const char* FolderDepthSource::last_problem() const noexcept { return s_->problem; }
std::size_t FolderDepthSource::arena_capacity_bytes() const noexcept {
  return s_->decoder.arena_capacity_bytes();
}
std::size_t FolderDepthSource::arena_high_water_bytes() const noexcept {
  return s_->decoder.arena_high_water_bytes();
}

// ---- DepthFolderWriter --------------------------------------------------------

DepthFolderWriter::DepthFolderWriter(const std::string& path, const DepthIntrinsics& intrinsics)
    : path_(path), intrinsics_(intrinsics) {
  intrinsics_.validate();
  if (intrinsics_.width > wire::kMaxSide || intrinsics_.height > wire::kMaxSide) {
    throw std::invalid_argument("DepthFolderWriter: image larger than 8192 pixels a side");
  }
  std::error_code ec;
  std::filesystem::create_directories(path_, ec);
  if (ec) throw std::runtime_error(path_ + ": cannot create the folder: " + ec.message());
  const std::string yaml = join(path_, kFolderIntrinsicsFile);
  {
    std::ofstream out(yaml, std::ios::trunc);
    out << "# Depth recording intrinsics (docs/depth.md \"Recording folder\")\n"
        << "width: " << intrinsics_.width << "\nheight: " << intrinsics_.height
        << "\nfx: " << shortest(intrinsics_.fx) << "\nfy: " << shortest(intrinsics_.fy)
        << "\ncx: " << shortest(intrinsics_.cx) << "\ncy: " << shortest(intrinsics_.cy)
        << "\ndepth_unit_m: " << shortest(intrinsics_.depth_unit_m)
        << "\nmin_range_m: " << shortest(intrinsics_.min_range_m)
        << "\nmax_range_m: " << shortest(intrinsics_.max_range_m) << "\n";
    if (!out.flush()) throw std::runtime_error(yaml + ": write failed");
  }
  const std::string list = join(path_, kFolderTimestampsFile);
  timestamps_ = std::fopen(list.c_str(), "w");
  if (timestamps_ == nullptr) {
    throw std::runtime_error(list + ": cannot create: " + std::strerror(errno));
  }
  std::fprintf(timestamps_, "# FILE TIMESTAMP_MS (camera clock; docs/depth.md \"Recording folder\")\n");
}

DepthFolderWriter::~DepthFolderWriter() {
  if (timestamps_ != nullptr) std::fclose(timestamps_);
}

std::string DepthFolderWriter::write(std::span<const std::uint16_t> depth, double timestamp_ms) {
  if (timestamps_ == nullptr) throw std::runtime_error(path_ + ": writer is closed");
  if (depth.size() != intrinsics_.pixel_count()) {
    throw std::invalid_argument("DepthFolderWriter: frame has " + std::to_string(depth.size()) +
                                " pixels, the folder's images " +
                                std::to_string(intrinsics_.pixel_count()));
  }
  if (!std::isfinite(timestamp_ms) || (frames_ > 0 && !(timestamp_ms > last_timestamp_ms_))) {
    throw std::invalid_argument("DepthFolderWriter: timestamps must be finite and increasing");
  }
  char name[32];
  std::snprintf(name, sizeof name, "depth_%06llu.png", static_cast<unsigned long long>(frames_));
  detail::write_png16(join(path_, name), depth, intrinsics_.width, intrinsics_.height);
  if (std::fprintf(timestamps_, "%s %.6f\n", name, timestamp_ms) < 0) {
    throw std::runtime_error(join(path_, kFolderTimestampsFile) + ": write failed");
  }
  ++frames_;
  last_timestamp_ms_ = timestamp_ms;
  return name;
}

std::string DepthFolderWriter::write(const DepthFrameView& frame) {
  if (!(frame.intrinsics == intrinsics_)) {
    throw std::invalid_argument("DepthFolderWriter: the frame's intrinsics are not the folder's");
  }
  return write(frame.depth, core::to_ms(frame.stamp.time_since_epoch()));
}

void DepthFolderWriter::close() {
  if (timestamps_ == nullptr) return;
  const bool ok = std::fflush(timestamps_) == 0 && std::ferror(timestamps_) == 0;
  const bool closed = std::fclose(timestamps_) == 0;
  timestamps_ = nullptr;
  if (!ok || !closed) throw std::runtime_error(join(path_, kFolderTimestampsFile) + ": write failed");
}

}  // namespace stage::depth
