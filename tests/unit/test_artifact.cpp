// The artifact (schema/artifact_v1.json): exact round trips, reproducible bytes, atomic
// writes, the schema against what the writer writes, a corpus of damaged files each
// caught with the dataset named, and seeded mutation loops that must never crash the
// loader.
//
// Damaged files are made two ways: raw byte edits, which the whole-file header must catch,
// and edits through the HDF5 C API followed by re-stamping the header (an independent
// implementation of its layout below), so that the inner checks are reached.
#include <dlfcn.h>
#include <execinfo.h>
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <ucontext.h>
#include <unistd.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "epc/control/parametric_qp.hpp"
#include "epc/db/blocks.hpp"
#include "epc/db/database.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/schema.hpp"
#include "epc/mpc/condensed.hpp"

namespace epc {
namespace {

using io::LoadOptions;
using io::LoadResult;
using io::read_artifact;
using io::write_artifact;

// ---- fixtures ----------------------------------------------------------------------------

// The outer loop: 3-axis double integrator, acceleration box on every axis, velocity box on
// x and y. It decomposes into three per-axis blocks: x and y share a class, z has its own.
MpcProblem outer_loop_problem() {
  const double dt = 0.1;
  const Mat I = Mat::Identity(3, 3);
  Mat A = Mat::Identity(6, 6);
  A.block(0, 3, 3, 3) = dt * I;
  Mat B(6, 3);
  B << 0.5 * dt * dt * I, dt * I;
  MpcProblem p = MpcProblem::create(A, B, 5, dt);
  Vec q(6);
  q << 10, 10, 10, 1, 1, 1;
  p.set_weights(q.asDiagonal(), 0.1 * I);
  for (int i = 0; i < 3; ++i) p.add_input_box(i, -14.6, 14.6);
  p.add_state_box(3, -1.65, 1.65);
  p.add_state_box(4, -1.65, 1.65);
  return p;
}

// A shorter horizon and one general row coupling x and y: x and y form one block that is
// not sign-symmetric; z is its own (symmetric) block.
MpcProblem coupled_problem() {
  MpcProblem p = outer_loop_problem();
  MpcProblem q = MpcProblem::create(p.A, p.B, 4, p.dt);
  q.set_weights(p.Q[0], p.R[0]);
  for (int i = 0; i < 3; ++i) q.add_input_box(i, -10.0, 12.0);
  Vec a = Vec::Zero(6);
  a(0) = 1.0;
  a(1) = 1.0;
  q.add_state_row(2, a, 3.0);
  return q;
}

ControllerTableData random_table(std::mt19937& rng, const BlockStructure& bs, std::size_t t,
                                 const ParameterLayout& layout) {
  const BlockStructure::Table& bt = bs.tables[t];
  const BlockStructure::Block& rep = bs.blocks[static_cast<std::size_t>(bt.representative)];
  ControllerTableData c;
  c.table_rows = static_cast<int32_t>(rep.rows.size());
  c.table_vars = static_cast<int32_t>(rep.vars.size());
  c.mirror.assign(bt.mirror.begin(), bt.mirror.end());
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_int_distribution<int> entries(3, 7), coin(0, 1);
  std::vector<int32_t> blocks;
  for (std::size_t b = 0; b < bs.blocks.size(); ++b)
    if (bs.blocks[b].table == static_cast<int>(t)) blocks.push_back(static_cast<int32_t>(b));
  const int E = entries(rng);
  std::vector<int32_t> rows(static_cast<std::size_t>(c.table_rows));
  std::iota(rows.begin(), rows.end(), 0);
  for (int e = 0; e < E; ++e) {
    const int na = std::uniform_int_distribution<int>(0, std::min(3, c.table_vars))(rng);
    std::shuffle(rows.begin(), rows.end(), rng);
    c.active_rows.insert(c.active_rows.end(), rows.begin(), rows.begin() + na);
    c.active_offsets.push_back(static_cast<int64_t>(c.active_rows.size()));
    Mat L(na, na);
    for (int i = 0; i < L.size(); ++i) L.data()[i] = normal(rng);
    const Mat M = L * L.transpose() + 0.5 * Mat::Identity(na, na);  // SPD, column-major
    c.matrices.insert(c.matrices.end(), M.data(), M.data() + M.size());
    c.matrix_offsets.push_back(static_cast<int64_t>(c.matrices.size()));
    for (int i = 0; i < layout.theta_size(); ++i) c.witness_theta.push_back(normal(rng));
    for (int i = 0; i < layout.bound_size(); ++i) c.witness_bounds.push_back(normal(rng));
    c.witness_block.push_back(
        blocks[std::uniform_int_distribution<std::size_t>(0, blocks.size() - 1)(rng)]);
    c.witness_mirrored.push_back(static_cast<int8_t>(c.symmetric() ? coin(rng) : 0));
  }
  const auto O = static_cast<int>(c.oriented());
  std::uniform_int_distribution<int> id(0, O - 1);
  for (int o = 0; o < O; ++o) {
    c.visits.push_back(std::uniform_int_distribution<int64_t>(0, 1000)(rng));
    c.importance.push_back(std::abs(normal(rng)));
  }
  std::map<std::pair<int32_t, int32_t>, int64_t> phi;
  for (int k = 0; k < 3 * O; ++k) phi[{id(rng), id(rng)}] += 1 + coin(rng) * 7;
  for (const auto& [edge, count] : phi) {
    c.phi_from.push_back(edge.first);
    c.phi_to.push_back(edge.second);
    c.phi_count.push_back(count);
  }
  // Omega: successors by decreasing count; cold start by decreasing visits.
  for (int o = 0; o < O; ++o) {
    std::vector<std::pair<int64_t, int32_t>> succ;
    for (const auto& [edge, count] : phi)
      if (edge.first == o) succ.push_back({-count, edge.second});
    std::sort(succ.begin(), succ.end());
    for (const auto& s : succ) c.omega.push_back(s.second);
    c.omega_offsets.push_back(static_cast<int64_t>(c.omega.size()));
  }
  c.cold_order.resize(static_cast<std::size_t>(O));
  std::iota(c.cold_order.begin(), c.cold_order.end(), 0);
  std::stable_sort(c.cold_order.begin(), c.cold_order.end(),
                   [&](int32_t a, int32_t b) { return c.visits[a] > c.visits[b]; });
  return c;
}

DatabaseData make_database(std::mt19937& rng, const std::string& name, const MpcProblem& p) {
  DatabaseData db;
  db.name = name;
  db.model = "outer_loop";
  db.vehicle_name = "hexarotor-3.86kg";
  db.problem = p;
  db.fallback = FallbackSpec{3, 2.5e4, 40};
  db.limits = ParameterLimits{250.0, 3e3, 40.0, 7e5, 1e5};  // not the defaults
  const CondensedMpc mpc(p);
  const BlockStructure bs = decompose(mpc);
  ParameterLayout layout;
  layout.nx = p.nx;
  layout.nu = p.nu;
  layout.N = p.N;
  layout.mx = mpc.mx();
  layout.mu = mpc.mu();
  for (std::size_t t = 0; t < bs.tables.size(); ++t)
    db.tables.push_back(random_table(rng, bs, t, layout));
  db.statistics = {{"flights", 200.0}, {"coverage_heldout", 0.9953}, {"build_seconds", 41.25}};
  record_candidate_budgets(db);  // recorded budgets travel through the file (schema 1.2)
  return db;
}

std::vector<DatabaseData> two_databases(unsigned seed = 1234) {
  std::mt19937 rng(seed);
  std::vector<DatabaseData> dbs;
  dbs.push_back(make_database(rng, "outer", outer_loop_problem()));
  dbs.push_back(make_database(rng, "coupled_2", coupled_problem()));
  return dbs;
}

// ---- comparisons ---------------------------------------------------------------------------

bool bits_equal(const double* a, const double* b, std::size_t n) {
  return n == 0 || std::memcmp(a, b, n * sizeof(double)) == 0;
}
bool bits_equal(const Mat& a, const Mat& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         bits_equal(a.data(), b.data(), static_cast<std::size_t>(a.size()));
}
bool bits_equal(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && bits_equal(a.data(), b.data(), a.size());
}
template <class T>
bool bits_equal(const std::vector<T>& a, const std::vector<T>& b) {
  return a == b;
}

// First difference between two databases, bitwise; "" if equal.
std::string difference(const DatabaseData& a, const DatabaseData& b, bool compare_vehicle_name) {
  if (a.name != b.name) return "name";
  if (a.model != b.model) return "model";
  if (compare_vehicle_name && a.vehicle_name != b.vehicle_name) return "vehicle_name";
  if (!bits_equal(&a.vehicle.mass, &b.vehicle.mass, 1)) return "vehicle.mass";
  if (!bits_equal(Mat(a.vehicle.inertia), Mat(b.vehicle.inertia))) return "vehicle.inertia";
  if (!bits_equal(&a.vehicle.gravity, &b.vehicle.gravity, 1)) return "vehicle.gravity";
  const MpcProblem &p = a.problem, &q = b.problem;
  if (p.nx != q.nx || p.nu != q.nu || p.N != q.N) return "problem dimensions";
  if (!bits_equal(&p.dt, &q.dt, 1)) return "problem.dt";
  if (!bits_equal(p.A, q.A) || !bits_equal(p.B, q.B)) return "problem.A/B";
  for (std::size_t k = 0; k < static_cast<std::size_t>(p.N); ++k) {
    const std::string s = "[" + std::to_string(k) + "]";
    if (!bits_equal(p.Q[k], q.Q[k])) return "problem.Q" + s;
    if (!bits_equal(p.R[k], q.R[k])) return "problem.R" + s;
    if (!bits_equal(p.Gx[k], q.Gx[k])) return "problem.Gx" + s;
    if (!bits_equal(p.Gu[k], q.Gu[k])) return "problem.Gu" + s;
    if (!bits_equal(Mat(p.gx[k]), Mat(q.gx[k]))) return "problem.gx" + s;
    if (!bits_equal(Mat(p.gu[k]), Mat(q.gu[k]))) return "problem.gu" + s;
    for (int side = 0; side < 2; ++side) {
      const auto& r = side ? p.input_rows[k] : p.state_rows[k];
      const auto& t = side ? q.input_rows[k] : q.state_rows[k];
      if (r.size() != t.size()) return "problem rows" + s;
      for (std::size_t i = 0; i < r.size(); ++i)
        if (r[i].side != t[i].side || r[i].step != t[i].step || r[i].box_index != t[i].box_index ||
            r[i].box_sign != t[i].box_sign)
          return "problem row metadata" + s;
    }
  }
  if (a.fallback.horizon != b.fallback.horizon ||
      !bits_equal(&a.fallback.slack_weight, &b.fallback.slack_weight, 1) ||
      a.fallback.max_iterations != b.fallback.max_iterations)
    return "fallback";
  {
    const ParameterLimits &l = a.limits, &m = b.limits;
    const double la[5] = {l.reference, l.c, l.uref, l.gx, l.gu};
    const double lb[5] = {m.reference, m.c, m.uref, m.gx, m.gu};
    if (!bits_equal(la, lb, 5)) return "limits";
  }
  if (a.statistics.size() != b.statistics.size()) return "statistics";
  for (std::size_t i = 0; i < a.statistics.size(); ++i)
    if (a.statistics[i].first != b.statistics[i].first ||
        !bits_equal(&a.statistics[i].second, &b.statistics[i].second, 1))
      return "statistics[" + std::to_string(i) + "]";
  if (a.tables.size() != b.tables.size()) return "table count";
  for (std::size_t t = 0; t < a.tables.size(); ++t) {
    const ControllerTableData &x = a.tables[t], &y = b.tables[t];
    const std::string s = "tables[" + std::to_string(t) + "].";
#define EPC_SAME(field) \
  if (!bits_equal(x.field, y.field)) return s + #field;
    if (x.table_rows != y.table_rows || x.table_vars != y.table_vars) return s + "sizes";
    EPC_SAME(mirror)
    EPC_SAME(active_offsets)
    EPC_SAME(active_rows)
    EPC_SAME(matrix_offsets)
    EPC_SAME(matrices)
    EPC_SAME(witness_theta)
    EPC_SAME(witness_bounds)
    EPC_SAME(witness_block)
    EPC_SAME(witness_mirrored)
    EPC_SAME(visits)
    EPC_SAME(importance)
    EPC_SAME(phi_from)
    EPC_SAME(phi_to)
    EPC_SAME(phi_count)
    EPC_SAME(omega_offsets)
    EPC_SAME(omega)
    EPC_SAME(cold_order)
    if (x.candidate_budget != y.candidate_budget || x.cold_budget != y.cold_budget)
      return s + "budgets";
#undef EPC_SAME
  }
  return {};
}

// ---- files ---------------------------------------------------------------------------------

class TempDir {
 public:
  TempDir() {
    char tmpl[] = "/tmp/epc_artifact_test_XXXXXX";
    const char* d = ::mkdtemp(tmpl);
    path_ = d ? d : "/tmp";
  }
  ~TempDir() {
    const std::string cmd = "rm -rf '" + path_ + "'";
    if (path_ != "/tmp") (void)!std::system(cmd.c_str());
  }
  std::string file(const std::string& name) const { return path_ + "/" + name; }
  const std::string& path() const { return path_; }
  std::vector<std::string> entries() const {
    std::vector<std::string> out;
    const std::string cmd = "ls -A '" + path_ + "'";
    FILE* p = ::popen(cmd.c_str(), "r");
    char line[4096];
    while (p && std::fgets(line, sizeof line, p)) {
      std::string s(line);
      if (!s.empty() && s.back() == '\n') s.pop_back();
      out.push_back(s);
    }
    if (p) ::pclose(p);
    return out;
  }

 private:
  std::string path_;
};

std::vector<unsigned char> read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(f), {});
}

void write_bytes(const std::string& path, const std::vector<unsigned char>& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

// The user-block header as schema/README.md describes it, written independently of the
// library: magic, version, block size, length, payload digest, header digest.
void restamp(std::vector<unsigned char>& b) {
  if (b.size() < 512) return;
  auto le = [&](std::size_t at, std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i)
      b[at + static_cast<std::size_t>(i)] = static_cast<unsigned char>(v >> (8 * i));
  };
  std::fill(b.begin(), b.begin() + 512, 0);
  std::memcpy(b.data(), "EPCARTF1", 8);
  le(8, 1, 4);
  le(12, 512, 4);
  le(16, b.size(), 8);
  Fnv1a64 payload;
  payload.bytes(b.data() + 512, b.size() - 512);
  le(24, payload.value(), 8);
  Fnv1a64 header;
  header.bytes(b.data(), 32);
  le(32, header.value(), 8);
}
void restamp(const std::string& path) {
  std::vector<unsigned char> b = read_bytes(path);
  restamp(b);
  write_bytes(path, b);
}

::testing::AssertionResult Contains(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << text << "\" does not contain \"" << part << "\"";
}

const io::DatasetSpec* find_spec(io::Scope scope, const std::string& path) {
  for (const io::DatasetSpec& s : io::artifact_schema().datasets)
    if (s.scope == scope && path == s.path) return &s;
  return nullptr;
}

// ---- HDF5 edits ----------------------------------------------------------------------------

struct H5File {
  explicit H5File(const std::string& path) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    id = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  }
  ~H5File() {
    if (id >= 0) H5Fclose(id);
  }
  hid_t id = -1;
};

std::string hex_digest(const void* data, std::size_t n) {
  Fnv1a64 f;
  f.bytes(data, n);
  return hash_hex(f.value());
}

void set_string_attribute(hid_t object, const char* name, const std::string& value) {
  if (H5Aexists(object, name) > 0) H5Adelete(object, name);
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, std::max<std::size_t>(1, value.size()));
  H5Tset_strpad(type, H5T_STR_NULLPAD);
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t attr = H5Acreate2(object, name, type, space, H5P_DEFAULT, H5P_DEFAULT);
  std::string buf = value.empty() ? std::string(1, '\0') : value;
  H5Awrite(attr, type, buf.data());
  H5Aclose(attr);
  H5Sclose(space);
  H5Tclose(type);
}

void set_string_attribute(hid_t file, const std::string& object, const char* name,
                          const std::string& value) {
  const hid_t o = H5Oopen(file, object.c_str(), H5P_DEFAULT);
  ASSERT_GE(o, 0) << object;
  set_string_attribute(o, name, value);
  H5Oclose(o);
}

// Replaces a dataset by one of the given file type, extents and elements (native type
// `mem`), with a correct digest (and the schema's unit) so that only the intended defect
// remains.
void replace_dataset(hid_t file, const std::string& path, hid_t file_type, hid_t mem,
                     const std::vector<hsize_t>& dims, const void* data, std::size_t bytes,
                     const char* unit = nullptr) {
  if (H5Lexists(file, path.c_str(), H5P_DEFAULT) > 0) H5Ldelete(file, path.c_str(), H5P_DEFAULT);
  const hid_t space = dims.empty()
                          ? H5Screate(H5S_SCALAR)
                          : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  const hid_t ds =
      H5Dcreate2(file, path.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(ds, 0) << path;
  if (data && bytes) H5Dwrite(ds, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  set_string_attribute(ds, "digest", hex_digest(data, bytes));
  if (unit) set_string_attribute(ds, "unit", unit);
  H5Dclose(ds);
  H5Sclose(space);
}

template <class T>
std::vector<T> read_dataset(hid_t file, const std::string& path, hid_t mem,
                            std::vector<hsize_t>* dims = nullptr) {
  const hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  const hid_t space = H5Dget_space(ds);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  if (dims) {
    dims->assign(static_cast<std::size_t>(std::max(0, H5Sget_simple_extent_ndims(space))), 0);
    if (!dims->empty()) H5Sget_simple_extent_dims(space, dims->data(), nullptr);
  }
  std::vector<T> v(static_cast<std::size_t>(std::max<hssize_t>(n, 0)));
  if (!v.empty()) H5Dread(ds, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(space);
  H5Dclose(ds);
  return v;
}

// Reads a dataset, lets `edit` change its elements, writes it back with a fresh digest.
template <class T>
void edit_dataset(hid_t file, const std::string& path, hid_t file_type, hid_t mem,
                  const std::function<void(std::vector<T>&)>& edit) {
  std::vector<hsize_t> dims;
  std::vector<T> v = read_dataset<T>(file, path, mem, &dims);
  edit(v);
  if (dims.size() == 1) dims[0] = v.size();  // lists may grow or shrink
  replace_dataset(file, path, file_type, mem, dims, v.data(), v.size() * sizeof(T));
}

// ---- tests: round trip, reproducibility, atomicity -------------------------------------------

TEST(Artifact, RoundTripIsExactForTwoDatabases) {
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases();
  ASSERT_EQ(dbs[0].tables.size(), 2u);  // x/y class and z class
  ASSERT_TRUE(dbs[0].tables[0].symmetric());
  ASSERT_FALSE(dbs[1].tables[0].symmetric());  // the coupled x-y block
  std::string error;
  io::WriteOptions opts;
  opts.generator = "epc test 0.1";
  ASSERT_TRUE(write_artifact(dir.file("a.h5"), dbs, &error, opts)) << error;
  const LoadResult r = read_artifact(dir.file("a.h5"));
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.schema_version, "1.2");
  EXPECT_EQ(r.generator, "epc test 0.1");
  EXPECT_EQ(r.created_utc.size(), 20u);
  ASSERT_EQ(r.databases.size(), 2u);
  for (std::size_t i = 0; i < dbs.size(); ++i) {
    EXPECT_EQ(difference(dbs[i], r.databases[i], true), "") << dbs[i].name;
    EXPECT_EQ(problem_hash(dbs[i]), problem_hash(r.databases[i]));
  }
}

TEST(Artifact, EmptyTablesStatisticsAndStringsRoundTrip) {
  TempDir dir;
  std::mt19937 rng(7);
  DatabaseData db = make_database(rng, "empty-ish", outer_loop_problem());
  db.vehicle_name.clear();  // the model must name a known one (Database::create, the loader)
  db.statistics.clear();
  for (ControllerTableData& t : db.tables) {
    const ControllerTableData fresh;
    const auto rows = t.table_rows, vars = t.table_vars;
    auto mirror = t.mirror;
    t = fresh;
    t.table_rows = rows;
    t.table_vars = vars;
    t.mirror = mirror;
  }
  std::string error;
  ASSERT_TRUE(write_artifact(dir.file("e.h5"), {db}, &error)) << error;
  const LoadResult r = read_artifact(dir.file("e.h5"));
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.generator.rfind("epc ", 0), 0u) << r.generator;
  EXPECT_EQ(difference(db, r.databases[0], true), "");
}

TEST(Artifact, TwoWritesAreByteIdenticalApartFromTheTimestamp) {
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases();
  io::WriteOptions a, b;
  a.created_utc = "2020-01-01T00:00:00Z";
  b.created_utc = "2031-12-31T23:59:59Z";
  std::string error;
  ASSERT_TRUE(write_artifact(dir.file("a1.h5"), dbs, &error, a)) << error;
  ASSERT_TRUE(write_artifact(dir.file("a2.h5"), dbs, &error, a)) << error;
  ASSERT_TRUE(write_artifact(dir.file("b.h5"), dbs, &error, b)) << error;
  const auto a1 = read_bytes(dir.file("a1.h5")), a2 = read_bytes(dir.file("a2.h5")),
             bb = read_bytes(dir.file("b.h5"));
  EXPECT_EQ(a1, a2);
  // Another timestamp: only its 20 bytes and the two header digests may differ.
  ASSERT_EQ(a1.size(), bb.size());
  const std::string stamp(a.created_utc);
  const auto at = std::search(a1.begin(), a1.end(), stamp.begin(), stamp.end());
  ASSERT_NE(at, a1.end());
  const auto offset = static_cast<std::size_t>(at - a1.begin());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < a1.size(); ++i) {
    if (a1[i] == bb[i]) continue;
    ++differing;
    const bool in_stamp = i >= offset && i < offset + stamp.size();
    const bool in_digests = i >= 24 && i < 40;
    EXPECT_TRUE(in_stamp || in_digests) << "byte " << i << " differs";
  }
  EXPECT_GT(differing, 0u);
  // And the timestamp is the default's only effect.
  ASSERT_TRUE(write_artifact(dir.file("now.h5"), dbs, &error)) << error;
  EXPECT_EQ(read_bytes(dir.file("now.h5")).size(), a1.size());
}

TEST(Artifact, FailedWritesLeaveNothingBehind) {
  TempDir dir;
  std::vector<DatabaseData> dbs = two_databases();
  std::string error;
  // A directory that does not exist.
  EXPECT_FALSE(write_artifact(dir.file("missing/x.h5"), dbs, &error));
  EXPECT_TRUE(Contains(error, "missing/x.h5"));
  EXPECT_TRUE(dir.entries().empty());

  // An existing artifact stays as it was whatever the failure.
  const std::string path = dir.file("keep.h5");
  ASSERT_TRUE(write_artifact(path, dbs, &error)) << error;
  const auto before = read_bytes(path);
  auto expect_refused = [&](std::vector<DatabaseData> bad, const std::string& part) {
    std::string e;
    EXPECT_FALSE(write_artifact(path, bad, &e));
    EXPECT_TRUE(Contains(e, part));
    EXPECT_EQ(read_bytes(path), before);
    EXPECT_EQ(dir.entries(), std::vector<std::string>{"keep.h5"});
  };
  for (const char* name : {"", "has space", "-dash", "a/b", "x.y",
                           "0123456789012345678901234567890123456789012345678901234567890123456"}) {
    std::vector<DatabaseData> bad = dbs;
    bad[1].name = name;
    expect_refused(bad, "database name");
  }
  {
    std::vector<DatabaseData> bad = dbs;
    bad[1].name = bad[0].name;
    expect_refused(bad, "used twice");
  }
  {  // content the loader would refuse is never written
    std::vector<DatabaseData> bad = dbs;
    std::swap(bad[0].tables[1].cold_order[0], bad[0].tables[1].cold_order[1]);
    bad[0].tables[1].cold_order[0] = bad[0].tables[1].cold_order[1];
    expect_refused(bad, "/databases/outer/tables/1/cold_order");
  }
  {
    std::vector<DatabaseData> bad = dbs;
    bad[0].problem.R[2](0, 0) = -1.0;
    expect_refused(bad, "/databases/outer/problem/R");
  }
  {
    std::vector<DatabaseData> bad = dbs;
    bad[0].tables.pop_back();
    expect_refused(bad, "/databases/outer/tables: 1 tables");
  }
  expect_refused({}, "at least one database");
  // A directory at the path is refused before anything is written (io::check_output_path),
  // the directory left as it was.
  ASSERT_EQ(::mkdir(dir.file("adir").c_str(), 0700), 0);
  EXPECT_FALSE(write_artifact(dir.file("adir"), dbs, &error));
  EXPECT_TRUE(Contains(error, "adir: is a directory")) << error;
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"adir", "keep.h5"}));
  ASSERT_EQ(::rmdir(dir.file("adir").c_str()), 0);
  // A read-only directory: the temporary file cannot be created.
  if (::geteuid() != 0) {
    ASSERT_EQ(::chmod(dir.path().c_str(), 0500), 0);
    expect_refused(dbs, "is not writable");
    ::chmod(dir.path().c_str(), 0700);
  }
}

// ---- tests: the schema against the writer ---------------------------------------------------

struct Walk {
  std::set<std::string> datasets, groups;
  std::map<std::string, std::set<std::string>> attributes;  // object -> names
};

herr_t collect_attribute(hid_t, const char* name, const H5A_info_t*, void* out) {
  static_cast<std::set<std::string>*>(out)->insert(name);
  return 0;
}

herr_t collect_link(hid_t group, const char* name, const H5L_info_t*, void* data) {
  Walk& w = *static_cast<Walk*>(data);
  const hid_t o = H5Oopen(group, name, H5P_DEFAULT);
  const std::string path = std::string("/") + name;
  if (H5Iget_type(o) == H5I_DATASET) w.datasets.insert(path);
  if (H5Iget_type(o) == H5I_GROUP) w.groups.insert(path);
  hsize_t idx = 0;
  H5Aiterate2(o, H5_INDEX_NAME, H5_ITER_INC, &idx, collect_attribute, &w.attributes[path]);
  H5Oclose(o);
  return 0;
}

// A concrete path in schema terms: the database name becomes {database}, a table index
// {table}.
std::string generic(const std::string& path, const std::vector<std::string>& names) {
  for (const std::string& n : names) {
    const std::string p = "/databases/" + n;
    if (path.compare(0, p.size(), p) == 0 && (path.size() == p.size() || path[p.size()] == '/')) {
      std::string rest = path.substr(p.size());
      const std::string t = "/tables/";
      if (rest.compare(0, t.size(), t) == 0 && rest.size() > t.size()) {
        const std::size_t end = rest.find('/', t.size());
        rest = t + "{table}" + (end == std::string::npos ? "" : rest.substr(end));
      }
      return "/databases/{database}" + rest;
    }
  }
  return path;
}

TEST(ArtifactSchema, ListsExactlyWhatTheWriterWrites) {
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases();
  std::string error;
  ASSERT_TRUE(write_artifact(dir.file("a.h5"), dbs, &error)) << error;
  Walk w;
  {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    const hid_t f = H5Fopen(dir.file("a.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    hsize_t idx = 0;
    H5Aiterate2(f, H5_INDEX_NAME, H5_ITER_INC, &idx, collect_attribute, &w.attributes["/"]);
    H5Lvisit(f, H5_INDEX_NAME, H5_ITER_INC, collect_link, &w);
    H5Fclose(f);
  }
  const std::vector<std::string> names = {"outer", "coupled_2"};
  const io::ArtifactSchema& schema = io::artifact_schema();
  auto template_of = [](const io::DatasetSpec& s) {
    switch (s.scope) {
      case io::Scope::kFile:
        return std::string("/") + s.path;
      case io::Scope::kDatabase:
        return "/databases/{database}/" + std::string(s.path);
      case io::Scope::kTable:
        return "/databases/{database}/tables/{table}/" + std::string(s.path);
    }
    return std::string();
  };
  std::set<std::string> written, listed;
  for (const std::string& d : w.datasets) {
    written.insert(generic(d, names));
    // Every dataset carries its digest, and a unit exactly when the schema gives one.
    const std::string g = generic(d, names);
    const io::DatasetSpec* s = nullptr;
    for (const io::DatasetSpec& x : schema.datasets)
      if (template_of(x) == g) s = &x;
    ASSERT_NE(s, nullptr) << d << " is written but not in the schema";
    std::set<std::string> expected = {"digest"};
    if (s->unit) expected.insert("unit");
    EXPECT_EQ(w.attributes[d], expected) << d;
  }
  for (const io::DatasetSpec& s : schema.datasets) listed.insert(template_of(s));
  EXPECT_EQ(written, listed);

  std::set<std::string> groups_written,
      groups_listed = {"/databases/{database}", "/databases/{database}/tables/{table}"};
  for (const std::string& g : w.groups) groups_written.insert(generic(g, names));
  for (const io::GroupSpec& g : schema.groups)
    groups_listed.insert(g.scope == io::Scope::kFile
                             ? std::string("/") + g.path
                             : "/databases/{database}/" + std::string(g.path));
  EXPECT_EQ(groups_written, groups_listed);

  std::set<std::string> root_attrs, db_attrs;
  for (const io::AttributeSpec& a : schema.attributes)
    (a.scope == io::Scope::kFile ? root_attrs : db_attrs).insert(a.name);
  EXPECT_EQ(w.attributes["/"], root_attrs);
  for (const std::string& n : names) EXPECT_EQ(w.attributes["/databases/" + n], db_attrs) << n;
}

TEST(ArtifactSchema, GeneratedTablesMatchTheSchemaFile) {
  std::ifstream f(std::string(EPC_SOURCE_DIR) + "/schema/artifact_v1.json");
  ASSERT_TRUE(f.good());
  const std::string text((std::istreambuf_iterator<char>(f)), {});
  const io::ArtifactSchema& schema = io::artifact_schema();
  EXPECT_EQ(text, schema.json);
  EXPECT_EQ(std::string(schema.version), "1.2");
  EXPECT_EQ(schema.major, 1);
  EXPECT_EQ(schema.user_block_size, 512u);
  // Every dataset the JSON lists appears in the tables, with its dtype and shape text.
  std::size_t listed = 0;
  for (std::size_t at = text.find("\"path\": \"", text.find("\"datasets\""));
       at != std::string::npos; at = text.find("\"path\": \"", at + 1)) {
    const std::size_t b = at + 9, e = text.find('"', b);
    const std::string path = text.substr(b, e - b);
    const std::size_t scope_at = text.rfind("\"scope\": \"", at);
    const std::string scope =
        text.substr(scope_at + 10, text.find('"', scope_at + 10) - scope_at - 10);
    const io::Scope s = scope == "table" ? io::Scope::kTable : io::Scope::kDatabase;
    EXPECT_NE(find_spec(s, path), nullptr) << scope << " " << path;
    ++listed;
  }
  EXPECT_EQ(listed, schema.datasets.size);
  const io::DatasetSpec* q = find_spec(io::Scope::kDatabase, "problem/Q");
  ASSERT_NE(q, nullptr);
  EXPECT_EQ(q->rank, 3);
  EXPECT_EQ(std::string(q->shape[0].text) + " " + q->shape[1].text + " " + q->shape[2].text,
            "N nx nx");
  const io::DatasetSpec* w = find_spec(io::Scope::kTable, "witness_theta");
  ASSERT_NE(w, nullptr);
  EXPECT_EQ(std::string(w->shape[1].text), "theta_size");
  EXPECT_EQ(io::dataset_path(*w, "outer", 3), "/databases/outer/tables/3/witness_theta");
}

// Runs a shell command; its exit status, with stdout and stderr in *out.
int run_command(const std::string& command, std::string* out) {
  out->clear();
  FILE* p = ::popen((command + " 2>&1").c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out->append(buf, n);
  const int status = ::pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(ArtifactSchema, ReadmeTablesAreCurrent) {
  const std::string dir = std::string(EPC_SOURCE_DIR) + "/schema/";
  std::string out;
  EXPECT_EQ(
      run_command(std::string("'") + EPC_PYTHON3 + "' '" + dir + "generate_schema.py' --schema '" +
                      dir + "artifact_v1.json' --check-readme '" + dir + "README.md'",
                  &out),
      0)
      << out;
}

// schema/inspect_artifact.py shares no code with the library: it checks the header, the
// digests and the problem hashes from the README's description alone.
TEST(ArtifactSchema, IndependentPythonReaderAgrees) {
  std::string python, out;
  for (const std::string& candidate : {std::string("/usr/bin/python3"), std::string(EPC_PYTHON3)})
    if (python.empty() && run_command("'" + candidate + "' -c 'import h5py, numpy'", &out) == 0)
      python = candidate;
  // scripts/setup.sh installs python3-h5py and python3-numpy: missing, the test fails.
  ASSERT_FALSE(python.empty()) << "no python3 with h5py and numpy (/usr/bin/python3 or "
                               << EPC_PYTHON3 << "); run scripts/setup.sh";
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases();
  std::string error;
  ASSERT_TRUE(write_artifact(dir.file("a.h5"), dbs, &error)) << error;
  const std::string inspect =
      "'" + python + "' '" + EPC_SOURCE_DIR + "/schema/inspect_artifact.py' --controllers ";
  ASSERT_EQ(run_command(inspect + dir.file("a.h5"), &out), 0) << out;
  for (const DatabaseData& db : dbs)
    EXPECT_TRUE(
        Contains(out, db.name + ": model outer_loop, problem " + hash_hex(problem_hash(db))));
  EXPECT_TRUE(Contains(out, "table 1: 10 rows, 5 variables"));
  // It sees a stale dataset digest as the library does.
  {
    H5File f(dir.file("a.h5"));
    const hid_t ds = H5Dopen2(f.id, "/databases/coupled_2/problem/gu", H5P_DEFAULT);
    const double v = 123.0;
    const hid_t space = H5Dget_space(ds);
    const hsize_t start = 0, count = 1;
    H5Sselect_hyperslab(space, H5S_SELECT_SET, &start, nullptr, &count, nullptr);
    const hid_t mem = H5Screate_simple(1, &count, nullptr);
    H5Dwrite(ds, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, &v);
    H5Sclose(mem);
    H5Sclose(space);
    H5Dclose(ds);
  }
  restamp(dir.file("a.h5"));
  EXPECT_EQ(run_command(inspect + dir.file("a.h5"), &out), 1) << out;
  EXPECT_TRUE(Contains(out, "/databases/coupled_2/problem/gu: digest mismatch"));
  const LoadResult r = read_artifact(dir.file("a.h5"));
  EXPECT_TRUE(Contains(r.error, "/databases/coupled_2/problem/gu: digest mismatch"));
}

// ---- tests: damaged files ---------------------------------------------------------------------

class DamagedArtifact : public ::testing::Test {
 protected:
  void SetUp() override {
    dbs_ = two_databases();
    std::string error;
    ASSERT_TRUE(write_artifact(good_, dbs_, &error)) << error;
    const LoadResult r = read_artifact(good_);
    ASSERT_TRUE(r.ok) << r.error;
  }

  // A copy of the good file edited through HDF5, then re-stamped; the load must fail with
  // every part in the message.
  void expect_rejected(const std::function<void(hid_t)>& edit,
                       const std::vector<std::string>& parts, const LoadOptions& opts = {}) {
    const std::string path = dir_.file("bad.h5");
    write_bytes(path, read_bytes(good_));
    {
      H5File f(path);
      ASSERT_GE(f.id, 0);
      edit(f.id);
    }
    restamp(path);
    const LoadResult r = read_artifact(path, opts);
    EXPECT_FALSE(r.ok);
    EXPECT_TRUE(r.databases.empty());
    EXPECT_TRUE(Contains(r.error, path));
    for (const std::string& p : parts) EXPECT_TRUE(Contains(r.error, p));
  }

  // A raw byte edit without re-stamping: the header must catch it.
  void expect_raw_rejected(const std::function<void(std::vector<unsigned char>&)>& edit,
                           const std::string& part) {
    const std::string path = dir_.file("raw.h5");
    std::vector<unsigned char> b = read_bytes(good_);
    edit(b);
    write_bytes(path, b);
    const LoadResult r = read_artifact(path);
    EXPECT_FALSE(r.ok);
    EXPECT_TRUE(Contains(r.error, part));
  }

  TempDir dir_;
  std::string good_ = dir_.file("good.h5");
  std::vector<DatabaseData> dbs_;
};

TEST_F(DamagedArtifact, RawEditsAreCaughtByTheHeader) {
  expect_raw_rejected([](auto& b) { b[b.size() / 2] ^= 0x10; }, "header: payload digest");
  expect_raw_rejected([](auto& b) { b[b.size() - 1] ^= 0x01; }, "header: payload digest");
  expect_raw_rejected([](auto& b) { b[600] ^= 0x80; }, "header: payload digest");  // superblock
  expect_raw_rejected([](auto& b) { b[0] = 'X'; }, "magic");
  expect_raw_rejected([](auto& b) { b[17] ^= 1; }, "header digest");  // file length
  expect_raw_rejected([](auto& b) { b[300] = 1; }, "reserved byte 300");
  expect_raw_rejected([](auto& b) { b.resize(b.size() - 100); }, "(truncated)");
  expect_raw_rejected([](auto& b) { b.resize(300); }, "fewer than its 512-byte header");
  expect_raw_rejected([](auto& b) { b.push_back(0); }, "(bytes appended)");
  expect_raw_rejected([](auto& b) { b.clear(); }, "fewer than its 512-byte header");
}

TEST_F(DamagedArtifact, MissingOrSpecialFiles) {
  LoadResult r = read_artifact(dir_.file("nope.h5"));
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "nope.h5: does not exist")) << r.error;
  r = read_artifact(dir_.path());
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "is a directory"));
  const std::string fifo = dir_.file("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  r = read_artifact(fifo);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "is a FIFO (named pipe), expected a regular file")) << r.error;
  // A plain HDF5 file without the header.
  const std::string plain = dir_.file("plain.h5");
  {
    const hid_t f = H5Fcreate(plain.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    H5Fclose(f);
  }
  r = read_artifact(plain);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "magic"));
}

TEST_F(DamagedArtifact, LimitsAreCheckedBeforeAllocating) {
  LoadOptions o;
  o.limits.max_file_bytes = 1000;
  LoadResult r = read_artifact(good_, o);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "above the limit of 1000"));
  o = {};
  o.limits.max_dataset_bytes = 1000;
  r = read_artifact(good_, o);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "exceed the dataset limit of 1000 bytes"));
  o = {};
  o.limits.max_condensed_bytes = 1000;
  r = read_artifact(good_, o);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "/databases/outer/problem: the condensed problem"));
  o = {};
  o.limits.max_databases = 1;
  r = read_artifact(good_, o);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "(attribute databases): 2 entries, above the limit of 1"));
}

TEST_F(DamagedArtifact, FlippedMatrixValueFailsItsDigest) {
  expect_rejected(
      [](hid_t f) {
        // One element of Q, written in place: the digest attribute stays the old one.
        const hid_t ds = H5Dopen2(f, "/databases/outer/problem/Q", H5P_DEFAULT);
        const hid_t space = H5Dget_space(ds);
        const hsize_t start[3] = {2, 1, 1}, count[3] = {1, 1, 1};
        H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
        const hid_t mem = H5Screate_simple(1, count, nullptr);
        const double v = 10.000000000000002;
        H5Dwrite(ds, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, &v);
        H5Sclose(mem);
        H5Sclose(space);
        H5Dclose(ds);
      },
      {"/databases/outer/problem/Q: digest mismatch"});
}

TEST_F(DamagedArtifact, MissingDatasetGroupOrAttribute) {
  expect_rejected([](hid_t f) { H5Ldelete(f, "/databases/outer/tables/0/visits", H5P_DEFAULT); },
                  {"/databases/outer/tables/0/visits: missing; expected a i64 dataset of shape O"});
  expect_rejected([](hid_t f) { H5Ldelete(f, "/databases/coupled_2/vehicle", H5P_DEFAULT); },
                  {"/databases/coupled_2/vehicle: missing group"});
  expect_rejected(
      [](hid_t f) {
        const hid_t ds = H5Dopen2(f, "/databases/outer/problem/A", H5P_DEFAULT);
        H5Adelete(ds, "digest");
        H5Dclose(ds);
      },
      {"/databases/outer/problem/A (attribute digest): missing"});
  expect_rejected(
      [](hid_t f) {
        const hid_t ds = H5Dopen2(f, "/databases/outer/vehicle/mass", H5P_DEFAULT);
        H5Adelete(ds, "unit");
        H5Dclose(ds);
      },
      {"/databases/outer/vehicle/mass (attribute unit): missing"});
  expect_rejected(
      [](hid_t f) { set_string_attribute(f, "/databases/outer/problem/dt", "unit", "ms"); },
      {"/databases/outer/problem/dt (attribute unit): \"ms\", expected \"s\""});
  expect_rejected([](hid_t f) { H5Adelete(f, "epc_schema_version"); },
                  {"/ (attribute epc_schema_version): missing; expected \"1.<minor>\""});
  // An unknown model is refused by name; a known but different one by the problem hash.
  expect_rejected([](hid_t f) { set_string_attribute(f, "/databases/outer", "model", "x"); },
                  {"/databases/outer: attribute model is 'x', expected outer_loop, inner_loop or "
                   "full_state"});
  expect_rejected(
      [](hid_t f) { set_string_attribute(f, "/databases/outer", "model", "inner_loop"); },
      {"/databases/outer (attribute problem_hash)", "the stored model"});
}

TEST_F(DamagedArtifact, SchemaVersions) {
  expect_rejected([](hid_t f) { set_string_attribute(f, "/", "epc_schema_version", "2.0"); },
                  {"/ (attribute epc_schema_version): schema 2.0 has major version 2, this "
                   "reader reads major 1"});
  expect_rejected([](hid_t f) { set_string_attribute(f, "/", "epc_schema_version", "1"); },
                  {"\"1\" is not major.minor"});
  expect_rejected(
      [](hid_t f) {
        // An empty list of databases (the groups removed with it).
        H5Adelete(f, "databases");
        const hsize_t zero = 0;
        const hid_t type = H5Tcopy(H5T_C_S1);
        const hid_t space = H5Screate_simple(1, &zero, nullptr);
        H5Aclose(H5Acreate2(f, "databases", type, space, H5P_DEFAULT, H5P_DEFAULT));
        H5Sclose(space);
        H5Tclose(type);
        H5Ldelete(f, "/databases/outer", H5P_DEFAULT);
        H5Ldelete(f, "/databases/coupled_2", H5P_DEFAULT);
      },
      {"/ (attribute databases): empty; expected at least one database"});
  // An object the schema does not list: refused in a 1.2 file ...
  auto add_extra = [](hid_t f) {
    const double v = 1.0;
    replace_dataset(f, "/databases/outer/tables/0/future_thing", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                    {}, &v, sizeof v);
  };
  expect_rejected(add_extra, {"/databases/outer/tables/0/future_thing: not in schema 1.2"});
  expect_rejected(
      [](hid_t f) {
        const double v = 1.0;
        replace_dataset(f, "/extra", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, &v, sizeof v);
      },
      {"/extra: not in schema 1.2"});
  // ... and ignored in a file of a newer minor version.
  const std::string path = dir_.file("newer.h5");
  write_bytes(path, read_bytes(good_));
  {
    H5File f(path);
    add_extra(f.id);
    set_string_attribute(f.id, "/", "epc_schema_version", "1.7");
  }
  restamp(path);
  const LoadResult r = read_artifact(path);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.schema_version, "1.7");
  EXPECT_EQ(difference(dbs_[0], r.databases[0], true), "");
}

// A file of schema 1.0 has no parameter_limits: it loads, and its databases get the defaults.
TEST_F(DamagedArtifact, OlderMinorWithoutParameterLimitsGetsTheDefaults) {
  const std::string path = dir_.file("older.h5");
  write_bytes(path, read_bytes(good_));
  {
    H5File f(path);
    ASSERT_EQ(H5Ldelete(f.id, "/databases/outer/parameter_limits", H5P_DEFAULT), 0);
    ASSERT_EQ(H5Ldelete(f.id, "/databases/coupled_2/parameter_limits", H5P_DEFAULT), 0);
    for (std::size_t d = 0; d < dbs_.size(); ++d)
      for (std::size_t t = 0; t < dbs_[d].tables.size(); ++t)
        for (const char* ds : {"candidate_budget", "cold_budget"}) {
          const std::string p =
              "/databases/" + dbs_[d].name + "/tables/" + std::to_string(t) + "/" + ds;
          ASSERT_EQ(H5Ldelete(f.id, p.c_str(), H5P_DEFAULT), 0) << p;
        }
    set_string_attribute(f.id, "/", "epc_schema_version", "1.0");
  }
  restamp(path);
  const LoadResult r = read_artifact(path);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.schema_version, "1.0");
  DatabaseData expected = dbs_[0];
  expected.limits = ParameterLimits{};
  for (ControllerTableData& t : expected.tables) t.candidate_budget = t.cold_budget = 0;
  EXPECT_EQ(difference(expected, r.databases[0], true), "");
  // The same file claiming 1.1 is missing a dataset of its version.
  {
    H5File f(path);
    set_string_attribute(f.id, "/", "epc_schema_version", "1.1");
  }
  restamp(path);
  const LoadResult r11 = read_artifact(path);
  EXPECT_FALSE(r11.ok);
  EXPECT_TRUE(Contains(r11.error, "parameter_limits"));
}

// A file of schema 1.1 records no candidate budgets: it loads with 0 (not recorded), and the
// database derives them from the stored statistics, the same as recorded ones.
TEST_F(DamagedArtifact, OlderMinorWithoutBudgetsDerivesThem) {
  const std::string path = dir_.file("older_budget.h5");
  write_bytes(path, read_bytes(good_));
  const std::size_t tables = dbs_[0].tables.size();
  {
    H5File f(path);
    for (std::size_t d = 0; d < dbs_.size(); ++d)
      for (std::size_t t = 0; t < dbs_[d].tables.size(); ++t)
        for (const char* ds : {"candidate_budget", "cold_budget"}) {
          const std::string p =
              "/databases/" + dbs_[d].name + "/tables/" + std::to_string(t) + "/" + ds;
          ASSERT_EQ(H5Ldelete(f.id, p.c_str(), H5P_DEFAULT), 0) << p;
        }
    set_string_attribute(f.id, "/", "epc_schema_version", "1.1");
  }
  restamp(path);
  const LoadResult r = read_artifact(path);
  ASSERT_TRUE(r.ok) << r.error;
  ASSERT_EQ(r.databases[0].tables.size(), tables);
  for (const ControllerTableData& t : r.databases[0].tables) {
    EXPECT_EQ(t.candidate_budget, 0);
    EXPECT_EQ(t.cold_budget, 0);
  }
  std::string error;
  const auto recorded = Database::create(dbs_[0], &error);
  ASSERT_TRUE(recorded) << error;
  const auto derived = Database::create(r.databases[0], &error);
  ASSERT_TRUE(derived) << error;
  for (int t = 0; t < static_cast<int>(tables); ++t) {
    EXPECT_EQ(derived->candidate_budget(t), recorded->candidate_budget(t));
    EXPECT_EQ(derived->cold_budget(t), recorded->cold_budget(t));
    EXPECT_GE(derived->candidate_budget(t), 1);
  }
  // The same file claiming 1.2 is missing datasets of its version.
  {
    H5File f(path);
    set_string_attribute(f.id, "/", "epc_schema_version", "1.2");
  }
  restamp(path);
  const LoadResult r12 = read_artifact(path);
  EXPECT_FALSE(r12.ok);
  EXPECT_TRUE(Contains(r12.error, "budget")) << r12.error;
  // A negative budget is refused, naming the dataset.
  expect_rejected(
      [](hid_t f) {
        const int32_t v = -3;
        replace_dataset(f, "/databases/outer/tables/0/candidate_budget", H5T_STD_I32LE,
                        H5T_NATIVE_INT32, {}, &v, sizeof v);
      },
      {"/databases/outer/tables/0/candidate_budget", "-3", ">= 0"});
}

TEST_F(DamagedArtifact, TableArraysThatDisagree) {
  const std::string t0 = "/databases/outer/tables/0/";
  auto edit_i32 = [](const std::string& path, std::function<void(std::vector<int32_t>&)> fn) {
    return [=](hid_t f) { edit_dataset<int32_t>(f, path, H5T_STD_I32LE, H5T_NATIVE_INT32, fn); };
  };
  auto edit_i64 = [](const std::string& path, std::function<void(std::vector<int64_t>&)> fn) {
    return [=](hid_t f) { edit_dataset<int64_t>(f, path, H5T_STD_I64LE, H5T_NATIVE_INT64, fn); };
  };
  expect_rejected(edit_i32(t0 + "cold_order", [](auto& v) { v[1] = v[0]; }),
                  {t0 + "cold_order: entry 1", "expected a permutation of 0.."});
  expect_rejected(edit_i32(t0 + "cold_order", [](auto& v) { v[0] = 1000; }),
                  {t0 + "cold_order: entry 0 is 1000", "(out of range)"});
  expect_rejected(edit_i64(t0 + "active_offsets", [](auto& v) { v[0] = 1; }),
                  {t0 + "active_offsets: offset 0 is 1, expected 0"});
  expect_rejected(edit_i64(t0 + "active_offsets",
                           [](auto& v) {
                             std::swap(v[1], v[2]);
                             v[1] += 5;
                           }),
                  {t0 + "active_offsets"});
  expect_rejected(edit_i64(t0 + "active_offsets", [](auto& v) { v.back() -= 1; }),
                  {t0 + "active_offsets: last offset"});
  expect_rejected(edit_i64(t0 + "matrix_offsets", [](auto& v) { v.back() += 1; }),
                  {t0 + "matrix_offsets"});
  expect_rejected(edit_i32(t0 + "active_rows", [](auto& v) { v[0] = 20; }),
                  {t0 + "active_rows: entry 0 is 20, expected a row in [0, 20)"});
  expect_rejected(edit_i32(t0 + "mirror", [](auto& v) { std::swap(v[0], v[1]); }),
                  {t0 + "mirror", "involution"});
  expect_rejected(edit_i32(t0 + "phi_to", [](auto& v) { v[0] = -1; }),
                  {t0 + "phi_to: entry 0 is -1, expected a controller in [0, "});
  expect_rejected(edit_i32(t0 + "phi_from", [](auto& v) { std::swap(v.front(), v.back()); }),
                  {t0 + "phi_from", "strictly increasing"});
  expect_rejected(edit_i32(t0 + "omega", [](auto& v) { v[0] = 99999; }),
                  {t0 + "omega: entry 0 is 99999"});
  expect_rejected(edit_i32(t0 + "witness_block", [](auto& v) { v[0] = 2; }),  // the z block
                  {t0 + "witness_block: entry 0 is 2, expected a block of class 0"});
  expect_rejected(edit_i32(t0 + "table_rows", [](auto& v) { v[0] = 30; }),
                  {t0 + "mirror: 20 entries, expected table_rows (30) or none"});
  // The coupled x-y block (16 input rows, one general row) has no mirror.
  expect_rejected(edit_i32("/databases/coupled_2/tables/0/table_rows", [](auto& v) { v[0] = 18; }),
                  {"/databases/coupled_2/tables/0/table_rows: 18, expected the rows of block "
                   "class 0 (17)"});
  expect_rejected(
      [](hid_t f) {
        const std::vector<int32_t> m = {1, 0};
        replace_dataset(f, "/databases/coupled_2/tables/0/mirror", H5T_STD_I32LE, H5T_NATIVE_INT32,
                        {2}, m.data(), 8);
      },
      {"/databases/coupled_2/tables/0/mirror: 2 entries, expected table_rows (17) or none"});
  expect_rejected(
      [&](hid_t f) {
        // A phi array shorter than its siblings.
        edit_dataset<int64_t>(f, t0 + "phi_count", H5T_STD_I64LE, H5T_NATIVE_INT64,
                              [](auto& v) { v.pop_back(); });
      },
      {t0 + "phi_count: expected shape"});
  expect_rejected(
      [&](hid_t f) {
        // witness_theta with theta_size - 1 columns.
        std::vector<hsize_t> dims;
        auto v = read_dataset<double>(f, t0 + "witness_theta", H5T_NATIVE_DOUBLE, &dims);
        dims[1] -= 1;
        v.resize(dims[0] * dims[1]);
        replace_dataset(f, t0 + "witness_theta", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims, v.data(),
                        v.size() * sizeof(double));
      },
      {t0 + "witness_theta: expected shape [", ", 51] (E x theta_size), got [", ", 50]"});
  expect_rejected(
      [&](hid_t f) {
        // visits one short: O is taken from visits, so importance disagrees.
        edit_dataset<int64_t>(f, t0 + "visits", H5T_STD_I64LE, H5T_NATIVE_INT64,
                              [](auto& v) { v.pop_back(); });
      },
      {"/databases/outer/tables/0/", "expected shape"});
  expect_rejected([](hid_t f) { H5Ldelete(f, "/databases/outer/tables/1", H5P_DEFAULT); },
                  {"/databases/outer/tables: 1 tables, expected one per block class of the "
                   "problem (2)"});
  expect_rejected(
      [](hid_t f) {
        H5Lmove(f, "/databases/outer/tables/1", f, "/databases/outer/tables/7", H5P_DEFAULT,
                H5P_DEFAULT);
      },
      {"/databases/outer/tables: 2 links, expected the tables 0..1; '1' is missing"});
}

TEST_F(DamagedArtifact, DtypesRanksExtentsAndValues) {
  const std::string t0 = "/databases/outer/tables/0/";
  expect_rejected(
      [&](hid_t f) {
        // visits as i32 instead of i64.
        auto v = read_dataset<int32_t>(f, t0 + "visits", H5T_NATIVE_INT32);
        replace_dataset(f, t0 + "visits", H5T_STD_I32LE, H5T_NATIVE_INT32, {v.size()}, v.data(),
                        v.size() * 4);
      },
      {t0 + "visits: expected dtype i64 (H5T_STD_I64LE), got a signed 32-bit integer"});
  expect_rejected(
      [&](hid_t f) {
        auto v = read_dataset<double>(f, "/databases/outer/problem/A", H5T_NATIVE_DOUBLE);
        replace_dataset(f, "/databases/outer/problem/A", H5T_IEEE_F64BE, H5T_NATIVE_DOUBLE,
                        {v.size()}, v.data(), v.size() * 8);
      },
      {"/databases/outer/problem/A: expected dtype f64 (H5T_IEEE_F64LE), got a 64-bit float, "
       "big-endian"});
  expect_rejected(
      [&](hid_t f) {
        // A flattened A: rank 1 instead of 2.
        auto v = read_dataset<double>(f, "/databases/outer/problem/A", H5T_NATIVE_DOUBLE);
        replace_dataset(f, "/databases/outer/problem/A", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                        {v.size()}, v.data(), v.size() * 8);
      },
      {"/databases/outer/problem/A: expected rank 2 (nx x nx), got rank 1"});
  expect_rejected(
      [&](hid_t f) {
        // Q of N x nx x (nx - 1).
        std::vector<hsize_t> dims;
        auto v = read_dataset<double>(f, "/databases/outer/problem/Q", H5T_NATIVE_DOUBLE, &dims);
        dims[2] = 5;
        v.resize(5 * 6 * 5);
        replace_dataset(f, "/databases/outer/problem/Q", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims,
                        v.data(), v.size() * 8);
      },
      {"/databases/outer/problem/Q: expected shape [5, 6, 6] (N x nx x nx), got [5, 6, 5]"});
  expect_rejected(
      [&](hid_t f) {
        // A dataspace of 2^40 elements, never allocated: refused before any allocation.
        const std::string p = t0 + "matrices";
        H5Ldelete(f, p.c_str(), H5P_DEFAULT);
        const hsize_t n = hsize_t{1} << 40;
        const hid_t space = H5Screate_simple(1, &n, nullptr);
        const hid_t ds =
            H5Dcreate2(f, p.c_str(), H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
        set_string_attribute(ds, "digest", "0000000000000000");
        H5Dclose(ds);
        H5Sclose(space);
      },
      {t0 + "matrices: extents [1099511627776] of 8-byte elements (8796093022208 bytes) exceed "
            "what the file's"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<double>(f, "/databases/coupled_2/tables/1/importance", H5T_IEEE_F64LE,
                             H5T_NATIVE_DOUBLE,
                             [](auto& v) { v[3] = std::numeric_limits<double>::quiet_NaN(); });
      },
      {"/databases/coupled_2/tables/1/importance: element 3 is nan, expected a finite value"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<double>(f, "/databases/outer/problem/gx", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                             [](auto& v) { v[0] = -std::numeric_limits<double>::infinity(); });
      },
      {"/databases/outer/problem/gx: element 0 is -inf"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<int32_t>(f, "/databases/outer/problem/nx", H5T_STD_I32LE, H5T_NATIVE_INT32,
                              [](auto& v) { v[0] = 0; });
      },
      {"/databases/outer/problem/nx: gives nx = 0, expected nx >= 1"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<int32_t>(f, "/databases/outer/problem/state_row_counts", H5T_STD_I32LE,
                              H5T_NATIVE_INT32, [](auto& v) { v[1] = -4; });
      },
      {"/databases/outer/problem/state_row_counts: entry 1 is -4, expected >= 0"});
  expect_rejected(
      [&](hid_t f) {
        // A soft link where a dataset belongs.
        H5Ldelete(f, "/databases/outer/problem/B", H5P_DEFAULT);
        H5Lcreate_soft("/databases/coupled_2/problem/B", f, "/databases/outer/problem/B",
                       H5P_DEFAULT, H5P_DEFAULT);
      },
      {"/databases/outer/problem/B: expected a hard link"});
  expect_rejected(
      [&](hid_t f) {
        H5Ldelete(f, "/databases/outer/problem/B", H5P_DEFAULT);
        H5Gclose(
            H5Gcreate2(f, "/databases/outer/problem/B", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
      },
      {"/databases/outer/problem/B: expected a dataset"});
}

TEST_F(DamagedArtifact, ProblemAndHashes) {
  // R not positive definite (digest kept consistent): the problem does not validate.
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<double>(f, "/databases/outer/problem/R", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                             [](auto& v) { v[9] = -0.1; });
      },
      {"/databases/outer/problem/R: R[1]: expected symmetric positive definite"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<int32_t>(f, "/databases/outer/fallback/horizon", H5T_STD_I32LE,
                              H5T_NATIVE_INT32, [](auto& v) { v[0] = 6; });
      },
      {"/databases/outer/fallback/horizon: 6, expected 1..N (5)"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<int8_t>(f, "/databases/outer/problem/row_side", H5T_STD_I8LE, H5T_NATIVE_INT8,
                             [](auto& v) { v[0] = 1; });
      },
      {"/databases/outer/problem/row_side: row 0 is 1, expected 0 (a state row)"});
  // A consistent edit of the content (a different bound) changes the recomputed hash.
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<double>(f, "/databases/outer/problem/gu", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                             [](auto& v) { v[0] = 14.0; });
      },
      {"/databases/outer (attribute problem_hash): \"" + hash_hex(problem_hash(dbs_[0])) + "\""});
  expect_rejected(
      [](hid_t f) {
        set_string_attribute(f, "/databases/coupled_2", "problem_hash", "0123456789abcdef");
      },
      {"/databases/coupled_2 (attribute problem_hash): \"0123456789abcdef\", but the stored "
       "model, vehicle, problem and fallback give "});
  // The decomposition of the stored problem must give the stored tables: drop the velocity
  // box from the stored problem (x and y then join z's class: one table, not two).
  expect_rejected(
      [&](hid_t f) {
        MpcProblem p = outer_loop_problem();
        MpcProblem q = MpcProblem::create(p.A, p.B, p.N, p.dt);
        q.set_weights(p.Q[0], p.R[0]);
        for (int i = 0; i < 3; ++i) q.add_input_box(i, -14.6, 14.6);
        DatabaseData d = dbs_[0];
        d.problem = q;
        const std::string pp = "/databases/outer/problem/";
        const std::vector<int32_t> zeros(5, 0), six(5, 6);
        replace_dataset(f, pp + "state_row_counts", H5T_STD_I32LE, H5T_NATIVE_INT32, {5},
                        zeros.data(), 20);
        replace_dataset(f, pp + "Gx", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {0, 6}, nullptr, 0);
        replace_dataset(f, pp + "gx", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {0}, nullptr, 0);
        for (const char* name : {"row_side", "row_step", "row_box_index", "row_box_sign"}) {
          const bool i8 = name == std::string("row_side") || name == std::string("row_box_sign");
          std::vector<hsize_t> dims;
          if (i8) {
            auto v = read_dataset<int8_t>(f, pp + name, H5T_NATIVE_INT8, &dims);
            v.erase(v.begin(), v.begin() + 20);
            replace_dataset(f, pp + name, H5T_STD_I8LE, H5T_NATIVE_INT8, {v.size()}, v.data(),
                            v.size());
          } else {
            auto v = read_dataset<int32_t>(f, pp + name, H5T_NATIVE_INT32, &dims);
            v.erase(v.begin(), v.begin() + 20);
            replace_dataset(f, pp + name, H5T_STD_I32LE, H5T_NATIVE_INT32, {v.size()}, v.data(),
                            v.size() * 4);
          }
        }
        // Witness bounds must keep their shape (E x bound_size) for the structural check to
        // be reached.
        for (int t = 0; t < 2; ++t) {
          const std::string w = "/databases/outer/tables/" + std::to_string(t) + "/witness_bounds";
          std::vector<hsize_t> dims;
          auto v = read_dataset<double>(f, w, H5T_NATIVE_DOUBLE, &dims);
          dims[1] = 30;
          v.resize(dims[0] * dims[1]);
          replace_dataset(f, w, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims, v.data(), v.size() * 8);
        }
        set_string_attribute(f, "/databases/outer", "problem_hash", hash_hex(problem_hash(d)));
      },
      {"/databases/outer/tables: 2 tables, expected one per block class of the problem (1)"});
}

TEST_F(DamagedArtifact, ExpectedHashesFromTheCaller) {
  LoadOptions o;
  o.expected_hashes["outer"] = problem_hash(dbs_[0]);
  o.expected_hashes["coupled_2"] = problem_hash(dbs_[1]);
  LoadResult r = read_artifact(good_, o);
  ASSERT_TRUE(r.ok) << r.error;

  const std::uint64_t other = problem_hash(dbs_[0]) ^ 0x5a5a;
  o.expected_hashes["outer"] = other;
  r = read_artifact(good_, o);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "/databases/outer: database 'outer' was built for problem " +
                                    hash_hex(problem_hash(dbs_[0])) + ", the configuration gives " +
                                    hash_hex(other)));
  o = {};
  o.expected_hash = problem_hash(dbs_[1]);
  r = read_artifact(good_, o);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "database 'outer' was built for problem"));
  o = {};
  o.expected_hashes["inner"] = 42;
  r = read_artifact(good_, o);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error,
                       "/databases/inner: missing; the configuration expects database "
                       "'inner' built for problem 000000000000002a"));
}

// ---- tests: mutation loops -----------------------------------------------------------------

// Iterations of a mutation loop: `fallback`, or EPC_ARTIFACT_FUZZ_ITERATIONS for a longer
// local run (which then also lifts the time bound; EPC_ARTIFACT_FUZZ_SEED picks another
// sequence of the re-stamped loop).
int fuzz_iterations(int fallback, bool* overridden) {
  const char* env = std::getenv("EPC_ARTIFACT_FUZZ_ITERATIONS");
  *overridden = env && std::atoi(env) > 0;
  return *overridden ? std::atoi(env) : fallback;
}

// Bit flips, byte overwrites, truncations and chunk duplications of a valid file.
std::vector<unsigned char> mutate(const std::vector<unsigned char>& good, std::mt19937& rng,
                                  std::size_t lo = 0) {
  std::vector<unsigned char> b = good;
  const int edits = std::uniform_int_distribution<int>(1, 3)(rng);
  for (int e = 0; e < edits && b.size() > lo + 1; ++e) {
    std::uniform_int_distribution<std::size_t> pos(lo, b.size() - 1);
    switch (std::uniform_int_distribution<int>(0, 4)(rng)) {
      case 0:
        b[pos(rng)] ^=
            static_cast<unsigned char>(1u << std::uniform_int_distribution<int>(0, 7)(rng));
        break;
      case 1:
        b[pos(rng)] = static_cast<unsigned char>(std::uniform_int_distribution<int>(0, 255)(rng));
        break;
      case 2: {  // a run of bytes: zeros, 0xff, or random
        const std::size_t at = pos(rng);
        const std::size_t n = std::min<std::size_t>(
            b.size() - at, std::uniform_int_distribution<std::size_t>(2, 16)(rng));
        const int kind = std::uniform_int_distribution<int>(0, 2)(rng);
        for (std::size_t i = 0; i < n; ++i)
          b[at + i] =
              kind == 0 ? 0
              : kind == 1
                  ? 0xff
                  : static_cast<unsigned char>(std::uniform_int_distribution<int>(0, 255)(rng));
        break;
      }
      case 3:
        b.resize(pos(rng));
        break;
      case 4: {  // duplicate a chunk over another place, or insert it
        const std::size_t from = pos(rng), to = pos(rng);
        const std::size_t n =
            std::min<std::size_t>({b.size() - from, b.size() - to,
                                   std::uniform_int_distribution<std::size_t>(1, 64)(rng)});
        const std::vector<unsigned char> chunk(b.begin() + static_cast<std::ptrdiff_t>(from),
                                               b.begin() + static_cast<std::ptrdiff_t>(from + n));
        if (std::uniform_int_distribution<int>(0, 1)(rng))
          std::copy(chunk.begin(), chunk.end(), b.begin() + static_cast<std::ptrdiff_t>(to));
        else
          b.insert(b.begin() + static_cast<std::ptrdiff_t>(to), chunk.begin(), chunk.end());
        break;
      }
    }
  }
  return b;
}

TEST(ArtifactFuzz, RawMutationsAreAllRejected) {
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases(99);
  std::string error;
  ASSERT_TRUE(write_artifact(dir.file("good.h5"), dbs, &error)) << error;
  const std::vector<unsigned char> good = read_bytes(dir.file("good.h5"));
  std::mt19937 rng(20240611);
  const auto start = std::chrono::steady_clock::now();
  int unchanged = 0, iterations = 0;
  bool long_run = false;
  const int total = fuzz_iterations(3000, &long_run);
  for (; iterations < total; ++iterations) {
    const std::vector<unsigned char> b = mutate(good, rng);
    write_bytes(dir.file("m.h5"), b);
    const LoadResult r = read_artifact(dir.file("m.h5"));
    if (b == good) {
      ++unchanged;
      ASSERT_TRUE(r.ok) << r.error;
    } else {
      ASSERT_FALSE(r.ok) << "iteration " << iterations << " was accepted";
      ASSERT_FALSE(r.error.empty());
    }
    if (!long_run && std::chrono::steady_clock::now() - start > std::chrono::seconds(30)) break;
  }
  EXPECT_GE(iterations, std::min(total, 500));
  RecordProperty("iterations", iterations);
  RecordProperty("unchanged", unchanged);
}

// Exit statuses of a loading child (anything else, e.g. a sanitizer's exit code, fails).
constexpr int kAccepted = 0;
constexpr int kAcceptedChanged = 20;  // accepted, but not the original content
constexpr int kRejected = 21;
constexpr int kRejectedUnnamed = 22;  // an error that does not name the file
constexpr int kLibhdf5Crash = 86;     // a crash inside libhdf5 itself

const char* library_of(const void* pc) {
  Dl_info info{};
  return pc && ::dladdr(pc, &info) && info.dli_fname ? info.dli_fname : "";
}
bool in_libhdf5(const void* pc) {
  return std::strstr(library_of(pc), "libhdf5") != nullptr;
}
// The C library, the dynamic loader and the sanitizer runtimes: a fault there belongs to
// their caller.
bool in_system_library(const void* pc) {
  const char* lib = library_of(pc);
  for (const char* name : {"libc.so", "ld-linux", "libm.so", "libpthread", "libasan", "libubsan"})
    if (std::strstr(lib, name)) return true;
  return false;
}

// In the child: a fault whose code is in libhdf5 (the faulting instruction, or for a fault
// in the C library its first caller outside it; for an abort, any frame of the stack) exits
// with kLibhdf5Crash; any other fault stays a crash.
void classify_crash(int sig, siginfo_t*, void* context) {
  const void* pc = nullptr;
#if defined(__x86_64__) && defined(__GLIBC__)
  pc = reinterpret_cast<const void*>(static_cast<ucontext_t*>(context)->uc_mcontext.gregs[REG_RIP]);
#elif defined(__aarch64__) && defined(__GLIBC__)
  pc = reinterpret_cast<const void*>(static_cast<ucontext_t*>(context)->uc_mcontext.pc);
#else
  (void)context;
#endif
  void* frames[64];
  const int n = ::backtrace(frames, 64);
  bool hdf5 = false;
  if (sig == SIGABRT) {  // glibc's heap checks and the sanitizers abort: look at the callers
    for (int i = 0; i < n && !hdf5; ++i) hdf5 = in_libhdf5(frames[i]);
  } else if (in_system_library(pc)) {
    // Frames above the interrupted one are the handler's; find the interrupted PC.
    int i = 0;
    while (i < n && frames[i] != pc) ++i;
    while (i < n && in_system_library(frames[i])) ++i;
    hdf5 = i < n && in_libhdf5(frames[i]);
  } else {
    hdf5 = in_libhdf5(pc);
  }
  if (hdf5) ::_exit(kLibhdf5Crash);
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

void install_crash_classifier() {
  struct sigaction sa {};
  sa.sa_sigaction = classify_crash;
  sa.sa_flags = SA_SIGINFO | SA_RESETHAND;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) ::sigaction(sig, &sa, nullptr);
}

// One load in a child process: the exit status that describes the outcome.
int load_outcome(const std::string& path, const std::vector<DatabaseData>& original) {
  const LoadResult r = read_artifact(path);
  if (!r.ok) return r.error.find(path) == std::string::npos ? kRejectedUnnamed : kRejected;
  for (std::size_t i = 0; i < original.size(); ++i)
    if (i >= r.databases.size() || !difference(original[i], r.databases[i], false).empty())
      return kAcceptedChanged;
  return kAccepted;
}

// Outcome of a file that ended its child: kLibhdf5Crash, 1000 + signal, or 2000 + status.
constexpr int kSignalled = 1000;
constexpr int kExited = 2000;

// Loads files[begin, end) in one child process, appending one outcome per file to `out`
// until the child ends early; then the outcome of the file it ended on.
void load_in_one_child(const std::vector<std::vector<unsigned char>>& files, std::size_t begin,
                       std::size_t end, const std::string& dir,
                       const std::vector<DatabaseData>& original, std::vector<int>& out) {
  int fds[2];
  if (::pipe(fds) != 0) return;
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) return;
  if (pid == 0) {
    ::close(fds[0]);
    install_crash_classifier();
#ifndef EPC_SANITIZED
    struct rlimit lim {};
    lim.rlim_cur = lim.rlim_max = rlim_t{2} << 30;
    ::setrlimit(RLIMIT_AS, &lim);
#endif
    for (std::size_t i = begin; i < end; ++i) {
      const std::string path = dir + "/child_" + std::to_string(i % 2) + ".h5";
      write_bytes(path, files[i]);
      ::alarm(20);
      const auto code = static_cast<unsigned char>(load_outcome(path, original));
      if (::write(fds[1], &code, 1) != 1) ::_exit(kExited - 1);
    }
    ::_exit(0);
  }
  ::close(fds[1]);
  const std::size_t before = out.size();
  unsigned char code;
  while (::read(fds[0], &code, 1) == 1) out.push_back(code);
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (out.size() - before < end - begin)
    out.push_back(WIFSIGNALED(status)                    ? kSignalled + WTERMSIG(status)
                  : WEXITSTATUS(status) == kLibhdf5Crash ? kLibhdf5Crash
                                                         : kExited + WEXITSTATUS(status));
}

// Loads every file of `files` in child processes (a fork per batch keeps this cheap under
// the sanitizers), each load bounded in time and, outside sanitizer builds, in memory.
// Returns one outcome per file: an exit status of load_outcome, or how the child ended on
// that file. When a child ends early, every file it loaded is loaded again in a child of its
// own, so that damage left by one load is never blamed on another.
std::vector<int> load_in_children(const std::vector<std::vector<unsigned char>>& files,
                                  const std::string& dir,
                                  const std::vector<DatabaseData>& original) {
  std::vector<int> out;
  while (out.size() < files.size()) {
    const std::size_t begin = out.size();
    load_in_one_child(files, begin, files.size(), dir, original, out);
    if (out.size() == begin) break;  // no child could be started
    const bool ended_early = out.back() >= kSignalled || out.back() == kLibhdf5Crash;
    if (ended_early && out.size() - begin > 1) {
      out.resize(begin);
      for (std::size_t i = begin; out.size() == i && i < files.size(); ++i) {
        load_in_one_child(files, i, i + 1, dir, original, out);
        if (out.back() >= kSignalled || out.back() == kLibhdf5Crash) break;
      }
    }
  }
  return out;
}

// Mutations with the header re-stamped reach libhdf5 and the structural checks. Each load
// runs in a child process with a time and memory bound. A load that succeeds must give the
// original content (every dataset is covered by its digest); one that fails must name the
// file; a crash in our code fails the test.
//
// libhdf5 1.10 is not hardened against damaged metadata and crashes on some of these files:
// a local heap whose data-segment size is 2^64 - 1 corrupts its heap (H5HL_protect, reached
// from H5Lexists; h5dump aborts on the same file), and an attribute message whose dataspace
// claims more data than the message holds is over-read (H5O attribute decoding, reached
// from H5Aexists; reported by AddressSanitizer). In production the header digest keeps such
// bytes away from it; here a crash inside libhdf5 is counted and reported, not failed.
TEST(ArtifactFuzz, RestampedMutationsNeverCrashTheLoader) {
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases(5);
  std::string error;
  ASSERT_TRUE(write_artifact(dir.file("good.h5"), dbs, &error)) << error;
  const std::vector<unsigned char> good = read_bytes(dir.file("good.h5"));
  const char* seed = std::getenv("EPC_ARTIFACT_FUZZ_SEED");
  std::mt19937 rng(seed ? static_cast<unsigned>(std::atoll(seed)) : 777u);
  int accepted = 0, rejected = 0;
  std::vector<std::string> crashes, libhdf5_crashes;
  const auto start = std::chrono::steady_clock::now();
  int iterations = 0;
  bool long_run = false;
  const int total = fuzz_iterations(1500, &long_run);
  const char* keep = std::getenv("EPC_ARTIFACT_FUZZ_KEEP");  // where to save crashing files
  while (iterations < total) {
    std::vector<std::vector<unsigned char>> batch;
    for (int i = 0; i < 50 && iterations + static_cast<int>(batch.size()) < total; ++i) {
      batch.push_back(mutate(good, rng, 512));
      restamp(batch.back());
    }
    const std::vector<int> outcomes = load_in_children(batch, dir.path(), dbs);
    ASSERT_EQ(outcomes.size(), batch.size());
    for (std::size_t i = 0; i < batch.size(); ++i, ++iterations) {
      const int o = outcomes[i];
      const std::string it = "iteration " + std::to_string(iterations);
      if (o == kAccepted) {
        ++accepted;
      } else if (o == kRejected) {
        ++rejected;
      } else if (o == kLibhdf5Crash) {
        libhdf5_crashes.push_back(it);
        if (keep)
          write_bytes(std::string(keep) + "/libhdf5_" + std::to_string(iterations) + ".h5",
                      batch[i]);
      } else if (o >= kSignalled) {
        crashes.push_back(it + (o >= kExited ? ": exit " + std::to_string(o - kExited)
                                             : ": signal " + std::to_string(o - kSignalled)));
        if (keep)
          write_bytes(std::string(keep) + "/crash_" + std::to_string(iterations) + ".h5", batch[i]);
      } else {
        ADD_FAILURE() << it
                      << (o == kAcceptedChanged ? ": accepted with changed content"
                                                : ": an error without the file name");
      }
    }
    if (!long_run && std::chrono::steady_clock::now() - start > std::chrono::seconds(30)) break;
  }
  EXPECT_TRUE(crashes.empty()) << crashes.size() << " loads died, first: " << crashes.front();
  if (!libhdf5_crashes.empty())
    std::printf(
        "note: libhdf5 itself crashed on %zu re-stamped files (first: %s); the header "
        "digest keeps such files from it in production\n",
        libhdf5_crashes.size(), libhdf5_crashes.front().c_str());
  EXPECT_GE(iterations, std::min(total, 100));
  EXPECT_GT(rejected, 0);
  RecordProperty("iterations", iterations);
  RecordProperty("accepted", accepted);
  RecordProperty("rejected", rejected);
  RecordProperty("libhdf5_crashes", static_cast<int>(libhdf5_crashes.size()));
}

// The libhdf5 1.10 failure the mutation loop found, made deterministic: the first local
// heap of the file (a group's link names) claims a data segment of 2^64 - 1 bytes. The
// header digest refuses the file before libhdf5 sees it; with the header re-stamped,
// libhdf5 corrupts its own heap (H5HL_protect, from H5Lexists) and the process dies. This
// test documents the failure and shows that it stays contained in the child (it also
// passes once libhdf5 rejects such a heap cleanly).
TEST(ArtifactFuzz, KnownLibhdf5LocalHeapFailureIsKeptOut) {
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases();
  std::string error;
  ASSERT_TRUE(write_artifact(dir.file("good.h5"), dbs, &error)) << error;
  std::vector<unsigned char> b = read_bytes(dir.file("good.h5"));
  const char sig[] = "HEAP";
  const auto heap = std::search(b.begin() + 512, b.end(), sig, sig + 4);
  ASSERT_NE(heap, b.end());
  std::fill(heap + 8, heap + 16, 0xff);  // version, 3 reserved bytes, then the size
  write_bytes(dir.file("raw.h5"), b);
  const LoadResult r = read_artifact(dir.file("raw.h5"));
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(Contains(r.error, "header: payload digest"));

  restamp(b);
  const std::vector<int> outcome = load_in_children({b}, dir.path(), dbs);
  ASSERT_EQ(outcome.size(), 1u);
  EXPECT_TRUE(outcome[0] == kLibhdf5Crash || outcome[0] == kRejected)
      << "outcome " << outcome[0] << " (1000 + signal, 2000 + exit status: outside libhdf5)";
  RecordProperty("libhdf5_crashed", outcome[0] == kLibhdf5Crash ? 1 : 0);
}

// Values a forger with recomputed digests can store that contradict the rest of the file:
// the loader refuses each, naming the dataset, before the problem hash is compared.
TEST_F(DamagedArtifact, SemanticContradictionsAreRefused) {
  const std::string pp = "/databases/outer/problem/";
  // Nominal bounds no input satisfies: every tick would be infeasible.
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<double>(f, pp + "gu", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, [](auto& v) {
          for (double& x : v) x = -x;
        });
      },
      {pp + "gu: gu[0]: no input u_0 satisfies the 6 input rows of step 0"});
  // Row 20 is the first input row, +e_0 of u_0 (20 state rows come first).
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<int8_t>(f, pp + "row_box_sign", H5T_STD_I8LE, H5T_NATIVE_INT8,
                             [](auto& v) { v[20] = -1; });
      },
      {pp + "row_box_sign: row 20 says -e_0 (a box row of u_0[0])"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<double>(f, pp + "Gx", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                             [](auto& v) { v[3] = 2.0; });  // row 0 is +e_3 of x_1
      },
      {pp + "row_box_index: row 0 says +e_3 (a box row of x_1[3])"});
  expect_rejected(
      [&](hid_t f) {
        const double dt = 1e20;
        replace_dataset(f, pp + "dt", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, &dt, sizeof dt, "s");
      },
      {pp + "dt: 1e+20 s, expected a prediction step in [0.0001, 10] s"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<double>(f, pp + "B", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                             [](auto& v) { std::fill(v.begin(), v.end(), 0.0); });
      },
      {pp + "B: all zero"});
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<int32_t>(f, "/databases/outer/fallback/max_iterations", H5T_STD_I32LE,
                              H5T_NATIVE_INT32, [](auto& v) { v[0] = 1000000; });
      },
      {"/databases/outer/fallback/max_iterations: 1000000, expected 1..10000"});
  // Every cached M_a negated: still symmetric, no longer positive definite.
  const ControllerTableData& t0 = dbs_[0].tables[0];
  long first = -1;
  for (long e = 0; e < t0.entries() && first < 0; ++e)
    if (t0.active_offsets[static_cast<std::size_t>(e) + 1] >
        t0.active_offsets[static_cast<std::size_t>(e)])
      first = e;
  ASSERT_GE(first, 0);
  expect_rejected(
      [&](hid_t f) {
        edit_dataset<double>(f, "/databases/outer/tables/0/matrices", H5T_IEEE_F64LE,
                             H5T_NATIVE_DOUBLE, [](auto& v) {
                               for (double& x : v) x = -x;
                             });
      },
      {"/databases/outer/tables/0/matrices: entry " + std::to_string(first) +
       " is not positive definite"});
}

// ---- tests: write errors --------------------------------------------------------------------

// A write that fails with EFBIG (a file-size limit; a full disk is the same path) is an error
// naming the file; nothing is left behind, no HDF5 object stays open, and the process exits
// normally afterwards (the library's exit-time cleanup once crashed on a file whose close
// had failed). Run in a child: the limit and the exit belong to it.
TEST(Artifact, WriteErrorIsAnErrorNotACrash) {
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases();
  const std::string path = dir.file("big.h5");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    struct rlimit old {};
    ::getrlimit(RLIMIT_FSIZE, &old);
    struct rlimit lim = old;
    lim.rlim_cur = 1024;
    ::setrlimit(RLIMIT_FSIZE, &lim);
    std::string error;
    int code = 0;
    if (write_artifact(path, dbs, &error))
      code = 10;
    else if (!Contains(error, path) || !Contains(error, "File too large"))
      code = 11;
    else if (dir.entries() != std::vector<std::string>{})
      code = 12;
    else if (H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) != 0)
      code = 13;
    ::setrlimit(RLIMIT_FSIZE, &old);
    // The library is still usable: the same write now succeeds and loads.
    if (code == 0 && !write_artifact(path, dbs, &error)) code = 14;
    if (code == 0 && !read_artifact(path).ok) code = 15;
    if (code == 0 && H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) != 0) code = 16;
    std::exit(code);  // exit, not _exit: libhdf5's atexit cleanup runs
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "the child died of signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0)
      << "10: the write succeeded; 11: the error does not name the file and EFBIG; 12: files "
         "left behind; 13/16: HDF5 objects left open; 14/15: the next write or load failed";
}

// Paths that are not regular files are refused, and stay what they were.
TEST(Artifact, SpecialFilesAreNotReplaced) {
  TempDir dir;
  const std::vector<DatabaseData> dbs = two_databases();
  const std::string fifo = dir.file("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string error;
  EXPECT_FALSE(write_artifact(fifo, dbs, &error));
  EXPECT_TRUE(Contains(error, "fifo: is a FIFO")) << error;
  struct stat st {};
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"fifo"});
}

}  // namespace
}  // namespace epc
