// The depth link as a DepthSource (stage/depth/source.hpp; docs/depth.md
// "Sources"): a DepthReceiver bound to the link's address and port. Frame
// accounting for a sender that numbers its frames (stage_sim in hil mode):
// every frame sent is either taken, or dropped as superseded (complete, but
// a newer one was taken first or the pool overwrote it) or lost (incomplete
// on the link, or no datagram of it arrived: a gap in the seqs).
// Construction opens the socket (may throw std::system_error /
// std::invalid_argument); the rest is real-time safe.
#pragma once

#include <string>
#include <string_view>

#include "stage/depth/config.hpp"
#include "stage/depth/source.hpp"
#include "stage/depth/udp_link.hpp"

namespace stage::depth {

class UdpDepthSource final : public DepthSource {
 public:
  explicit UdpDepthSource(const DepthLinkOptions& options);

  std::string_view kind() const noexcept override { return "udp"; }
  std::string describe() const override;
  int poll(core::Duration timeout) noexcept override;
  const DepthFrame* acquire_latest() noexcept override;
  void release(const DepthFrame* frame) noexcept override { rx_.release(frame); }
  DepthSourceCounters counters() const noexcept override;

  const DepthReceiver& receiver() const noexcept { return rx_; }

 private:
  DepthLinkOptions options_;
  DepthReceiver rx_;
  core::RelaxedCounter taken_;
};

}  // namespace stage::depth
