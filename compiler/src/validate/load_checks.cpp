// The loader's verdict as named checks. read_artifact stops at the first problem and says
// where ("<file>: <HDF5 path>: <what was expected>"); the message decides which check
// failed and whether the file is an artifact at all (docs/validate.md, "Exit codes").
#include <cstring>
#include <fstream>
#include <functional>
#include <string>

#include "epc/compiler/validate/validate.hpp"
#include "epc/io/output_file.hpp"

namespace epc::compiler {
namespace {

bool has(const std::string& s, const char* part) {
  return s.find(part) != std::string::npos;
}

bool starts_with_magic(const std::string& file, const char* magic) {
  if (!io::check_input_file(file).empty()) return false;  // a FIFO would block the open
  std::ifstream f(file, std::ios::binary);
  char buf[8] = {};
  if (!f.read(buf, sizeof buf)) return false;
  return std::memcmp(buf, magic, sizeof buf) == 0;
}

struct Classified {
  const char* check = nullptr;  // nullptr: unusable
};

// Order matters: the more specific phrases first.
// magic_ok is asked only for a short file: the loader refused anything but a regular file
// without opening it, and opening a FIFO to read its magic would block.
Classified classify(const std::string& what, const std::function<bool()>& magic_ok) {
  using namespace check_name;
  // read_file's messages (no HDF5 path in front): the file could not be read at all.
  const bool file_level =
      what.rfind("cannot open:", 0) == 0 || what.rfind("cannot stat:", 0) == 0 ||
      what.rfind("cannot read ", 0) == 0 || what.rfind("the file has", 0) == 0 ||
      has(what, "is a directory") || has(what, "not a regular file") ||
      // io::check_input_file: "does not exist", "is a FIFO (named pipe), expected ...".
      what.rfind("does not exist", 0) == 0 || what.rfind("cannot be used:", 0) == 0 ||
      (what.rfind("is a ", 0) == 0 && has(what, "expected a"));
  if (file_level || has(what, "expected the magic") || has(what, "libhdf5 cannot open the file") ||
      has(what, "cannot set up the file image"))
    return {};
  if (has(what, "header: header version")) return {kSchema};
  if (has(what, "fewer than its")) return magic_ok() ? Classified{kChecksums} : Classified{};
  if (what.rfind("header:", 0) == 0 || has(what, "digest mismatch")) return {kChecksums};
  if (has(what, "problem_hash") || has(what, "was built for problem")) return {kProblemHash};
  if (has(what, "finite value")) return {kFinite};
  if (has(what, "epc_schema_version") || has(what, "missing") || has(what, "not in schema") ||
      has(what, "outside the schema") || has(what, "expected a group") ||
      has(what, "expected a dataset") || has(what, "hard link") || has(what, "expected dtype") ||
      has(what, "string") || has(what, "cannot look up") || has(what, "cannot open the") ||
      has(what, "cannot read the") || has(what, "(attribute") || has(what, "storage") ||
      has(what, "links, expected"))
    return {kSchema};
  return {kDimensions};
}

// "/databases/<name>/tables/<t>/..." at the start of `what`: the database and table.
void locate(const std::string& what, Offender& o) {
  const std::string root = "/databases/";
  o.detail = what.substr(0, what.find_first_of(" :"));
  if (what.rfind(root, 0) != 0) return;
  const std::size_t end = what.find_first_of("/ :", root.size());
  o.database = what.substr(root.size(), end - root.size());
  const std::string tables = "/tables/";
  if (end != std::string::npos && what.compare(end, tables.size(), tables) == 0) {
    try {
      o.table = std::stoi(what.substr(end + tables.size()));
    } catch (...) {
      o.table = -1;
    }
  }
}

}  // namespace

const CheckResult* ValidationReport::find(const std::string& name) const {
  for (const CheckResult& c : checks)
    if (c.name == name) return &c;
  return nullptr;
}

ValidationReport load_failure_report(const std::string& file, const std::string& error,
                                     const char* magic) {
  ValidationReport r;
  r.file = file;
  const std::string prefix = file + ": ";
  const std::string what = error.rfind(prefix, 0) == 0 ? error.substr(prefix.size()) : error;
  const Classified c =
      classify(what, [&] { return magic != nullptr && starts_with_magic(file, magic); });
  using namespace check_name;
  for (const char* name : {kSchema, kDimensions, kChecksums, kFinite, kProblemHash, kHessian,
                           kCachedMatrices, kIndependence, kWitness, kOrdering, kSamples, kModel}) {
    CheckResult check;
    check.name = name;
    if (c.check && std::strcmp(name, c.check) == 0) {
      check.passed = false;
      check.checked = 1;
      check.failed = 1;
      check.worst.present = true;
      locate(what, check.worst);
      check.message = what;
    } else {
      check.passed = false;
      check.skipped = true;
      check.message = "not evaluated: the loader stopped at the first problem";
    }
    r.checks.push_back(check);
  }
  r.verdict = c.check ? Verdict::kInvalid : Verdict::kUnusable;
  if (!c.check) r.error = error;
  return r;
}

}  // namespace epc::compiler
