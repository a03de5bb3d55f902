// The depth link as a DepthSource: see stage/depth/udp_source.hpp.
#include "stage/depth/udp_source.hpp"

namespace stage::depth {

UdpDepthSource::UdpDepthSource(const DepthLinkOptions& options) : options_(options), rx_(options) {}

std::string UdpDepthSource::describe() const {
  std::string s = "UDP depth link on " + options_.address + ":" + std::to_string(rx_.local_port()) +
                  ", receive buffer " + std::to_string(rx_.rcvbuf_granted_bytes()) + " bytes granted of " +
                  std::to_string(options_.rcvbuf_bytes) + " asked, frames up to " +
                  std::to_string(options_.frames.max_width) + "x" +
                  std::to_string(options_.frames.max_height);
  return s;
}

int UdpDepthSource::poll(core::Duration timeout) noexcept { return rx_.poll(timeout); }

const DepthFrame* UdpDepthSource::acquire_latest() noexcept {
  const DepthFrame* f = rx_.acquire_latest();
  if (f != nullptr) taken_.add();
  return f;
}

DepthSourceCounters UdpDepthSource::counters() const noexcept {
  const ReceiverStats s = rx_.stats();
  DepthSourceCounters c;
  c.frames = s.assembler.frames_completed;
  c.taken = taken_.get();
  c.superseded = s.assembler.frames_skipped + s.assembler.frames_overwritten;
  c.lost = s.assembler.frames_incomplete + s.assembler.frames_missing;
  c.errors = s.socket_errors;
  return c;
}

}  // namespace stage::depth
