// epc export --cpp: a database as C++ source for the epc runtime on targets without HDF5
// (docs/export.md, "ARM64 companion computers"). Every value is written as a hexadecimal
// floating literal, so the DatabaseData the function returns is bit for bit the artifact's and
// Database::create builds the same database on every target.
#include <cstdio>
#include <sstream>

#include "epc/compiler/export/c_export.hpp"

namespace epc::compiler {
// Named (not unnamed): the compiler library is built in unity batches.
namespace cpp_database_detail {

std::string hex(double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%a", v);
  return buf;
}

std::string quoted(const std::string& s) {
  std::string q = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\%03o",
                    static_cast<unsigned>(static_cast<unsigned char>(c)));
      q += buf;
      continue;
    }
    q += c;
  }
  return q + "\"";
}

class Source {
 public:
  std::ostringstream arrays, body;
  int next = 0;

  // A static array and an expression that copies it into a std::vector<T>.
  template <class T>
  std::string vec(const std::vector<T>& v, const char* type) {
    if (v.empty()) return "{}";
    const std::string name = "a" + std::to_string(next++);
    arrays << "const " << type << " " << name << "[] = {";
    for (std::size_t i = 0; i < v.size(); ++i)
      arrays << (i % 8 == 0 ? "\n    " : " ") << static_cast<long long>(v[i]) << ",";
    arrays << "};\n";
    return std::string("std::vector<") + type + ">(" + name + ", " + name + " + " +
           std::to_string(v.size()) + ")";
  }
  std::string reals(const double* v, std::size_t n) {
    if (n == 0) return "";
    const std::string name = "a" + std::to_string(next++);
    arrays << "const double " << name << "[] = {";
    for (std::size_t i = 0; i < n; ++i) arrays << (i % 4 == 0 ? "\n    " : " ") << hex(v[i]) << ",";
    arrays << "};\n";
    return name;
  }
  std::string dvec(const std::vector<double>& v) {
    if (v.empty()) return "{}";
    const std::string a = reals(v.data(), v.size());
    return "std::vector<double>(" + a + ", " + a + " + " + std::to_string(v.size()) + ")";
  }
  std::string mat(const Mat& m) {
    const std::string a = reals(m.data(), static_cast<std::size_t>(m.size()));
    return "mat(" + std::to_string(m.rows()) + ", " + std::to_string(m.cols()) + ", " +
           (a.empty() ? "nullptr" : a) + ")";
  }
  std::string vec(const Vec& v) {
    const std::string a = reals(v.data(), static_cast<std::size_t>(v.size()));
    return "vec(" + std::to_string(v.size()) + ", " + (a.empty() ? "nullptr" : a) + ")";
  }
};

}  // namespace cpp_database_detail

ExportFile generate_cpp_database(const DatabaseData& d, const std::string& name) {
  using namespace cpp_database_detail;
  Source s;
  std::ostringstream& b = s.body;
  b << "  epc::DatabaseData d;\n"
    << "  d.name = " << quoted(d.name) << ";\n"
    << "  d.model = " << quoted(d.model) << ";\n"
    << "  d.vehicle_name = " << quoted(d.vehicle_name) << ";\n"
    << "  d.vehicle.mass = " << hex(d.vehicle.mass) << ";\n"
    << "  d.vehicle.inertia = " << s.mat(d.vehicle.inertia) << ";\n"
    << "  d.vehicle.gravity = " << hex(d.vehicle.gravity) << ";\n";
  const MpcProblem& p = d.problem;
  b << "  epc::MpcProblem& p = d.problem;\n"
    << "  p.nx = " << p.nx << ";\n  p.nu = " << p.nu << ";\n  p.N = " << p.N << ";\n"
    << "  p.dt = " << hex(p.dt) << ";\n"
    << "  p.A = " << s.mat(p.A) << ";\n  p.B = " << s.mat(p.B) << ";\n";
  auto mats = [&](const char* field, const std::vector<Mat>& v) {
    b << "  p." << field << ".clear();\n";
    for (const Mat& m : v) b << "  p." << field << ".push_back(" << s.mat(m) << ");\n";
  };
  auto vecs = [&](const char* field, const std::vector<Vec>& v) {
    b << "  p." << field << ".clear();\n";
    for (const Vec& x : v) b << "  p." << field << ".push_back(" << s.vec(x) << ");\n";
  };
  auto rows = [&](const char* field, const std::vector<std::vector<ConstraintRow>>& v) {
    b << "  p." << field << ".assign(" << v.size() << ", {});\n";
    for (std::size_t k = 0; k < v.size(); ++k)
      for (const ConstraintRow& r : v[k])
        b << "  p." << field << "[" << k << "].push_back(row(" << static_cast<int>(r.side) << ", "
          << r.step << ", " << r.box_index << ", " << r.box_sign << "));\n";
  };
  mats("Q", p.Q);
  mats("R", p.R);
  mats("Gx", p.Gx);
  mats("Gu", p.Gu);
  vecs("gx", p.gx);
  vecs("gu", p.gu);
  rows("state_rows", p.state_rows);
  rows("input_rows", p.input_rows);
  b << "  d.fallback.horizon = " << d.fallback.horizon << ";\n"
    << "  d.fallback.slack_weight = " << hex(d.fallback.slack_weight) << ";\n"
    << "  d.fallback.max_iterations = " << d.fallback.max_iterations << ";\n"
    << "  d.limits.reference = " << hex(d.limits.reference) << ";\n"
    << "  d.limits.c = " << hex(d.limits.c) << ";\n"
    << "  d.limits.uref = " << hex(d.limits.uref) << ";\n"
    << "  d.limits.gx = " << hex(d.limits.gx) << ";\n"
    << "  d.limits.gu = " << hex(d.limits.gu) << ";\n";
  for (const ControllerTableData& t : d.tables) {
    b << "  {\n    epc::ControllerTableData t;\n"
      << "    t.table_rows = " << t.table_rows << ";\n"
      << "    t.table_vars = " << t.table_vars << ";\n"
      << "    t.mirror = " << s.vec(t.mirror, "int32_t") << ";\n"
      << "    t.active_offsets = " << s.vec(t.active_offsets, "int64_t") << ";\n"
      << "    t.active_rows = " << s.vec(t.active_rows, "int32_t") << ";\n"
      << "    t.matrix_offsets = " << s.vec(t.matrix_offsets, "int64_t") << ";\n"
      << "    t.matrices = " << s.dvec(t.matrices) << ";\n"
      << "    t.witness_theta = " << s.dvec(t.witness_theta) << ";\n"
      << "    t.witness_bounds = " << s.dvec(t.witness_bounds) << ";\n"
      << "    t.witness_block = " << s.vec(t.witness_block, "int32_t") << ";\n"
      << "    t.witness_mirrored = " << s.vec(t.witness_mirrored, "int8_t") << ";\n"
      << "    t.visits = " << s.vec(t.visits, "int64_t") << ";\n"
      << "    t.importance = " << s.dvec(t.importance) << ";\n"
      << "    t.phi_from = " << s.vec(t.phi_from, "int32_t") << ";\n"
      << "    t.phi_to = " << s.vec(t.phi_to, "int32_t") << ";\n"
      << "    t.phi_count = " << s.vec(t.phi_count, "int64_t") << ";\n"
      << "    t.omega_offsets = " << s.vec(t.omega_offsets, "int64_t") << ";\n"
      << "    t.omega = " << s.vec(t.omega, "int32_t") << ";\n"
      << "    t.cold_order = " << s.vec(t.cold_order, "int32_t") << ";\n"
      << "    d.tables.push_back(std::move(t));\n  }\n";
  }
  for (const auto& [key, value] : d.statistics)
    b << "  d.statistics.emplace_back(" << quoted(key) << ", " << hex(value) << ");\n";
  b << "  return d;\n";

  std::ostringstream out;
  out << "// " << name << "_database.cpp -- database '" << d.name << "' (" << d.model
      << ") as C++ source for the epc runtime, generated by epc export --cpp; regenerate it\n"
      << "// rather than edit it. epc::Database::create(" << name
      << "_database_data(), &error) builds the same\n"
      << "// database as loading the artifact (docs/export.md).\n"
      << "#include <cstdint>\n#include <vector>\n\n#include \"epc/db/database_data.hpp\"\n\n"
      << "namespace {\n\n"
      << "epc::Mat mat(int rows, int cols, const double* v) {\n"
      << "  epc::Mat m(rows, cols);\n"
      << "  for (int i = 0; i < rows * cols; ++i) m.data()[i] = v[i];\n"
      << "  return m;\n}\n"
      << "epc::Vec vec(int n, const double* v) {\n"
      << "  epc::Vec x(n);\n  for (int i = 0; i < n; ++i) x[i] = v[i];\n  return x;\n}\n"
      << "epc::ConstraintRow row(int side, int step, int box_index, int box_sign) {\n"
      << "  epc::ConstraintRow r;\n"
      << "  r.side = static_cast<epc::ConstraintSide>(side);\n"
      << "  r.step = step;\n  r.box_index = box_index;\n  r.box_sign = box_sign;\n"
      << "  return r;\n}\n\n"
      << s.arrays.str() << "\n}  // namespace\n\n"
      << "/// The database, bit for bit the artifact's. Allocates.\n"
      << "epc::DatabaseData " << name << "_database_data() {\n"
      << s.body.str() << "}\n";
  return ExportFile{name + "_database.cpp", out.str()};
}

}  // namespace epc::compiler
