// DepthFrameAssembler (assembler.hpp): wire format v1 chunks -> frames in
// preallocated buffers; every malformed or unusable datagram is counted.
#include "stage/depth/assembler.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <stdexcept>
#include <string>

namespace stage::depth {

const char* to_string(ChunkResult r) noexcept {
  switch (r) {
    case ChunkResult::kAccepted: return "accepted";
    case ChunkResult::kFrameComplete: return "frame complete";
    case ChunkResult::kTooShort: return "too short";
    case ChunkResult::kBadMagic: return "bad magic";
    case ChunkResult::kBadVersion: return "bad version";
    case ChunkResult::kBadGeometry: return "bad geometry";
    case ChunkResult::kTooLarge: return "too large";
    case ChunkResult::kInconsistent: return "inconsistent";
    case ChunkResult::kOutOfOrder: return "out of order";
    case ChunkResult::kDuplicate: return "duplicate";
    case ChunkResult::kNoBuffer: return "no buffer";
  }
  return "unknown";
}

DepthFrameAssembler::DepthFrameAssembler(const AssemblerOptions& options) : options_(options) {
  auto bad = [](const std::string& m) { throw std::invalid_argument("depth assembler: " + m); };
  if (options.max_width == 0 || options.max_width > wire::kMaxSide || options.max_height == 0 ||
      options.max_height > wire::kMaxSide) {
    bad("max_width and max_height must be in [1, " + std::to_string(wire::kMaxSide) + "]");
  }
  if (options.frame_buffers < 2 || options.frame_buffers > 64) {
    bad("frame_buffers must be in [2, 64]");
  }
  const std::size_t max_pixels = std::size_t{options.max_width} * options.max_height;
  slots_.resize(options.frame_buffers);
  for (Slot& s : slots_) s.frame = DepthFrame(max_pixels);
  rows_seen_.assign(options.max_height, 0);
  chunks_seen_.assign(options.max_height, 0);
}

std::size_t DepthFrameAssembler::ready_count() const noexcept {
  return static_cast<std::size_t>(std::count_if(
      slots_.begin(), slots_.end(), [](const Slot& s) { return s.state == SlotState::kReady; }));
}

AssemblerStats DepthFrameAssembler::stats() const noexcept {
  AssemblerStats s;
  s.datagrams = counters_.datagrams.get();
  s.chunks_accepted = counters_.chunks_accepted.get();
  s.frames_completed = counters_.frames_completed.get();
  s.too_short = counters_.too_short.get();
  s.bad_magic = counters_.bad_magic.get();
  s.bad_version = counters_.bad_version.get();
  s.bad_geometry = counters_.bad_geometry.get();
  s.too_large = counters_.too_large.get();
  s.inconsistent = counters_.inconsistent.get();
  s.out_of_order = counters_.out_of_order.get();
  s.duplicate = counters_.duplicate.get();
  s.no_buffer = counters_.no_buffer.get();
  s.frames_incomplete = counters_.frames_incomplete.get();
  s.frames_overwritten = counters_.frames_overwritten.get();
  s.frames_skipped = counters_.frames_skipped.get();
  s.frames_missing = counters_.frames_missing.get();
  return s;
}

void DepthFrameAssembler::drop_active() noexcept {
  if (active_ < 0) return;
  slots_[static_cast<std::size_t>(active_)].state = SlotState::kFree;
  active_ = -1;
  counters_.frames_incomplete.add();
}

void DepthFrameAssembler::flush() noexcept { drop_active(); }

bool DepthFrameAssembler::same_frame(const wire::ChunkHeader& h) const noexcept {
  const wire::ChunkHeader& a = active_header_;
  return h.chunk_count == a.chunk_count && h.stamp_ns == a.stamp_ns &&
         h.intrinsics == a.intrinsics && h.pose == a.pose;
}

ChunkResult DepthFrameAssembler::start_frame(const wire::ChunkHeader& h) noexcept {
  drop_active();
  int pick = -1;
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    if (slots_[i].state == SlotState::kFree) {
      pick = static_cast<int>(i);
      break;
    }
  }
  if (pick < 0) {  // keep latest: overwrite the oldest frame nobody took
    std::uint64_t oldest = ~std::uint64_t{0};
    for (std::size_t i = 0; i < slots_.size(); ++i) {
      if (slots_[i].state == SlotState::kReady && slots_[i].ready_order < oldest) {
        oldest = slots_[i].ready_order;
        pick = static_cast<int>(i);
      }
    }
    if (pick < 0) return ChunkResult::kNoBuffer;
    counters_.frames_overwritten.add();
  }
  active_ = pick;
  Slot& slot = slots_[static_cast<std::size_t>(pick)];
  slot.state = SlotState::kAssembling;
  slot.frame.seq = h.seq;
  slot.frame.stamp = core::time_from_ns(h.stamp_ns);
  slot.frame.intrinsics = h.intrinsics;
  slot.frame.pose = h.pose;
  active_header_ = h;
  rows_received_ = 0;
  std::fill_n(rows_seen_.begin(), h.intrinsics.height, std::uint8_t{0});
  std::fill_n(chunks_seen_.begin(), h.chunk_count, std::uint8_t{0});
  return ChunkResult::kAccepted;
}

ChunkResult DepthFrameAssembler::add(std::span<const std::uint8_t> datagram) noexcept {
  counters_.datagrams.add();
  wire::ChunkHeader h;
  std::span<const std::uint8_t> payload;
  switch (wire::parse_header(datagram, h, payload)) {
    case wire::ParseStatus::kOk: break;
    case wire::ParseStatus::kTooShort: counters_.too_short.add(); return ChunkResult::kTooShort;
    case wire::ParseStatus::kBadMagic: counters_.bad_magic.add(); return ChunkResult::kBadMagic;
    case wire::ParseStatus::kBadVersion: counters_.bad_version.add(); return ChunkResult::kBadVersion;
    case wire::ParseStatus::kBadGeometry:
      counters_.bad_geometry.add();
      return ChunkResult::kBadGeometry;
  }
  if (h.intrinsics.width > options_.max_width || h.intrinsics.height > options_.max_height) {
    counters_.too_large.add();
    return ChunkResult::kTooLarge;
  }

  // Where does this seq stand relative to the frame in progress (or the last
  // one completed)? Serial-number arithmetic over 32 bits.
  const bool have_ref = active_ >= 0 || has_last_completed_;
  const std::uint32_t ref = active_ >= 0 ? active_header_.seq : last_completed_seq_;
  const auto ahead = static_cast<std::int32_t>(h.seq - ref);
  if (have_ref && ahead == 0 && active_ < 0) {
    counters_.duplicate.add();  // a chunk of the frame completed last
    return ChunkResult::kDuplicate;
  }
  if (have_ref && ahead < 0 && static_cast<std::uint32_t>(-static_cast<std::int64_t>(ahead)) <=
                                   kRestartWindow) {
    counters_.out_of_order.add();
    return ChunkResult::kOutOfOrder;
  }
  if (!have_ref || ahead != 0) {
    // Frames between the reference and this one that never showed a chunk
    // (a jump beyond the restart window is a restarted sender, not a gap).
    if (have_ref && ahead > 1 && static_cast<std::uint32_t>(ahead) <= kRestartWindow) {
      counters_.frames_missing.add(static_cast<std::uint64_t>(ahead - 1));
    }
    if (start_frame(h) == ChunkResult::kNoBuffer) {
      counters_.no_buffer.add();
      return ChunkResult::kNoBuffer;
    }
  } else if (!same_frame(h)) {
    counters_.inconsistent.add();
    return ChunkResult::kInconsistent;
  }

  if (chunks_seen_[h.chunk_index] != 0) {
    counters_.duplicate.add();
    return ChunkResult::kDuplicate;
  }
  for (std::uint32_t r = h.first_row; r < std::uint32_t{h.first_row} + h.row_count; ++r) {
    if (rows_seen_[r] != 0) {
      counters_.inconsistent.add();  // overlaps rows another chunk brought
      return ChunkResult::kInconsistent;
    }
  }
  chunks_seen_[h.chunk_index] = 1;
  std::fill_n(rows_seen_.begin() + h.first_row, h.row_count, std::uint8_t{1});
  rows_received_ += h.row_count;

  Slot& slot = slots_[static_cast<std::size_t>(active_)];
  const std::size_t width = h.intrinsics.width;
  std::uint16_t* dst = slot.frame.pixels.data() + std::size_t{h.first_row} * width;
  const std::size_t px = std::size_t{h.row_count} * width;
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(dst, payload.data(), px * sizeof(std::uint16_t));
  } else {
    for (std::size_t i = 0; i < px; ++i) {
      dst[i] = static_cast<std::uint16_t>(payload[2 * i] | (payload[2 * i + 1] << 8U));
    }
  }
  counters_.chunks_accepted.add();

  if (rows_received_ < h.intrinsics.height) return ChunkResult::kAccepted;
  slot.state = SlotState::kReady;
  slot.ready_order = next_ready_order_++;
  has_last_completed_ = true;
  last_completed_seq_ = h.seq;
  active_ = -1;
  counters_.frames_completed.add();
  return ChunkResult::kFrameComplete;
}

const DepthFrame* DepthFrameAssembler::acquire() noexcept {
  Slot* best = nullptr;
  for (Slot& s : slots_) {
    if (s.state == SlotState::kReady && (best == nullptr || s.ready_order < best->ready_order)) {
      best = &s;
    }
  }
  if (best == nullptr) return nullptr;
  best->state = SlotState::kHeld;
  return &best->frame;
}

const DepthFrame* DepthFrameAssembler::acquire_latest() noexcept {
  Slot* best = nullptr;
  for (Slot& s : slots_) {
    if (s.state == SlotState::kReady && (best == nullptr || s.ready_order > best->ready_order)) {
      best = &s;
    }
  }
  if (best == nullptr) return nullptr;
  for (Slot& s : slots_) {
    if (s.state == SlotState::kReady && &s != best) {
      s.state = SlotState::kFree;
      counters_.frames_skipped.add();
    }
  }
  best->state = SlotState::kHeld;
  return &best->frame;
}

void DepthFrameAssembler::release(const DepthFrame* frame) noexcept {
  for (Slot& s : slots_) {
    if (&s.frame == frame && s.state == SlotState::kHeld) {
      s.state = SlotState::kFree;
      return;
    }
  }
}

}  // namespace stage::depth
