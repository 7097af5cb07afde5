// epc export: the generator of NAME.h and NAME_data.c, and the substitution of NAME.c
// (c_query_template.cpp). Everything the C query reads is computed here from the Database's
// own caches (ParametricQp::K, W, Gamma, the tables' M_a), so that a double export evaluates
// the runtime's numbers; the few structures the runtime keeps private (the primal sweep, the
// fallback solver's factor L and L^-1 Gamma') are rebuilt by the runtime's own rules.
#include "epc/compiler/export/c_export.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

#include "epc/io/output_file.hpp"
#include "export/c_templates.hpp"

namespace epc::compiler {
// A named namespace rather than an unnamed one: the compiler library is built in unity batches,
// where the helpers of several files share one translation unit.
namespace c_export_detail {

// ---- text helpers -------------------------------------------------------------------------

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  std::size_t pos = 0;
  while ((pos = s.find(from, pos)) != std::string::npos) {
    s.replace(pos, from.size(), to);
    pos += to.size();
  }
  return s;
}

std::string upper(const std::string& s) {
  std::string u = s;
  for (char& c : u)
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  return u;
}

// A C literal of the export's real type that reads back as exactly the stored value (after
// rounding to float for a float export).
std::string real_literal(double v, bool single) {
  const double r = single ? static_cast<double>(static_cast<float>(v)) : v;
  if (std::isinf(r)) return r > 0 ? "INFINITY" : "-INFINITY";
  char buf[64];
  if (single)
    std::snprintf(buf, sizeof buf, "%.9g", r);
  else
    std::snprintf(buf, sizeof buf, "%.17g", v);
  std::string s = buf;
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  if (single) s += "f";
  return s;
}

// ---- the sweep of ParametricQp::primal_feasible (parametric_qp.cpp, build_lazy_structure) --

struct Sweep {
  std::vector<int> row, mirror, base;
  std::vector<long> ptr{0};
  std::vector<int> col;
  std::vector<double> val;
};

// One entry per representative row (no mirror, or the first of a pair), ascending; an entry
// starts from the earlier entry whose row differs from its own in the fewest columns, all of
// them zero in the earlier row, and adds the differing columns.
Sweep build_sweep(const ParametricQp& qp) {
  const Mat& G = qp.Gamma();
  const Index n = G.cols(), m = G.rows();
  Sweep s;
  for (Index i = 0; i < m; ++i) {
    const int q = qp.mirror_row(static_cast<int>(i));
    if (q >= 0 && q < i) continue;
    int best = -1, best_nnz = 0;
    for (Index j = 0; j < n; ++j) best_nnz += G(i, j) != 0.0 ? 1 : 0;
    for (std::size_t e = 0; e < s.row.size(); ++e) {
      const Index p = s.row[e];
      int nnz = 0;
      bool ok = true;
      for (Index j = 0; j < n && ok; ++j) {
        if (G(i, j) == G(p, j)) continue;
        ok = G(p, j) == 0.0;
        ++nnz;
      }
      if (ok && nnz < best_nnz) {
        best = static_cast<int>(e);
        best_nnz = nnz;
      }
    }
    for (Index j = 0; j < n; ++j) {
      const double base = best >= 0 ? G(s.row[static_cast<std::size_t>(best)], j) : 0.0;
      if (G(i, j) == base) continue;
      s.col.push_back(static_cast<int>(j));
      s.val.push_back(G(i, j));
    }
    s.row.push_back(static_cast<int>(i));
    s.mirror.push_back(q);
    s.base.push_back(best);
    s.ptr.push_back(static_cast<long>(s.col.size()));
  }
  return s;
}

// Gtheta by rows on its non-zeros, indexed into the full theta (ParametricQp::bound_at).
struct BoundTerms {
  std::vector<long> ptr{0};
  std::vector<int> theta;
  std::vector<double> val;
};
BoundTerms bound_terms(const ParametricQp& qp) {
  BoundTerms t;
  const Mat& Gt = qp.Gtheta();
  for (Index i = 0; i < Gt.rows(); ++i) {
    for (Index j = 0; j < Gt.cols(); ++j) {
      const double a = Gt(i, j);
      if (a == 0.0) continue;
      t.theta.push_back(qp.theta_columns()[static_cast<std::size_t>(j)]);
      t.val.push_back(a);
    }
    t.ptr.push_back(static_cast<long>(t.theta.size()));
  }
  return t;
}

// ---- the fallback solver's setup (DualActiveSetQp::setup on the augmented problem) --------

struct FallbackSetup {
  int na = 0;
  Mat L;         // na x na lower Cholesky factor of blkdiag(H, S I)
  Vec inv_diag;  // na
  Mat G;         // na x m, column i = L^-1 Gamma_aug_i'
  Vec row_norm;  // m
  Vec inv_norm;  // m
  bool ok = true;
};

FallbackSetup fallback_setup(const Mat& H, const Mat& Gamma, const std::vector<int>& soft,
                             double S) {
  FallbackSetup f;
  const int n = static_cast<int>(H.rows()), m = static_cast<int>(Gamma.rows());
  const int ns = static_cast<int>(soft.size());
  const int na = n + ns;
  f.na = na;
  Mat Ha = Mat::Zero(na, na), Ga = Mat::Zero(m, na);
  Ha.topLeftCorner(n, n) = H;
  Ga.leftCols(n) = Gamma;
  for (int j = 0; j < ns; ++j) {
    Ha(n + j, n + j) = S;
    Ga(soft[static_cast<std::size_t>(j)], n + j) = -1.0;
  }
  double max_diag = 0.0;
  for (int j = 0; j < na; ++j) max_diag = std::max(max_diag, std::abs(Ha(j, j)));
  const double pivot_floor = 4.0 * na * std::numeric_limits<double>::epsilon() * max_diag;
  f.L = Mat::Zero(na, na);
  f.inv_diag = Vec::Zero(na);
  for (int j = 0; j < na; ++j) {
    const double pivot = Ha(j, j) - f.L.row(j).head(j).squaredNorm();
    if (!(pivot > pivot_floor)) {
      f.ok = false;
      return f;
    }
    const double ljj = std::sqrt(pivot);
    f.L(j, j) = ljj;
    f.inv_diag(j) = 1.0 / ljj;
    for (int i = j + 1; i < na; ++i) {
      const double hij = 0.5 * (Ha(i, j) + Ha(j, i));
      f.L(i, j) = (hij - f.L.row(i).head(j).dot(f.L.row(j).head(j))) / ljj;
    }
  }
  f.G = Mat::Zero(na, m);
  f.row_norm = Vec::Zero(m);
  f.inv_norm = Vec::Ones(m);
  for (int i = 0; i < m; ++i) {
    Vec g = Ga.row(i).transpose();
    for (int j = 0; j < na; ++j) {
      const double xj = g(j) * f.inv_diag(j);
      g(j) = xj;
      for (int k = j + 1; k < na; ++k) g(k) -= xj * f.L(k, j);
    }
    f.G.col(i) = g;
    const double norm = g.norm();
    f.row_norm(i) = norm;
    f.inv_norm(i) = norm > 0.0 ? 1.0 / norm : 1.0;
  }
  return f;
}

// ---- the data file: named static const arrays, identical ones merged -----------------------

enum class Part { kTables, kMarkov, kBlocks, kFallback, kGlobal, kGuard };

class DataWriter {
 public:
  DataWriter(std::string prefix, bool single) : prefix_(std::move(prefix)), single_(single) {}

  /// Type names of the three integer kinds, chosen by the caller.
  std::string idx_type, off_type, ctrl_type;
  std::size_t idx_size = 1, off_size = 2, ctrl_size = 1;

  std::string reals(const std::string& name, const std::vector<double>& v, Part part) {
    if (v.empty()) return "0";
    std::ostringstream os;
    for (std::size_t i = 0; i < v.size(); ++i) {
      os << (i % 6 == 0 ? "\n  " : " ") << real_literal(v[i], single_);
      if (i + 1 < v.size()) os << ",";
    }
    return emit(prefix_ + "_real", name, os.str(), v.size(), single_ ? 4 : 8, part);
  }
  std::string reals(const std::string& name, const Mat& m, Part part) {
    return reals(name, std::vector<double>(m.data(), m.data() + m.size()), part);
  }
  /// A guarded float export's residuals: lo_i = float(v_i - double(float(v_i))), so that
  /// double(hi_i) + double(lo_i) is v_i to about 2^-48 relative. "0" when there is no guard.
  std::string residuals(const std::string& name, const std::vector<double>& v) {
    if (!guard || v.empty()) return "0";
    std::vector<double> lo(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) {
      const double hi = static_cast<double>(static_cast<float>(v[i]));
      lo[i] = std::isfinite(hi) ? v[i] - hi : 0.0;
    }
    return reals(name, lo, Part::kGuard);
  }
  std::string residuals(const std::string& name, const Mat& m) {
    return residuals(name, std::vector<double>(m.data(), m.data() + m.size()));
  }
  bool guard = false;
  std::string reals(const std::string& name, const Vec& v, Part part) {
    return reals(name, std::vector<double>(v.data(), v.data() + v.size()), part);
  }
  template <class T>
  std::string ints(const std::string& name, const std::vector<T>& v, const std::string& type,
                   std::size_t size, Part part) {
    if (v.empty()) return "0";
    std::ostringstream os;
    for (std::size_t i = 0; i < v.size(); ++i) {
      os << (i % 16 == 0 ? "\n  " : " ") << static_cast<long long>(v[i]);
      if (i + 1 < v.size()) os << ",";
    }
    return emit(type, name, os.str(), v.size(), size, part);
  }
  template <class T>
  std::string idx(const std::string& name, const std::vector<T>& v, Part part) {
    return ints(name, v, idx_type, idx_size, part);
  }
  template <class T>
  std::string off(const std::string& name, const std::vector<T>& v, Part part) {
    return ints(name, v, off_type, off_size, part);
  }
  template <class T>
  std::string ctrl(const std::string& name, const std::vector<T>& v, Part part) {
    return ints(name, v, ctrl_type, ctrl_size, part);
  }
  /// A struct or other text that counts `bytes` towards `part`.
  void raw(const std::string& text, std::uint64_t bytes, Part part) {
    body_ << text;
    count(part, bytes);
  }

  std::string body() const { return body_.str(); }
  std::uint64_t bytes(Part p) const { return bytes_.count(p) ? bytes_.at(p) : 0; }
  std::uint64_t total() const {
    std::uint64_t t = 0;
    for (const auto& [p, b] : bytes_) t += b;
    return t;
  }

 private:
  std::string emit(const std::string& type, const std::string& name, const std::string& values,
                   std::size_t count_, std::size_t size, Part part) {
    const std::string key = type + "|" + values;
    auto it = pool_.find(key);
    if (it != pool_.end()) return it->second;
    body_ << "static const " << type << " " << name << "[" << count_ << "] = {" << values << "};\n";
    pool_.emplace(key, name);
    count(part, static_cast<std::uint64_t>(count_ * size));
    return name;
  }
  void count(Part p, std::uint64_t b) { bytes_[p] += b; }

  std::string prefix_;
  bool single_;
  std::ostringstream body_;
  std::map<std::string, std::string> pool_;
  std::map<Part, std::uint64_t> bytes_;
};

template <class T>
std::vector<long> to_long(const std::vector<T>& v) {
  return std::vector<long>(v.begin(), v.end());
}

// The narrowest signed type holding [lo, hi], and its size.
std::pair<std::string, std::size_t> signed_type(long lo, long hi) {
  if (lo >= -128 && hi <= 127) return {"int8_t", 1};
  if (lo >= -32768 && hi <= 32767) return {"int16_t", 2};
  return {"int32_t", 4};
}
std::pair<std::string, std::size_t> unsigned_type(long hi) {
  if (hi <= 255) return {"uint8_t", 1};
  if (hi <= 65535) return {"uint16_t", 2};
  return {"uint32_t", 4};
}

std::string define(const std::string& U, const std::string& name, long value) {
  return "#define " + U + "_" + name + " " + std::to_string(value) + "\n";
}

}  // namespace c_export_detail

ExportTolerances export_tolerances(ExportPrecision precision, bool guard) {
  ExportTolerances t;
  if (precision == ExportPrecision::kFloat) {
    // Guarded: the checks decide at the runtime's tolerances (their rounding is bounded and a
    // decision inside the bound is taken in double); otherwise scaled to float rounding.
    t.primal = guard ? 1e-9 : 1e-5;
    t.dual = guard ? 1e-9 : 1e-5;
    t.rounding_tol = 1e-5;
    t.qp_feasibility = 1e-5;
    t.qp_dependency = 1e-4;
    t.qp_stationarity = 1e-3;
    t.eps = static_cast<double>(std::numeric_limits<float>::epsilon());
  }
  return t;
}

std::string check_export_name(const std::string& name) {
  if (name.empty() || name.size() > 32) return "expected 1..32 characters";
  if (!(name[0] >= 'a' && name[0] <= 'z')) return "expected a lower-case letter first";
  for (char c : name)
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_'))
      return "expected only a-z, 0-9 and _";
  static const char* const keywords[] = {
      "auto",    "break",  "case",     "char",   "const",    "continue", "default",
      "do",      "double", "else",     "enum",   "extern",   "float",    "for",
      "goto",    "if",     "inline",   "int",    "long",     "register", "restrict",
      "return",  "short",  "signed",   "sizeof", "static",   "struct",   "switch",
      "typedef", "union",  "unsigned", "void",   "volatile", "while"};
  for (const char* k : keywords)
    if (name == k) return "is a C keyword";
  return {};
}

bool generate_c_export(const Database& db, const ExportOptions& options, CExport* out,
                       std::string* error) {
  using namespace c_export_detail;
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  const std::string why = check_export_name(options.name);
  if (!why.empty()) return fail("export name '" + options.name + "': " + why);
  const std::string P = options.name, U = upper(options.name);
  const bool single = options.precision == ExportPrecision::kFloat;
  if (options.guard && !single) return fail("guarded checks are for a float export");
  const bool guard = options.guard;
  const ExportTolerances tol = export_tolerances(options.precision, guard);
  const ParameterLayout& L = db.layout();
  const BlockStructure& bs = db.blocks();
  const FallbackProblem& fp = db.fallback();
  const DatabaseData& data = db.data();
  const int nblocks = static_cast<int>(bs.blocks.size());
  const int ntables = static_cast<int>(data.tables.size());
  const int nfb = static_cast<int>(fp.block_qps.size());
  const int theta_size = L.theta_size(), bound_size = L.bound_size();
  const int fb_theta = static_cast<int>(fp.theta_index.size());
  const int fb_bound = static_cast<int>(fp.bound_index.size());

  // Dimensions and the ranges the integer types must hold.
  int max_n = 1, max_m = 1, max_sweep = 1, fb_max_n = 1, fb_max_na = 1, fb_max_m = 1, fb_max_nc = 1,
      max_active = 0;
  long max_oriented = 1, max_index = std::max({theta_size, bound_size, fb_theta, fb_bound, L.nu}),
       max_offset = 0;
  std::vector<Sweep> sweeps;
  std::vector<BoundTerms> terms;
  for (int b = 0; b < nblocks; ++b) {
    const ParametricQp& qp = db.block_qp(b);
    max_n = std::max(max_n, qp.n());
    max_m = std::max(max_m, qp.m());
    sweeps.push_back(build_sweep(qp));
    terms.push_back(bound_terms(qp));
    max_sweep = std::max(max_sweep, static_cast<int>(sweeps.back().row.size()));
    max_offset = std::max({max_offset, sweeps.back().ptr.back(), terms.back().ptr.back(),
                           static_cast<long>(qp.Gamma().size())});
  }
  for (const ControllerTableData& tb : data.tables) {
    max_oriented = std::max(max_oriented, static_cast<long>(tb.oriented()));
    max_offset =
        std::max({max_offset, static_cast<long>(tb.active_rows.size()),
                  static_cast<long>(tb.matrices.size()), static_cast<long>(tb.omega.size())});
    for (std::size_t e = 0; e + 1 < tb.active_offsets.size(); ++e)
      max_active =
          std::max(max_active, static_cast<int>(tb.active_offsets[e + 1] - tb.active_offsets[e]));
  }
  std::vector<FallbackSetup> setups;
  std::vector<BoundTerms> fb_terms;
  for (int k = 0; k < nfb; ++k) {
    const ParametricQp& q = fp.block_qps[static_cast<std::size_t>(k)];
    setups.push_back(fallback_setup(q.H(), q.Gamma(), fp.soft_rows[static_cast<std::size_t>(k)],
                                    data.fallback.slack_weight));
    if (!setups.back().ok)
      return fail("fallback block " + std::to_string(k) +
                  ": the soft QP's Hessian is not numerically positive definite");
    fb_terms.push_back(bound_terms(q));
    fb_max_n = std::max(fb_max_n, q.n());
    fb_max_na = std::max(fb_max_na, setups.back().na);
    fb_max_m = std::max(fb_max_m, q.m());
    fb_max_nc = std::max(fb_max_nc, static_cast<int>(q.theta_columns().size()));
    max_offset = std::max(max_offset, fb_terms.back().ptr.back());
  }
  // The exact QP of every block (a miss under MissPolicy::kSolve): the fallback's solver on the
  // block's own problem without soft rows; its state has the fallback's layout, so the state's
  // sizes cover both.
  std::vector<FallbackSetup> exact_setups;
  for (int b = 0; b < nblocks; ++b) {
    const ParametricQp& qp = db.block_qp(b);
    exact_setups.push_back(fallback_setup(qp.H(), qp.Gamma(), {}, 0.0));
    if (!exact_setups.back().ok)
      return fail("block " + std::to_string(b) +
                  ": the QP's Hessian is not numerically positive definite");
  }
  fb_max_n = std::max(fb_max_n, max_n);
  fb_max_na = std::max(fb_max_na, max_n);
  fb_max_m = std::max(fb_max_m, max_m);
  // The distinct active sets of every table, sorted by size and rows, for the solve's lookup.
  struct SetIndex {
    std::vector<long> ids, offsets{0}, rows;
  };
  std::vector<SetIndex> set_index;
  for (const ControllerTableData& tb : data.tables) {
    std::map<std::vector<long>, long> first;
    const long O = static_cast<long>(tb.oriented());
    for (long o = 0; o < O; ++o) {
      const bool sym = tb.symmetric();
      const auto e = static_cast<std::size_t>(sym ? o / 2 : o);
      const bool mirrored = sym && (o % 2) == 1;
      std::vector<long> rows;
      for (int64_t i = tb.active_offsets[e]; i < tb.active_offsets[e + 1]; ++i) {
        const int r = tb.active_rows[static_cast<std::size_t>(i)];
        rows.push_back(mirrored ? tb.mirror[static_cast<std::size_t>(r)] : r);
      }
      std::sort(rows.begin(), rows.end());
      rows.insert(rows.begin(), static_cast<long>(rows.size()));  // order by size first
      first.emplace(std::move(rows), o);
    }
    SetIndex ix;
    for (const auto& [key, o] : first) {
      ix.ids.push_back(o);
      ix.rows.insert(ix.rows.end(), key.begin() + 1, key.end());
      ix.offsets.push_back(static_cast<long>(ix.rows.size()));
    }
    max_offset = std::max(max_offset, static_cast<long>(ix.rows.size()));
    set_index.push_back(std::move(ix));
  }
  max_index = std::max({max_index, static_cast<long>(max_m), static_cast<long>(fb_max_m),
                        static_cast<long>(max_n), static_cast<long>(fb_max_na)});
  if (max_m > 32767 || fb_max_m > 32767) return fail("a block has more than 32767 constraint rows");

  DataWriter w(P, single);
  w.guard = guard;
  const auto [idx_t, idx_s] = signed_type(-1, max_index);
  const auto [off_t, off_s] = unsigned_type(max_offset);
  const auto [ctrl_t, ctrl_s] = unsigned_type(max_oriented - 1);
  w.idx_type = P + "_idx";
  w.idx_size = idx_s;
  w.off_type = P + "_off";
  w.off_size = off_s;
  w.ctrl_type = P + "_ctrl";
  w.ctrl_size = ctrl_s;
  const std::size_t rs = single ? 4 : 8, ps = sizeof(void*) >= 8 ? 8 : 4;

  // ---- tables ----
  std::ostringstream tables;
  tables << "static const " << P << "_table tables_[" << ntables << "] = {\n";
  for (int t = 0; t < ntables; ++t) {
    const ControllerTableData& tb = data.tables[static_cast<std::size_t>(t)];
    const std::string s = "t" + std::to_string(t) + "_";
    const std::string mirror = w.idx(s + "mirror", tb.mirror, Part::kTables);
    const std::string ao = w.off(s + "active_offsets", tb.active_offsets, Part::kTables);
    const std::string ar = w.idx(s + "active_rows", tb.active_rows, Part::kTables);
    const std::string mo = w.off(s + "matrix_offsets", tb.matrix_offsets, Part::kTables);
    const std::string mm = w.reals(s + "matrices", tb.matrices, Part::kTables);
    const std::string ml = w.residuals(s + "matrices_lo", tb.matrices);
    const std::string oo = w.off(s + "omega_offsets", tb.omega_offsets, Part::kMarkov);
    const std::string om = w.ctrl(s + "omega", tb.omega, Part::kMarkov);
    const std::string co = w.ctrl(s + "cold_order", tb.cold_order, Part::kMarkov);
    const SetIndex& ix = set_index[static_cast<std::size_t>(t)];
    const std::string si = w.ctrl(s + "set_ids", ix.ids, Part::kTables);
    const std::string so = w.off(s + "set_offsets", ix.offsets, Part::kTables);
    const std::string sr = w.idx(s + "set_rows", ix.rows, Part::kTables);
    tables << "  {" << tb.entries() << ", " << tb.oriented() << ", " << (tb.symmetric() ? 1 : 0)
           << ", " << db.candidate_budget(t) << ", " << db.cold_budget(t) << ", " << mirror << ", "
           << ao << ", " << ar << ", " << mo << ", " << mm << ", " << ml << ", " << oo << ", " << om
           << ", " << co << ", " << ix.ids.size() << ", " << si << ", " << so << ", " << sr
           << "},\n";
  }
  tables << "};\n";

  // ---- blocks ----
  std::ostringstream blocks;
  blocks << "static const " << P << "_block blocks_[" << nblocks << "] = {\n";
  for (int b = 0; b < nblocks; ++b) {
    const ParametricQp& qp = db.block_qp(b);
    const Sweep& sw = sweeps[static_cast<std::size_t>(b)];
    const BoundTerms& bt = terms[static_cast<std::size_t>(b)];
    const std::string s = "b" + std::to_string(b) + "_";
    std::vector<long> gam_ptr{0}, gam_col;
    std::vector<double> gam_val;
    for (Index i = 0; i < qp.Gamma().rows(); ++i) {
      for (Index j = 0; j < qp.Gamma().cols(); ++j)
        if (qp.Gamma()(i, j) != 0.0) {
          gam_col.push_back(static_cast<long>(j));
          gam_val.push_back(qp.Gamma()(i, j));
        }
      gam_ptr.push_back(static_cast<long>(gam_col.size()));
    }
    // The guard's band (docs/export.md, "Guarded checks"): every quantity v of a check is a
    // sum of products with stored data, and its float value is within k_v u m_v of the exact
    // value on the rounded parameters, m_v its evaluation with absolute values and k_v the
    // roundings along its longest path (one per term and one per stored factor, plus the
    // k of its inputs).
    const int table = bs.blocks[static_cast<std::size_t>(b)].table;
    int max_na = 0, max_gt = 0, max_gam = 0;
    {
      const ControllerTableData& tb = data.tables[static_cast<std::size_t>(table)];
      for (std::size_t e = 0; e + 1 < tb.active_offsets.size(); ++e)
        max_na =
            std::max(max_na, static_cast<int>(tb.active_offsets[e + 1] - tb.active_offsets[e]));
      for (std::size_t i = 0; i + 1 < bt.ptr.size(); ++i)
        max_gt = std::max(max_gt, static_cast<int>(bt.ptr[i + 1] - bt.ptr[i]));
      for (std::size_t i = 0; i + 1 < gam_ptr.size(); ++i)
        max_gam = std::max(max_gam, static_cast<int>(gam_ptr[i + 1] - gam_ptr[i]));
    }
    const int nc = static_cast<int>(qp.theta_columns().size());
    const int k_unc = nc + 1, k_gam = max_gt + 2;
    const int k_s = std::max(k_unc, k_gam) + max_gam + 2;
    const int k_lambda = k_s + max_na + 1;
    const int k_plan = k_lambda + max_na + 2;
    const int k_sweep = k_plan + qp.n() + 1;
    const int k_check = std::max(k_lambda + 1, std::max(k_sweep, k_gam) + 2);
    // 1.25: the second-order terms (k u < 1e-3 here) and the float rounding of m itself.
    const double band = guard ? 1.25 * k_check * std::ldexp(1.0, -24) : 0.0;
    blocks << "  {" << qp.n() << ", " << qp.m() << ", " << nc << ", " << qp.nu_first() << ", "
           << table << ", " << static_cast<int>(sw.row.size()) << ", " << real_literal(band, single)
           << ",\n   " << w.idx(s + "vars", qp.vars(), Part::kBlocks) << ", "
           << w.idx(s + "theta_cols", qp.theta_columns(), Part::kBlocks) << ", "
           << w.reals(s + "K", qp.K(), Part::kBlocks) << ",\n   "
           << w.idx(s + "g_index", qp.rows(), Part::kBlocks) << ", "
           << w.off(s + "gt_ptr", bt.ptr, Part::kBlocks) << ", "
           << w.idx(s + "gt_theta", bt.theta, Part::kBlocks) << ", "
           << w.reals(s + "gt_val", bt.val, Part::kBlocks) << ",\n   "
           << w.off(s + "gam_ptr", gam_ptr, Part::kBlocks) << ", "
           << w.idx(s + "gam_col", gam_col, Part::kBlocks) << ", "
           << w.reals(s + "gam_val", gam_val, Part::kBlocks) << ", "
           << w.reals(s + "W", qp.W(), Part::kBlocks) << ",\n   "
           << w.idx(s + "sw_row", sw.row, Part::kBlocks) << ", "
           << w.idx(s + "sw_mirror", sw.mirror, Part::kBlocks) << ", "
           << w.idx(s + "sw_base", sw.base, Part::kBlocks) << ", "
           << w.off(s + "sw_ptr", sw.ptr, Part::kBlocks) << ", "
           << w.idx(s + "sw_col", sw.col, Part::kBlocks) << ", "
           << w.reals(s + "sw_val", sw.val, Part::kBlocks) << ",\n   "
           << w.residuals(s + "K_lo", qp.K()) << ", " << w.residuals(s + "gt_val_lo", bt.val)
           << ", " << w.residuals(s + "gam_val_lo", gam_val) << ", "
           << w.residuals(s + "W_lo", qp.W()) << ", " << w.residuals(s + "sw_val_lo", sw.val)
           << "},\n";
  }
  blocks << "};\n";

  // ---- fallback blocks, and the exact QP of every block ----
  std::ostringstream fallbacks;
  auto qp_struct = [&](const std::string& s, const ParametricQp& q, const FallbackSetup& su,
                       const BoundTerms& bt, const std::vector<int>& soft, double slack_weight) {
    std::vector<long> soft_col(static_cast<std::size_t>(q.m()), -1);
    for (std::size_t j = 0; j < soft.size(); ++j)
      soft_col[static_cast<std::size_t>(soft[j])] = static_cast<long>(j);
    fallbacks << "  {" << q.n() << ", " << q.m() << ", " << static_cast<int>(soft.size()) << ", "
              << su.na << ", " << static_cast<int>(q.theta_columns().size()) << ", " << q.nu_first()
              << ", " << real_literal(slack_weight, single) << ",\n   "
              << w.idx(s + "vars", q.vars(), Part::kFallback) << ", "
              << w.idx(s + "theta_cols", q.theta_columns(), Part::kFallback) << ", "
              << w.reals(s + "Htheta", q.Htheta(), Part::kFallback) << ",\n   "
              << w.idx(s + "g_index", q.rows(), Part::kFallback) << ", "
              << w.off(s + "gt_ptr", bt.ptr, Part::kFallback) << ", "
              << w.idx(s + "gt_theta", bt.theta, Part::kFallback) << ", "
              << w.reals(s + "gt_val", bt.val, Part::kFallback) << ",\n   "
              << w.idx(s + "soft_rows", soft, Part::kFallback) << ", "
              << w.idx(s + "soft_col", soft_col, Part::kFallback) << ", "
              << w.reals(s + "H", q.H(), Part::kFallback) << ", "
              << w.reals(s + "Gamma", q.Gamma(), Part::kFallback) << ",\n   "
              << w.reals(s + "L", su.L, Part::kFallback) << ", "
              << w.reals(s + "L_inv_diag", su.inv_diag, Part::kFallback) << ", "
              << w.reals(s + "G", su.G, Part::kFallback) << ", "
              << w.reals(s + "row_norm", su.row_norm, Part::kFallback) << ", "
              << w.reals(s + "inv_row_norm", su.inv_norm, Part::kFallback) << "},\n";
  };
  if (nfb > 0) fallbacks << "static const " << P << "_fallback fallback_[" << nfb << "] = {\n";
  for (int k = 0; k < nfb; ++k)
    qp_struct("f" + std::to_string(k) + "_", fp.block_qps[static_cast<std::size_t>(k)],
              setups[static_cast<std::size_t>(k)], fb_terms[static_cast<std::size_t>(k)],
              fp.soft_rows[static_cast<std::size_t>(k)], data.fallback.slack_weight);
  if (nfb > 0) fallbacks << "};\n";
  fallbacks << "static const " << P << "_fallback exact_[" << nblocks << "] = {\n";
  for (int b = 0; b < nblocks; ++b)
    qp_struct("x" + std::to_string(b) + "_", db.block_qp(b),
              exact_setups[static_cast<std::size_t>(b)], terms[static_cast<std::size_t>(b)], {},
              0.0);
  fallbacks << "};\n";

  // ---- global arrays ----
  std::vector<long> const_g;
  std::vector<double> const_c;
  for (int r : bs.constant_rows) {
    const_g.push_back(r);
    for (Index j = 0; j < L.nx; ++j) const_c.push_back(db.mpc().gamma_c()(r, j));
  }
  const Vec gu_nominal = MpcParameters::nominal(data.problem).gu;
  const ParameterLimits& lim = data.limits;
  const std::vector<double> limits = {lim.reference, lim.c, lim.uref, lim.gx, lim.gu};
  const std::string g_theta = w.idx("theta_index", fp.theta_index, Part::kGlobal);
  const std::string g_bound = w.idx("bound_index", fp.bound_index, Part::kGlobal);
  const std::string g_bofi = w.idx("block_of_first_input", fp.block_of_first_input, Part::kGlobal);
  const std::string g_cg = w.idx("constant_row_g", const_g, Part::kGlobal);
  const std::string g_cc = w.reals("constant_row_c", const_c, Part::kGlobal);
  const std::string g_lo = w.reals("input_lower", db.input_lower(), Part::kGlobal);
  const std::string g_hi = w.reals("input_upper", db.input_upper(), Part::kGlobal);
  const std::string g_safe = w.reals("safe_input", db.safe_input(), Part::kGlobal);
  const std::string g_gu = w.reals("gu_nominal", gu_nominal, Part::kGlobal);
  const std::string g_lim = w.reals("limits", limits, Part::kGlobal);
  // The state-dependent terms of theta (NAME_state_terms): the model's A and the state rows'
  // coefficients on the state they bound, stacked like gx.
  const MpcProblem& prob = data.problem;
  Mat state_rows = Mat::Zero(L.mx, L.nx);
  {
    Index o = 0;
    for (int k = 0; k < prob.N; ++k) {
      const Mat& Gk = prob.Gx[static_cast<std::size_t>(k)];
      state_rows.middleRows(o, Gk.rows()) = Gk;
      o += Gk.rows();
    }
  }
  const std::string g_A = w.reals("model_A", prob.A, Part::kGlobal);
  const std::string g_sx = w.reals("state_row_x", state_rows, Part::kGlobal);
  const std::string g_gx = w.reals("gx_nominal", prob.stacked_gx(), Part::kGlobal);
  w.raw(tables.str(), static_cast<std::uint64_t>(ntables) * (6 * 4 + 12 * ps), Part::kTables);
  w.raw(blocks.str(), static_cast<std::uint64_t>(nblocks) * (6 * 4 + rs + 20 * ps), Part::kBlocks);
  w.raw(fallbacks.str(), static_cast<std::uint64_t>(nfb + nblocks) * (6 * 4 + rs + 14 * ps),
        Part::kFallback);
  std::ostringstream dbs;
  dbs << "const " << P << "_database " << P << "_db = {blocks_, tables_, "
      << (nfb > 0 ? "fallback_" : "0") << ", " << g_theta << ", " << g_bound << ", " << g_bofi
      << ", " << g_cg << ", " << g_cc << ", " << g_lo << ", " << g_hi << ", " << g_safe << ", "
      << g_gu << ", " << g_lim << ", " << g_A << ", " << g_sx << ", " << g_gx << ", exact_};\n";
  w.raw(dbs.str(), 17 * ps, Part::kGlobal);

  // ---- the header ----
  auto at_least_1 = [](long v) { return std::max(1L, v); };
  std::ostringstream h;
  const std::string real = single ? "float" : "double";
  h << "/* " << P << ".h -- a controller database exported by epc export for the C99 query in " << P
    << ".c.\n *\n";
  if (!options.provenance.empty()) h << " * Source: " << options.provenance << "\n";
  h << " * Model " << data.model << ", vehicle " << data.vehicle_name << ", database '" << data.name
    << "'; " << real << " precision.\n"
    << " * " << nblocks << " blocks, " << ntables << " tables, ";
  long oriented = 0, entries = 0;
  for (const ControllerTableData& tb : data.tables) {
    oriented += static_cast<long>(tb.oriented());
    entries += static_cast<long>(tb.entries());
  }
  h << entries << " stored controllers (" << oriented << " oriented), " << nfb
    << " fallback blocks.\n"
    << " * Generated; regenerate it rather than edit it. Usage and semantics: docs/export.md.\n"
    << " */\n"
    << "#ifndef " << U << "_H\n#define " << U << "_H\n\n#include <stdint.h>\n\n"
    << "#ifdef __cplusplus\nextern \"C\" {\n#endif\n\n"
    << "typedef " << real << " " << P << "_real;\n"
    << "typedef " << idx_t << " " << P << "_idx;   /* rows, variables, parameter indices */\n"
    << "typedef " << off_t << " " << P << "_off;   /* offsets into the flat tables */\n"
    << "typedef " << ctrl_t << " " << P << "_ctrl; /* oriented controller ids */\n\n"
    << "/* Dimensions of the MPC problem (report eq. 2.25-2.30) and of the tables. */\n"
    << define(U, "NX", L.nx) << define(U, "NU", L.nu) << define(U, "N", L.N) << "#define " << U
    << "_DT " << real_literal(data.problem.dt, false) << " /* prediction step [s] */\n"
    << define(U, "MX", L.mx) << define(U, "MU", L.mu) << define(U, "THETA_SIZE", theta_size)
    << define(U, "BOUND_SIZE", bound_size) << define(U, "NBLOCKS", nblocks)
    << define(U, "NTABLES", ntables) << define(U, "NFALLBACK", nfb)
    << define(U, "NCONSTANT_ROWS", static_cast<long>(bs.constant_rows.size()))
    << define(U, "MAX_N", max_n) << define(U, "MAX_M", max_m) << define(U, "MAX_SWEEP", max_sweep)
    << define(U, "MAX_ORIENTED", max_oriented) << define(U, "CHECKED_BYTES", (max_oriented + 7) / 8)
    << define(U, "FB_HORIZON", data.fallback.horizon) << define(U, "FB_THETA_SIZE", fb_theta)
    << define(U, "FB_BOUND_SIZE", fb_bound) << define(U, "FB_MAX_N", fb_max_n)
    << define(U, "FB_MAX_NA", fb_max_na) << define(U, "FB_MAX_M", fb_max_m)
    << define(U, "FB_MAX_NC", fb_max_nc)
    << "/* Bound on the fallback QP's add/drop steps per fallback block and tick. */\n"
    << define(U, "FB_MAX_ITERATIONS", data.fallback.max_iterations) << "\n"
    << "/* Tolerances (docs/export.md, \"Precision\"). */\n";
  auto tol_define = [&](const char* name, double v) {
    h << "#define " << U << "_" << name << " ((" << P << "_real)" << real_literal(v, single)
      << ")\n";
  };
  tol_define("PRIMAL_TOL", tol.primal);
  tol_define("DUAL_TOL", tol.dual);
  tol_define("QP_FEASIBILITY_TOL", tol.qp_feasibility);
  tol_define("QP_DEPENDENCY_TOL", tol.qp_dependency);
  tol_define("QP_STATIONARITY_TOL", tol.qp_stationarity);
  tol_define("EPS", tol.eps);
  tol_define("ROUNDING_TOL", tol.rounding_tol);
  h << "/* 1: guarded checks (float evaluation, a double check within the rounding band). */\n"
    << define(U, "GUARD", guard ? 1 : 0);
  h << "/* What a block does when no candidate within its budget applies (the runtime's\n"
    << " * MissPolicy): its exact QP, answered from the stored controller of the optimal active "
       "set\n"
    << " * where there is one (the default); or the soft-constrained fallback QP only. */\n"
    << "#define " << U << "_MISS_SOLVE 0\n#define " << U << "_MISS_SOFT_FALLBACK 1\n";
  h << "\n/* How a tick was answered (the runtime's QueryStatus). */\n"
    << "#define " << U << "_STATUS_DATABASE 0    /* every block: a stored controller, the exact "
    << "MPC command */\n"
    << "#define " << U << "_STATUS_FALLBACK 1    /* a block was answered by a solve (the exact "
    << "QP's optimum, or the soft fallback) */\n"
    << "#define " << U << "_STATUS_LAST_RESORT 2 /* clipped unconstrained law, or an answer "
    << "clipped into the box */\n"
    << "#define " << U << "_STATUS_REJECTED_INPUT 3 /* bad parameters: the previous command */\n"
    << "/* The parameter field a rejected tick was refused for. */\n"
    << "#define " << U << "_FIELD_NONE (-1)\n#define " << U << "_FIELD_REFERENCE 0\n#define " << U
    << "_FIELD_C 1\n#define " << U << "_FIELD_UREF 2\n#define " << U << "_FIELD_GX 3\n#define " << U
    << "_FIELD_GU 4\n\n";
  h << "/* The run-time parameters theta of one tick (the runtime's MpcParameters), in deviation\n"
    << " * coordinates about the current state: r = references x_1..x_N (N nx), c = the affine\n"
    << " * term c~ (nx), uref = u_0..u_{N-1} (N nu), gx / gu = stacked state / input bounds. */\n"
    << "typedef struct {\n"
    << "  " << P << "_real r[" << at_least_1(L.N * L.nx) << "];\n"
    << "  " << P << "_real c[" << at_least_1(L.nx) << "];\n"
    << "  " << P << "_real uref[" << at_least_1(L.N * L.nu) << "];\n"
    << "  " << P << "_real gx[" << at_least_1(L.mx) << "];\n"
    << "  " << P << "_real gu[" << at_least_1(L.mu) << "];\n"
    << "} " << P << "_params;\n\n"
    << "typedef struct {\n"
    << "  int32_t max_candidates; /* checks per tick over all blocks; 0 = no cap */\n"
    << "  /* Checks per block and tick after a database answer of the block, and after a reset:\n"
    << "   * k > 0, 0 = no budget, -1 = the table's Markov-derived budget (" << P << "_table). */\n"
    << "  int32_t candidate_budget;\n  int32_t cold_budget;\n"
    << "  " << P << "_real primal_tol;\n  " << P << "_real dual_tol;\n"
    << "  int32_t miss; /* " << U << "_MISS_* */\n"
    << "} " << P << "_options;\n\n"
    << "typedef struct {\n"
    << "  int32_t status;              /* " << U << "_STATUS_* */\n"
    << "  int32_t candidates_checked;  /* over all blocks */\n"
    << "  int32_t blocks_hit;          /* blocks answered by a stored controller */\n"
    << "  int32_t blocks;\n"
    << "  int32_t fallback_iterations; /* add/drop steps of the fallback QPs */\n"
    << "  int32_t clamped_bounds;      /* gu entries looser than nominal, replaced by it */\n"
    << "  int32_t rejected_field;      /* " << U << "_FIELD_* */\n"
    << "  int32_t rechecks;            /* guarded checks decided in double (" << U << "_GUARD) */\n"
    << "  int32_t blocks_found_by_solve; /* of blocks_hit: found by the exact solve */\n"
    << "  int32_t blocks_solved;       /* answered by the exact QP's optimum (no stored set) */\n"
    << "  int32_t blocks_soft;         /* answered by the soft fallback or its last resort */\n"
    << "  int32_t solves, solve_iterations; /* exact solves run, their add/drop steps */\n"
    << "} " << P << "_result;\n\n";
  // Workspace.
  const long NA = fb_max_na, FM = fb_max_m;
  h << "/* The fallback QP's state of one fallback block: its factorization is kept from tick to\n"
    << " * tick (a warm start from the previous active set reuses it). */\n"
    << "typedef struct {\n"
    << "  " << P << "_real q[" << NA * NA << "], r[" << NA * NA << "];\n"
    << "  " << P << "_real r_inv_diag[" << NA << "], lambda_active[" << NA << "], c[" << NA
    << "], y[" << NA << "];\n"
    << "  " << P << "_real d[" << NA << "], e[" << NA << "], z[" << NA << "], r_step[" << NA
    << "], u[" << NA << "];\n"
    << "  " << P << "_real slack[" << FM << "], lambda[" << FM << "];\n"
    << "  " << P << "_real partial_multiplier;\n"
    << "  int16_t active[" << NA << "], warm[" << NA + 1 << "], warm_rows[" << FM << "];\n"
    << "  uint8_t in_active[" << FM << "], in_warm[" << FM << "];\n"
    << "  int32_t q_count, updates_since_fresh, iterations, partial_row, warm_n;\n"
    << "} " << P << "_fallback_state;\n\n"
    << "/* Everything a tick reads and writes besides the static tables: one per control thread,\n"
    << " * initialized once with " << P << "_workspace_init. Its size is sizeof(" << P
    << "_workspace). */\n"
    << "typedef struct {\n"
    << "  " << P << "_real theta[" << at_least_1(theta_size) << "], g[" << at_least_1(bound_size)
    << "];\n"
    << "  " << P << "_real theta_f[" << at_least_1(fb_theta) << "], g_f[" << at_least_1(fb_bound)
    << "];\n"
    << "  " << P << "_real u_unc[" << max_n << "], u[" << max_n << "], gam[" << max_m
    << "], lambda[" << max_n << "], s_a[" << max_n << "];\n"
    << "  " << P << "_real y[" << max_sweep + 1 << "];\n"
    << "  " << P << "_real fb_theta_b[" << fb_max_nc << "], fb_gamma[" << fb_max_m << "], fb_h["
    << fb_max_n << "];\n"
    << "  " << P << "_real last_u0[" << at_least_1(L.nu) << "];\n"
    << "  " << P << "_fallback_state fb[" << at_least_1(nfb) << "];\n"
    << "  " << P << "_fallback_state ex[" << at_least_1(nblocks)
    << "]; /* exact solve per block */\n"
    << "  int32_t solved_last[" << at_least_1(nblocks)
    << "]; /* the block's last miss was solved */\n"
    << "  int32_t previous[" << at_least_1(nblocks) << "]; /* Markov state per block */\n"
    << "  int32_t used[" << at_least_1(nblocks)
    << "];     /* controller of the last tick, -1 after a miss */\n"
    << "  int32_t has_last;\n"
    << "  int16_t rows[" << max_n << "];\n"
    << "  uint8_t active_mask[" << max_m << "], checked[" << (max_oriented + 7) / 8
    << "], fallback_done[" << at_least_1(nfb) << "];\n";
  if (guard)
    h << "  /* The guard: magnitudes of the float check, the double check of one block. */\n"
      << "  " << P << "_real m_u_unc[" << max_n << "], m_gam[" << max_m << "], m_s[" << max_n
      << "], m_lambda[" << max_n << "], m_u[" << max_n << "], m_y[" << max_sweep + 1 << "];\n"
      << "  double d_u_unc[" << max_n << "], d_gam[" << max_m << "], d_s[" << max_n
      << "], d_lambda[" << max_n << "], d_u[" << max_n << "], d_y[" << max_sweep + 1 << "];\n"
      << "  int32_t d_ready; /* the double U_unc and bounds of the current block are set */\n"
      << "  /* Bounds on the rounding of a passing check's first inputs and of the command. */\n"
      << "  " << P << "_real hit_err[" << max_n << "], u_err[" << at_least_1(L.nu) << "];\n";
  h << "} " << P << "_workspace;\n\n";
  const std::uint64_t fb_state =
      rs * static_cast<std::uint64_t>(2 * NA * NA + 9 * NA + 2 * FM + 1) +
      2 * static_cast<std::uint64_t>(2 * NA + 1 + FM) + 2 * static_cast<std::uint64_t>(FM) + 20;
  const std::uint64_t ws_bytes =
      rs * static_cast<std::uint64_t>(at_least_1(theta_size) + at_least_1(bound_size) +
                                      at_least_1(fb_theta) + at_least_1(fb_bound) + 4 * max_n +
                                      max_m + max_sweep + 1 + fb_max_nc + fb_max_m + fb_max_n +
                                      at_least_1(L.nu)) +
      fb_state * static_cast<std::uint64_t>(at_least_1(nfb) + at_least_1(nblocks)) +
      4 * static_cast<std::uint64_t>(3 * at_least_1(nblocks) + 1) +
      2 * static_cast<std::uint64_t>(max_n) +
      static_cast<std::uint64_t>(max_m + (max_oriented + 7) / 8 + at_least_1(nfb)) +
      (guard ? static_cast<std::uint64_t>(rs + 8) * (5 * max_n + max_m + max_sweep + 1) + 4 +
                   rs * static_cast<std::uint64_t>(max_n + at_least_1(L.nu))
             : 0);
  h << "/* Sets up a workspace (once, before the first tick). No allocation. */\n"
    << "void " << P << "_workspace_init(" << P << "_workspace* ws);\n"
    << "/* Zero references, c and uref; the nominal bounds gx, gu. */\n"
    << "void " << P << "_nominal_params(" << P << "_params* p);\n"
    << "/* The terms of theta that follow from the current state x (nx), in deviation coordinates\n"
    << " * about it: c = (A - I) x (the model's free motion, before any learned disturbance is\n"
    << " * added) and gx = gx_nominal - Gx x. The references r, uref and a tightened gu are the\n"
    << " * caller's (r_k = reference of x_k minus x). */\n"
    << "void " << P << "_state_terms(const " << P << "_real x[" << U << "_NX], " << P
    << "_params* p);\n"
    << "/* Forgets the Markov state, the warm starts and the last command (a mode switch). */\n"
    << "void " << P << "_reset(" << P << "_workspace* ws);\n"
    << "/* The runtime's defaults: no cap, the tables' Markov-derived budgets (-1), the exact\n"
    << " * solve on a miss; the export's tolerances. */\n"
    << P << "_options " << P << "_default_options(void);\n"
    << "/* One tick: parameters p, command u0 (nu) out. Always writes a finite u0 inside the\n"
    << " * nominal input box. Bounded time: at most every stored controller checked once per\n"
    << " * block (or the budgets and max_candidates of the options), then at most\n * " << U
    << "_FB_MAX_ITERATIONS add/drop steps of the exact QP and of each fallback block. */\n"
    << P << "_result " << P << "_query(" << P << "_workspace* ws, const " << P
    << "_params* p, const " << P << "_options* options,\n    " << P << "_real u0[" << U
    << "_NU]);\n\n";
  // Layout of the static data.
  h << "/* ---- the static tables (" << P << "_data.c), read-only; their layout is part of the\n"
    << " * export's interface for tools and tests, not needed to call the query ---- */\n"
    << "typedef struct {\n"
    << "  int32_t entries, oriented, symmetric;\n"
    << "  int32_t candidate_budget, cold_budget; /* Markov-derived checks per block and tick */\n"
    << "  const " << P << "_idx* mirror;          /* table rows: the mirrored row (symmetric) */\n"
    << "  const " << P << "_off* active_offsets;  /* entries + 1 */\n"
    << "  const " << P << "_idx* active_rows;     /* rows of each entry, local to the block */\n"
    << "  const " << P << "_off* matrix_offsets;  /* entries + 1 */\n"
    << "  const " << P << "_real* matrices;       /* M_a = (Gamma_a H^-1 Gamma_a')^-1, na x na */\n"
    << "  const " << P << "_real* matrices_lo;    /* the guard's residuals of M_a, or 0 */\n"
    << "  const " << P << "_off* omega_offsets;   /* oriented + 1 */\n"
    << "  const " << P << "_ctrl* omega;          /* Markov successors, most frequent first */\n"
    << "  const " << P << "_ctrl* cold_order;     /* oriented, most visited first */\n"
    << "  int32_t nsets;                        /* distinct active sets, by size and rows: */\n"
    << "  const " << P << "_ctrl* set_ids;        /* the first oriented controller of each */\n"
    << "  const " << P << "_off* set_offsets;     /* nsets + 1 */\n"
    << "  const " << P << "_idx* set_rows;        /* each set's rows, ascending */\n"
    << "} " << P << "_table;\n\n"
    << "typedef struct {\n"
    << "  int32_t n, m, nc, nu_first, table, nsweep;\n"
    << "  " << P << "_real band;         /* the guard's rounding band per unit magnitude */\n"
    << "  const " << P << "_idx* vars;       /* n: decision variables (first nu_first: u_0) */\n"
    << "  const " << P << "_idx* theta_cols; /* nc: entries of theta the block reads */\n"
    << "  const " << P << "_real* K;         /* n x nc: U_unc = K theta_b */\n"
    << "  const " << P << "_idx* g_index;    /* m: entry of g of each row */\n"
    << "  const " << P << "_off* gt_ptr;     /* m + 1: bound terms gamma_i += theta[k] v */\n"
    << "  const " << P << "_idx* gt_theta;\n"
    << "  const " << P << "_real* gt_val;\n"
    << "  const " << P << "_off* gam_ptr;    /* m + 1: Gamma by rows */\n"
    << "  const " << P << "_idx* gam_col;\n"
    << "  const " << P << "_real* gam_val;\n"
    << "  const " << P << "_real* W;         /* n x m: H^-1 Gamma' */\n"
    << "  const " << P << "_idx* sw_row;     /* nsweep: primal sweep (row, mirror, base) */\n"
    << "  const " << P << "_idx* sw_mirror;\n"
    << "  const " << P << "_idx* sw_base;\n"
    << "  const " << P << "_off* sw_ptr;\n"
    << "  const " << P << "_idx* sw_col;\n"
    << "  const " << P << "_real* sw_val;\n"
    << "  /* The guard's residuals of K, gt_val, gam_val, W, sw_val (0 without the guard). */\n"
    << "  const " << P << "_real *K_lo, *gt_val_lo, *gam_val_lo, *W_lo, *sw_val_lo;\n"
    << "} " << P << "_block;\n\n"
    << "typedef struct {\n"
    << "  int32_t n, m, ns, na, nc, nu_first; /* na = n + ns: U and the slacks */\n"
    << "  " << P << "_real slack_weight;\n"
    << "  const " << P << "_idx* vars;\n"
    << "  const " << P << "_idx* theta_cols; /* into the fallback's theta */\n"
    << "  const " << P << "_real* Htheta;    /* n x nc: h = Htheta theta_b */\n"
    << "  const " << P << "_idx* g_index;\n"
    << "  const " << P << "_off* gt_ptr;\n"
    << "  const " << P << "_idx* gt_theta;\n"
    << "  const " << P << "_real* gt_val;\n"
    << "  const " << P << "_idx* soft_rows;  /* ns */\n"
    << "  const " << P << "_idx* soft_col;   /* m: slack of the row, -1 if hard */\n"
    << "  const " << P << "_real* H;         /* n x n */\n"
    << "  const " << P << "_real* Gamma;     /* m x n */\n"
    << "  const " << P << "_real* L;         /* na x na: blkdiag(H, S I) = L L' */\n"
    << "  const " << P << "_real* L_inv_diag;\n"
    << "  const " << P << "_real* G;         /* na x m: L^-1 Gamma_aug' */\n"
    << "  const " << P << "_real* row_norm;\n"
    << "  const " << P << "_real* inv_row_norm;\n"
    << "} " << P << "_fallback;\n\n"
    << "typedef struct {\n"
    << "  const " << P << "_block* blocks;\n"
    << "  const " << P << "_table* tables;\n"
    << "  const " << P << "_fallback* fallback;\n"
    << "  const " << P << "_idx* theta_index;          /* fallback theta from theta */\n"
    << "  const " << P << "_idx* bound_index;          /* fallback g from g */\n"
    << "  const " << P << "_idx* block_of_first_input; /* nu: fallback block, -1 none */\n"
    << "  const " << P << "_idx* constant_row_g;\n"
    << "  const " << P << "_real* constant_row_c;\n"
    << "  const " << P << "_real* input_lower;         /* nu: the nominal box of u_0 */\n"
    << "  const " << P << "_real* input_upper;\n"
    << "  const " << P << "_real* safe_input;\n"
    << "  const " << P << "_real* gu_nominal;          /* mu */\n"
    << "  const " << P << "_real* limits;              /* r, c, uref, gx, gu magnitudes */\n"
    << "  const " << P << "_real* model_A;             /* nx x nx: x+ = A x + B u + c */\n"
    << "  const " << P << "_real* state_row_x;         /* mx x nx: state rows on their x_k */\n"
    << "  const " << P << "_real* gx_nominal;          /* mx */\n"
    << "  const " << P << "_fallback* exact;           /* nblocks: each block's exact QP */\n"
    << "} " << P << "_database;\n\n"
    << "extern const " << P << "_database " << P << "_db;\n\n"
    << "#ifdef __cplusplus\n}\n#endif\n\n#endif /* " << U << "_H */\n";

  std::ostringstream d;
  d << "/* " << P << "_data.c -- the static tables of " << P << ".h (generated by epc export). */\n"
    << "#include <math.h>\n\n#include \"" << P << ".h\"\n\n"
    << w.body();

  std::string c = export_detail::kQuerySourceTemplate;
  c = replace_all(c, "@SQRT@", single ? "sqrtf" : "sqrt");
  c = replace_all(c, "@FABS@", single ? "fabsf" : "fabs");
  c = replace_all(c, "@P@", P);
  c = replace_all(c, "@U@", U);

  CExport e;
  e.files = {{P + ".h", h.str()}, {P + ".c", c}, {P + "_data.c", d.str()}};
  ExportSummary& s = e.summary;
  s.blocks = nblocks;
  s.tables = ntables;
  s.fallback_blocks = nfb;
  s.oriented_controllers = oriented;
  s.entries = entries;
  s.table_bytes = w.bytes(Part::kTables);
  s.markov_bytes = w.bytes(Part::kMarkov);
  s.block_bytes = w.bytes(Part::kBlocks);
  s.fallback_bytes = w.bytes(Part::kFallback);
  s.guard_bytes = w.bytes(Part::kGuard);
  s.data_bytes = w.total();
  s.workspace_bytes = ws_bytes;
  s.fallback_max_iterations = data.fallback.max_iterations;
  s.max_active_rows = max_active;
  *out = std::move(e);
  return true;
}

bool write_c_export(const CExport& e, const std::string& dir, std::string* error) {
  for (const ExportFile& f : e.files) {
    const std::string path = dir + "/" + f.name;
    std::string err = io::check_output_path(path, {});
    if (err.empty()) err = io::write_output_file(path, f.text);
    if (!err.empty()) {
      if (error) *error = err;
      return false;
    }
  }
  return true;
}

}  // namespace epc::compiler
