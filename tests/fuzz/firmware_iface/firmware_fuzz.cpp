// libFuzzer target: bytes from the network or the bus must never crash or
// corrupt the firmware link (docs/firmware_protocol.md sections 5 and 7).
// The input is read as a UDP tunnel datagram; whatever decodes, and the raw
// bytes cut into CAN frames, go through the codec and BaseLink with time
// advancing, and the link's invariants are checked.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <span>

#include "stage/fw/base_link.hpp"
#include "stage/fw/codec.hpp"
#include "stage/fw/firmware_config.hpp"
#include "stage/fw/udp_tunnel.hpp"

namespace {

void check(bool ok) {
  if (!ok) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace stage;
  static const fw::FirmwareConfig config{};
  fw::BaseLink link(config);
  core::Time now = core::time_from_ns(1'000'000'000);

  std::array<fw::CanFrame, 64> frames{};
  std::size_t count = 0;
  std::uint32_t sequence = 0;
  const auto status = fw::udp_tunnel::decode_datagram(std::span<const std::uint8_t>(data, size),
                                                      frames, count, sequence);
  if (status == fw::udp_tunnel::DatagramStatus::kOk) {
    check(count <= frames.size());
    for (std::size_t i = 0; i < count; ++i) {
      (void)fw::decode(frames[i]);
      (void)link.on_frame(frames[i]);
    }
  }

  // The same bytes as raw frames: 2 id bytes, 1 dlc byte, 8 data bytes.
  for (std::size_t off = 0; off + 11 <= size; off += 11) {
    fw::CanFrame f{};
    f.id = (std::uint32_t{data[off]} | (std::uint32_t{data[off + 1]} << 8)) & 0x7FF;
    f.dlc = static_cast<std::uint8_t>(data[off + 2] % 16);
    std::memcpy(f.data.data(), data + off + 3, 8);
    now += core::from_ms(data[off + 2] / 16);
    f.timestamp = now;
    const fw::Decoded d = fw::decode(f);
    if (d.status == fw::DecodeStatus::kOk) check(f.dlc == 8);
    (void)link.on_frame(f);
    // The same payload sealed (DLC 8, valid CRC), so that every signal
    // decoder and the state assembly see arbitrary values: decoded angles
    // stay within their documented ranges (docs/firmware_protocol.md 3).
    fw::CanFrame sealed = f;
    sealed.dlc = 8;
    fw::seal_frame(sealed, fw::frame_counter(sealed));
    const fw::Decoded ds = fw::decode(sealed);
    const auto* a = std::get_if<fw::StateAttitude>(&ds.message);
    if (ds.status == fw::DecodeStatus::kOk && a != nullptr) {
      check(std::abs(a->roll_rad) <= 3.1416 + 1e-9 && std::abs(a->pitch_rad) <= 1.5708 + 1e-9);
    }
    (void)link.on_frame(sealed);
    const fw::RobotState& rs = link.latest_state();
    check(std::abs(rs.roll_rad) <= 3.1416 + 1e-9 && std::abs(rs.pitch_rad) <= 1.5708 + 1e-9);
    const fw::LinkStatus& s = link.update(now);
    // An active or latched e-stop never leaves the link "ok".
    if (s.estop_active || s.estop_latched) check(!s.ok());
  }
  return 0;
}
