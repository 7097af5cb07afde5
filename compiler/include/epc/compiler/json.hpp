#pragma once
// The compiler's one JSON writer, for every machine-readable output (epc validate --json,
// epc inspect --json, report.json): JsonWriter streams a document with commas and nesting
// tracked; json_quote and json_number are the literals it writes, for the report's writers
// that lay their documents out by hand. Strings are escaped, non-finite numbers written as
// null. Allocates.
#include <cstdint>
#include <string>
#include <vector>

namespace epc::compiler {

class JsonWriter {
 public:
  JsonWriter& begin_object();
  JsonWriter& end_object();
  JsonWriter& begin_array();
  JsonWriter& end_array();
  /// The key of the next value inside an object.
  JsonWriter& key(const std::string& k);
  JsonWriter& value(const std::string& v);
  JsonWriter& value(const char* v) { return value(std::string(v)); }
  JsonWriter& value(double v);
  JsonWriter& value(long long v);
  JsonWriter& value(long v) { return value(static_cast<long long>(v)); }
  JsonWriter& value(int v) { return value(static_cast<long long>(v)); }
  JsonWriter& value(std::uint64_t v);
  JsonWriter& value(bool v);
  JsonWriter& null();

  /// The document so far (complete once every begin has its end).
  const std::string& str() const { return out_; }

 private:
  void separate();
  std::string out_;
  std::vector<bool> first_;  // per open container: no element yet
  bool after_key_ = false;
};

/// `s` as a JSON string literal, quotes included.
std::string json_quote(const std::string& s);

/// A JSON number: integers (|v| < 1e15) exactly, others with 17 significant digits (enough to
/// round-trip a double); NaN and infinities as null.
std::string json_number(double v);

}  // namespace epc::compiler
