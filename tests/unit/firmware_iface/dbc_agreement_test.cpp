// The codec follows firmware_iface/stage_base.dbc (docs/firmware_protocol.md
// section 3): this test parses the DBC itself (BO_, SG_, BA_ GenMsgCycleTime
// lines), compares every message and signal with the codec's tables, and
// checks the codec's encode/decode bit by bit against the DBC definitions
// with its own bit packing. Where python3 with canmatrix (Debian
// python3-canmatrix) or cantools is installed, the DBC must also load in that
// tool, the tool's view of every message and signal must equal the codec's,
// and the tool must decode and re-encode the codec's frames identically.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "stage/fw/codec.hpp"

namespace stage::fw {
namespace {

struct DbcSignal {
  std::string name;
  int start = 0;
  int length = 0;
  bool intel = true;
  bool is_signed = false;
  double factor = 1.0;
  double offset = 0.0;
  double min = 0.0;
  double max = 0.0;
  std::string unit;
};

struct DbcMessage {
  std::uint32_t id = 0;
  std::string name;
  int dlc = 0;
  std::string sender;
  int cycle_ms = -1;
  std::vector<DbcSignal> signals;
  const DbcSignal* find(const std::string& n) const {
    for (const auto& s : signals) {
      if (s.name == n) return &s;
    }
    return nullptr;
  }
  /// The signal, or (with a test failure) an empty one.
  const DbcSignal& at(const std::string& n) const {
    static const DbcSignal kMissing{};
    const DbcSignal* s = find(n);
    if (s == nullptr) {
      ADD_FAILURE() << name << " has no signal " << n;
      return kMissing;
    }
    return *s;
  }
};

std::map<std::uint32_t, DbcMessage> parse_dbc(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << "cannot open " << path;
  const std::regex bo(R"(^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)\s*$)");
  const std::regex sg(
      R"(^\s+SG_\s+(\w+)\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*\(([-+0-9.eE]+),([-+0-9.eE]+)\)\s*\[([-+0-9.eE]+)\|([-+0-9.eE]+)\]\s*\"([^\"]*)\"\s+(.*)$)");
  const std::regex cycle(R"(^BA_\s+\"GenMsgCycleTime\"\s+BO_\s+(\d+)\s+(\d+)\s*;)");
  std::map<std::uint32_t, DbcMessage> out;
  DbcMessage* current = nullptr;
  std::string line;
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_match(line, m, bo)) {
      DbcMessage msg;
      msg.id = static_cast<std::uint32_t>(std::stoul(m[1]));
      msg.name = m[2];
      msg.dlc = std::stoi(m[3]);
      msg.sender = m[4];
      current = &(out[msg.id] = msg);
    } else if (std::regex_match(line, m, sg)) {
      EXPECT_NE(current, nullptr) << "SG_ outside BO_: " << line;
      if (current == nullptr) continue;
      DbcSignal s;
      s.name = m[1];
      s.start = std::stoi(m[2]);
      s.length = std::stoi(m[3]);
      s.intel = m[4] == "1";
      s.is_signed = m[5] == "-";
      s.factor = std::stod(m[6]);
      s.offset = std::stod(m[7]);
      s.min = std::stod(m[8]);
      s.max = std::stod(m[9]);
      s.unit = m[10];
      current->signals.push_back(s);
    } else if (std::regex_search(line, m, cycle)) {
      const auto id = static_cast<std::uint32_t>(std::stoul(m[1]));
      if (out.count(id) != 0) out[id].cycle_ms = std::stoi(m[2]);
    } else if (line.rfind(" SG_", 0) == 0) {
      ADD_FAILURE() << "unparsed SG_ line: " << line;
    } else if (line.empty()) {
      current = nullptr;
    }
  }
  return out;
}

const std::map<std::uint32_t, DbcMessage>& dbc() {
  static const auto db = parse_dbc(STAGE_FW_DBC_FILE);
  return db;
}

// Independent Intel bit packing, one bit at a time.
std::uint64_t dbc_extract(const CanFrame& f, const DbcSignal& s) {
  std::uint64_t raw = 0;
  for (int i = 0; i < s.length; ++i) {
    const int bit = s.start + i;
    const std::uint64_t b = (f.data[static_cast<std::size_t>(bit / 8)] >> (bit % 8)) & 1u;
    raw |= b << i;
  }
  return raw;
}
double dbc_physical(const CanFrame& f, const DbcSignal& s) {
  const std::uint64_t raw = dbc_extract(f, s);
  std::int64_t v = static_cast<std::int64_t>(raw);
  if (s.is_signed && ((raw >> (s.length - 1)) & 1u) != 0) v -= std::int64_t{1} << s.length;
  return static_cast<double>(v) * s.factor + s.offset;
}
void dbc_insert(CanFrame& f, const DbcSignal& s, double physical) {
  const auto v = static_cast<std::int64_t>(std::llround((physical - s.offset) / s.factor));
  const auto raw = static_cast<std::uint64_t>(v);
  for (int i = 0; i < s.length; ++i) {
    const int bit = s.start + i;
    auto& byte = f.data[static_cast<std::size_t>(bit / 8)];
    const auto mask = static_cast<std::uint8_t>(1u << (bit % 8));
    byte = ((raw >> i) & 1u) != 0 ? static_cast<std::uint8_t>(byte | mask)
                                  : static_cast<std::uint8_t>(byte & ~mask);
  }
}
std::uint8_t independent_crc(const CanFrame& f) {
  // CRC-8 SAE J1850 with a 256-entry table built here.
  std::array<std::uint8_t, 256> table{};
  for (int i = 0; i < 256; ++i) {
    auto c = static_cast<std::uint8_t>(i);
    for (int k = 0; k < 8; ++k) c = static_cast<std::uint8_t>((c & 0x80) ? (c << 1) ^ 0x1D : (c << 1));
    table[static_cast<std::size_t>(i)] = c;
  }
  std::uint8_t crc = 0xFF;
  const std::array<std::uint8_t, 2> id{static_cast<std::uint8_t>(f.id & 0xFF),
                                       static_cast<std::uint8_t>(f.id >> 8)};
  for (const auto b : id) crc = table[crc ^ b];
  for (std::size_t i = 0; i < 7; ++i) crc = table[crc ^ f.data[i]];
  return static_cast<std::uint8_t>(crc ^ 0xFF);
}

// Field access for every signal of every message.
struct Field {
  std::function<void(Message&, double)> set;
  std::function<double(const Message&)> get;
  bool angle = false;
};
template <class T, class F>
Field field(F member) {
  return Field{[member](Message& m, double v) {
                 using V = std::remove_reference_t<decltype(std::get<T>(m).*member)>;
                 if constexpr (std::is_same_v<V, bool>) {
                   std::get<T>(m).*member = v != 0.0;
                 } else if constexpr (std::is_enum_v<V>) {
                   std::get<T>(m).*member = static_cast<V>(static_cast<int>(v));
                 } else {
                   std::get<T>(m).*member = static_cast<V>(v);
                 }
               },
               [member](const Message& m) { return static_cast<double>(std::get<T>(m).*member); }};
}

struct MessageFields {
  Message prototype;
  std::map<std::string, Field> fields;
};

std::map<MessageKind, MessageFields> all_fields() {
  std::map<MessageKind, MessageFields> f;
  f[MessageKind::kBaseEStop] = {EStop{}, {{"active", field<EStop>(&EStop::active)},
                                          {"source_button", field<EStop>(&EStop::source_button)},
                                          {"source_remote", field<EStop>(&EStop::source_remote)},
                                          {"source_base", field<EStop>(&EStop::source_base)}}};
  f[MessageKind::kBaseHeartbeat] = {
      BaseHeartbeat{},
      {{"mode", field<BaseHeartbeat>(&BaseHeartbeat::mode)},
       {"base_kind", field<BaseHeartbeat>(&BaseHeartbeat::kind)},
       {"ready", field<BaseHeartbeat>(&BaseHeartbeat::ready)},
       {"fault_present", field<BaseHeartbeat>(&BaseHeartbeat::fault_present)},
       {"estop_active", field<BaseHeartbeat>(&BaseHeartbeat::estop_active)},
       {"motors_powered", field<BaseHeartbeat>(&BaseHeartbeat::motors_powered)},
       {"low_battery", field<BaseHeartbeat>(&BaseHeartbeat::low_battery)},
       {"command_timeout", field<BaseHeartbeat>(&BaseHeartbeat::command_timeout)},
       {"protocol_version", field<BaseHeartbeat>(&BaseHeartbeat::protocol_version)}}};
  f[MessageKind::kPlannerVelocityCmd] = {
      VelocityCommand{},
      {{"vx", field<VelocityCommand>(&VelocityCommand::vx_mps)},
       {"vy", field<VelocityCommand>(&VelocityCommand::vy_mps)},
       {"vz", field<VelocityCommand>(&VelocityCommand::vz_mps)},
       {"yaw_rate", field<VelocityCommand>(&VelocityCommand::yaw_rate_radps)}}};
  f[MessageKind::kPlannerModeRequest] = {ModeRequestMsg{},
                                         {{"mode", field<ModeRequestMsg>(&ModeRequestMsg::mode)}}};
  f[MessageKind::kPlannerHeartbeat] = {
      PlannerHeartbeat{},
      {{"state", field<PlannerHeartbeat>(&PlannerHeartbeat::state)},
       {"stop_request", field<PlannerHeartbeat>(&PlannerHeartbeat::stop_request)},
       {"uptime", field<PlannerHeartbeat>(&PlannerHeartbeat::uptime_s)}}};
  f[MessageKind::kBaseStatePoseXy] = {StatePoseXy{},
                                      {{"x", field<StatePoseXy>(&StatePoseXy::x_m)},
                                       {"y", field<StatePoseXy>(&StatePoseXy::y_m)},
                                       {"pose_valid", field<StatePoseXy>(&StatePoseXy::pose_valid)}}};
  Field yaw = field<StatePoseZYaw>(&StatePoseZYaw::yaw_rad);
  yaw.angle = true;
  f[MessageKind::kBaseStatePoseZYaw] = {StatePoseZYaw{},
                                        {{"z", field<StatePoseZYaw>(&StatePoseZYaw::z_m)}, {"yaw", yaw}}};
  f[MessageKind::kBaseStateVel] = {StateVel{},
                                   {{"vx", field<StateVel>(&StateVel::vx_mps)},
                                    {"vy", field<StateVel>(&StateVel::vy_mps)},
                                    {"vz", field<StateVel>(&StateVel::vz_mps)},
                                    {"yaw_rate", field<StateVel>(&StateVel::yaw_rate_radps)}}};
  Field roll = field<StateAttitude>(&StateAttitude::roll_rad);
  roll.angle = true;  // wrapped to [-pi, pi] like yaw
  f[MessageKind::kBaseStateAttitude] = {
      StateAttitude{}, {{"roll", roll}, {"pitch", field<StateAttitude>(&StateAttitude::pitch_rad)}}};
  f[MessageKind::kBaseFault] = {FaultReport{},
                                {{"code", field<FaultReport>(&FaultReport::code)},
                                 {"subsystem", field<FaultReport>(&FaultReport::subsystem)},
                                 {"severity", field<FaultReport>(&FaultReport::severity)},
                                 {"active", field<FaultReport>(&FaultReport::active)},
                                 {"active_count", field<FaultReport>(&FaultReport::active_count)}}};
  f[MessageKind::kBaseBattery] = {Battery{},
                                  {{"voltage", field<Battery>(&Battery::voltage_v)},
                                   {"current", field<Battery>(&Battery::current_a)},
                                   {"charge", field<Battery>(&Battery::charge_pct)},
                                   {"temperature", field<Battery>(&Battery::temperature_c)}}};
  return f;
}

// Test values of a signal: both ends of the range and an interior step.
std::vector<double> test_values(const DbcSignal& s) {
  const double steps = std::round((s.max - s.min) / s.factor);
  const double mid = s.min + std::round(steps * 0.37) * s.factor;
  return {s.min, s.max, mid};
}

bool same_value(double a, double b, double tol, bool angle) {
  if (angle) {
    const double d = std::remainder(a - b, 2.0 * std::numbers::pi);
    return std::abs(d) <= tol;
  }
  return std::abs(a - b) <= tol;
}

TEST(DbcAgreement, EveryMessageMatchesTheCodecTable) {
  ASSERT_EQ(dbc().size(), protocol_messages().size());
  for (const MessageSpec& spec : protocol_messages()) {
    SCOPED_TRACE(std::string(spec.name));
    ASSERT_EQ(dbc().count(spec.id), 1u);
    const DbcMessage& msg = dbc().at(spec.id);
    EXPECT_EQ(msg.name, spec.name);
    EXPECT_EQ(msg.dlc, spec.dlc);
    EXPECT_EQ(msg.sender, spec.direction == Direction::kBaseToPlanner ? "BASE" : "PLANNER");
    EXPECT_EQ(msg.cycle_ms, static_cast<int>(spec.period_ms));
    EXPECT_LE(spec.id, 0x7FFu);
  }
}

TEST(DbcAgreement, EverySignalMatchesFieldByField) {
  for (const MessageSpec& spec : protocol_messages()) {
    const DbcMessage& msg = dbc().at(spec.id);
    EXPECT_EQ(msg.signals.size(), spec.signals.size()) << spec.name;
    std::uint64_t used = 0;
    for (const DbcSignal& d : msg.signals) {
      SCOPED_TRACE(std::string(spec.name) + "." + d.name);
      const SignalSpec* s = find_signal(spec, d.name);
      ASSERT_NE(s, nullptr) << "signal missing from the codec";
      EXPECT_EQ(d.start, s->start_bit);
      EXPECT_EQ(d.length, s->length);
      EXPECT_TRUE(d.intel) << "the protocol is little-endian (Intel) only";
      EXPECT_EQ(d.is_signed, s->is_signed);
      EXPECT_DOUBLE_EQ(d.factor, s->factor);
      EXPECT_DOUBLE_EQ(d.offset, s->offset);
      EXPECT_DOUBLE_EQ(d.min, s->min);
      EXPECT_DOUBLE_EQ(d.max, s->max);
      EXPECT_EQ(d.unit, s->unit);
      // Ranges are whole steps and fit the field.
      const double raw_min = (d.min - d.offset) / d.factor;
      const double raw_max = (d.max - d.offset) / d.factor;
      EXPECT_NEAR(raw_min, std::round(raw_min), 1e-6);
      EXPECT_NEAR(raw_max, std::round(raw_max), 1e-6);
      const double lo = d.is_signed ? -std::ldexp(1.0, d.length - 1) : 0.0;
      const double hi = d.is_signed ? std::ldexp(1.0, d.length - 1) - 1 : std::ldexp(1.0, d.length) - 1;
      EXPECT_GE(std::round(raw_min), lo);
      EXPECT_LE(std::round(raw_max), hi);
      // No overlap, inside 8 bytes.
      ASSERT_LE(d.start + d.length, 64);
      const std::uint64_t mask = (d.length == 64 ? ~0ull : ((1ull << d.length) - 1)) << d.start;
      EXPECT_EQ(used & mask, 0u) << "overlapping signals";
      used |= mask;
    }
    // Every message has the common footer.
    ASSERT_NE(msg.find("counter"), nullptr) << spec.name;
    ASSERT_NE(msg.find("crc"), nullptr) << spec.name;
    EXPECT_EQ(msg.at("counter").start, 52);
    EXPECT_EQ(msg.at("counter").length, 4);
    EXPECT_EQ(msg.at("crc").start, 56);
    EXPECT_EQ(msg.at("crc").length, 8);
  }
}

TEST(DbcAgreement, CodecEncodeMatchesDbcBitsForEverySignal) {
  const auto fields = all_fields();
  for (const MessageSpec& spec : protocol_messages()) {
    const DbcMessage& msg = dbc().at(spec.id);
    const MessageFields& mf = fields.at(spec.kind);
    EXPECT_EQ(mf.fields.size() + 2, msg.signals.size()) << spec.name << ": field map incomplete";
    for (const auto& [name, fld] : mf.fields) {
      const DbcSignal* d = msg.find(name);
      ASSERT_NE(d, nullptr) << spec.name << "." << name;
      for (const double v : test_values(*d)) {
        SCOPED_TRACE(std::string(spec.name) + "." + name + " = " + std::to_string(v));
        Message m = mf.prototype;
        fld.set(m, v);
        const std::uint8_t counter = 11;
        const CanFrame f = encode(m, counter);
        EXPECT_EQ(f.id, msg.id);
        EXPECT_EQ(f.dlc, msg.dlc);
        EXPECT_TRUE(same_value(dbc_physical(f, *d), v, d->factor / 2, fld.angle))
            << "DBC reads " << dbc_physical(f, *d);
        EXPECT_EQ(dbc_extract(f, msg.at("counter")), counter);
        EXPECT_EQ(dbc_extract(f, msg.at("crc")), independent_crc(f));
        // Other signals keep their prototype (zero) values.
        for (const DbcSignal& other : msg.signals) {
          if (other.name == name || other.name == "counter" || other.name == "crc") continue;
          EXPECT_EQ(dbc_physical(f, other), mf.fields.at(other.name).get(mf.prototype)) << other.name;
        }
      }
    }
  }
}

TEST(DbcAgreement, CodecDecodesFramesPackedPerDbc) {
  const auto fields = all_fields();
  for (const MessageSpec& spec : protocol_messages()) {
    const DbcMessage& msg = dbc().at(spec.id);
    const MessageFields& mf = fields.at(spec.kind);
    for (const auto& [name, fld] : mf.fields) {
      const DbcSignal& d = msg.at(name);
      for (const double v : test_values(d)) {
        SCOPED_TRACE(std::string(spec.name) + "." + name + " = " + std::to_string(v));
        CanFrame f{};
        f.id = msg.id;
        f.dlc = static_cast<std::uint8_t>(msg.dlc);
        dbc_insert(f, d, v);
        dbc_insert(f, msg.at("counter"), 6);
        f.data[7] = independent_crc(f);
        const Decoded dec = decode(f);
        ASSERT_EQ(dec.status, DecodeStatus::kOk) << to_string(dec.status);
        EXPECT_EQ(dec.counter, 6);
        EXPECT_NEAR(fld.get(dec.message), v, d.factor / 2);
      }
    }
  }
}

TEST(ProtocolDoc, CansendExamplesAreValidFrames) {
  std::ifstream doc(std::string(STAGE_SOURCE_DIR) + "/docs/firmware_protocol.md");
  ASSERT_TRUE(doc.good());
  const std::regex cansend(R"(^cansend \w+ ([0-9A-Fa-f]{3})#([0-9A-Fa-f]{16})\s)");
  std::string line;
  std::smatch m;
  int examples = 0;
  while (std::getline(doc, line)) {
    if (!std::regex_search(line, m, cansend)) continue;
    CanFrame f{};
    f.id = static_cast<std::uint32_t>(std::stoul(m[1], nullptr, 16));
    f.dlc = 8;
    const std::string hex = m[2];
    for (std::size_t i = 0; i < 8; ++i) {
      f.data[i] = static_cast<std::uint8_t>(std::stoul(hex.substr(2 * i, 2), nullptr, 16));
    }
    EXPECT_EQ(decode(f).status, DecodeStatus::kOk) << line;
    ++examples;
  }
  EXPECT_GE(examples, 10);
}

// ------------------------------------------------------------- standard tools
/// A python interpreter that can import `module`, or "" when there is none.
std::string python_with(const std::string& module) {
  for (const char* py : {"python3", "/usr/bin/python3"}) {
    const std::string cmd = std::string(py) + " -c 'import " + module + "' >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return py;
  }
  return "";
}

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), static_cast<int>(buf.size()), p) != nullptr) out += buf.data();
  const int rc = ::pclose(p);
  EXPECT_EQ(rc, 0) << cmd << "\n" << out;
  return out;
}

/// One codec-encoded frame per signal and test value, and what it must decode to.
struct ToolCase {
  std::uint32_t id;
  std::string signal;
  double value;
  double tol;
  bool angle;
};

std::string write_tool_frames(std::vector<ToolCase>& cases) {
  const auto fields = all_fields();
  std::ostringstream frames;
  for (const MessageSpec& spec : protocol_messages()) {
    const DbcMessage& msg = dbc().at(spec.id);
    for (const auto& [name, fld] : fields.at(spec.kind).fields) {
      const DbcSignal& d = msg.at(name);
      for (const double v : test_values(d)) {
        Message m = fields.at(spec.kind).prototype;
        fld.set(m, v);
        const CanFrame f = encode(m, 5);
        frames << f.id << ' ';
        for (const auto b : f.data) {
          std::array<char, 3> hex{};
          std::snprintf(hex.data(), hex.size(), "%02x", b);
          frames << hex.data();
        }
        frames << ' ' << name << '\n';
        cases.push_back({f.id, name, v, d.factor / 2, fld.angle});
      }
    }
  }
  const std::string file = std::string(STAGE_BINARY_DIR) + "/fw_tool_frames.txt";
  std::ofstream(file) << frames.str();
  return file;
}

/// Checks the tool's "F id signal value counter same" lines against `cases`.
void check_tool_decodes(const std::string& out, const std::vector<ToolCase>& cases) {
  std::istringstream lines(out);
  std::size_t i = 0;
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("F ", 0) != 0) continue;
    ASSERT_LT(i, cases.size()) << line;
    std::istringstream ls(line.substr(2));
    std::uint32_t id = 0;
    std::string name;
    double value = 0;
    int counter = 0;
    std::string same;
    ls >> id >> name >> value >> counter >> same;
    const ToolCase& e = cases[i++];
    SCOPED_TRACE(line);
    EXPECT_EQ(id, e.id);
    EXPECT_EQ(name, e.signal);
    EXPECT_TRUE(same_value(value, e.value, e.tol, e.angle)) << value << " vs " << e.value;
    EXPECT_EQ(counter, 5);
    EXPECT_EQ(same, "same") << "re-encoding by the tool changed the frame";
  }
  EXPECT_EQ(i, cases.size()) << out;
}

/// Checks the tool's "M ..." and "S ..." lines (its view of the DBC) against the codec.
void check_tool_metadata(const std::string& out) {
  std::istringstream lines(out);
  std::string line;
  std::size_t messages = 0;
  std::size_t signals = 0;
  while (std::getline(lines, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    SCOPED_TRACE(line);
    if (tag == "M") {
      std::uint32_t id = 0;
      std::string name;
      std::string sender;
      int size = 0;
      int cycle = 0;
      ls >> id >> name >> size >> sender >> cycle;
      const MessageSpec* spec = find_message(id);
      ASSERT_NE(spec, nullptr);
      EXPECT_EQ(name, spec->name);
      EXPECT_EQ(size, spec->dlc);
      EXPECT_EQ(sender, spec->direction == Direction::kBaseToPlanner ? "BASE" : "PLANNER");
      EXPECT_EQ(cycle, static_cast<int>(spec->period_ms));
      ++messages;
    } else if (tag == "S") {
      std::uint32_t id = 0;
      std::string name;
      std::string unit;
      int start = 0;
      int size = 0;
      int little = 0;
      int is_signed = 0;
      double factor = 0;
      double offset = 0;
      double min = 0;
      double max = 0;
      ls >> id >> name >> start >> size >> little >> is_signed >> factor >> offset >> min >> max >> unit;
      const MessageSpec* spec = find_message(id);
      ASSERT_NE(spec, nullptr);
      const SignalSpec* sig = find_signal(*spec, name);
      ASSERT_NE(sig, nullptr);
      EXPECT_EQ(start, sig->start_bit);
      EXPECT_EQ(size, sig->length);
      EXPECT_EQ(little, 1);
      EXPECT_EQ(is_signed != 0, sig->is_signed);
      EXPECT_DOUBLE_EQ(factor, sig->factor);
      EXPECT_DOUBLE_EQ(offset, sig->offset);
      EXPECT_DOUBLE_EQ(min, sig->min);
      EXPECT_DOUBLE_EQ(max, sig->max);
      EXPECT_EQ(unit == "-" ? std::string() : unit, sig->unit);
      ++signals;
    }
  }
  std::size_t want_signals = 0;
  for (const MessageSpec& spec : protocol_messages()) want_signals += spec.signals.size();
  EXPECT_EQ(messages, protocol_messages().size()) << out;
  EXPECT_EQ(signals, want_signals) << out;
}

TEST(DbcStandardTools, CanmatrixReadsTheDbcLikeTheCodec) {
  const std::string py = python_with("canmatrix.formats");
  if (py.empty()) {
    GTEST_SKIP() << "python3 canmatrix not installed (Debian: apt-get install python3-canmatrix)";
  }
  std::vector<ToolCase> cases;
  const std::string frames_file = write_tool_frames(cases);
  const std::string script = std::string(STAGE_BINARY_DIR) + "/fw_canmatrix_check.py";
  std::ofstream(script) << R"PY(
import sys
import canmatrix, canmatrix.formats
db = canmatrix.formats.loadp(sys.argv[1])[""]
for f in db.frames:
    fid = f.arbitration_id.id
    print("M", fid, f.name, f.size, f.transmitters[0], int(f.attributes.get("GenMsgCycleTime", 0)))
    for s in f.signals:
        print("S", fid, s.name, s.start_bit, s.size, int(s.is_little_endian), int(s.is_signed),
              repr(float(s.factor)), repr(float(s.offset)), repr(float(s.min)), repr(float(s.max)), s.unit or "-")
for line in open(sys.argv[2]):
    fid, hexdata, name = line.split()
    data = bytes.fromhex(hexdata)
    f = db.frame_by_id(canmatrix.ArbitrationId(int(fid)))
    d = f.decode(data)
    again = bytes(f.encode({k: v.raw_value for k, v in d.items()}))
    print("F", fid, name, repr(float(d[name].phys_value)), int(d["counter"].raw_value),
          "same" if again == data else "differs:" + again.hex())
)PY";
  const std::string out =
      run(py + " " + script + " " + STAGE_FW_DBC_FILE + " " + frames_file + " 2>/dev/null");
  check_tool_metadata(out);
  check_tool_decodes(out, cases);
}

TEST(DbcStandardTools, CantoolsReadsTheDbcLikeTheCodec) {
  const std::string py = python_with("cantools");
  if (py.empty()) {
    GTEST_SKIP() << "python3 cantools not installed (pip install cantools; Debian 12 has no "
                    "python3-cantools package); canmatrix and the parser above check the DBC";
  }
  std::vector<ToolCase> cases;
  const std::string frames_file = write_tool_frames(cases);
  const std::string script = std::string(STAGE_BINARY_DIR) + "/fw_cantools_check.py";
  std::ofstream(script) << R"PY(
import sys, cantools
db = cantools.database.load_file(sys.argv[1])
for m in db.messages:
    cycle = m.cycle_time if m.cycle_time is not None else 0
    print("M", m.frame_id, m.name, m.length, m.senders[0], cycle)
    for s in m.signals:
        lo = s.minimum if s.minimum is not None else 0.0
        hi = s.maximum if s.maximum is not None else 0.0
        print("S", m.frame_id, s.name, s.start, s.length, int(s.byte_order == "little_endian"),
              int(s.is_signed), repr(float(s.scale)), repr(float(s.offset)), repr(float(lo)),
              repr(float(hi)), s.unit or "-")
for line in open(sys.argv[2]):
    fid, hexdata, name = line.split()
    data = bytes.fromhex(hexdata)
    msg = db.get_message_by_frame_id(int(fid))
    values = msg.decode(data, decode_choices=False, scaling=False)
    again = msg.encode(values, scaling=False, strict=False)
    phys = msg.decode(data, decode_choices=False, scaling=True)
    print("F", fid, name, repr(float(phys[name])), int(values["counter"]),
          "same" if again == data else "differs:" + again.hex())
)PY";
  const std::string out =
      run(py + " " + script + " " + STAGE_FW_DBC_FILE + " " + frames_file + " 2>&1");
  check_tool_metadata(out);
  check_tool_decodes(out, cases);
}

}  // namespace
}  // namespace stage::fw
