#pragma once
// Typed, located access to a YAML document: every failure becomes a ConfigError that
// names the file, the 1-based line and the full key path.
#include <yaml-cpp/yaml.h>

#include <initializer_list>
#include <string>
#include <vector>

#include "epc/compiler/config_error.hpp"
#include "epc/types.hpp"

namespace epc::compiler {

/// `v` in at most 6 significant digits ("%.6g"): numbers in messages stay short.
std::string format_number(double v);

class YamlReader {
 public:
  /// No number in a config is larger than this in magnitude (as_double refuses it): a
  /// 1e308 in any field is a mistake or an attack, never a vehicle, problem or reference.
  static constexpr double kMaxMagnitude = 1e9;

  /// Parses `path`; a missing file, a syntax error, a second document, a duplicate key (both
  /// lines named) or more than 100000 nodes (aliases expanded) is a ConfigError. A UTF-8 byte
  /// order mark is allowed (yaml-cpp skips it).
  static YamlReader load(const std::string& path);

  YamlReader(std::string file, YAML::Node node, std::string key);

  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const YAML::Node& node() const { return node_; }
  int line() const;

  bool has(const std::string& child) const;
  /// The child mapping entry; missing is an error.
  YamlReader at(const std::string& child) const;
  /// Sequence element i.
  YamlReader at(std::size_t i) const;
  std::size_t size() const;
  bool is_sequence() const { return node_.IsSequence(); }
  bool is_map() const { return node_.IsMap(); }

  /// Fails on any mapping key not in `allowed` (catches typos like 'horizn').
  void allow_only(std::initializer_list<const char*> allowed) const;

  double as_double() const;
  int as_int() const;
  bool as_bool() const;
  std::string as_string() const;
  /// The value as a path relative to `dir` (absolute paths as they are) that names a
  /// regular file; a missing file, folder, FIFO or device fails naming this key.
  std::string as_file(const std::string& dir) const;
  /// A sequence of numbers; with expected >= 0 its length must match.
  Vec as_vector(int expected = -1) const;
  /// A sequence of equal-length number sequences.
  Mat as_matrix(int rows = -1, int cols = -1) const;

  double get_double(const std::string& child, double fallback) const;
  int get_int(const std::string& child, int fallback) const;

  [[noreturn]] void fail(const std::string& expected) const;

 private:
  std::string file_;
  YAML::Node node_;
  std::string key_;
};

/// `file` as written in a config file of folder `dir`: relative paths are taken from `dir`,
/// absolute ones (and any path when `dir` is empty) as they are.
std::string path_from(const std::string& dir, const std::string& file);

}  // namespace epc::compiler
