// Strict YAML configuration loader: see stage/core/config.hpp.
#include "stage/core/config.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <type_traits>

namespace stage::core::config {
namespace {

std::string join_lines(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) {
    if (!out.empty()) out += '\n';
    out += l;
  }
  return out;
}

const char* type_name(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "null";
    case YAML::NodeType::Scalar: return "a scalar";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Map: return "a mapping";
    default: return "undefined";
  }
}

template <class T>
std::string range_text(const Range<T>& r) {
  std::ostringstream os;
  if (r.min && r.max) {
    os << "between " << +*r.min << " and " << +*r.max;
  } else if (r.min) {
    os << "at least " << +*r.min;
  } else if (r.max) {
    os << "at most " << +*r.max;
  }
  return os.str();
}

template <class T>
bool in_range(T v, const Range<T>& r) {
  return !((r.min && v < *r.min) || (r.max && v > *r.max));
}

// Parses an integer scalar exactly (no fraction, no overflow, no trailing text).
// YAML 1.2 core schema: decimal (a leading zero is still decimal), 0x hex, 0o octal.
template <class T>
bool parse_integer(const std::string& s, T& out) {
  if (s.empty()) return false;
  const std::size_t sign = (s[0] == '-' || s[0] == '+') ? 1 : 0;
  int base = 10;
  std::string digits = s;
  if (s.compare(sign, 2, "0x") == 0 || s.compare(sign, 2, "0X") == 0) {
    base = 16;
  } else if (s.compare(sign, 2, "0o") == 0) {
    base = 8;
    digits = s.substr(0, sign) + s.substr(sign + 2);
  }
  std::size_t pos = 0;
  try {
    if constexpr (std::is_signed_v<T>) {
      const long long v = std::stoll(digits, &pos, base);
      if (pos != digits.size()) return false;
      if (v < static_cast<long long>(std::numeric_limits<T>::min()) ||
          v > static_cast<long long>(std::numeric_limits<T>::max()))
        return false;
      out = static_cast<T>(v);
    } else {
      if (digits.front() == '-') return false;
      const unsigned long long v = std::stoull(digits, &pos, base);
      if (pos != digits.size()) return false;
      if (v > static_cast<unsigned long long>(std::numeric_limits<T>::max())) return false;
      out = static_cast<T>(v);
    }
  } catch (const std::exception&) {
    return false;
  }
  return true;
}

bool parse_double(const std::string& s, double& out) {
  if (s.empty()) return false;
  if (s == ".inf" || s == "+.inf" || s == "-.inf" || s == ".nan" || s == ".NaN") return false;
  std::size_t pos = 0;
  try {
    out = std::stod(s, &pos);
  } catch (const std::exception&) {
    return false;
  }
  return pos == s.size() && std::isfinite(out);
}

}  // namespace

ConfigError::ConfigError(std::vector<std::string> problems)
    : std::runtime_error(join_lines(problems)), problems_(std::move(problems)) {}

void LoadContext::error(const std::string& path, const std::string& message) {
  problems.push_back(file + ": " + (path.empty() ? std::string("(top level)") : path) + ": " +
                     message);
}

Node::Node(YAML::Node yaml, std::string path, std::shared_ptr<LoadContext> ctx)
    : yaml_(std::move(yaml)), path_(std::move(path)), ctx_(std::move(ctx)) {
  if (yaml_.IsDefined() && !yaml_.IsNull() && !yaml_.IsMap()) {
    ctx_->error(path_, std::string("expected a mapping, found ") + type_name(yaml_));
    valid_mapping_ = false;
  }
}

Node::~Node() = default;

std::string Node::path_of(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

bool Node::has(std::string_view key) const {
  if (!valid_mapping_ || !yaml_.IsMap()) return false;
  return static_cast<bool>(yaml_[std::string(key)]);
}

bool Node::lookup(std::string_view key, YAML::Node& value) {
  used_.emplace(key);
  if (!valid_mapping_ || !yaml_.IsMap()) return false;
  YAML::Node v = yaml_[std::string(key)];
  if (!v) return false;
  value = v;
  return true;
}

void Node::error(std::string_view key, const std::string& message) {
  ctx_->error(path_of(key), message);
}

void Node::error(const std::string& message) { ctx_->error(path_, message); }

void Node::require(std::string_view key) {
  if (!has(key)) error(key, "is required");
}

template <class T>
void Node::get_integer(std::string_view key, T& out, Range<T> range) {
  YAML::Node v;
  if (!lookup(key, v)) return;
  T parsed{};
  if (!v.IsScalar() || !parse_integer(v.Scalar(), parsed)) {
    std::ostringstream os;
    os << "expected an integer from " << +std::numeric_limits<T>::min() << " to "
       << +std::numeric_limits<T>::max() << ", found "
       << (v.IsScalar() ? "'" + v.Scalar() + "'" : std::string(type_name(v)));
    error(key, os.str());
    return;
  }
  if (!in_range(parsed, range)) {
    std::ostringstream os;
    os << "value " << +parsed << " is out of range: must be " << range_text(range);
    error(key, os.str());
    return;
  }
  out = parsed;
}

template <class T>
void Node::get_floating(std::string_view key, T& out, Range<T> range) {
  YAML::Node v;
  if (!lookup(key, v)) return;
  double parsed = 0.0;
  if (!v.IsScalar() || !parse_double(v.Scalar(), parsed)) {
    error(key, "expected a finite number, found " +
                   (v.IsScalar() ? "'" + v.Scalar() + "'" : std::string(type_name(v))));
    return;
  }
  if (std::fabs(parsed) > static_cast<double>(std::numeric_limits<T>::max())) {
    error(key, "value " + v.Scalar() + " does not fit the setting's number type");
    return;
  }
  const T value = static_cast<T>(parsed);
  if (!in_range(value, range)) {
    std::ostringstream os;
    os << "value " << parsed << " is out of range: must be " << range_text(range);
    error(key, os.str());
    return;
  }
  out = value;
}

void Node::get(std::string_view key, double& out, Range<double> range) { get_floating(key, out, range); }
void Node::get(std::string_view key, float& out, Range<float> range) { get_floating(key, out, range); }
void Node::get(std::string_view key, std::int64_t& out, Range<std::int64_t> range) { get_integer(key, out, range); }
void Node::get(std::string_view key, std::int32_t& out, Range<std::int32_t> range) { get_integer(key, out, range); }
void Node::get(std::string_view key, std::uint32_t& out, Range<std::uint32_t> range) { get_integer(key, out, range); }
void Node::get(std::string_view key, std::uint16_t& out, Range<std::uint16_t> range) { get_integer(key, out, range); }
void Node::get(std::string_view key, std::uint8_t& out, Range<std::uint8_t> range) { get_integer(key, out, range); }
void Node::get(std::string_view key, std::size_t& out, Range<std::size_t> range) {
  std::uint64_t v = out;
  Range<std::uint64_t> r{range.min ? std::optional<std::uint64_t>(*range.min) : std::nullopt,
                         range.max ? std::optional<std::uint64_t>(*range.max) : std::nullopt};
  get_integer<std::uint64_t>(key, v, r);
  out = static_cast<std::size_t>(v);
}

void Node::get(std::string_view key, bool& out) {
  YAML::Node v;
  if (!lookup(key, v)) return;
  if (v.IsScalar()) {
    const std::string& s = v.Scalar();
    if (s == "true" || s == "True" || s == "TRUE") { out = true; return; }
    if (s == "false" || s == "False" || s == "FALSE") { out = false; return; }
  }
  error(key, "expected true or false, found " +
                 (v.IsScalar() ? "'" + v.Scalar() + "'" : std::string(type_name(v))));
}

bool Node::read_string_raw(std::string_view key, std::string& out) {
  YAML::Node v;
  if (!lookup(key, v)) return false;
  if (!v.IsScalar()) {
    error(key, std::string("expected a string, found ") + type_name(v));
    return false;
  }
  out = v.Scalar();
  return true;
}

void Node::get(std::string_view key, std::string& out) { read_string_raw(key, out); }

void Node::get(std::string_view key, std::vector<double>& out, std::size_t size) {
  YAML::Node v;
  if (!lookup(key, v)) return;
  if (!v.IsSequence()) {
    error(key, std::string("expected a list of numbers, found ") + type_name(v));
    return;
  }
  if (size != 0 && v.size() != size) {
    error(key, "expected " + std::to_string(size) + " numbers, found " + std::to_string(v.size()));
    return;
  }
  std::vector<double> values;
  for (std::size_t i = 0; i < v.size(); ++i) {
    double d = 0.0;
    if (!v[i].IsScalar() || !parse_double(v[i].Scalar(), d)) {
      error(std::string(key) + "[" + std::to_string(i) + "]", "expected a finite number");
      return;
    }
    values.push_back(d);
  }
  out = std::move(values);
}

void Node::get(std::string_view key, std::vector<int>& out, std::size_t size) {
  YAML::Node v;
  if (!lookup(key, v)) return;
  if (!v.IsSequence()) {
    error(key, std::string("expected a list of integers, found ") + type_name(v));
    return;
  }
  if (size != 0 && v.size() != size) {
    error(key, "expected " + std::to_string(size) + " integers, found " + std::to_string(v.size()));
    return;
  }
  std::vector<int> values;
  for (std::size_t i = 0; i < v.size(); ++i) {
    int x = 0;
    if (!v[i].IsScalar() || !parse_integer(v[i].Scalar(), x)) {
      error(std::string(key) + "[" + std::to_string(i) + "]", "expected an integer");
      return;
    }
    values.push_back(x);
  }
  out = std::move(values);
}

void Node::get(std::string_view key, std::vector<std::string>& out) {
  YAML::Node v;
  if (!lookup(key, v)) return;
  if (!v.IsSequence()) {
    error(key, std::string("expected a list of strings, found ") + type_name(v));
    return;
  }
  std::vector<std::string> values;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].IsScalar()) {
      error(std::string(key) + "[" + std::to_string(i) + "]", "expected a string");
      return;
    }
    values.push_back(v[i].Scalar());
  }
  out = std::move(values);
}

void Node::get_duration(std::string_view key, Duration& out, Range<double> range, double unit_ns,
                        const char* unit) {
  double value = static_cast<double>(out.count()) / unit_ns;
  if (!has(key)) {
    used_.emplace(key);
    return;
  }
  const std::size_t before = ctx_->problems.size();
  get_floating(key, value, range);
  if (ctx_->problems.size() != before) return;
  if (std::fabs(value * unit_ns) > 9.2e18) {
    error(key, std::string("duration too large in ") + unit);
    return;
  }
  out = Duration{static_cast<std::int64_t>(std::llround(value * unit_ns))};
}

void Node::get_ms(std::string_view key, Duration& out, Range<double> r) { get_duration(key, out, r, 1e6, "ms"); }
void Node::get_s(std::string_view key, Duration& out, Range<double> r) { get_duration(key, out, r, 1e9, "s"); }
void Node::get_us(std::string_view key, Duration& out, Range<double> r) { get_duration(key, out, r, 1e3, "us"); }

Node& Node::child(std::string_view key) {
  YAML::Node v;
  const bool present = lookup(key, v);
  children_.push_back(std::make_unique<Node>(present ? v : YAML::Node(YAML::NodeType::Null),
                                             path_of(key), ctx_));
  return *children_.back();
}

void Node::for_each(std::string_view key, const std::function<void(Node&, std::size_t)>& fn) {
  YAML::Node v;
  if (!lookup(key, v)) return;
  if (v.IsNull()) return;
  if (!v.IsSequence()) {
    error(key, std::string("expected a list, found ") + type_name(v));
    return;
  }
  for (std::size_t i = 0; i < v.size(); ++i) {
    children_.push_back(std::make_unique<Node>(
        v[i], path_of(key) + "[" + std::to_string(i) + "]", ctx_));
    Node& element = *children_.back();
    if (!v[i].IsMap()) {
      // The constructor reported scalars and lists; an empty element is null.
      if (!v[i].IsDefined() || v[i].IsNull()) element.error("expected a mapping, found an empty list element");
      continue;
    }
    fn(element, i);
  }
}

void Node::finish() {
  if (finished_) return;
  finished_ = true;
  if (valid_mapping_ && yaml_.IsMap()) {
    std::set<std::string> seen;
    for (const auto& kv : yaml_) {
      const std::string key = kv.first.as<std::string>("");
      if (!seen.insert(key).second) {
        error(key, "duplicate key on line " + std::to_string(kv.first.Mark().line + 1) +
                       " (only the first value would be used)");
        continue;
      }
      if (used_.find(key) == used_.end()) {
        error(key, "unknown key (not a setting of '" + (path_.empty() ? std::string("the top level") : path_) + "')");
      }
    }
  }
  for (auto& c : children_) c->finish();
}

void load_string(const std::string& text, const std::string& name,
                 const std::function<void(Node&)>& reader) {
  auto ctx = std::make_shared<LoadContext>();
  ctx->file = name;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    ctx->problems.push_back(name + ":" + std::to_string(e.mark.line + 1) + ":" +
                            std::to_string(e.mark.column + 1) + ": YAML syntax error: " + e.msg);
    throw ConfigError(ctx->problems);
  }
  Node node(root, "", ctx);
  reader(node);
  node.finish();
  if (!ctx->problems.empty()) throw ConfigError(ctx->problems);
}

void load_file(const std::string& path, const std::function<void(Node&)>& reader) {
  std::string text;
  {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (f == nullptr) {
      throw ConfigError({path + ": cannot open: " + std::strerror(errno)});
    }
    char buf[4096];
    std::size_t n = 0;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
    const bool failed = std::ferror(f) != 0;
    std::fclose(f);
    if (failed) throw ConfigError({path + ": read error"});
  }
  load_string(text, path, reader);
}

std::string ms_text(Duration d) {
  std::ostringstream os;
  os << to_ms(d);
  return os.str();
}

}  // namespace stage::core::config
