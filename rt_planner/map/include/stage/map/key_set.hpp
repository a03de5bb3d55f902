// A fixed-capacity open-addressing set of voxel keys, used for M_G's global
// frontier set (STAGE step 2, RegisterGlobalFrontiers) and cluster scratch.
// Linear probing with backward-shift deletion (no tombstones). Capacity is
// fixed at construction (allocates, may throw); insert/erase/contains are
// real-time safe and never allocate: a full set refuses inserts.
#pragma once

#include <octomap/OcTreeKey.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace stage::map {

/// Packs an OctoMap key (3 x 16 bit) into 48 bits.
constexpr std::uint64_t pack_key(const octomap::OcTreeKey& k) noexcept {
  return (std::uint64_t{k.k[0]} << 32) | (std::uint64_t{k.k[1]} << 16) | std::uint64_t{k.k[2]};
}
inline octomap::OcTreeKey unpack_key(std::uint64_t p) noexcept {
  return octomap::OcTreeKey(static_cast<octomap::key_type>((p >> 32) & 0xFFFFu),
                            static_cast<octomap::key_type>((p >> 16) & 0xFFFFu),
                            static_cast<octomap::key_type>(p & 0xFFFFu));
}

class FlatKeySet {
 public:
  /// Holds up to `max_elements` keys (table of the next power of two >= 2x).
  explicit FlatKeySet(std::size_t max_elements) : max_elements_(max_elements) {
    std::size_t cap = 16;
    while (cap < 2 * max_elements) cap <<= 1;
    slots_.assign(cap, kEmpty);
    mask_ = cap - 1;
  }

  std::size_t size() const noexcept { return size_; }
  std::size_t max_size() const noexcept { return max_elements_; }
  bool empty() const noexcept { return size_ == 0; }
  /// Table slots (what for_each walks).
  std::size_t slot_count() const noexcept { return slots_.size(); }

  bool contains(std::uint64_t key) const noexcept {
    for (std::size_t i = slot_of(key);; i = (i + 1) & mask_) {
      if (slots_[i] == key) return true;
      if (slots_[i] == kEmpty) return false;
    }
  }

  enum class Insert : std::uint8_t { kInserted, kPresent, kFull };
  Insert insert(std::uint64_t key) noexcept {
    std::size_t i = slot_of(key);
    for (;; i = (i + 1) & mask_) {
      if (slots_[i] == key) return Insert::kPresent;
      if (slots_[i] == kEmpty) break;
    }
    if (size_ >= max_elements_) return Insert::kFull;
    slots_[i] = key;
    ++size_;
    return Insert::kInserted;
  }

  bool erase(std::uint64_t key) noexcept {
    std::size_t i = slot_of(key);
    for (;; i = (i + 1) & mask_) {
      if (slots_[i] == kEmpty) return false;
      if (slots_[i] == key) break;
    }
    // Backward shift: move later members of the probe chain into the hole.
    std::size_t hole = i;
    for (std::size_t j = (i + 1) & mask_; slots_[j] != kEmpty; j = (j + 1) & mask_) {
      const std::size_t home = slot_of(slots_[j]);
      // slots_[j] may fill the hole if its home is not in (hole, j] cyclically.
      const bool home_in_range = hole <= j ? (home > hole && home <= j) : (home > hole || home <= j);
      if (!home_in_range) {
        slots_[hole] = slots_[j];
        hole = j;
      }
    }
    slots_[hole] = kEmpty;
    --size_;
    return true;
  }

  void clear() noexcept {
    if (size_ == 0) return;
    std::fill(slots_.begin(), slots_.end(), kEmpty);
    size_ = 0;
  }

  /// Calls fn(packed_key) for every member (table order).
  template <class Fn>
  void for_each(Fn&& fn) const {
    for (const std::uint64_t s : slots_) {
      if (s != kEmpty) fn(s);
    }
  }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
  std::size_t slot_of(std::uint64_t key) const noexcept {
    // splitmix64 finaliser: keys of neighbouring voxels spread over the table.
    std::uint64_t z = key + 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return static_cast<std::size_t>(z ^ (z >> 31)) & mask_;
  }

  std::vector<std::uint64_t> slots_;
  std::size_t mask_ = 0;
  std::size_t size_ = 0;
  std::size_t max_elements_ = 0;
};

}  // namespace stage::map
