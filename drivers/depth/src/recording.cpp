// Depth recordings (recording.hpp): the wire format's datagrams in a file,
// each behind a u32 little-endian length.
#include "stage/depth/recording.hpp"

#include <array>
#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace stage::depth {
namespace {

constexpr std::size_t kMaxRecordBytes = 65536;

[[noreturn]] void fail(const std::string& what, const std::string& path) {
  throw std::runtime_error("depth recording " + path + ": " + what + " (" + std::strerror(errno) + ")");
}

}  // namespace

DepthRecordingWriter::DepthRecordingWriter(const std::string& path, std::size_t max_datagram_bytes)
    : path_(path), encoder_(max_datagram_bytes), buffer_(max_datagram_bytes) {
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr) fail("cannot create", path);
  if (std::fwrite(kRecordingMagic, 1, sizeof kRecordingMagic, file_) != sizeof kRecordingMagic) {
    std::fclose(file_);
    file_ = nullptr;
    fail("write failed", path);
  }
}

DepthRecordingWriter::~DepthRecordingWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

EncodeStatus DepthRecordingWriter::write(const DepthFrameView& frame) {
  if (file_ == nullptr) throw std::runtime_error("depth recording " + path_ + ": closed");
  const EncodeStatus st = encoder_.check(frame);
  if (st != EncodeStatus::kOk) return st;
  const std::size_t n = encoder_.chunk_count(frame.intrinsics);
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t bytes = 0;
    const EncodeStatus s = encoder_.encode_chunk(frame, i, buffer_, bytes);
    if (s != EncodeStatus::kOk) return s;
    const std::array<std::uint8_t, 4> len{
        static_cast<std::uint8_t>(bytes & 0xFFU), static_cast<std::uint8_t>((bytes >> 8U) & 0xFFU),
        static_cast<std::uint8_t>((bytes >> 16U) & 0xFFU), static_cast<std::uint8_t>(bytes >> 24U)};
    if (std::fwrite(len.data(), 1, len.size(), file_) != len.size() ||
        std::fwrite(buffer_.data(), 1, bytes, file_) != bytes) {
      fail("write failed", path_);
    }
  }
  ++frames_;
  return EncodeStatus::kOk;
}

void DepthRecordingWriter::close() {
  if (file_ == nullptr) return;
  const bool ok = std::fflush(file_) == 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!ok || !closed) fail("close failed", path_);
}

DepthRecordingReader::DepthRecordingReader(const std::string& path, const AssemblerOptions& frames)
    : assembler_(frames), record_(kMaxRecordBytes) {
  file_ = std::fopen(path.c_str(), "rb");
  if (file_ == nullptr) fail("cannot open", path);
  char magic[sizeof kRecordingMagic] = {};
  if (std::fread(magic, 1, sizeof magic, file_) != sizeof magic ||
      std::memcmp(magic, kRecordingMagic, sizeof magic) != 0) {
    std::fclose(file_);
    file_ = nullptr;
    throw std::runtime_error("depth recording " + path + ": not a depth recording (bad magic)");
  }
}

DepthRecordingReader::~DepthRecordingReader() {
  if (file_ != nullptr) std::fclose(file_);
}

const DepthFrame* DepthRecordingReader::next() {
  if (held_ != nullptr) {
    assembler_.release(held_);
    held_ = nullptr;
  }
  while (!truncated_ && !bad_record_) {
    if (const DepthFrame* f = assembler_.acquire()) {
      held_ = f;
      return f;
    }
    std::array<std::uint8_t, 4> len{};
    const std::size_t got = std::fread(len.data(), 1, len.size(), file_);
    if (got == 0) break;  // clean end of file
    if (got != len.size()) {
      truncated_ = true;
      break;
    }
    const std::size_t bytes = std::size_t{len[0]} | (std::size_t{len[1]} << 8U) |
                              (std::size_t{len[2]} << 16U) | (std::size_t{len[3]} << 24U);
    if (bytes > kMaxRecordBytes) {
      bad_record_ = true;
      break;
    }
    if (std::fread(record_.data(), 1, bytes, file_) != bytes) {
      truncated_ = true;
      break;
    }
    ++records_;
    (void)assembler_.add({record_.data(), bytes});
  }
  assembler_.flush();  // a frame cut by the end of the file is incomplete
  if (const DepthFrame* f = assembler_.acquire()) {
    held_ = f;
    return f;
  }
  return nullptr;
}

}  // namespace stage::depth
