#include "h5.hpp"

#include <cstring>
#include <sstream>

#include "epc/db/problem_hash.hpp"

namespace epc::io::detail {
namespace sv = schema_v1;
namespace {

std::mutex& hdf5_mutex() {
  static std::mutex m;
  return m;
}

struct ErrorEnds {
  std::string outer, inner;
};
// Walking downward visits the API call first and the root cause last.
herr_t record_ends(unsigned, const H5E_error2_t* e, void* out) {
  auto* ends = static_cast<ErrorEnds*>(out);
  if (e && e->desc && *e->desc) {
    if (ends->outer.empty()) ends->outer = e->desc;
    ends->inner = e->desc;
  }
  return 0;
}

void put_le(unsigned char* p, std::uint64_t v, std::size_t bytes) {
  for (std::size_t i = 0; i < bytes; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
std::uint64_t get_le(const unsigned char* p, std::size_t bytes) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < bytes; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}
std::uint64_t fnv(const unsigned char* p, std::size_t n) {
  Fnv1a64 f;
  f.bytes(p, n);
  return f.value();
}

}  // namespace

Hdf5Guard::Hdf5Guard() : lock_(hdf5_mutex()) {
  H5Eget_auto2(H5E_DEFAULT, &old_func_, &old_data_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

Hdf5Guard::~Hdf5Guard() {
  H5Eclear2(H5E_DEFAULT);
  H5Eset_auto2(H5E_DEFAULT, old_func_, old_data_);
}

std::string hdf5_detail() {
  ErrorEnds ends;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, record_ends, &ends);
  H5Eclear2(H5E_DEFAULT);
  if (ends.outer.empty()) return "no detail from libhdf5";
  return ends.inner == ends.outer ? ends.outer : ends.outer + ": " + ends.inner;
}

void stamp_header(unsigned char* file, std::size_t size) {
  std::memset(file, 0, sv::kUserBlockSize);
  std::memcpy(file + sv::kOffset_magic, sv::kMagic, 8);
  put_le(file + sv::kOffset_header_version, sv::kHeaderVersion, 4);
  put_le(file + sv::kOffset_user_block_size, sv::kUserBlockSize, 4);
  put_le(file + sv::kOffset_file_length, size, 8);
  put_le(file + sv::kOffset_payload_digest,
         fnv(file + sv::kUserBlockSize, size - sv::kUserBlockSize), 8);
  put_le(file + sv::kOffset_header_digest, fnv(file, sv::kOffset_header_digest), 8);
}

std::string check_header(const unsigned char* file, std::size_t size) {
  std::ostringstream os;
  if (size < sv::kUserBlockSize) {
    os << "header: the file has " << size << " bytes, fewer than its " << sv::kUserBlockSize
       << "-byte header (truncated, or not an epc artifact)";
    return os.str();
  }
  if (std::memcmp(file + sv::kOffset_magic, sv::kMagic, 8) != 0)
    return std::string("header: expected the magic \"") + sv::kMagic +
           "\" at byte 0 (not an epc artifact, or its header is damaged)";
  const std::uint64_t header_digest = get_le(file + sv::kOffset_header_digest, 8);
  if (header_digest != fnv(file, sv::kOffset_header_digest))
    return "header: the header digest does not match bytes 0.." +
           std::to_string(sv::kOffset_header_digest - 1) + " (the header is damaged)";
  const std::uint64_t version = get_le(file + sv::kOffset_header_version, 4);
  if (version != sv::kHeaderVersion) {
    os << "header: header version " << version << ", this reader reads version "
       << sv::kHeaderVersion;
    return os.str();
  }
  const std::uint64_t block = get_le(file + sv::kOffset_user_block_size, 4);
  if (block != sv::kUserBlockSize) {
    os << "header: user block of " << block << " bytes, expected " << sv::kUserBlockSize;
    return os.str();
  }
  const std::uint64_t length = get_le(file + sv::kOffset_file_length, 8);
  if (length != size) {
    os << "header: the header gives a file length of " << length << " bytes, the file has " << size
       << (size < length ? " (truncated)" : " (bytes appended)");
    return os.str();
  }
  for (std::size_t i = sv::kHeaderEnd; i < sv::kUserBlockSize; ++i)
    if (file[i] != 0) {
      os << "header: reserved byte " << i << " is " << static_cast<int>(file[i]) << ", expected 0";
      return os.str();
    }
  const std::uint64_t stored = get_le(file + sv::kOffset_payload_digest, 8);
  const std::uint64_t actual = fnv(file + sv::kUserBlockSize, size - sv::kUserBlockSize);
  if (stored != actual)
    return "header: payload digest " + hash_hex(stored) + ", the file's bytes give " +
           hash_hex(actual) + " (the file was changed or damaged after it was written)";
  return {};
}

hid_t file_type(DType t) {
  switch (t) {
    case DType::kInt8:
      return H5T_STD_I8LE;
    case DType::kInt32:
      return H5T_STD_I32LE;
    case DType::kInt64:
      return H5T_STD_I64LE;
    case DType::kFloat64:
      return H5T_IEEE_F64LE;
    case DType::kString:
      break;
  }
  return H5I_INVALID_HID;
}

hid_t memory_type(DType t) {
  switch (t) {
    case DType::kInt8:
      return H5T_NATIVE_INT8;
    case DType::kInt32:
      return H5T_NATIVE_INT32;
    case DType::kInt64:
      return H5T_NATIVE_INT64;
    case DType::kFloat64:
      return H5T_NATIVE_DOUBLE;
    case DType::kString:
      break;
  }
  return H5I_INVALID_HID;
}

}  // namespace epc::io::detail
