#include "yaml_reader.hpp"

#include "epc/io/output_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace epc::compiler {

std::string path_from(const std::string& dir, const std::string& file) {
  const std::filesystem::path p(file);
  return p.is_absolute() || dir.empty() ? file : (std::filesystem::path(dir) / p).string();
}

std::string format_number(double v) {
  char s[32];
  std::snprintf(s, sizeof s, "%.6g", v);
  return s;
}

namespace {

// A config is a few hundred nodes; this bound lets a "billion laughs" document (aliases of
// aliases, each expanding its anchor again) or a huge matrix fail at once instead of being
// walked for hours (docs/exploration.md, "Limits").
constexpr long kMaxYamlNodes = 100000;

// Every node of the document, aliases expanded, with a budget: duplicate mapping keys are
// refused (yaml-cpp keeps the first value silently), naming both lines.
void check_document(const YAML::Node& root, const std::string& path) {
  std::vector<YAML::Node> stack{root};
  long visited = 0;
  while (!stack.empty()) {
    const YAML::Node n = stack.back();
    stack.pop_back();
    if (++visited > kMaxYamlNodes) {
      std::ostringstream os;
      os << path << ":" << std::max(0, n.Mark().line) + 1 << ": more than " << kMaxYamlNodes
         << " YAML nodes (with aliases expanded); expected a configuration of ordinary size";
      throw ConfigError(os.str());
    }
    if (n.IsMap()) {
      std::map<std::string, int> first_line;
      for (const auto& kv : n) {
        const int line = kv.first.Mark().line + 1;
        const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : std::string();
        if (!kv.first.IsScalar()) {
          std::ostringstream os;
          os << path << ":" << line << ": expected a plain key, got a "
             << (kv.first.IsMap() ? "mapping" : "sequence") << " as a key";
          throw ConfigError(os.str());
        }
        const auto [it, inserted] = first_line.emplace(key, line);
        if (!inserted) {
          std::ostringstream os;
          os << path << ":" << line << ": duplicate key '" << key << "' (first given at line "
             << it->second << "); expected each key once";
          throw ConfigError(os.str());
        }
        stack.push_back(kv.second);
      }
    } else if (n.IsSequence()) {
      for (const auto& e : n) stack.push_back(e);
    }
  }
}

}  // namespace

YamlReader YamlReader::load(const std::string& path) {
  // A folder, FIFO or device would open and then fail (or block) inside the parser.
  if (const std::string bad = io::check_input_file(path); !bad.empty())
    throw ConfigError(path + ": " + bad + " (expected a YAML file)");
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the file (expected a readable YAML file)");
  try {
    const std::vector<YAML::Node> docs = YAML::LoadAll(in);
    if (docs.size() > 1) {
      std::ostringstream os;
      os << path << ":" << std::max(0, docs[1].Mark().line) + 1
         << ": a second YAML document ('---'); expected one document per file";
      throw ConfigError(os.str());
    }
    const YAML::Node root = docs.empty() ? YAML::Node() : docs[0];
    if (!root.IsMap()) throw ConfigError(path + ":1: expected a YAML mapping at the top level");
    check_document(root, path);
    return YamlReader(path, root, "");
  } catch (const YAML::Exception& e) {
    std::ostringstream os;
    os << path << ":" << e.mark.line + 1 << ": YAML syntax error: " << e.msg;
    throw ConfigError(os.str());
  }
}

std::string YamlReader::as_file(const std::string& dir) const {
  const std::string path = path_from(dir, as_string());
  if (const std::string bad = io::check_input_file(path); !bad.empty())
    fail("a readable file ('" + path + "' " + bad + ")");
  return path;
}

YamlReader::YamlReader(std::string file, YAML::Node node, std::string key)
    : file_(std::move(file)), node_(std::move(node)), key_(std::move(key)) {}

int YamlReader::line() const {
  return node_.Mark().line >= 0 ? node_.Mark().line + 1 : 1;
}

void YamlReader::fail(const std::string& expected) const {
  std::ostringstream os;
  os << file_ << ":" << line() << ": ";
  if (!key_.empty()) os << "key '" << key_ << "': ";
  os << "expected " << expected;
  if (node_ && node_.IsScalar()) os << ", got '" << node_.Scalar() << "'";
  throw ConfigError(os.str());
}

bool YamlReader::has(const std::string& child) const {
  return node_.IsMap() && node_[child].IsDefined() && !node_[child].IsNull();
}

YamlReader YamlReader::at(const std::string& child) const {
  const std::string k = key_.empty() ? child : key_ + "." + child;
  if (!node_.IsMap()) fail("a mapping with key '" + child + "'");
  YAML::Node c = node_[child];
  if (!c.IsDefined() || c.IsNull()) {
    std::ostringstream os;
    os << file_ << ":" << line() << ": missing key '" << k << "'";
    throw ConfigError(os.str());
  }
  return YamlReader(file_, c, k);
}

YamlReader YamlReader::at(std::size_t i) const {
  if (!node_.IsSequence() || i >= node_.size())
    fail("a sequence with an element " + std::to_string(i));
  return YamlReader(file_, node_[i], key_ + "[" + std::to_string(i) + "]");
}

std::size_t YamlReader::size() const {
  if (!node_.IsSequence()) fail("a sequence");
  return node_.size();
}

void YamlReader::allow_only(std::initializer_list<const char*> allowed) const {
  if (!node_.IsMap()) fail("a mapping");
  for (const auto& kv : node_) {
    const std::string name = kv.first.as<std::string>();
    bool ok = false;
    for (const char* a : allowed) ok = ok || name == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      std::ostringstream os;
      os << file_ << ":" << kv.first.Mark().line + 1 << ": unknown key '"
         << (key_.empty() ? name : key_ + "." + name) << "' (expected one of: " << list << ")";
      throw ConfigError(os.str());
    }
  }
}

double YamlReader::as_double() const {
  if (!node_.IsScalar()) fail("a number");
  double v = 0.0;
  try {
    v = node_.as<double>();
  } catch (const YAML::Exception&) {
    fail("a number");
  }
  if (!std::isfinite(v)) fail("a finite number");
  if (std::abs(v) > kMaxMagnitude)
    fail("a number of magnitude at most " + format_number(kMaxMagnitude));
  return v;
}

int YamlReader::as_int() const {
  if (!node_.IsScalar()) fail("an integer");
  try {
    return node_.as<int>();
  } catch (const YAML::Exception&) {
    fail("an integer");
  }
}

bool YamlReader::as_bool() const {
  if (!node_.IsScalar()) fail("true or false");
  try {
    return node_.as<bool>();
  } catch (const YAML::Exception&) {
    fail("true or false");
  }
}

std::string YamlReader::as_string() const {
  if (!node_.IsScalar()) fail("a string");
  return node_.Scalar();
}

Vec YamlReader::as_vector(int expected) const {
  if (!node_.IsSequence())
    fail(expected >= 0 ? "a list of " + std::to_string(expected) + " numbers"
                       : "a list of numbers");
  if (expected >= 0 && static_cast<int>(node_.size()) != expected)
    fail("a list of " + std::to_string(expected) + " numbers, got " + std::to_string(node_.size()));
  Vec v(static_cast<Index>(node_.size()));
  for (std::size_t i = 0; i < node_.size(); ++i) v(static_cast<Index>(i)) = at(i).as_double();
  return v;
}

Mat YamlReader::as_matrix(int rows, int cols) const {
  if (!node_.IsSequence()) fail("a list of rows");
  const int r = static_cast<int>(node_.size());
  if (rows >= 0 && r != rows) fail(std::to_string(rows) + " rows, got " + std::to_string(r));
  if (r == 0) return Mat(0, cols >= 0 ? cols : 0);
  const Vec first = at(0).as_vector(cols);
  Mat M(r, first.size());
  M.row(0) = first.transpose();
  for (int i = 1; i < r; ++i)
    M.row(i) =
        at(static_cast<std::size_t>(i)).as_vector(static_cast<int>(first.size())).transpose();
  return M;
}

double YamlReader::get_double(const std::string& child, double fallback) const {
  return has(child) ? at(child).as_double() : fallback;
}

int YamlReader::get_int(const std::string& child, int fallback) const {
  return has(child) ? at(child).as_int() : fallback;
}

}  // namespace epc::compiler
