// Strict YAML configuration (CONVENTIONS: config structs with in-class
// defaults, loaded from YAML and validated; every key used exactly once).
//
// A component keeps its options in a plain struct with defaults and a
// `void read_config(stage::core::config::Node& node, Options& out)` that calls
// `node.get(...)` for every field. Keys absent from the file keep the default.
// Unknown keys, wrong types and out-of-range values are collected with the
// file, the key path and what is allowed; `load_file` reports all at once by
// throwing `ConfigError`. Not real-time safe: call at start-up only.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <limits>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "stage/core/time.hpp"

namespace stage::core::config {

/// Thrown by load_file / load_string when the configuration is not valid.
/// what() holds every problem, one per line: "FILE: key.path: message".
class ConfigError : public std::runtime_error {
 public:
  explicit ConfigError(std::vector<std::string> problems);
  const std::vector<std::string>& problems() const noexcept { return problems_; }

 private:
  std::vector<std::string> problems_;
};

/// Inclusive numeric range; an empty optional bound is unbounded.
template <class T>
struct Range {
  std::optional<T> min{};
  std::optional<T> max{};
};

/// Shared state of one load: the file name and the problems found so far.
struct LoadContext {
  std::string file;
  std::vector<std::string> problems;
  void error(const std::string& path, const std::string& message);
};

/// One YAML mapping with the keys it has handed out. `finish()` (called by
/// load_file for every node) reports keys that nobody read.
class Node {
 public:
  Node(YAML::Node yaml, std::string path, std::shared_ptr<LoadContext> ctx);
  ~Node();
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  /// True when the key is present in the file.
  bool has(std::string_view key) const;

  /// Numbers, with an inclusive range. Integers reject fractions and overflow.
  void get(std::string_view key, double& out, Range<double> range = {});
  void get(std::string_view key, float& out, Range<float> range = {});
  void get(std::string_view key, std::int64_t& out, Range<std::int64_t> range = {});
  void get(std::string_view key, std::int32_t& out, Range<std::int32_t> range = {});
  void get(std::string_view key, std::uint32_t& out, Range<std::uint32_t> range = {});
  void get(std::string_view key, std::uint16_t& out, Range<std::uint16_t> range = {});
  void get(std::string_view key, std::uint8_t& out, Range<std::uint8_t> range = {});
  void get(std::string_view key, std::size_t& out, Range<std::size_t> range = {});
  void get(std::string_view key, bool& out);
  void get(std::string_view key, std::string& out);
  /// A list of numbers (e.g. a calibration table). `size` > 0 demands that many.
  void get(std::string_view key, std::vector<double>& out, std::size_t size = 0);
  void get(std::string_view key, std::vector<int>& out, std::size_t size = 0);
  void get(std::string_view key, std::vector<std::string>& out);

  /// Durations: the key names its unit (`period_ms`, `timeout_s`, `stale_us`).
  void get_ms(std::string_view key, Duration& out, Range<double> range_ms = {});
  void get_s(std::string_view key, Duration& out, Range<double> range_s = {});
  void get_us(std::string_view key, Duration& out, Range<double> range_us = {});

  /// A string out of a fixed set of names.
  template <class E>
  void get_enum(std::string_view key, E& out,
                std::initializer_list<std::pair<std::string_view, E>> names) {
    std::string s;
    for (const auto& [name, value] : names) {
      if (value == out) s = name;
    }
    if (!read_string_raw(key, s)) return;
    for (const auto& [name, value] : names) {
      if (name == s) {
        out = value;
        return;
      }
    }
    std::string allowed;
    for (const auto& [name, value] : names) {
      (void)value;
      allowed += (allowed.empty() ? "" : ", ") + std::string(name);
    }
    error(key, "'" + s + "' is not one of: " + allowed);
  }

  /// A nested mapping, owned by this node. Absent: an empty node (every field
  /// keeps its default).
  Node& child(std::string_view key);

  /// A sequence of mappings; `fn(Node&, index)` is called for each element.
  void for_each(std::string_view key, const std::function<void(Node&, std::size_t)>& fn);

  /// Reports a problem at `path.key` (for cross-field checks).
  void error(std::string_view key, const std::string& message);
  /// Reports a problem at this node's own path.
  void error(const std::string& message);

  /// Demands that the key is present (call before or after get).
  void require(std::string_view key);

  const std::string& path() const noexcept { return path_; }
  std::string path_of(std::string_view key) const;

  /// Reports keys of this mapping (and its children) that were never read.
  /// Idempotent.
  void finish();

 private:
  bool lookup(std::string_view key, YAML::Node& value);
  bool read_string_raw(std::string_view key, std::string& out);
  template <class T>
  void get_integer(std::string_view key, T& out, Range<T> range);
  template <class T>
  void get_floating(std::string_view key, T& out, Range<T> range);
  void get_duration(std::string_view key, Duration& out, Range<double> range, double unit_ns,
                    const char* unit);

  YAML::Node yaml_;
  std::string path_;
  std::shared_ptr<LoadContext> ctx_;
  std::set<std::string, std::less<>> used_;
  std::vector<std::unique_ptr<Node>> children_;
  bool valid_mapping_ = true;
  bool finished_ = false;
};

/// Parses `path` and calls `reader(root)`; throws ConfigError listing every
/// problem (syntax, unknown keys, types, ranges) found in the whole file.
void load_file(const std::string& path, const std::function<void(Node&)>& reader);

/// Same as load_file on text in memory; `name` stands for the file in messages.
void load_string(const std::string& text, const std::string& name,
                 const std::function<void(Node&)>& reader);

/// A duration in milliseconds as cross-field messages show it ("20", "12.5").
std::string ms_text(Duration d);

/// Convenience: loads a struct with a free `read_config(Node&, T&)`.
template <class T>
T load_file_as(const std::string& path) {
  T value{};
  load_file(path, [&](Node& root) { read_config(root, value); });
  return value;
}

}  // namespace stage::core::config
