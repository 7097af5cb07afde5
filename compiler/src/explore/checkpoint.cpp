#include "epc/compiler/explore/checkpoint.hpp"

#include <boost/archive/text_iarchive.hpp>
#include <boost/archive/text_oarchive.hpp>
#include <boost/serialization/deque.hpp>
#include <boost/serialization/string.hpp>
#include <boost/serialization/vector.hpp>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "epc/io/output_file.hpp"
#include "table_serialization.hpp"

namespace boost::serialization {

template <class Archive>
void serialize(Archive& ar, epc::compiler::ExplorationState& s, const unsigned /*version*/) {
  ar& s.config_digest& s.next& s.stopped& s.stop_reason& s.ticks& s.misses& s.qp_failures& s
      .qp_iterations& s.saturated_steps& s.tracking_sq_sum& s.max_abs_velocity& s.window& s
      .window_misses& s.saturation& s.tables;
}

}  // namespace boost::serialization

namespace epc::compiler {
namespace {

constexpr const char* kMagic = "epc-checkpoint";
constexpr int kFormat = 1;

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

}  // namespace

bool save_checkpoint(const std::string& path, const ExplorationState& state, std::string* error) {
  std::ostringstream payload;
  {
    boost::archive::text_oarchive ar(payload);
    ar << state;
  }
  const std::string body = payload.str();
  char header[96];
  std::snprintf(header, sizeof header, "%s %d %016llx %zu\n", kMagic, kFormat,
                static_cast<unsigned long long>(fnv1a(body)), body.size());
  // An exclusive, unique temporary (never a planted file or symlink, never another
  // build's) renamed onto the checkpoint: a kill leaves the previous checkpoint whole.
  std::string e = io::write_output_file(path, std::string(header) + body);
  if (!e.empty()) {
    if (error) *error = e;
    return false;
  }
  return true;
}

bool load_checkpoint(const std::string& path, ExplorationState* state, std::string* error) {
  auto fail = [&](const std::string& what) {
    if (error) *error = path + ": " + what;
    return false;
  };
  if (const std::string bad = io::check_input_file(path); !bad.empty())
    return fail(bad + " (expected a checkpoint to resume from)");
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail("no checkpoint to resume from (file missing or unreadable)");
  std::string magic;
  int format = 0;
  std::string digest_hex;
  std::size_t size = 0;
  in >> magic >> format >> digest_hex >> size;
  if (!in || magic != kMagic) return fail("not an epc checkpoint");
  if (format != kFormat)
    return fail("checkpoint format " + std::to_string(format) + ", expected " +
                std::to_string(kFormat));
  in.get();  // the newline
  if (size > (std::size_t{1} << 32)) return fail("absurd payload size in the header");
  std::string body(size, '\0');
  in.read(body.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::size_t>(in.gcount()) != size) return fail("truncated checkpoint");
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(fnv1a(body)));
  if (digest_hex != hex) return fail("checkpoint digest mismatch (damaged file)");
  try {
    std::istringstream is(body);
    boost::archive::text_iarchive ar(is);
    ar >> *state;
  } catch (const std::exception& e) {
    return fail(std::string("cannot decode the checkpoint: ") + e.what());
  }
  return true;
}

}  // namespace epc::compiler
