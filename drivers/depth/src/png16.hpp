// 16-bit grayscale PNG images of depth (docs/depth.md "Recording folder"),
// through libpng. Private to stage_depth.
//
// Png16Decoder decodes from memory with libpng's allocator redirected to an
// arena allocated at construction and reset for every image, so decode() is
// noexcept and allocates nothing. libpng reports errors by longjmp back to
// decode(); no C++ object with a destructor lives in the frames it unwinds.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace stage::depth::detail {

/// Bump allocator with a LIFO free (libpng grows its read buffer by
/// free-then-malloc of the newest block).
class DecoderArena {
 public:
  explicit DecoderArena(std::size_t capacity_bytes);
  void* allocate(std::size_t bytes) noexcept;
  void free(void* p) noexcept;
  void reset() noexcept { top_ = 0; }
  std::size_t capacity_bytes() const noexcept { return storage_.size() * sizeof(Block); }
  std::size_t high_water_bytes() const noexcept { return high_water_; }

 private:
  struct alignas(16) Block {
    unsigned char bytes[16];
  };
  std::vector<Block> storage_;
  std::size_t top_ = 0;  // in blocks
  std::size_t high_water_ = 0;
};

class Png16Decoder {
 public:
  /// Arena for images up to max_width pixels wide.
  explicit Png16Decoder(std::uint32_t max_width);

  /// Decodes `file`, which must be a width x height, 16-bit grayscale,
  /// non-interlaced PNG, into `out` (row-major, host byte order; at least
  /// width * height pixels). nullptr on success, else what is wrong (text
  /// valid until the next call). Real-time safe.
  const char* decode(std::span<const std::uint8_t> file, std::uint32_t width,
                     std::uint32_t height, std::span<std::uint16_t> out) noexcept;

  std::size_t arena_capacity_bytes() const noexcept { return arena_.capacity_bytes(); }
  std::size_t arena_high_water_bytes() const noexcept { return arena_.high_water_bytes(); }

 private:
  DecoderArena arena_;
  char message_[160] = {};
};

/// Writes pixels (row-major, width x height) as a 16-bit grayscale PNG.
/// Throws std::runtime_error naming the path when it cannot be written.
void write_png16(const std::string& path, std::span<const std::uint16_t> pixels,
                 std::uint32_t width, std::uint32_t height);

}  // namespace stage::depth::detail
