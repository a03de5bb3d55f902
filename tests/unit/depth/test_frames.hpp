// Test helpers: deterministic depth frames and their encoded chunks.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "stage/depth/encoder.hpp"
#include "stage/depth/frame.hpp"

namespace stage::depth::testing {

/// A frame whose pixels are a seeded pattern (some zeros = no return).
struct TestFrame {
  DepthIntrinsics intrinsics;
  std::vector<std::uint16_t> pixels;
  std::uint32_t seq = 0;
  core::Time stamp{};
  CameraPose pose{};

  DepthFrameView view() const { return {seq, stamp, intrinsics, pose, pixels}; }
};

inline TestFrame make_frame(std::uint32_t width, std::uint32_t height, std::uint32_t seq,
                            std::uint64_t seed = 7) {
  TestFrame f;
  f.intrinsics = DepthIntrinsics::d455().scaled(width, height);
  f.seq = seq;
  f.stamp = core::time_from_ns(1'000'000'000LL + 66'666'667LL * seq);
  f.pose.valid = true;
  f.pose.position_m = {1.5, -2.25, 0.75};
  f.pose.orientation_wxyz = {0.5, 0.5, -0.5, 0.5};
  std::mt19937 rng(static_cast<std::mt19937::result_type>(seed + seq));
  f.pixels.resize(f.intrinsics.pixel_count());
  for (auto& p : f.pixels) {
    const auto r = rng();
    p = (r % 17U == 0U) ? std::uint16_t{0} : static_cast<std::uint16_t>(400U + (r >> 8U) % 60000U);
  }
  return f;
}

/// Every chunk of the frame as its own datagram.
inline std::vector<std::vector<std::uint8_t>> encode_all(const DepthFrameEncoder& enc,
                                                         const DepthFrameView& v) {
  std::vector<std::vector<std::uint8_t>> out;
  const std::size_t n = enc.chunk_count(v.intrinsics);
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<std::uint8_t> d(enc.max_datagram_bytes());
    std::size_t written = 0;
    if (enc.encode_chunk(v, i, d, written) != EncodeStatus::kOk) return {};
    d.resize(written);
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace stage::depth::testing
