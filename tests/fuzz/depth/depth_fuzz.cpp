// libFuzzer target over the depth wire format (docs/depth.md): header parser,
// DepthFrameAssembler and DepthFrameEncoder. Two modes, picked by bit 0 of
// the first byte:
//  - raw: the rest is a stream of datagrams, each preceded by a 2-byte
//    little-endian length, fed to an assembler; every complete frame is
//    checked and re-encoded, and must assemble again into the same pixels;
//  - structured: the bytes choose a frame size, datagram size, seqs and
//    pixels; the frames are encoded and each chunk is sent, dropped,
//    duplicated, swapped with the next, cut or corrupted as the bytes say.
//    A frame whose chunks were only reordered or duplicated must come out
//    whole and equal, unless an earlier chunk was cut or corrupted.
// Each input gets its own assembler (deterministic). Invariants are checked
// with __builtin_trap (a crash for libFuzzer).
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "stage/depth/assembler.hpp"
#include "stage/depth/encoder.hpp"
#include "stage/depth/wire_format.hpp"

namespace {

using namespace stage::depth;

constexpr std::uint32_t kMaxW = 64;
constexpr std::uint32_t kMaxH = 48;

/// Reads bytes of the input in order; zeros past the end.
struct Bytes {
  const std::uint8_t* data;
  std::size_t size;
  std::size_t at = 0;
  std::uint8_t next() noexcept { return at < size ? data[at++] : std::uint8_t{0}; }
  std::uint16_t next16() noexcept { return static_cast<std::uint16_t>(next() | (next() << 8U)); }
};

void check_frame(const DepthFrame& f) {
  if (f.intrinsics.problem() != nullptr) __builtin_trap();
  if (f.intrinsics.width > kMaxW || f.intrinsics.height > kMaxH) __builtin_trap();
  if (!is_well_formed(f.pose)) __builtin_trap();
  const DepthFrameEncoder enc(wire::kHeaderBytes + 2 * kMaxW);
  DepthFrameAssembler again({kMaxW, kMaxH, 2});
  std::vector<std::uint8_t> buf(enc.max_datagram_bytes());
  const DepthFrameView v = f.view();
  const std::size_t n = enc.chunk_count(v.intrinsics);
  if (n == 0) __builtin_trap();
  ChunkResult last = ChunkResult::kAccepted;
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t bytes = 0;
    if (enc.encode_chunk(v, i, buf, bytes) != EncodeStatus::kOk) __builtin_trap();
    last = again.add({buf.data(), bytes});
  }
  if (last != ChunkResult::kFrameComplete) __builtin_trap();
  const DepthFrame* g = again.acquire();
  if (g == nullptr || !std::equal(v.depth.begin(), v.depth.end(), g->depth().begin())) {
    __builtin_trap();
  }
}

void check_counters(const DepthFrameAssembler& a, std::size_t fed) {
  const AssemblerStats s = a.stats();
  if (s.datagrams != fed) __builtin_trap();
  if (s.chunks_accepted + s.dropped_chunks() != s.datagrams) __builtin_trap();
}

void drain(DepthFrameAssembler& a) {
  while (const DepthFrame* f = a.acquire()) {
    check_frame(*f);
    a.release(f);
  }
}

void raw_mode(std::span<const std::uint8_t> all) {
  wire::ChunkHeader h;
  std::span<const std::uint8_t> payload;
  if (wire::parse_header(all, h, payload) == wire::ParseStatus::kOk) {
    if (payload.size() != std::size_t{h.row_count} * h.intrinsics.width * 2U) __builtin_trap();
    if (std::uint32_t{h.first_row} + h.row_count > h.intrinsics.height) __builtin_trap();
    if (h.chunk_index >= h.chunk_count) __builtin_trap();
  }
  DepthFrameAssembler assembler({kMaxW, kMaxH, 3});
  std::size_t fed = 0;
  std::size_t at = 0;
  while (at + 2 <= all.size()) {
    const std::size_t len =
        std::min<std::size_t>(all.size() - at - 2, all[at] | (all[at + 1] << 8U));
    (void)assembler.add(all.subspan(at + 2, len));
    ++fed;
    at += 2 + len;
    drain(assembler);
  }
  check_counters(assembler, fed);
}

void structured_mode(Bytes& in) {
  const std::uint32_t w = 1U + in.next() % kMaxW;
  const std::uint32_t h = 1U + in.next() % kMaxH;
  const DepthFrameEncoder enc(wire::kHeaderBytes + 2U * w * (1U + in.next() % 8U));
  const std::size_t frames = 1U + in.next() % 4U;
  std::uint32_t seq = static_cast<std::uint32_t>(in.next16()) << 16U | in.next16();
  DepthFrameAssembler assembler({kMaxW, kMaxH, 2});
  std::size_t fed = 0;
  // A cut or corrupted chunk may carry any seq (e.g. one far ahead, which
  // makes the following frames out of order): no whole-frame promise after it.
  bool tainted = false;
  for (std::size_t k = 0; k < frames; ++k) {
    seq += 1U + in.next() % 3U;
    DepthIntrinsics intr = DepthIntrinsics::d455().scaled(w, h);
    std::vector<std::uint16_t> px(intr.pixel_count());
    for (auto& p : px) p = in.next16();
    DepthFrameView v{seq, stage::core::time_from_ns(in.next16()), intr, {}, px};
    v.pose.valid = (in.next() & 1U) != 0;
    const std::size_t n = enc.chunk_count(intr);
    if (n == 0) __builtin_trap();
    std::vector<std::vector<std::uint8_t>> chunks(n);
    for (std::size_t i = 0; i < n; ++i) {
      chunks[i].resize(enc.max_datagram_bytes());
      std::size_t bytes = 0;
      if (enc.encode_chunk(v, i, chunks[i], bytes) != EncodeStatus::kOk) __builtin_trap();
      chunks[i].resize(bytes);
    }
    bool clean = true;
    for (std::size_t i = 0; i < n; ++i) {
      std::vector<std::uint8_t>& c = chunks[i];
      switch (in.next() % 8U) {
        case 1: clean = false; continue;  // dropped
        case 2: (void)assembler.add(c); ++fed; break;  // duplicate (sent twice below)
        case 3:
          if (i + 1 < n) std::swap(chunks[i], chunks[i + 1]);  // reordered
          break;
        case 4: tainted = true; c.resize(in.next16() % (c.size() + 1)); break;  // cut
        case 5: {
          tainted = true;
          const std::size_t at = in.next16() % c.size();
          c[at] = static_cast<std::uint8_t>(c[at] ^ (1U + in.next()));  // corrupted
          break;
        }
        default: break;
      }
      (void)assembler.add(chunks[i]);
      ++fed;
    }
    if (clean && !tainted) {
      const DepthFrame* got = nullptr;
      while (const DepthFrame* f = assembler.acquire()) {
        if (got != nullptr) assembler.release(got);
        got = f;
      }
      if (got == nullptr || got->seq != seq ||
          !std::equal(px.begin(), px.end(), got->depth().begin())) {
        __builtin_trap();
      }
      check_frame(*got);
      assembler.release(got);
    }
    drain(assembler);
  }
  check_counters(assembler, fed);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  if ((data[0] & 1U) == 0) {
    raw_mode({data + 1, size - 1});
  } else {
    Bytes in{data, size, 1};
    structured_mode(in);
  }
  return 0;
}
