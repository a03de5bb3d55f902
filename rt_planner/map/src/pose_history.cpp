// The pose history ring (docs/world_model.md, "Pose history and deskew").
#include "stage/map/pose_history.hpp"

#include <bit>
#include <cmath>
#include <stdexcept>

namespace stage::map {

PoseHistory::PoseHistory(const PoseHistoryConfig& config) : config_(config) {
  if (config_.capacity < 2) throw std::invalid_argument("pose_history: capacity must be >= 2");
  if (config_.max_gap <= core::Duration::zero()) {
    throw std::invalid_argument("pose_history: max_gap_ms must be > 0");
  }
  slots_ = std::make_unique<Slot[]>(config_.capacity);
}

PoseHistory::~PoseHistory() = default;

PosePushResult PoseHistory::push(core::Time stamp, const Eigen::Isometry3d& pose) noexcept {
  return push(stamp, pose.translation(), Eigen::Quaterniond(pose.rotation()));
}

PosePushResult PoseHistory::push(core::Time stamp, const Eigen::Vector3d& position,
                                 const Eigen::Quaterniond& orientation) noexcept {
  const double qn = orientation.norm();
  if (!position.allFinite() || !orientation.coeffs().allFinite() || !(qn > 1e-9)) {
    not_finite_.fetch_add(1, std::memory_order_relaxed);
    return PosePushResult::kNotFinite;
  }
  const std::uint64_t i = head_.load(std::memory_order_relaxed);
  if (i > 0 && stamp <= newest_) {
    not_newer_.fetch_add(1, std::memory_order_relaxed);
    return PosePushResult::kNotNewer;
  }
  const Eigen::Quaterniond q = orientation.normalized();
  const std::array<double, 7> v{position.x(), position.y(), position.z(), q.w(), q.x(), q.y(), q.z()};
  Slot& s = slots_[i % config_.capacity];
  s.seq.store(2 * i + 1, std::memory_order_release);
  s.words[0].store(static_cast<std::uint64_t>(stamp.time_since_epoch().count()), std::memory_order_release);
  for (std::size_t k = 0; k < v.size(); ++k) {
    s.words[k + 1].store(std::bit_cast<std::uint64_t>(v[k]), std::memory_order_release);
  }
  s.seq.store(2 * i + 2, std::memory_order_release);
  newest_ = stamp;
  head_.store(i + 1, std::memory_order_release);
  return PosePushResult::kOk;
}

bool PoseHistory::read(std::uint64_t index, Sample& out) const noexcept {
  const Slot& s = slots_[index % config_.capacity];
  const std::uint64_t want = 2 * index + 2;
  if (s.seq.load(std::memory_order_acquire) != want) return false;
  std::array<std::uint64_t, kWords> w{};
  for (std::size_t k = 0; k < kWords; ++k) w[k] = s.words[k].load(std::memory_order_acquire);
  if (s.seq.load(std::memory_order_relaxed) != want) return false;
  out.stamp = core::time_from_ns(static_cast<std::int64_t>(w[0]));
  out.position = {std::bit_cast<double>(w[1]), std::bit_cast<double>(w[2]), std::bit_cast<double>(w[3])};
  out.orientation = Eigen::Quaterniond(std::bit_cast<double>(w[4]), std::bit_cast<double>(w[5]),
                                       std::bit_cast<double>(w[6]), std::bit_cast<double>(w[7]));
  return true;
}

bool PoseHistory::try_lookup(core::Time t, PoseLookup& out) const noexcept {
  const std::uint64_t head = head_.load(std::memory_order_acquire);
  if (head == 0) {
    out.status = PoseLookupStatus::kEmpty;
    return true;
  }
  Sample newest;
  if (!read(head - 1, newest)) return false;
  if (t > newest.stamp) {
    out.status = PoseLookupStatus::kAfterNewest;
    out.by = t - newest.stamp;
    return true;
  }
  // The oldest sample kept; one slot of slack so that the writer's next
  // sample does not overwrite it during the search.
  std::uint64_t lo = head > config_.capacity - 1 ? head - (config_.capacity - 1) : 0;
  Sample a;
  if (!read(lo, a)) return false;
  if (t < a.stamp) {
    out.status = PoseLookupStatus::kBeforeOldest;
    out.by = a.stamp - t;
    return true;
  }
  // Invariant: stamp(lo) <= t <= stamp(hi); samples are strictly increasing.
  std::uint64_t hi = head - 1;
  Sample b = newest;
  while (hi - lo > 1) {
    const std::uint64_t mid = lo + (hi - lo) / 2;
    Sample m;
    if (!read(mid, m)) return false;
    if (m.stamp <= t) {
      lo = mid;
      a = m;
    } else {
      hi = mid;
      b = m;
    }
  }
  if (t == a.stamp || lo == hi) {
    out.status = PoseLookupStatus::kOk;
    out.position = a.position;
    out.orientation = a.orientation;
    return true;
  }
  if (t == b.stamp) {
    out.status = PoseLookupStatus::kOk;
    out.position = b.position;
    out.orientation = b.orientation;
    return true;
  }
  const core::Duration gap = b.stamp - a.stamp;
  if (gap > config_.max_gap) {
    out.status = PoseLookupStatus::kGap;
    out.by = gap;
    return true;
  }
  const double f = static_cast<double>((t - a.stamp).count()) / static_cast<double>(gap.count());
  out.status = PoseLookupStatus::kOk;
  out.position = (1.0 - f) * a.position + f * b.position;
  out.orientation = a.orientation.slerp(f, b.orientation);
  return true;
}

PoseLookup PoseHistory::lookup(core::Time t) const noexcept {
  PoseLookup out;
  for (int attempt = 0; attempt < kMaxReadAttempts; ++attempt) {
    if (try_lookup(t, out)) return out;
  }
  // The writer lapped the reader every time: t is at the old end of the ring.
  out.status = PoseLookupStatus::kBeforeOldest;
  out.by = core::Duration::zero();
  return out;
}

PoseHistoryCounters PoseHistory::counters() const noexcept {
  PoseHistoryCounters c;
  c.pushed = head_.load(std::memory_order_acquire);
  c.not_finite = not_finite_.load(std::memory_order_relaxed);
  c.not_newer = not_newer_.load(std::memory_order_relaxed);
  return c;
}

}  // namespace stage::map
