// Schema-driven HDF5 input from an untrusted (but header-verified) file image. Everything
// is read through the generated tables; each object is checked for its kind, link type,
// dtype, rank, storage and size before its elements are allocated.
#include <cstring>
#include <map>
#include <set>
#include <sstream>

#include "epc/db/problem_hash.hpp"
#include "h5.hpp"

namespace epc::io::detail {
namespace sv = schema_v1;
namespace {

const char* hdf5_type_name(DType t) {
  switch (t) {
    case DType::kInt8:
      return "H5T_STD_I8LE";
    case DType::kInt32:
      return "H5T_STD_I32LE";
    case DType::kInt64:
      return "H5T_STD_I64LE";
    case DType::kFloat64:
      return "H5T_IEEE_F64LE";
    case DType::kString:
      return "a fixed-length string";
  }
  return "?";
}

std::string describe_type(hid_t type) {
  std::ostringstream os;
  const H5T_class_t c = H5Tget_class(type);
  const std::size_t size = H5Tget_size(type);
  switch (c) {
    case H5T_INTEGER:
      os << (H5Tget_sign(type) == H5T_SGN_NONE ? "unsigned " : "signed ") << 8 * size
         << "-bit integer";
      break;
    case H5T_FLOAT:
      os << 8 * size << "-bit float";
      break;
    case H5T_STRING:
      os << (H5Tis_variable_str(type) > 0 ? "variable-length string"
                                          : std::to_string(size) + "-byte string");
      break;
    default:
      os << "type class " << static_cast<int>(c) << " of " << size << " bytes";
      return os.str();
  }
  if (c == H5T_INTEGER || c == H5T_FLOAT)
    os << (H5Tget_order(type) == H5T_ORDER_BE ? ", big-endian" : ", little-endian");
  return os.str();
}

bool parse_version(const std::string& s, int* major, int* minor) {
  const std::size_t dot = s.find('.');
  if (dot == std::string::npos || dot == 0 || dot > 4 || s.size() - dot - 1 == 0 ||
      s.size() - dot - 1 > 4)
    return false;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (i != dot && (s[i] < '0' || s[i] > '9')) return false;
  *major = std::stoi(s.substr(0, dot));
  *minor = std::stoi(s.substr(dot + 1));
  return true;
}

class Reader {
 public:
  Reader(const LoadLimits& limits, std::uint64_t payload) : limits_(limits), payload_(payload) {}

  std::string error;
  bool strict = true;  ///< a file of our minor or older: nothing outside the schema
  int minor = 0;       ///< the file's schema minor version

  bool fail(const std::string& path, const std::string& what) {
    if (error.empty()) error = (path.empty() ? "/" : path) + ": " + what;
    return false;
  }
  bool fail_h5(const std::string& path, const std::string& what) {
    return fail(path, what + " (" + hdf5_detail() + ")");
  }

  // Whether `name` exists in `parent` as a hard link (anything else is refused: soft and
  // external links could point outside the file).
  bool link(hid_t parent, const std::string& name, const std::string& path, bool* present) {
    const htri_t e = H5Lexists(parent, name.c_str(), H5P_DEFAULT);
    if (e < 0) return fail_h5(path, "cannot look up the link");
    *present = e > 0;
    if (!*present) return true;
    H5L_info_t info;
    if (H5Lget_info(parent, name.c_str(), &info, H5P_DEFAULT) < 0)
      return fail_h5(path, "cannot read the link");
    if (info.type != H5L_TYPE_HARD) return fail(path, "expected a hard link");
    return true;
  }

  bool open(hid_t parent, const std::string& name, const std::string& path, H5I_type_t kind,
            Hid& out) {
    Hid o(H5Oopen(parent, name.c_str(), H5P_DEFAULT), H5Oclose);
    if (!o.valid()) return fail_h5(path, "cannot open the object");
    if (H5Iget_type(o.get()) != kind)
      return fail(path, kind == H5I_GROUP ? "expected a group" : "expected a dataset");
    out = std::move(o);
    return true;
  }

  bool open_group(hid_t parent, const std::string& name, const std::string& path, Hid& out) {
    bool present = false;
    if (!link(parent, name, path, &present)) return false;
    if (!present) return fail(path, "missing group");
    return open(parent, name, path, H5I_GROUP, out);
  }

  bool link_count(hid_t group, const std::string& path, std::size_t max, std::size_t* n) {
    H5G_info_t info;
    if (H5Gget_info(group, &info) < 0) return fail_h5(path, "cannot read the group");
    if (info.nlinks > max) {
      std::ostringstream os;
      os << info.nlinks << " links, above the limit of " << max;
      return fail(path, os.str());
    }
    *n = static_cast<std::size_t>(info.nlinks);
    return true;
  }

  // `known` of the group's links exist; in a strict file there must be no others.
  bool only_known(hid_t group, const std::string& path, std::size_t links, std::size_t known) {
    if (!strict || links <= known) return true;
    for (hsize_t i = 0; i < links; ++i) {
      const ssize_t len =
          H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
      if (len < 0 || static_cast<std::size_t>(len) > limits_.max_string_bytes) continue;
      std::vector<char> buf(static_cast<std::size_t>(len) + 1, '\0');
      if (H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, buf.data(), buf.size(),
                             H5P_DEFAULT) < 0)
        continue;
      const std::string name(buf.data());
      if (known_.count(name) == 0)
        return fail(path + (path == "/" ? "" : "/") + name,
                    std::string("not in schema ") + sv::kVersion +
                        " (files of this minor version or older hold only the listed objects)");
    }
    return fail(path, "holds objects outside the schema");
  }

  // Fixed-length string attribute(s): rank 0 gives one string, rank 1 up to max_count.
  bool string_attribute(hid_t object, const std::string& path, const char* name, int rank,
                        std::size_t max_count, bool required, std::vector<std::string>* out,
                        bool* present) {
    out->clear();
    *present = false;
    const std::string where = path + " (attribute " + name + ")";
    const htri_t e = H5Aexists(object, name);
    if (e < 0) return fail_h5(where, "cannot look up the attribute");
    if (e == 0) return !required || fail(where, "missing");
    *present = true;
    Hid a(H5Aopen(object, name, H5P_DEFAULT), H5Aclose);
    if (!a.valid()) return fail_h5(where, "cannot open the attribute");
    Hid type(H5Aget_type(a.get()), H5Tclose);
    Hid space(H5Aget_space(a.get()), H5Sclose);
    if (!type.valid() || !space.valid()) return fail_h5(where, "cannot read the attribute");
    if (H5Tget_class(type.get()) != H5T_STRING || H5Tis_variable_str(type.get()) != 0)
      return fail(where, "expected a fixed-length string, got a " + describe_type(type.get()));
    const std::size_t size = H5Tget_size(type.get());
    if (size == 0 || size > limits_.max_string_bytes)
      return fail(where, std::to_string(size) + "-byte string, above the limit of " +
                             std::to_string(limits_.max_string_bytes));
    const H5S_class_t sc = H5Sget_simple_extent_type(space.get());
    std::size_t count = 1;
    if (rank == 0) {
      if (sc != H5S_SCALAR) return fail(where, "expected a scalar");
    } else {
      hsize_t n = 0;
      if (sc != H5S_SIMPLE || H5Sget_simple_extent_ndims(space.get()) != 1 ||
          H5Sget_simple_extent_dims(space.get(), &n, nullptr) != 1)
        return fail(where, "expected a list (rank 1)");
      if (n > max_count)
        return fail(
            where, std::to_string(n) + " entries, above the limit of " + std::to_string(max_count));
      count = static_cast<std::size_t>(n);
    }
    Hid mtype(H5Tcopy(type.get()), H5Tclose);
    std::vector<char> buf(size * count + 1, '\0');
    if (!mtype.valid() || (count > 0 && H5Aread(a.get(), mtype.get(), buf.data()) < 0))
      return fail_h5(where, "cannot read the attribute");
    for (std::size_t i = 0; i < count; ++i) {
      const char* b = buf.data() + i * size;
      std::size_t len = 0;
      while (len < size && b[len] != '\0') ++len;  // NUL padding or terminator
      out->emplace_back(b, len);
    }
    return true;
  }

  bool string_attribute(hid_t object, const std::string& path, const char* name, bool required,
                        std::string* out, bool* present) {
    std::vector<std::string> v;
    if (!string_attribute(object, path, name, 0, 1, required, &v, present)) return false;
    *out = v.empty() ? std::string() : v.front();
    return true;
  }

  bool dataset(hid_t group, const std::string& path, const DatasetSpec& spec, RawDataset& out) {
    out = RawDataset{};
    bool present = false;
    if (!link(group, spec.name, path, &present)) return false;
    if (!present) {
      if (spec.required && spec.since_minor <= minor)  // newer datasets: absent in older files
        return fail(path, std::string("missing; expected a ") + dtype_name(spec.dtype) +
                              " dataset of shape " + format_shape(spec));
      return true;
    }
    ++known_present_;
    Hid ds;
    if (!open(group, spec.name, path, H5I_DATASET, ds)) return false;

    Hid type(H5Dget_type(ds.get()), H5Tclose);
    if (!type.valid()) return fail_h5(path, "cannot read the datatype");
    std::size_t esize = element_size(spec.dtype);
    Hid mtype;
    if (spec.dtype == DType::kString) {
      if (H5Tget_class(type.get()) != H5T_STRING || H5Tis_variable_str(type.get()) != 0)
        return fail(path,
                    "expected dtype string (fixed-length), got a " + describe_type(type.get()));
      esize = H5Tget_size(type.get());
      if (esize == 0 || esize > limits_.max_string_bytes)
        return fail(path, std::to_string(esize) + "-byte strings, above the limit of " +
                              std::to_string(limits_.max_string_bytes));
      mtype = Hid(H5Tcopy(type.get()), H5Tclose);
    } else {
      if (H5Tequal(type.get(), file_type(spec.dtype)) <= 0)
        return fail(path, std::string("expected dtype ") + dtype_name(spec.dtype) + " (" +
                              hdf5_type_name(spec.dtype) + "), got a " + describe_type(type.get()));
      mtype = Hid(H5Tcopy(memory_type(spec.dtype)), H5Tclose);
    }
    if (!mtype.valid()) return fail_h5(path, "cannot create the memory type");

    Hid space(H5Dget_space(ds.get()), H5Sclose);
    if (!space.valid()) return fail_h5(path, "cannot read the dataspace");
    const H5S_class_t sc = H5Sget_simple_extent_type(space.get());
    const int rank = sc == H5S_SCALAR   ? 0
                     : sc == H5S_SIMPLE ? H5Sget_simple_extent_ndims(space.get())
                                        : -1;
    if (rank != spec.rank)
      return fail(path, "expected rank " + std::to_string(spec.rank) + " (" + format_shape(spec) +
                            "), got " +
                            (rank < 0 ? "an empty dataspace" : "rank " + std::to_string(rank)));
    hsize_t dims[3] = {0, 0, 0};
    if (rank > 0 && H5Sget_simple_extent_dims(space.get(), dims, nullptr) != rank)
      return fail_h5(path, "cannot read the extents");
    std::vector<std::uint64_t> extents(dims, dims + rank);
    std::uint64_t count = 1;
    for (std::uint64_t e : extents)
      if (__builtin_mul_overflow(count, e, &count)) count = UINT64_MAX;
    std::uint64_t bytes = 0;
    if (__builtin_mul_overflow(count, static_cast<std::uint64_t>(esize), &bytes))
      bytes = UINT64_MAX;
    // Before anything is allocated: the elements must fit in the file (datasets are stored
    // unfiltered, so a genuine one cannot be larger), together with all read so far.
    if (bytes > payload_ || total_ > payload_ - bytes || bytes > limits_.max_dataset_bytes) {
      std::ostringstream os;
      os << "extents " << format_extents(extents) << " of " << esize << "-byte elements ("
         << (bytes == UINT64_MAX ? std::string("overflowing") : std::to_string(bytes))
         << " bytes) exceed "
         << (bytes > limits_.max_dataset_bytes && bytes <= payload_
                 ? "the dataset limit of " + std::to_string(limits_.max_dataset_bytes) + " bytes"
                 : "what the file's " + std::to_string(payload_) + " bytes can hold");
      return fail(path, os.str());
    }

    Hid dcpl(H5Dget_create_plist(ds.get()), H5Pclose);
    if (!dcpl.valid()) return fail_h5(path, "cannot read the creation properties");
    const H5D_layout_t layout = H5Pget_layout(dcpl.get());
    if (layout != H5D_CONTIGUOUS && layout != H5D_COMPACT)
      return fail(path, "expected contiguous or compact storage (no chunks, virtual sources)");
    if (H5Pget_external_count(dcpl.get()) != 0)
      return fail(path, "expected storage inside the file (no external files)");
    if (H5Pget_nfilters(dcpl.get()) != 0) return fail(path, "expected unfiltered storage");
    if (H5Dget_storage_size(ds.get()) != bytes)
      return fail(path, "stores " + std::to_string(H5Dget_storage_size(ds.get())) +
                            " bytes, expected " + std::to_string(bytes) + " for extents " +
                            format_extents(extents));

    out.present = true;
    out.dtype = spec.dtype;
    out.extents = std::move(extents);
    out.element_size = esize;
    out.bytes.resize(static_cast<std::size_t>(bytes));
    total_ += bytes;
    if (bytes > 0 &&
        H5Dread(ds.get(), mtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.bytes.data()) < 0)
      return fail_h5(path, "cannot read the elements");

    std::string digest, unit;
    bool has = false;
    if (!string_attribute(ds.get(), path, "digest", true, &digest, &has)) return false;
    const std::string actual = hash_hex(dataset_digest(out));
    if (digest != actual)
      return fail(path, "digest mismatch: the attribute gives " + digest + ", the elements give " +
                            actual + " (the dataset was changed or damaged after it was written)");
    if (!string_attribute(ds.get(), path, "unit", spec.unit != nullptr, &unit, &has)) return false;
    if (spec.unit && unit != spec.unit)
      return fail(path + " (attribute unit)",
                  "\"" + unit + "\", expected \"" + std::string(spec.unit) + "\"");
    if (!spec.unit && has && strict)
      return fail(path + " (attribute unit)", "unexpected: the dataset has no unit");
    return true;
  }

  // The datasets of one scope instance below `root`, and its groups (kept in `groups`).
  // `extra` links of the root are accounted for by the caller.
  bool scope(hid_t root, Scope scope, const std::string& root_path, DatasetSet& set,
             std::map<std::string, Hid>& groups, std::size_t extra) {
    const ArtifactSchema& schema = artifact_schema();
    auto read_group = [&](hid_t g, const char* group_path, const std::string& path) {
      known_.clear();
      known_present_ = 0;
      for (std::size_t i = 0; i < schema.datasets.size; ++i) {
        const DatasetSpec& s = schema.datasets[i];
        if (s.scope != scope || std::strcmp(s.group, group_path) != 0) continue;
        known_.insert(s.name);
        if (!dataset(g, path + (path == "/" ? "" : "/") + s.name, s, set[i])) return false;
      }
      return true;
    };
    if (!read_group(root, "", root_path)) return false;
    std::size_t root_known = known_present_ + extra;
    std::set<std::string> root_names = known_;
    for (const GroupSpec& g : schema.groups) {
      if (g.scope != scope || *g.parent) continue;
      const std::string path = (root_path == "/" ? "" : root_path) + "/" + g.name;
      Hid h;
      if (!open_group(root, g.name, path, h)) return false;
      ++root_known;
      root_names.insert(g.name);
      const bool instances = std::strcmp(g.name, "tables") == 0;  // children: the table scope
      if (!read_group(h.get(), g.path, path)) return false;
      std::size_t links = 0;
      if (!instances && scope != Scope::kFile) {
        if (!link_count(h.get(), path, limits_.max_links_per_group, &links) ||
            !only_known(h.get(), path, links, known_present_))
          return false;
      }
      groups[g.name] = std::move(h);
    }
    std::size_t links = 0;
    known_ = root_names;
    return link_count(root, root_path, limits_.max_links_per_group, &links) &&
           only_known(root, root_path, links, root_known);
  }

  std::uint64_t payload() const { return payload_; }

 private:
  const LoadLimits& limits_;
  std::uint64_t payload_;
  std::uint64_t total_ = 0;
  std::set<std::string> known_;
  std::size_t known_present_ = 0;
};

}  // namespace

std::string read_hdf5(const std::vector<unsigned char>& image, const LoadLimits& limits,
                      FileInfo& info, std::vector<EncodedDatabase>& dbs) {
  const ArtifactSchema& schema = artifact_schema();
  Reader r(limits, image.size() - sv::kUserBlockSize);
  Hid fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // The verified bytes themselves are parsed (in memory), never the file again: what was
  // checked is what is read.
  if (!fapl.valid() || H5Pset_fapl_core(fapl.get(), 1 << 16, 0) < 0 ||
      H5Pset_file_image(fapl.get(), const_cast<unsigned char*>(image.data()), image.size()) < 0 ||
      H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG) < 0)
    return "/: cannot set up the file image (" + hdf5_detail() + ")";
  Hid file(H5Fopen("epc-artifact-image", H5F_ACC_RDONLY, fapl.get()), H5Fclose);
  if (!file.valid()) return "/: libhdf5 cannot open the file (" + hdf5_detail() + ")";
  Hid root(H5Gopen2(file.get(), "/", H5P_DEFAULT), H5Gclose);
  if (!root.valid()) return "/: cannot open the root group (" + hdf5_detail() + ")";

  bool present = false;
  std::string version;
  const std::string expect = "expected \"" + std::to_string(sv::kMajor) + ".<minor>\"";
  if (!r.string_attribute(root.get(), "/", "epc_schema_version", false, &version, &present))
    return r.error;
  if (!present) return "/ (attribute epc_schema_version): missing; " + expect;
  int major = 0, minor = 0;
  if (!parse_version(version, &major, &minor))
    return "/ (attribute epc_schema_version): \"" + version + "\" is not major.minor; " + expect;
  if (major != sv::kMajor)
    return "/ (attribute epc_schema_version): schema " + version + " has major version " +
           std::to_string(major) + ", this reader reads major " + std::to_string(sv::kMajor) +
           " only";
  info.schema_version = version;
  info.minor = minor;
  r.strict = minor <= sv::kMinor;
  r.minor = minor;

  std::vector<std::string> names;
  for (std::size_t i = 0; i < schema.attributes.size; ++i) {
    const AttributeSpec& a = schema.attributes[i];
    if (a.scope != Scope::kFile) continue;
    const auto id = static_cast<sv::Attr>(i);
    std::vector<std::string> v;
    if (!r.string_attribute(root.get(), "/", a.name, a.rank, limits.max_databases, a.required, &v,
                            &present))
      return r.error;
    if (id == sv::Attr::kFile_epc_generator && !v.empty()) info.generator = v.front();
    if (id == sv::Attr::kFile_created_utc && !v.empty()) info.created_utc = v.front();
    if (id == sv::Attr::kFile_databases) names = v;
  }
  if (names.empty()) return "/ (attribute databases): empty; expected at least one database";
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::string e = check_database_name(names[i]);
    if (!e.empty()) return "/ (attribute databases): entry " + std::to_string(i) + ": " + e;
    for (std::size_t j = 0; j < i; ++j)
      if (names[j] == names[i])
        return "/ (attribute databases): '" + names[i] + "' is listed twice";
  }

  std::map<std::string, Hid> top;
  DatasetSet none;
  if (!r.scope(root.get(), Scope::kFile, "/", none, top, 0)) return r.error;
  const hid_t databases = top["databases"].get();
  std::size_t links = 0;
  if (!r.link_count(databases, "/databases", limits.max_databases, &links)) return r.error;
  if (r.strict && links != names.size())
    return "/databases: " + std::to_string(links) +
           " links, expected one group per name in the root attribute databases (" +
           std::to_string(names.size()) + ")";

  dbs.clear();
  dbs.reserve(names.size());
  for (const std::string& name : names) {
    const std::string dbp = database_path(name);
    Hid g;
    if (!r.open_group(databases, name, dbp, g)) return r.error;
    dbs.emplace_back();
    EncodedDatabase& db = dbs.back();
    db.name = name;
    for (std::size_t i = 0; i < schema.attributes.size; ++i) {
      const AttributeSpec& a = schema.attributes[i];
      if (a.scope != Scope::kDatabase) continue;
      std::string v;
      if (!r.string_attribute(g.get(), dbp, a.name, a.required, &v, &present)) return r.error;
      switch (static_cast<sv::Attr>(i)) {
        case sv::Attr::kDatabase_model:
          db.model = v;
          break;
        case sv::Attr::kDatabase_vehicle_name:
          db.vehicle_name = v;
          break;
        case sv::Attr::kDatabase_problem_hash:
          db.problem_hash = v;
          break;
        default:
          break;
      }
    }
    std::map<std::string, Hid> groups;
    if (!r.scope(g.get(), Scope::kDatabase, dbp, db.datasets, groups, 0)) return r.error;
    const hid_t tables = groups["tables"].get();
    const std::string tp = dbp + "/tables";
    if (!r.link_count(tables, tp, limits.max_tables, &links)) return r.error;
    for (std::size_t t = 0; t < links; ++t) {
      const std::string tname = std::to_string(t);
      bool has = false;
      if (!r.link(tables, tname, tp + "/" + tname, &has)) return r.error;
      if (!has) {
        if (!r.strict) break;  // a newer minor may keep other objects here
        return tp + ": " + std::to_string(links) + " links, expected the tables 0.." +
               std::to_string(links - 1) + "; '" + tname + "' is missing";
      }
      Hid tg;
      if (!r.open_group(tables, tname, tp + "/" + tname, tg)) return r.error;
      db.tables.emplace_back();
      std::map<std::string, Hid> none_groups;
      if (!r.scope(tg.get(), Scope::kTable, table_path(name, t), db.tables.back(), none_groups, 0))
        return r.error;
    }
  }
  return {};
}

}  // namespace epc::io::detail
