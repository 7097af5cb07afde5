#pragma once
#include <stdexcept>
#include <string>

namespace epc::compiler {

/// A configuration file that cannot be used. The message names the file, the line and
/// the key, and says what was expected: "problem.yaml:12: key 'horizon': expected a
/// positive integer, got '-3'".
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace epc::compiler
