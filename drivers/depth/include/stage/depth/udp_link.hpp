// The depth frame link over a local UDP socket (docs/depth.md "Wire format"
// and "Link options"). DepthSender encodes a frame (encoder.hpp) into buffers it
// allocated at construction and sends its chunks with sendmmsg(2) on a
// connected socket. DepthReceiver binds, reads with recvmmsg(2) into
// preallocated buffers and feeds a DepthFrameAssembler (assembler.hpp).
//
// Construction opens the socket, may throw std::system_error (socket calls)
// or std::invalid_argument (bad address, options). After that: send(),
// send_chunk(), receive(), poll(), acquire(), release() allocate nothing and
// are noexcept; the receiver never blocks except inside poll() up to its
// timeout; the sender's socket is blocking (a loopback send does not wait for
// the receiver; a full receiver drops datagrams).
#pragma once

#include <sys/socket.h>
#include <sys/uio.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "stage/core/counter.hpp"
#include "stage/core/time.hpp"
#include "stage/depth/assembler.hpp"
#include "stage/depth/config.hpp"
#include "stage/depth/encoder.hpp"
#include "stage/depth/frame.hpp"

namespace stage::depth {

struct SendResult {
  EncodeStatus status = EncodeStatus::kOk;
  std::size_t chunks = 0;  ///< chunks of the frame
  std::size_t sent = 0;    ///< chunks the kernel accepted
  int error = 0;           ///< errno of the first failed send, 0 if none
  bool ok() const noexcept { return status == EncodeStatus::kOk && chunks > 0 && sent == chunks; }
};

struct SenderStats {
  std::uint64_t frames_sent = 0;      ///< every chunk accepted by the kernel
  std::uint64_t frames_rejected = 0;  ///< the encoder refused the frame
  std::uint64_t chunks_sent = 0;
  std::uint64_t send_errors = 0;      ///< failed sendmmsg calls (ECONNREFUSED: no receiver yet)
};

class DepthSender {
 public:
  /// Connects a UDP socket to options.address:options.port (port must be > 0)
  /// and allocates buffers for a frame of frames.max_width x max_height.
  explicit DepthSender(const DepthLinkOptions& options);
  ~DepthSender();
  DepthSender(const DepthSender&) = delete;
  DepthSender& operator=(const DepthSender&) = delete;

  /// Sends every chunk of the frame. Real-time safe (no allocation).
  SendResult send(const DepthFrameView& frame) noexcept;
  /// Sends one chunk (to pace a large frame). Real-time safe.
  SendResult send_chunk(const DepthFrameView& frame, std::size_t chunk_index) noexcept;
  /// Chunks the frame takes (0 when it cannot be encoded).
  std::size_t chunk_count(const DepthFrameView& frame) const noexcept {
    return encoder_.chunk_count(frame.intrinsics);
  }

  SenderStats stats() const noexcept;
  int fd() const noexcept { return fd_; }
  const DepthFrameEncoder& encoder() const noexcept { return encoder_; }

 private:
  /// Sends chunks [first, first + count); returns how many went out, `error`
  /// = errno of a failed call (0 if none).
  std::size_t send_batch(std::size_t first, std::size_t count, int& error) noexcept;

  int fd_ = -1;
  DepthFrameEncoder encoder_;
  std::size_t max_pixels_ = 0;
  std::vector<std::uint8_t> buffer_;
  std::vector<std::size_t> sizes_;
  std::vector<::iovec> iov_;
  std::vector<::mmsghdr> msgs_;
  core::RelaxedCounter frames_sent_, frames_rejected_, chunks_sent_, send_errors_;
};

struct ReceiverStats {
  std::uint64_t datagrams = 0;     ///< received from the socket
  std::uint64_t truncated = 0;     ///< longer than the buffer (dropped)
  std::uint64_t socket_errors = 0; ///< failed recvmmsg / poll calls
  AssemblerStats assembler{};
};

class DepthReceiver {
 public:
  /// Binds options.address:options.port (0: ephemeral), non-blocking, and
  /// allocates batch_size buffers of 64 KiB plus the assembler's frames.
  explicit DepthReceiver(const DepthLinkOptions& options);
  ~DepthReceiver();
  DepthReceiver(const DepthReceiver&) = delete;
  DepthReceiver& operator=(const DepthReceiver&) = delete;

  /// Reads every datagram waiting (at most kMaxBatchesPerCall batches) without
  /// blocking and feeds the assembler. Returns the frames completed, or
  /// -errno on a socket error. Real-time safe.
  int receive() noexcept;
  /// Waits up to `timeout` (poll(2), ms resolution) for datagrams, then
  /// receive(). Returns the frames completed (0 on timeout) or -errno.
  int poll(core::Duration timeout) noexcept;
  /// poll() with the options' poll_timeout_ms.
  int poll() noexcept { return poll(poll_timeout_); }

  /// The oldest complete frame not yet taken, or nullptr; valid until
  /// release(). Real-time safe.
  const DepthFrame* acquire() noexcept { return assembler_.acquire(); }
  /// The newest complete frame (older waiting ones dropped, counted).
  const DepthFrame* acquire_latest() noexcept { return assembler_.acquire_latest(); }
  void release(const DepthFrame* frame) noexcept { assembler_.release(frame); }

  ReceiverStats stats() const noexcept;
  const DepthFrameAssembler& assembler() const noexcept { return assembler_; }
  int fd() const noexcept { return fd_; }
  /// The bound port (the kernel's choice when options.port was 0).
  std::uint16_t local_port() const noexcept { return local_port_; }
  /// Usable receive buffer the kernel granted [bytes].
  std::size_t rcvbuf_granted_bytes() const noexcept { return rcvbuf_granted_bytes_; }

  /// Bound on the work of one receive() call.
  static constexpr std::size_t kMaxBatchesPerCall = 64;

 private:
  int fd_ = -1;
  std::uint16_t local_port_ = 0;
  std::size_t rcvbuf_granted_bytes_ = 0;
  std::size_t batch_size_ = 0;
  core::Duration poll_timeout_{};
  std::vector<std::uint8_t> buffers_;
  std::vector<::iovec> iov_;
  std::vector<::mmsghdr> msgs_;
  DepthFrameAssembler assembler_;
  core::RelaxedCounter datagrams_, truncated_, socket_errors_;
};

}  // namespace stage::depth
