#include "epc/io/artifact.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <exception>
#include <new>

#include "encoding.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/output_file.hpp"
#include "h5.hpp"

namespace epc::io {
namespace {
namespace sv = schema_v1;
using detail::EncodedDatabase;

std::string errno_text() {
  return std::strerror(errno);
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

bool valid_timestamp(const std::string& s) {
  static const char pattern[] = "dddd-dd-ddTdd:dd:ddZ";
  if (s.size() != sizeof pattern - 1) return false;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (pattern[i] == 'd' ? (s[i] < '0' || s[i] > '9') : s[i] != pattern[i]) return false;
  return true;
}

bool read_all(int fd, unsigned char* p, std::size_t n, off_t offset) {
  while (n > 0) {
    const ssize_t r = ::pread(fd, p, n, offset);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
    offset += r;
  }
  return true;
}

// The whole file into memory, refusing anything but a regular file within the limit.
std::string read_file(const std::string& path, std::uint64_t max_bytes,
                      std::vector<unsigned char>& out) {
  if (std::string e = check_input_file(path); !e.empty()) return e;
  // O_NONBLOCK and the second look at the type: the path may have been replaced by a FIFO
  // since, and opening one must not wait for a writer.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return "cannot open: " + errno_text();
  struct stat st {};
  std::string e;
  if (::fstat(fd, &st) != 0) {
    e = "cannot stat: " + errno_text();
  } else if (!S_ISREG(st.st_mode)) {
    e = "is not a regular file (it changed while being opened)";
  } else if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
    e = "the file has " + std::to_string(st.st_size) + " bytes, above the limit of " +
        std::to_string(max_bytes);
  } else {
    out.resize(static_cast<std::size_t>(st.st_size));
    if (!out.empty() && !read_all(fd, out.data(), out.size(), 0))
      e = "cannot read " + std::to_string(out.size()) + " bytes (the file shrank, or " +
          errno_text() + ")";
  }
  ::close(fd);
  return e;
}

std::string check_for_write(const std::vector<DatabaseData>& dbs, const WriteOptions& options,
                            std::vector<EncodedDatabase>& encoded) {
  const LoadLimits limits;  // never write what a default loader refuses
  if (dbs.empty()) return "expected at least one database";
  if (dbs.size() > limits.max_databases)
    return std::to_string(dbs.size()) + " databases, above the loader's limit of " +
           std::to_string(limits.max_databases);
  if (options.generator.find('\0') != std::string::npos ||
      options.generator.size() > limits.max_string_bytes)
    return "the generator string must hold no NUL and at most " +
           std::to_string(limits.max_string_bytes) + " bytes";
  if (!options.created_utc.empty() && !valid_timestamp(options.created_utc))
    return "created_utc \"" + options.created_utc + "\": expected YYYY-MM-DDTHH:MM:SSZ";
  encoded.resize(dbs.size());
  for (std::size_t i = 0; i < dbs.size(); ++i) {
    const DatabaseData& db = dbs[i];
    std::string e = check_database_name(db.name);
    if (!e.empty()) return e;
    for (std::size_t j = 0; j < i; ++j)
      if (dbs[j].name == db.name) return "database name '" + db.name + "' is used twice";
    const std::string base = detail::database_path(db.name);
    if (db.tables.size() > limits.max_tables)
      return base + "/tables: " + std::to_string(db.tables.size()) +
             " tables, above the loader's limit of " + std::to_string(limits.max_tables);
    if (db.model.size() > limits.max_string_bytes ||
        db.vehicle_name.size() > limits.max_string_bytes)
      return base + ": model and vehicle_name must be at most " +
             std::to_string(limits.max_string_bytes) + " bytes";
    for (const auto& s : db.statistics)
      if (s.first.size() > limits.max_string_bytes)
        return base + "/statistics/names: '" + s.first.substr(0, 32) + "...' is longer than " +
               std::to_string(limits.max_string_bytes) + " bytes";
    if (!(e = detail::check_problem(db)).empty()) return e;
    if (!(e = detail::check_tables(db, limits.max_condensed_bytes)).empty()) return e;
    if (!(e = detail::encode(db, encoded[i])).empty()) return e;
    // The encoder against the schema: the same checks the loader applies.
    detail::DimValues dims;
    e = detail::check_scope(Scope::kDatabase, encoded[i].datasets, db.name, 0, sv::kMinor, dims);
    for (std::size_t t = 0; e.empty() && t < encoded[i].tables.size(); ++t) {
      detail::DimValues table_dims = dims;
      e = detail::check_scope(Scope::kTable, encoded[i].tables[t], db.name, t, sv::kMinor,
                              table_dims);
    }
    if (!e.empty()) return e;
  }
  return {};
}

}  // namespace

std::string check_database_name(const std::string& name) {
  bool ok = !name.empty() && name.size() <= 64 && name[0] != '-';
  for (char c : name)
    ok = ok && ((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                c == '_' || c == '-');
  if (ok) return {};
  std::string shown;
  for (char c : name.substr(0, 64)) shown += (c >= 32 && c < 127) ? c : '?';
  return "database name '" + shown +
         "': expected 1..64 characters of [A-Za-z0-9_-], not starting with '-'";
}

namespace {

// The complete file image of `databases` (header stamped), or a message.
std::string encode_artifact(const std::vector<DatabaseData>& databases, const WriteOptions& options,
                            std::vector<unsigned char>& image) {
  std::vector<EncodedDatabase> encoded;
  std::string e = check_for_write(databases, options, encoded);
  if (!e.empty()) return e;
  const std::string created = options.created_utc.empty() ? utc_now() : options.created_utc;
  const std::string generator =
      options.generator.empty() ? std::string("epc ") + EPC_IO_VERSION : options.generator;
  {
    detail::Hdf5Guard guard;
    e = detail::write_hdf5(encoded, generator, created, image);
  }
  if (!e.empty()) return e;
  detail::stamp_header(image.data(), image.size());
  return {};
}

}  // namespace

std::uint64_t artifact_size(const std::vector<DatabaseData>& databases, std::string* error,
                            const WriteOptions& options) {
  auto failed = [&](const std::string& what) {
    if (error) *error = what;
    return std::uint64_t{0};
  };
  try {
    std::vector<unsigned char> image;
    if (const std::string e = encode_artifact(databases, options, image); !e.empty())
      return failed(e);
    if (error) error->clear();
    return image.size();
  } catch (const std::bad_alloc&) {
    return failed("out of memory");
  } catch (const std::exception& ex) {
    return failed(ex.what());
  } catch (...) {
    return failed("unexpected failure");
  }
}

bool write_artifact(const std::string& path, const std::vector<DatabaseData>& databases,
                    std::string* error, const WriteOptions& options) {
  auto failed_as_is = [&](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  auto failed = [&](const std::string& what) { return failed_as_is(path + ": " + what); };
  try {
    // A path that is not a regular file would be replaced by the rename (a device node
    // turned into a file), so it is refused here too, not only by the tools.
    std::vector<unsigned char> image;
    std::string e = encode_artifact(databases, options, image);
    if (!e.empty()) return failed(e);
    if (std::string bad = check_output_path(path, {}); !bad.empty()) return failed_as_is(bad);
    OutputFile out(path);
    if (e.empty()) e = out.open();
    if (e.empty()) e = out.write(image.data(), image.size());
    if (e.empty()) e = out.commit();
    if (!e.empty()) return failed_as_is(e);
    if (error) error->clear();
    return true;
  } catch (const std::bad_alloc&) {
    return failed("out of memory");
  } catch (const std::exception& ex) {
    return failed(ex.what());
  } catch (...) {
    return failed("unexpected failure");
  }
}

LoadResult read_artifact(const std::string& path, const LoadOptions& options) {
  LoadResult result;
  auto failed = [&](const std::string& what) {
    result.ok = false;
    result.databases.clear();
    result.error = path + ": " + what;
    return result;
  };
  try {
    const LoadLimits& limits = options.limits;
    std::vector<EncodedDatabase> encoded;
    int file_minor = 0;
    {
      std::vector<unsigned char> image;
      std::string e = read_file(path, limits.max_file_bytes, image);
      if (!e.empty()) return failed(e);
      // Before libhdf5 sees a byte: it is not hardened against damaged metadata.
      if (!(e = detail::check_header(image.data(), image.size())).empty()) return failed(e);
      detail::FileInfo info;
      {
        detail::Hdf5Guard guard;
        e = detail::read_hdf5(image, limits, info, encoded);
      }
      file_minor = info.minor;
      result.schema_version = info.schema_version;
      result.generator = info.generator;
      result.created_utc = info.created_utc;
      if (!e.empty()) return failed(e);
    }

    for (EncodedDatabase& db : encoded) {
      detail::DimValues dims;
      std::string e =
          detail::check_scope(Scope::kDatabase, db.datasets, db.name, 0, file_minor, dims);
      for (std::size_t t = 0; e.empty() && t < db.tables.size(); ++t) {
        detail::DimValues table_dims = dims;
        e = detail::check_scope(Scope::kTable, db.tables[t], db.name, t, file_minor, table_dims);
      }
      if (!e.empty()) return failed(e);
      DatabaseData d;
      detail::decode(db, d);
      const std::string stored_hash = db.problem_hash;
      db = EncodedDatabase{};  // release the raw copy
      const std::string base = detail::database_path(d.name);
      if (!(e = detail::check_problem(d)).empty()) return failed(e);
      const std::string actual_hash = hash_hex(problem_hash(d));
      if (stored_hash != actual_hash)
        return failed(base + " (attribute problem_hash): \"" + stored_hash +
                      "\", but the stored model, vehicle, problem and fallback give " +
                      actual_hash + " (the attribute or the content was changed)");
      std::optional<std::uint64_t> expected = options.expected_hash;
      const auto it = options.expected_hashes.find(d.name);
      if (it != options.expected_hashes.end()) expected = it->second;
      if (expected && hash_hex(*expected) != actual_hash)
        return failed(base + ": database '" + d.name + "' was built for problem " + actual_hash +
                      ", the configuration gives " + hash_hex(*expected));
      if (!(e = detail::check_tables(d, limits.max_condensed_bytes)).empty()) return failed(e);
      result.databases.push_back(std::move(d));
    }
    for (const auto& [name, hash] : options.expected_hashes) {
      bool found = false;
      for (const DatabaseData& d : result.databases) found = found || d.name == name;
      if (!found)
        return failed(detail::database_path(name) +
                      ": missing; the configuration expects "
                      "database '" +
                      name + "' built for problem " + hash_hex(hash));
    }
    result.ok = true;
    return result;
  } catch (const std::bad_alloc&) {
    return failed("out of memory while loading");
  } catch (const std::exception& ex) {
    return failed(std::string("unexpected failure: ") + ex.what());
  } catch (...) {
    return failed("unexpected failure");
  }
}

}  // namespace epc::io
