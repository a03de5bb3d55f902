// Uniform grid hash of node positions (stage/explore/spatial_hash.hpp).
#include "stage/explore/spatial_hash.hpp"

#include <algorithm>
#include <bit>
#include <limits>

namespace stage::explore {

namespace {
// Cell indices stay within +-2^30, so the query loops never overflow.
constexpr double kMaxIndex = 1073741824.0;

// At least twice as many slots as nodes (a power of two, at most 2^31).
std::uint64_t slot_count(std::uint32_t max_nodes, std::uint32_t min_slots) noexcept {
  return std::bit_ceil(std::min<std::uint64_t>(std::max<std::uint64_t>({min_slots, 2ULL * max_nodes, 2ULL}), 1ULL << 31U));
}
}  // namespace

SpatialHash::SpatialHash(std::uint32_t max_nodes, std::uint32_t min_slots)
    : slots_(slot_count(max_nodes, min_slots)),
      mask_(static_cast<std::uint32_t>(slots_.size() - 1)),
      next_(max_nodes, kNone) {}

void SpatialHash::clear(double cell_m) noexcept {
  cell_m_ = cell_m > 1e-6 ? cell_m : 1e-6;
  for (Slot& s : slots_) s.head = kNone;
}

std::int32_t SpatialHash::index_of(double v) const noexcept {
  return static_cast<std::int32_t>(std::clamp(std::floor(v / cell_m_), -kMaxIndex, kMaxIndex));
}

double SpatialHash::cells_in(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) const noexcept {
  if (!lo.allFinite() || !hi.allFinite() || (lo.array() > hi.array()).any()) {
    return std::numeric_limits<double>::infinity();
  }
  double n = 1.0;
  for (int i = 0; i < 3; ++i) n *= static_cast<double>(index_of(hi[i])) - static_cast<double>(index_of(lo[i])) + 1.0;
  return n;
}

std::uint32_t SpatialHash::first_slot(const Cell& c) const noexcept {
  // One 64-bit mix of the three indices; the top bits pick the slot.
  std::uint64_t h = static_cast<std::uint32_t>(c[0]);
  h = h * 0x9E3779B97F4A7C15ULL ^ static_cast<std::uint32_t>(c[1]);
  h = h * 0x9E3779B97F4A7C15ULL ^ static_cast<std::uint32_t>(c[2]);
  h *= 0x9E3779B97F4A7C15ULL;
  return static_cast<std::uint32_t>(h >> 32U) & mask_;
}

std::uint32_t SpatialHash::head_of(const Cell& c) const noexcept {
  for (std::uint32_t s = first_slot(c);; s = (s + 1) & mask_) {
    const Slot& slot = slots_[s];
    if (slot.head == kNone) return kNone;
    if (slot.cell == c) return slot.head;
  }
}

void SpatialHash::insert(graph::NodeId id, const Eigen::Vector3d& p) noexcept {
  if (id >= next_.size() || !p.allFinite()) return;
  const Cell c = cell_of(p);
  // The table has more slots than nodes can occupy cells: a free slot is always found.
  for (std::uint32_t s = first_slot(c);; s = (s + 1) & mask_) {
    Slot& slot = slots_[s];
    if (slot.head == kNone) {
      slot.cell = c;
      next_[id] = kNone;
      slot.head = id;
      return;
    }
    if (slot.cell == c) {
      next_[id] = slot.head;
      slot.head = id;
      return;
    }
  }
}

}  // namespace stage::explore
