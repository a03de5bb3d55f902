// DepthSender / DepthReceiver (udp_link.hpp): wire format v1 over a UDP
// socket. Socket options from socket(7) (SO_SNDBUF, SO_RCVBUF(FORCE)) and
// udp(7); batches with sendmmsg(2) / recvmmsg(2).
#include "stage/depth/udp_link.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <string>
#include <system_error>

namespace stage::depth {
namespace {

/// Receive slot: the largest UDP payload over IPv4 (65507) fits.
constexpr std::size_t kSlotBytes = 65536;

[[noreturn]] void throw_errno(const std::string& what) {
  throw std::system_error(errno, std::generic_category(), "depth link: " + what);
}

/// Dotted quad or host name -> IPv4 address (network byte order).
in_addr resolve(const std::string& host) {
  in_addr a{};
  if (inet_pton(AF_INET, host.c_str(), &a) == 1) return a;
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* result = nullptr;
  const int rc = ::getaddrinfo(host.c_str(), nullptr, &hints, &result);
  if (rc != 0 || result == nullptr) {
    throw std::invalid_argument("depth link: cannot resolve '" + host + "': " + ::gai_strerror(rc));
  }
  sockaddr_in sin{};
  std::memcpy(&sin, result->ai_addr, sizeof sin);
  ::freeaddrinfo(result);
  return sin.sin_addr;
}

int clamp_int(std::size_t v) { return v > 0x3FFFFFFF ? 0x3FFFFFFF : static_cast<int>(v); }

}  // namespace

// ---------------------------------------------------------------- sender

DepthSender::DepthSender(const DepthLinkOptions& options)
    : encoder_(options.max_datagram_bytes) {
  if (options.port == 0) throw std::invalid_argument("depth sender: port must be > 0");
  if (options.frames.max_width == 0 || options.frames.max_width > wire::kMaxSide ||
      options.frames.max_height == 0 || options.frames.max_height > wire::kMaxSide) {
    throw std::invalid_argument("depth sender: max_width / max_height must be in [1, 8192]");
  }
  DepthIntrinsics largest;
  largest.width = options.frames.max_width;
  largest.height = options.frames.max_height;
  const std::size_t chunks = encoder_.chunk_count(largest);
  if (chunks == 0) throw std::invalid_argument("depth sender: one row does not fit a datagram");
  max_pixels_ = largest.pixel_count();

  sockaddr_in dst{};
  dst.sin_family = AF_INET;
  dst.sin_port = htons(options.port);
  dst.sin_addr = resolve(options.address);

  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw_errno("socket");
  try {
    if (options.sndbuf_bytes > 0) {
      const int want = clamp_int(options.sndbuf_bytes);
      if (::setsockopt(fd_, SOL_SOCKET, SO_SNDBUFFORCE, &want, sizeof want) != 0 &&
          ::setsockopt(fd_, SOL_SOCKET, SO_SNDBUF, &want, sizeof want) != 0) {
        throw_errno("setsockopt(SO_SNDBUF)");
      }
    }
    if (::connect(fd_, reinterpret_cast<const sockaddr*>(&dst), sizeof dst) != 0) {
      throw_errno("connect " + options.address + ":" + std::to_string(options.port));
    }
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
  buffer_.assign(chunks * encoder_.max_datagram_bytes(), 0);
  sizes_.assign(chunks, 0);
  iov_.assign(chunks, ::iovec{});
  msgs_.assign(chunks, ::mmsghdr{});
}

DepthSender::~DepthSender() {
  if (fd_ >= 0) ::close(fd_);
}

std::size_t DepthSender::send_batch(std::size_t first, std::size_t count, int& error) noexcept {
  error = 0;
  std::size_t done = 0;
  while (done < count) {
    for (std::size_t i = 0; i < count - done; ++i) {
      const std::size_t c = first + done + i;
      iov_[i].iov_base = buffer_.data() + c * encoder_.max_datagram_bytes();
      iov_[i].iov_len = sizes_[c];
      msgs_[i] = ::mmsghdr{};
      msgs_[i].msg_hdr.msg_iov = &iov_[i];
      msgs_[i].msg_hdr.msg_iovlen = 1;
    }
    const int n = ::sendmmsg(fd_, msgs_.data(), static_cast<unsigned>(count - done), 0);
    if (n < 0) {
      if (errno == EINTR) continue;
      error = errno;  // ECONNREFUSED: no receiver bound (yet)
      send_errors_.add();
      break;
    }
    if (n == 0) break;
    done += static_cast<std::size_t>(n);
  }
  chunks_sent_.add(done);
  return done;
}

SendResult DepthSender::send(const DepthFrameView& frame) noexcept {
  SendResult r;
  if (frame.intrinsics.pixel_count() > max_pixels_ || frame.intrinsics.width > 0xFFFF) {
    r.status = EncodeStatus::kBufferTooSmall;
    frames_rejected_.add();
    return r;
  }
  std::size_t chunks = 0;
  r.status = encoder_.encode(frame, buffer_, sizes_, chunks);
  if (r.status != EncodeStatus::kOk) {
    frames_rejected_.add();
    return r;
  }
  r.chunks = chunks;
  r.sent = send_batch(0, chunks, r.error);
  if (r.ok()) frames_sent_.add();
  return r;
}

SendResult DepthSender::send_chunk(const DepthFrameView& frame, std::size_t chunk_index) noexcept {
  SendResult r;
  r.chunks = encoder_.chunk_count(frame.intrinsics);
  const std::size_t room = encoder_.max_datagram_bytes();
  r.status = encoder_.encode_chunk(frame, chunk_index, {buffer_.data(), room}, sizes_[0]);
  if (r.status != EncodeStatus::kOk) {
    frames_rejected_.add();
    r.chunks = 0;
    return r;
  }
  r.sent = send_batch(0, 1, r.error);
  r.chunks = 1;  // of this call
  return r;
}

SenderStats DepthSender::stats() const noexcept {
  return {frames_sent_.get(), frames_rejected_.get(), chunks_sent_.get(), send_errors_.get()};
}

// -------------------------------------------------------------- receiver

DepthReceiver::DepthReceiver(const DepthLinkOptions& options) : assembler_(options.frames) {
  if (options.batch_size == 0) throw std::invalid_argument("depth receiver: batch_size must be > 0");
  sockaddr_in local{};
  local.sin_family = AF_INET;
  local.sin_port = htons(options.port);
  // The bind address must be a dotted quad (no name lookup at start-up).
  if (inet_pton(AF_INET, options.address.c_str(), &local.sin_addr) != 1) {
    throw std::invalid_argument("depth receiver: bind address '" + options.address +
                                "' is not an IPv4 address");
  }

  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw_errno("socket");
  try {
    if (options.rcvbuf_bytes > 0) {
      const int want = clamp_int(options.rcvbuf_bytes);
      if (::setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &want, sizeof want) != 0 &&
          ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &want, sizeof want) != 0) {
        throw_errno("setsockopt(SO_RCVBUF)");
      }
    }
    int granted = 0;
    socklen_t len = sizeof granted;
    if (::getsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &granted, &len) != 0) {
      throw_errno("getsockopt(SO_RCVBUF)");
    }
    rcvbuf_granted_bytes_ = static_cast<std::size_t>(granted) / 2;  // the kernel doubles it
    if (::bind(fd_, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0) {
      throw_errno("bind " + options.address + ":" + std::to_string(options.port));
    }
    sockaddr_in bound{};
    socklen_t bound_len = sizeof bound;
    if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&bound), &bound_len) != 0) {
      throw_errno("getsockname");
    }
    local_port_ = ntohs(bound.sin_port);
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
  batch_size_ = options.batch_size;
  poll_timeout_ = std::chrono::milliseconds(options.poll_timeout_ms);
  buffers_.assign(batch_size_ * kSlotBytes, 0);
  iov_.assign(batch_size_, ::iovec{});
  msgs_.assign(batch_size_, ::mmsghdr{});
  for (std::size_t i = 0; i < batch_size_; ++i) {
    iov_[i].iov_base = buffers_.data() + i * kSlotBytes;
    iov_[i].iov_len = kSlotBytes;
  }
}

DepthReceiver::~DepthReceiver() {
  if (fd_ >= 0) ::close(fd_);
}

int DepthReceiver::receive() noexcept {
  int completed = 0;
  for (std::size_t batch = 0; batch < kMaxBatchesPerCall; ++batch) {
    for (std::size_t i = 0; i < batch_size_; ++i) {
      msgs_[i] = ::mmsghdr{};
      msgs_[i].msg_hdr.msg_iov = &iov_[i];
      msgs_[i].msg_hdr.msg_iovlen = 1;
    }
    const int n =
        ::recvmmsg(fd_, msgs_.data(), static_cast<unsigned>(batch_size_), MSG_DONTWAIT, nullptr);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) break;
      socket_errors_.add();
      return -errno;
    }
    for (int i = 0; i < n; ++i) {
      const ::mmsghdr& m = msgs_[static_cast<std::size_t>(i)];
      datagrams_.add();
      if ((m.msg_hdr.msg_flags & MSG_TRUNC) != 0 || m.msg_len > kSlotBytes) {
        truncated_.add();
        continue;
      }
      const std::span<const std::uint8_t> bytes{
          buffers_.data() + static_cast<std::size_t>(i) * kSlotBytes, m.msg_len};
      if (assembler_.add(bytes) == ChunkResult::kFrameComplete) ++completed;
    }
    if (static_cast<std::size_t>(n) < batch_size_) break;
  }
  return completed;
}

int DepthReceiver::poll(core::Duration timeout) noexcept {
  const std::int64_t ms64 = std::clamp<std::int64_t>(
      (timeout.count() + 999'999) / 1'000'000, 0, 0x7FFFFFFF);
  ::pollfd p{fd_, POLLIN, 0};
  const int rc = ::poll(&p, 1, static_cast<int>(ms64));
  if (rc < 0) {
    if (errno == EINTR) return 0;
    socket_errors_.add();
    return -errno;
  }
  if (rc == 0) return 0;
  return receive();
}

ReceiverStats DepthReceiver::stats() const noexcept {
  return {datagrams_.get(), truncated_.get(), socket_errors_.get(), assembler_.stats()};
}

}  // namespace stage::depth
