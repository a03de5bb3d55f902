// 16-bit grayscale PNG decode (arena, no allocation) and encode: see png16.hpp.
#include "png16.hpp"

#include <png.h>

#include <algorithm>
#include <bit>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace stage::depth::detail {

// ---- arena -------------------------------------------------------------

// Each allocation is one header block holding its length in blocks, then the
// data blocks.
DecoderArena::DecoderArena(std::size_t capacity_bytes)
    : storage_((capacity_bytes + sizeof(Block) - 1) / sizeof(Block)) {}

void* DecoderArena::allocate(std::size_t bytes) noexcept {
  const std::size_t blocks = 1 + (bytes + sizeof(Block) - 1) / sizeof(Block);
  if (bytes == 0 || blocks > storage_.size() - top_) return nullptr;
  Block* header = &storage_[top_];
  std::memcpy(header->bytes, &blocks, sizeof blocks);
  top_ += blocks;
  high_water_ = std::max(high_water_, top_ * sizeof(Block));
  return header + 1;
}

void DecoderArena::free(void* p) noexcept {
  if (p == nullptr) return;
  Block* header = static_cast<Block*>(p) - 1;
  std::size_t blocks = 0;
  std::memcpy(&blocks, header->bytes, sizeof blocks);
  const auto index = static_cast<std::size_t>(header - storage_.data());
  if (index + blocks == top_) top_ = index;  // the newest block: give it back
}

namespace {

// ---- libpng callbacks (C frames between them and the setjmp: nothing here
// may own a resource) ----------------------------------------------------

struct ReadJob {
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
  std::size_t pos = 0;
  char* message = nullptr;
  std::size_t message_size = 0;
  png_structp png = nullptr;
  png_infop info = nullptr;
};

png_voidp arena_malloc(png_structp png, png_alloc_size_t bytes) {
  return static_cast<DecoderArena*>(png_get_mem_ptr(png))->allocate(bytes);
}

void arena_free(png_structp png, png_voidp p) {
  static_cast<DecoderArena*>(png_get_mem_ptr(png))->free(p);
}

void read_from_memory(png_structp png, png_bytep out, std::size_t bytes) {
  auto* job = static_cast<ReadJob*>(png_get_io_ptr(png));
  if (bytes > job->size - job->pos) png_error(png, "file ends inside a chunk (truncated)");
  std::memcpy(out, job->data + job->pos, bytes);
  job->pos += bytes;
}

[[noreturn]] void on_read_error(png_structp png, png_const_charp message) {
  auto* job = static_cast<ReadJob*>(png_get_error_ptr(png));
  std::snprintf(job->message, job->message_size, "%s", message);
  png_longjmp(png, 1);
}

void on_warning(png_structp, png_const_charp) {}

const char* color_type_name(int color_type) noexcept {
  switch (color_type) {
    case PNG_COLOR_TYPE_GRAY: return "gray";
    case PNG_COLOR_TYPE_GRAY_ALPHA: return "gray+alpha";
    case PNG_COLOR_TYPE_PALETTE: return "palette";
    case PNG_COLOR_TYPE_RGB: return "RGB";
    case PNG_COLOR_TYPE_RGB_ALPHA: return "RGBA";
    default: return "unknown colour type";
  }
}

// The setjmp frame: only trivially destructible locals; everything that
// changes after setjmp lives in *job (memory, not registers).
bool decode_rows(ReadJob* job, DecoderArena* arena, std::uint32_t width, std::uint32_t height,
                 std::uint16_t* out) noexcept {
  job->png = png_create_read_struct_2(PNG_LIBPNG_VER_STRING, job, on_read_error, on_warning,
                                      arena, arena_malloc, arena_free);
  if (job->png == nullptr) {
    std::snprintf(job->message, job->message_size, "decoder arena too small");
    return false;
  }
  job->info = png_create_info_struct(job->png);
  if (job->info == nullptr) {
    std::snprintf(job->message, job->message_size, "decoder arena too small");
    png_destroy_read_struct(&job->png, nullptr, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(job->png))) {
    png_destroy_read_struct(&job->png, &job->info, nullptr);
    return false;
  }
  png_set_read_fn(job->png, job, read_from_memory);
  // Text, colour profiles and the other ancillary chunks are not needed:
  // skipping them keeps the arena bound independent of the file's metadata.
  png_set_keep_unknown_chunks(job->png, PNG_HANDLE_CHUNK_NEVER, nullptr, -1);
  png_read_info(job->png, job->info);
  png_uint_32 w = 0;
  png_uint_32 h = 0;
  int bit_depth = 0;
  int color_type = 0;
  int interlace = 0;
  png_get_IHDR(job->png, job->info, &w, &h, &bit_depth, &color_type, &interlace, nullptr, nullptr);
  char problem[96];
  if (bit_depth != 16 || color_type != PNG_COLOR_TYPE_GRAY) {
    std::snprintf(problem, sizeof problem, "is a %d-bit %s PNG, not 16-bit gray", bit_depth,
                  color_type_name(color_type));
    png_error(job->png, problem);
  }
  if (w != width || h != height) {
    std::snprintf(problem, sizeof problem, "is %ux%u, the intrinsics say %ux%u", w, h, width,
                  height);
    png_error(job->png, problem);
  }
  if (interlace != PNG_INTERLACE_NONE) png_error(job->png, "is interlaced (not read)");
  if constexpr (std::endian::native == std::endian::little) png_set_swap(job->png);
  png_read_update_info(job->png, job->info);
  for (std::uint32_t y = 0; y < height; ++y) {
    png_read_row(job->png, reinterpret_cast<png_bytep>(out + std::size_t{y} * width), nullptr);
  }
  png_read_end(job->png, nullptr);  // checks the last CRCs and IEND
  png_destroy_read_struct(&job->png, &job->info, nullptr);
  return true;
}

// ---- write ----------------------------------------------------------------

struct WriteJob {
  std::FILE* file = nullptr;
  png_structp png = nullptr;
  png_infop info = nullptr;
  char message[160] = {};
};

[[noreturn]] void on_write_error(png_structp png, png_const_charp message) {
  auto* job = static_cast<WriteJob*>(png_get_error_ptr(png));
  std::snprintf(job->message, sizeof job->message, "%s", message);
  png_longjmp(png, 1);
}

bool encode_rows(WriteJob* job, const std::uint16_t* pixels, std::uint32_t width,
                 std::uint32_t height) noexcept {
  job->png = png_create_write_struct(PNG_LIBPNG_VER_STRING, job, on_write_error, on_warning);
  if (job->png == nullptr) return false;
  job->info = png_create_info_struct(job->png);
  if (job->info == nullptr) {
    png_destroy_write_struct(&job->png, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(job->png))) {
    png_destroy_write_struct(&job->png, &job->info);
    return false;
  }
  png_init_io(job->png, job->file);
  png_set_IHDR(job->png, job->info, width, height, 16, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(job->png, job->info);
  if constexpr (std::endian::native == std::endian::little) png_set_swap(job->png);
  for (std::uint32_t y = 0; y < height; ++y) {
    png_write_row(job->png, reinterpret_cast<png_const_bytep>(pixels + std::size_t{y} * width));
  }
  png_write_end(job->png, nullptr);
  png_destroy_write_struct(&job->png, &job->info);
  return true;
}

}  // namespace

// ---- Png16Decoder ---------------------------------------------------------

// libpng keeps about three rows (current, previous, filter scratch) plus the
// inflate state (~7 KiB) and its 32 KiB window, the IDAT read buffer and its
// own structs; 256 KiB + 8 rows leaves a wide margin (the tests check the
// high-water mark).
Png16Decoder::Png16Decoder(std::uint32_t max_width)
    : arena_(256U * 1024U + 8U * (std::size_t{max_width} * 2U + 64U)) {}

const char* Png16Decoder::decode(std::span<const std::uint8_t> file, std::uint32_t width,
                                 std::uint32_t height, std::span<std::uint16_t> out) noexcept {
  message_[0] = '\0';
  if (out.size() < std::size_t{width} * height) return "output buffer smaller than the image";
  if (file.size() < 8 || png_sig_cmp(file.data(), 0, 8) != 0) return "not a PNG file";
  arena_.reset();
  ReadJob job;
  job.data = file.data();
  job.size = file.size();
  job.message = message_;
  job.message_size = sizeof message_;
  if (decode_rows(&job, &arena_, width, height, out.data())) return nullptr;
  return message_[0] != '\0' ? message_ : "PNG decode failed";
}

void write_png16(const std::string& path, std::span<const std::uint16_t> pixels,
                 std::uint32_t width, std::uint32_t height) {
  if (pixels.size() < std::size_t{width} * height) {
    throw std::invalid_argument(path + ": fewer pixels than width x height");
  }
  WriteJob job;
  job.file = std::fopen(path.c_str(), "wb");
  if (job.file == nullptr) {
    throw std::runtime_error(path + ": cannot create: " + std::strerror(errno));
  }
  const bool encoded = encode_rows(&job, pixels.data(), width, height);
  const bool flushed = std::fflush(job.file) == 0 && std::ferror(job.file) == 0;
  const bool closed = std::fclose(job.file) == 0;
  if (!encoded) {
    throw std::runtime_error(path + ": PNG encode failed: " +
                             (job.message[0] != '\0' ? job.message : "libpng setup"));
  }
  if (!flushed || !closed) throw std::runtime_error(path + ": write failed (disk full?)");
}

}  // namespace stage::depth::detail
