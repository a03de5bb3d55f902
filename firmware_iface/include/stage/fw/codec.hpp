// Codec of the base firmware CAN protocol: docs/firmware_protocol.md
// sections 2-3 and firmware_iface/stage_base.dbc (the DBC is the reference;
// tests/unit/firmware_iface/dbc_agreement_test.cpp checks the two agree).
//
// Signals are little-endian ("Intel", DBC @1) bit fields; every frame has
// DLC 8, a 4-bit rolling counter at bits 52..55 and a CRC-8 SAE J1850 over
// the 11-bit ID (2 bytes, little-endian) and data bytes 0..6, in byte 7.
// Everything in this header is real-time safe: noexcept, no allocation.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <variant>

#include "stage/fw/can_frame.hpp"
#include "stage/fw/messages.hpp"

namespace stage::fw {

/// Who sends a message.
enum class Direction : std::uint8_t { kBaseToPlanner, kPlannerToBase };

/// One signal of a message, exactly as in the DBC's SG_ line.
struct SignalSpec {
  std::string_view name;
  std::uint8_t start_bit;   ///< Intel: bit index of the LSB (byte * 8 + bit)
  std::uint8_t length;      ///< [bits] 1..32
  bool is_signed;           ///< two's complement raw value
  double factor;            ///< physical = raw * factor + offset
  double offset;
  double min;               ///< physical range; encoding saturates to it
  double max;
  std::string_view unit;
};

/// One message, as in the DBC's BO_ line plus its signals.
struct MessageSpec {
  MessageKind kind;
  std::uint32_t id;
  std::string_view name;
  std::uint8_t dlc;
  Direction direction;
  std::uint32_t period_ms;  ///< nominal cycle time [ms]; 0 = event driven
  std::span<const SignalSpec> signals;
};

/// Every message of the protocol, in MessageKind order.
std::span<const MessageSpec> protocol_messages() noexcept;
/// The message with this standard ID, or nullptr.
const MessageSpec* find_message(std::uint32_t id) noexcept;
const MessageSpec& message_spec(MessageKind kind) noexcept;
/// The signal called `name` in `msg`, or nullptr.
const SignalSpec* find_signal(const MessageSpec& msg, std::string_view name) noexcept;

/// Footer layout shared by all messages.
inline constexpr std::uint8_t kCounterStartBit = 52;
inline constexpr std::uint8_t kCounterLength = 4;
inline constexpr std::uint8_t kCrcByte = 7;
inline constexpr std::uint8_t kCounterModulo = 16;
inline constexpr std::uint8_t kProtocolDlc = 8;

// ---------------------------------------------------------------- bit level
/// Raw (unsigned) bits of a little-endian field.
std::uint64_t get_raw_bits(const std::array<std::uint8_t, 8>& data, std::uint8_t start_bit,
                           std::uint8_t length) noexcept;
/// Writes the low `length` bits of `raw` into the field.
void set_raw_bits(std::array<std::uint8_t, 8>& data, std::uint8_t start_bit, std::uint8_t length,
                  std::uint64_t raw) noexcept;
/// Raw value with sign extension when the signal is signed.
std::int64_t get_raw(const CanFrame& frame, const SignalSpec& sig) noexcept;
/// physical = raw * factor + offset.
double get_physical(const CanFrame& frame, const SignalSpec& sig) noexcept;

/// What set_physical had to change.
struct EncodeStats {
  std::uint32_t saturated = 0;   ///< values outside [min, max], clamped
  std::uint32_t non_finite = 0;  ///< NaN or infinity, encoded as the value nearest 0
};
/// Rounds to the nearest raw step, saturating to [min, max]; NaN/inf become
/// the in-range value nearest zero. Returns false when the value was changed
/// by more than rounding (and counts it in `stats`).
bool set_physical(CanFrame& frame, const SignalSpec& sig, double value,
                  EncodeStats* stats = nullptr) noexcept;

// ---------------------------------------------------------------- counter, CRC
/// CRC-8 SAE J1850: poly 0x1D, init 0xFF, no reflection, final XOR 0xFF
/// (check value over "123456789" is 0x4B).
std::uint8_t crc8_sae_j1850(std::span<const std::uint8_t> bytes) noexcept;
/// The protocol CRC of a frame: over ID low byte, ID high byte, data[0..6].
std::uint8_t frame_crc(const CanFrame& frame) noexcept;
/// Writes the rolling counter (0..15) and then the CRC.
void seal_frame(CanFrame& frame, std::uint8_t counter) noexcept;
std::uint8_t frame_counter(const CanFrame& frame) noexcept;

// ---------------------------------------------------------------- messages
/// Decoded payload; the alternative index equals the MessageKind value.
using Message = std::variant<EStop, BaseHeartbeat, VelocityCommand, ModeRequestMsg,
                             PlannerHeartbeat, StatePoseXy, StatePoseZYaw, StateVel,
                             StateAttitude, FaultReport, Battery>;

/// Encodes a message into a sealed frame (ID, DLC 8, signals, counter, CRC).
/// Values are saturated to the signal ranges (see set_physical).
CanFrame encode(const EStop& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const BaseHeartbeat& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const VelocityCommand& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const ModeRequestMsg& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const PlannerHeartbeat& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const StatePoseXy& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const StatePoseZYaw& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const StateVel& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
/// Roll is wrapped to [-pi, pi]; pitch beyond +/-pi/2 saturates (counted).
CanFrame encode(const StateAttitude& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const FaultReport& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
CanFrame encode(const Battery& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;
/// Encodes whichever alternative `msg` holds.
CanFrame encode(const Message& msg, std::uint8_t counter, EncodeStats* stats = nullptr) noexcept;

enum class DecodeStatus : std::uint8_t {
  kOk = 0,
  kNotDataFrame,  ///< extended ID, remote or error frame
  kUnknownId,
  kBadDlc,
  kBadCrc,
  kBadValue,      ///< an enumeration signal holds an undefined value, or an
                  ///< angle lies outside its range (BASE_STATE_ATTITUDE)
};
std::string_view to_string(DecodeStatus status) noexcept;

struct Decoded {
  DecodeStatus status = DecodeStatus::kUnknownId;
  MessageKind kind = MessageKind::kBaseEStop;  ///< valid unless kNotDataFrame/kUnknownId
  std::uint8_t counter = 0;                    ///< rolling counter (valid when kOk)
  Message message{};
};

/// Checks frame type, ID, DLC and CRC, then decodes the signals.
Decoded decode(const CanFrame& frame) noexcept;

}  // namespace stage::fw
