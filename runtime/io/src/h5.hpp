#pragma once
// Thin RAII over the libhdf5 C API and the file-level steps of reading and writing.
#include <hdf5.h>

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "encoding.hpp"

namespace epc::io::detail {

/// Owns one HDF5 identifier. Move-only.
class Hid {
 public:
  using Closer = herr_t (*)(hid_t);
  Hid() = default;
  Hid(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Hid(const Hid&) = delete;
  Hid& operator=(const Hid&) = delete;
  Hid(Hid&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = H5I_INVALID_HID; }
  Hid& operator=(Hid&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = H5I_INVALID_HID;
    }
    return *this;
  }
  ~Hid() { reset(); }

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  /// Closes now; false if libhdf5 reported a failure (a file that could not be flushed).
  bool close() {
    const bool ok = id_ < 0 || closer_(id_) >= 0;
    id_ = H5I_INVALID_HID;
    return ok;
  }
  void reset() { close(); }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

/// Held while libhdf5 is used: the serial library is not thread-safe, and its own error
/// printing is silenced (every failure is reported through our results instead). The
/// previous error handler is restored on destruction.
class Hdf5Guard {
 public:
  Hdf5Guard();
  ~Hdf5Guard();
  Hdf5Guard(const Hdf5Guard&) = delete;
  Hdf5Guard& operator=(const Hdf5Guard&) = delete;

 private:
  std::unique_lock<std::mutex> lock_;
  H5E_auto2_t old_func_ = nullptr;
  void* old_data_ = nullptr;
};

/// The outermost and innermost descriptions on libhdf5's error stack; clears the stack.
std::string hdf5_detail();

/// Root attributes read from a file.
struct FileInfo {
  std::string schema_version;
  int minor = 0;
  std::string generator;
  std::string created_utc;
};

/// Builds the HDF5 file of the databases in memory into `image`, with the user block
/// reserved but not yet filled (stamp_header fills it). Touches no file. Returns an error
/// message or empty.
std::string write_hdf5(const std::vector<EncodedDatabase>& dbs, const std::string& generator,
                       const std::string& created_utc, std::vector<unsigned char>& image);

/// Reads an in-memory file image (header already verified) into datasets. Each dataset is
/// checked for link type, dtype, rank, storage layout, extents against `payload_bytes` and
/// the limits, digest and unit before it is kept. Returns "<path>: <what>" or empty.
std::string read_hdf5(const std::vector<unsigned char>& image, const LoadLimits& limits,
                      FileInfo& info, std::vector<EncodedDatabase>& dbs);

/// Fills the user-block header of a complete file image (size bytes). No allocation.
void stamp_header(unsigned char* file, std::size_t size);
/// Empty if the header of the file image is valid for its bytes, else what is wrong.
std::string check_header(const unsigned char* file, std::size_t size);

/// HDF5 file (little-endian, fixed) and in-memory (native) types of a schema dtype;
/// H5I_INVALID_HID for strings, which are handled separately.
hid_t file_type(DType t);
hid_t memory_type(DType t);

}  // namespace epc::io::detail
