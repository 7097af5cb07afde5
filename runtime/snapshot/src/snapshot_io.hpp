#pragma once
// The snapshot file: one header line "epc-learner-snapshot <version> <kind>", then a Boost
// text archive of the learner (its serialize() member). Written through epc::files (an
// exclusive temporary renamed into place); read back, after a regular-file check, with every
// failure turned into a message naming the file.
#include <boost/archive/text_iarchive.hpp>
#include <boost/archive/text_oarchive.hpp>
#include <boost/serialization/vector.hpp>

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "eigen_serialization.hpp"
#include "epc/io/output_file.hpp"

namespace epc::snapshot_detail {

constexpr const char* kMagic = "epc-learner-snapshot";
constexpr int kVersion = 1;

template <class Learner>
void save(const Learner& learner, const char* kind, const std::string& path) {
  // The archive is built in memory, then written through the tools' one output rule (an
  // exclusive temporary beside `path`, never a planted file or symlink, renamed into place).
  std::ostringstream out;
  out << kMagic << ' ' << kVersion << ' ' << kind << '\n';
  try {
    boost::archive::text_oarchive ar(out);
    ar << learner;
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot serialize the " + kind + " snapshot: " + e.what());
  }
  std::string error = io::check_output_path(path, {});
  if (error.empty()) error = io::write_output_file(path, out.str());
  if (!error.empty()) throw std::runtime_error(error);
}

template <class Learner>
void load(const std::string& path, const char* kind, Learner& learner) {
  // Checked without opening: a FIFO or device given as a snapshot must not block or react.
  const std::string not_a_file = io::check_input_file(path);
  if (!not_a_file.empty()) throw std::runtime_error(path + ": " + not_a_file);
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the learner snapshot");
  std::string line;
  std::getline(in, line);
  std::istringstream header(line);
  std::string magic, found_kind;
  int version = 0;
  header >> magic >> version >> found_kind;
  if (magic != kMagic)
    throw std::runtime_error(path + ": not a learner snapshot (expected a first line \"" +
                             std::string(kMagic) + " <version> <kind>\")");
  if (version < 1 || version > kVersion)
    throw std::runtime_error(path + ": snapshot version " + std::to_string(version) +
                             ", this build reads version " + std::to_string(kVersion));
  if (found_kind != kind)
    throw std::runtime_error(path + ": a " + found_kind + " snapshot, expected " + kind);
  Learner loaded;
  try {
    boost::archive::text_iarchive ar(in);
    ar >> loaded;
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": corrupt or truncated " + std::string(kind) +
                             " snapshot: " + e.what());
  }
  const std::string problem = loaded.check();
  if (!problem.empty())
    throw std::runtime_error(path + ": inconsistent " + std::string(kind) +
                             " snapshot: " + problem);
  learner = std::move(loaded);
}

}  // namespace epc::snapshot_detail
