// Recorded depth frames (DESIGN.md section 5: drivers/depth sources
// "simulator, recorded frames, librealsense"). A recording is the wire
// format (wire_format.hpp, docs/depth.md "Recordings") stored in a file: an
// 8-byte file magic, then one record per datagram: u32 little-endian length
// + the datagram bytes. Reading feeds the records through a
// DepthFrameAssembler, so a recording is checked exactly like the socket.
//
// Not real-time safe (file I/O): for tools, tests and replay threads.
// Construction throws std::runtime_error when the file cannot be opened or
// is not a recording.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "stage/depth/assembler.hpp"
#include "stage/depth/encoder.hpp"
#include "stage/depth/frame.hpp"

namespace stage::depth {

/// "SDFREC1\n": the first 8 bytes of a recording.
inline constexpr char kRecordingMagic[8] = {'S', 'D', 'F', 'R', 'E', 'C', '1', '\n'};

class DepthRecordingWriter {
 public:
  /// Creates (truncates) the file. `max_datagram_bytes` as DepthFrameEncoder.
  explicit DepthRecordingWriter(const std::string& path,
                                std::size_t max_datagram_bytes = wire::kMaxDatagramBytes);
  ~DepthRecordingWriter();
  DepthRecordingWriter(const DepthRecordingWriter&) = delete;
  DepthRecordingWriter& operator=(const DepthRecordingWriter&) = delete;

  /// Appends every chunk of the frame. kOk, or the encoder's refusal.
  /// Throws std::runtime_error when the write fails (disk full).
  EncodeStatus write(const DepthFrameView& frame);
  /// Flushes and closes; throws std::runtime_error on failure. Idempotent.
  void close();
  std::uint64_t frames_written() const noexcept { return frames_; }

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
  DepthFrameEncoder encoder_;
  std::vector<std::uint8_t> buffer_;
  std::uint64_t frames_ = 0;
};

class DepthRecordingReader {
 public:
  /// Opens the file and checks its magic.
  DepthRecordingReader(const std::string& path, const AssemblerOptions& frames = {});
  ~DepthRecordingReader();
  DepthRecordingReader(const DepthRecordingReader&) = delete;
  DepthRecordingReader& operator=(const DepthRecordingReader&) = delete;

  /// The next complete frame, valid until the next call; nullptr at the end
  /// of the file or at a broken record (see truncated() / bad_record()).
  const DepthFrame* next();

  /// The file ended inside a record.
  bool truncated() const noexcept { return truncated_; }
  /// A record length above 65536 bytes: the rest of the file is not read.
  bool bad_record() const noexcept { return bad_record_; }
  std::uint64_t records_read() const noexcept { return records_; }
  AssemblerStats stats() const noexcept { return assembler_.stats(); }

 private:
  std::FILE* file_ = nullptr;
  DepthFrameAssembler assembler_;
  const DepthFrame* held_ = nullptr;
  std::vector<std::uint8_t> record_;
  std::uint64_t records_ = 0;
  bool truncated_ = false;
  bool bad_record_ = false;
};

}  // namespace stage::depth
