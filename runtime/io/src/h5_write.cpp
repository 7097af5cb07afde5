// Schema-driven HDF5 output. Groups, attributes and datasets are created by walking the
// generated tables, so a file can only contain what the schema lists. Settings that make
// the bytes reproducible: no object timestamps, fixed library format bounds, insertion in
// schema order.
#include <cstring>
#include <map>

#include "epc/db/problem_hash.hpp"
#include "h5.hpp"

namespace epc::io::detail {
namespace sv = schema_v1;
namespace {

class Writer {
 public:
  std::string error;

  bool init() {
    gcpl_ = Hid(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
    dcpl_ = Hid(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    if (!gcpl_.valid() || !dcpl_.valid() || H5Pset_obj_track_times(gcpl_.get(), 0) < 0 ||
        H5Pset_obj_track_times(dcpl_.get(), 0) < 0 ||
        H5Pset_layout(dcpl_.get(), H5D_CONTIGUOUS) < 0)
      return fail("/", "cannot set up the creation properties");
    return true;
  }

  bool fail(const std::string& path, const std::string& what) {
    if (error.empty()) error = path + ": " + what + " (" + hdf5_detail() + ")";
    return false;
  }

  bool group(hid_t parent, const char* name, const std::string& path, Hid& out) {
    out = Hid(H5Gcreate2(parent, name, H5P_DEFAULT, gcpl_.get(), H5P_DEFAULT), H5Gclose);
    return out.valid() || fail(path, "cannot create the group");
  }

  // A fixed-length, NUL-padded string type of `size` bytes (>= 1).
  static Hid string_type(std::size_t size) {
    Hid t(H5Tcopy(H5T_C_S1), H5Tclose);
    if (!t.valid() || H5Tset_size(t.get(), size) < 0 ||
        H5Tset_strpad(t.get(), H5T_STR_NULLPAD) < 0 || H5Tset_cset(t.get(), H5T_CSET_UTF8) < 0)
      return Hid();
    return t;
  }

  bool string_attribute(hid_t object, const char* name, const std::string& value,
                        const std::string& path) {
    const std::size_t size = value.empty() ? 1 : value.size();
    Hid type = string_type(size);
    Hid space(H5Screate(H5S_SCALAR), H5Sclose);
    if (!type.valid() || !space.valid()) return fail(path, "cannot create a string type");
    Hid attr(H5Acreate2(object, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    std::vector<char> buf(size, '\0');
    std::memcpy(buf.data(), value.data(), value.size());
    if (!attr.valid() || H5Awrite(attr.get(), type.get(), buf.data()) < 0)
      return fail(path, std::string("cannot write attribute ") + name);
    return true;
  }

  bool string_list_attribute(hid_t object, const char* name, const std::vector<std::string>& v,
                             const std::string& path) {
    std::size_t size = 1;
    for (const std::string& s : v) size = std::max(size, s.size());
    Hid type = string_type(size);
    const hsize_t n = v.size();
    Hid space(H5Screate_simple(1, &n, nullptr), H5Sclose);
    if (!type.valid() || !space.valid()) return fail(path, "cannot create a string type");
    Hid attr(H5Acreate2(object, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    std::vector<char> buf(v.size() * size, '\0');
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!v[i].empty()) std::memcpy(buf.data() + i * size, v[i].data(), v[i].size());
    if (!attr.valid() || H5Awrite(attr.get(), type.get(), buf.data()) < 0)
      return fail(path, std::string("cannot write attribute ") + name);
    return true;
  }

  bool dataset(hid_t parent, const DatasetSpec& spec, const RawDataset& d,
               const std::string& path) {
    Hid space;
    if (spec.rank == 0) {
      space = Hid(H5Screate(H5S_SCALAR), H5Sclose);
    } else {
      std::vector<hsize_t> dims(d.extents.begin(), d.extents.end());
      space = Hid(H5Screate_simple(spec.rank, dims.data(), nullptr), H5Sclose);
    }
    Hid ftype, mtype;
    if (spec.dtype == DType::kString) {
      ftype = string_type(d.element_size);
      mtype = string_type(d.element_size);
    } else {
      ftype = Hid(H5Tcopy(file_type(spec.dtype)), H5Tclose);
      mtype = Hid(H5Tcopy(memory_type(spec.dtype)), H5Tclose);
    }
    if (!space.valid() || !ftype.valid() || !mtype.valid())
      return fail(path, "cannot create the dataspace or type");
    Hid ds(H5Dcreate2(parent, spec.name, ftype.get(), space.get(), H5P_DEFAULT, dcpl_.get(),
                      H5P_DEFAULT),
           H5Dclose);
    if (!ds.valid()) return fail(path, "cannot create the dataset");
    if (!d.bytes.empty() &&
        H5Dwrite(ds.get(), mtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, d.bytes.data()) < 0)
      return fail(path, "cannot write the dataset");
    if (!string_attribute(ds.get(), "digest", hash_hex(dataset_digest(d)), path)) return false;
    if (spec.unit && !string_attribute(ds.get(), "unit", spec.unit, path)) return false;
    return true;
  }

  // The datasets and groups of one scope instance, below its group `root`.
  bool scope(hid_t root, Scope scope, const DatasetSet& set, const std::string& root_path) {
    const ArtifactSchema& schema = artifact_schema();
    // Datasets directly in the scope's group first, then each group in schema order.
    auto write_group = [&](hid_t g, const char* group_path, const std::string& path) {
      for (std::size_t i = 0; i < schema.datasets.size; ++i) {
        const DatasetSpec& s = schema.datasets[i];
        if (s.scope != scope || std::strcmp(s.group, group_path) != 0) continue;
        if (!set[i].present) {
          if (s.required) return fail(path + "/" + s.name, "missing required dataset");
          continue;
        }
        if (!dataset(g, s, set[i], path + "/" + s.name)) return false;
      }
      return true;
    };
    if (!write_group(root, "", root_path)) return false;
    for (const GroupSpec& g : schema.groups) {
      if (g.scope != scope) continue;
      if (*g.parent) return fail(root_path + "/" + g.path, "nested groups are not supported");
      Hid h;
      const std::string path = root_path + "/" + g.name;
      if (!group(root, g.name, path, h) || !write_group(h.get(), g.path, path)) return false;
      groups_[g.name] = std::move(h);
    }
    return true;
  }

  hid_t open_group(const char* name) const {
    auto it = groups_.find(name);
    return it == groups_.end() ? H5I_INVALID_HID : it->second.get();
  }
  void close_groups() { groups_.clear(); }

 private:
  Hid gcpl_, dcpl_;
  std::map<std::string, Hid> groups_;
};

std::string attribute_value(sv::Attr id, const EncodedDatabase* db, const std::string& generator,
                            const std::string& created_utc, bool* known) {
  *known = true;
  switch (id) {
    case sv::Attr::kFile_epc_schema_version:
      return sv::kVersion;
    case sv::Attr::kFile_epc_generator:
      return generator;
    case sv::Attr::kFile_created_utc:
      return created_utc;
    case sv::Attr::kDatabase_model:
      return db ? db->model : std::string();
    case sv::Attr::kDatabase_vehicle_name:
      return db ? db->vehicle_name : std::string();
    case sv::Attr::kDatabase_problem_hash:
      return db ? db->problem_hash : std::string();
    default:
      *known = false;
      return {};
  }
}

}  // namespace

std::string write_hdf5(const std::vector<EncodedDatabase>& dbs, const std::string& generator,
                       const std::string& created_utc, std::vector<unsigned char>& image) {
  const ArtifactSchema& schema = artifact_schema();
  Hid fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
  Hid fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // Oldest object formats that hold everything (readable by HDF5 1.8 and later), and the
  // same ones on every build whatever the library's default. The file is built in memory
  // (the core driver without a backing store): libhdf5 never writes to storage, so a full
  // disk cannot fail inside it and leave a half-closed file in its tables; the caller
  // writes the image. CLOSE_SEMI: closing the file fails instead of closing handles still
  // open behind their owners' backs, so each handle is closed exactly once, by its owner.
  if (!fcpl.valid() || !fapl.valid() || H5Pset_userblock(fcpl.get(), sv::kUserBlockSize) < 0 ||
      H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_EARLIEST, H5F_LIBVER_V18) < 0 ||
      H5Pset_fapl_core(fapl.get(), std::size_t{1} << 20, 0) < 0 ||
      H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_SEMI) < 0)
    return "/: cannot set up the file properties (" + hdf5_detail() + ")";
  Hid file(H5Fcreate("epc-artifact-image", H5F_ACC_TRUNC, fcpl.get(), fapl.get()), H5Fclose);
  if (!file.valid()) return "cannot create the file image (" + hdf5_detail() + ")";
  // Declared after the file, so that its groups and property lists close before it.
  Writer w;
  if (!w.init()) return w.error;

  {
    Hid root(H5Gopen2(file.get(), "/", H5P_DEFAULT), H5Gclose);
    if (!root.valid()) return "/: cannot open the root group (" + hdf5_detail() + ")";
    std::vector<std::string> names;
    for (const EncodedDatabase& db : dbs) names.push_back(db.name);
    for (std::size_t i = 0; i < schema.attributes.size; ++i) {
      const AttributeSpec& a = schema.attributes[i];
      if (a.scope != Scope::kFile) continue;
      const auto id = static_cast<sv::Attr>(i);
      bool ok;
      if (id == sv::Attr::kFile_databases) {
        ok = w.string_list_attribute(root.get(), a.name, names, "/");
      } else {
        bool known;
        const std::string v = attribute_value(id, nullptr, generator, created_utc, &known);
        if (!known) return std::string("/: no value for attribute ") + a.name;
        ok = w.string_attribute(root.get(), a.name, v, "/");
      }
      if (!ok) return w.error;
    }
    if (!w.scope(root.get(), Scope::kFile, DatasetSet{}, "")) return w.error;
    const hid_t databases = w.open_group("databases");
    if (databases < 0) return "/databases: not created";
    for (const EncodedDatabase& db : dbs) {
      const std::string dbp = database_path(db.name);
      Hid g;
      if (!w.group(databases, db.name.c_str(), dbp, g)) return w.error;
      for (std::size_t i = 0; i < schema.attributes.size; ++i) {
        const AttributeSpec& a = schema.attributes[i];
        if (a.scope != Scope::kDatabase) continue;
        bool known;
        const std::string v =
            attribute_value(static_cast<sv::Attr>(i), &db, generator, created_utc, &known);
        if (!known) return dbp + ": no value for attribute " + a.name;
        if (!w.string_attribute(g.get(), a.name, v, dbp)) return w.error;
      }
      Writer inner;
      if (!inner.init() || !inner.scope(g.get(), Scope::kDatabase, db.datasets, dbp))
        return inner.error;
      const hid_t tables = inner.open_group("tables");
      if (tables < 0) return dbp + "/tables: not created";
      for (std::size_t t = 0; t < db.tables.size(); ++t) {
        const std::string tp = table_path(db.name, t);
        Hid tg;
        if (!inner.group(tables, std::to_string(t).c_str(), tp, tg)) return inner.error;
        if (!inner.scope(tg.get(), Scope::kTable, db.tables[t], tp)) return inner.error;
      }
    }
  }
  w.close_groups();
  if (H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0)
    return "cannot flush the file image (" + hdf5_detail() + ")";
  const ssize_t size = H5Fget_file_image(file.get(), nullptr, 0);
  if (size <= 0) return "cannot get the file image (" + hdf5_detail() + ")";
  // The image is the HDF5 part: it starts with the superblock, and the user block (whose
  // space the superblock's base address leaves) goes in front of it.
  image.assign(sv::kUserBlockSize + static_cast<std::size_t>(size), 0);
  if (H5Fget_file_image(file.get(), image.data() + sv::kUserBlockSize,
                        static_cast<std::size_t>(size)) != size)
    return "cannot copy the file image (" + hdf5_detail() + ")";
  static const unsigned char kSignature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  if (std::memcmp(image.data() + sv::kUserBlockSize, kSignature, sizeof kSignature) != 0)
    return "the file image does not start with the HDF5 superblock";
  if (!file.close()) return "cannot close the file image (" + hdf5_detail() + ")";
  return {};
}

}  // namespace epc::io::detail
