#include "encoding.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "epc/db/problem_hash.hpp"

namespace epc::io::detail {
namespace {

constexpr std::size_t index(Ds id) {
  return static_cast<std::size_t>(id);
}
constexpr std::size_t index(Dim id) {
  return static_cast<std::size_t>(id);
}

bool mul_overflow(std::int64_t a, std::int64_t b, std::int64_t* out) {
  return __builtin_mul_overflow(a, b, out);
}
bool add_overflow(std::int64_t a, std::int64_t b, std::int64_t* out) {
  return __builtin_add_overflow(a, b, out);
}

std::int64_t integer_at(const RawDataset& d, std::size_t i) {
  const unsigned char* p = d.bytes.data() + i * d.element_size;
  switch (d.dtype) {
    case DType::kInt8: {
      std::int8_t v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    case DType::kInt32: {
      std::int32_t v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    case DType::kInt64: {
      std::int64_t v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    default:
      return 0;
  }
}

// Evaluates a shape expression; false on overflow or an unknown dimension.
bool evaluate(const ShapeExpr& e, const DimValues& dims, std::int64_t* out) {
  std::int64_t sum = 0;
  for (int t = 0; t < e.nterms; ++t) {
    const ShapeTerm& term = e.terms[t];
    std::int64_t product = term.coefficient;
    for (int f = 0; f < term.ndims; ++f) {
      const auto d = static_cast<std::size_t>(term.dims[f]);
      if (!dims.known[d] || mul_overflow(product, dims.value[d], &product)) return false;
    }
    if (add_overflow(sum, product, &sum)) return false;
  }
  *out = sum;
  return true;
}

template <class T>
constexpr DType dtype_of();
template <>
constexpr DType dtype_of<std::int8_t>() {
  return DType::kInt8;
}
template <>
constexpr DType dtype_of<std::int32_t>() {
  return DType::kInt32;
}
template <>
constexpr DType dtype_of<std::int64_t>() {
  return DType::kInt64;
}
template <>
constexpr DType dtype_of<double>() {
  return DType::kFloat64;
}

// Fills the datasets of one scope; any mismatch with the schema is recorded, not thrown.
class Encoder {
 public:
  explicit Encoder(DatasetSet& set) : set_(set) {}

  template <class T>
  void put(Ds id, std::vector<std::uint64_t> extents, const T* data, std::size_t n) {
    const DatasetSpec& s = spec(id);
    std::uint64_t count = 1;
    for (std::uint64_t e : extents) count *= e;
    if (dtype_of<T>() != s.dtype || static_cast<int>(extents.size()) != s.rank || count != n) {
      if (error.empty())
        error = std::string("cannot encode ") + s.path + " as the schema's " + dtype_name(s.dtype) +
                " [" + format_shape(s) + "]";
      return;
    }
    RawDataset& d = set_[index(id)];
    d.present = true;
    d.dtype = s.dtype;
    d.extents = std::move(extents);
    d.element_size = sizeof(T);
    d.bytes.resize(n * sizeof(T));
    if (n) std::memcpy(d.bytes.data(), data, n * sizeof(T));
  }
  template <class T>
  void scalar(Ds id, T v) {
    put(id, {}, &v, 1);
  }
  template <class T>
  void vector(Ds id, const std::vector<T>& v) {
    put(id, {v.size()}, v.data(), v.size());
  }
  void matrix(Ds id, std::vector<std::uint64_t> extents, const std::vector<double>& v) {
    put(id, std::move(extents), v.data(), v.size());
  }
  // Fixed-length, NUL-padded to the longest (at least one byte, as HDF5 requires).
  void strings(Ds id, const std::vector<std::string>& v) {
    const DatasetSpec& s = spec(id);
    if (s.dtype != DType::kString || s.rank != 1) {
      if (error.empty()) error = std::string("cannot encode ") + s.path + " as strings";
      return;
    }
    std::size_t size = 1;
    for (const std::string& x : v) size = std::max(size, x.size());
    RawDataset& d = set_[index(id)];
    d.present = true;
    d.dtype = DType::kString;
    d.extents = {v.size()};
    d.element_size = size;
    d.bytes.assign(v.size() * size, 0);
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!v[i].empty()) std::memcpy(d.bytes.data() + i * size, v[i].data(), v[i].size());
  }

  std::string error;

 private:
  DatasetSet& set_;
};

template <class T>
std::vector<T> values(const RawDataset& d) {
  std::vector<T> out(d.bytes.size() / sizeof(T));
  if (!out.empty()) std::memcpy(out.data(), d.bytes.data(), out.size() * sizeof(T));
  return out;
}
template <class T>
T scalar(const RawDataset& d) {
  T v{};
  if (d.bytes.size() == sizeof(T)) std::memcpy(&v, d.bytes.data(), sizeof(T));
  return v;
}

std::vector<double> row_major(const Mat& m) {
  std::vector<double> out(static_cast<std::size_t>(m.size()));
  std::size_t o = 0;
  for (Index i = 0; i < m.rows(); ++i)
    for (Index j = 0; j < m.cols(); ++j) out[o++] = m(i, j);
  return out;
}
void append_row_major(std::vector<double>& out, const Mat& m) {
  for (Index i = 0; i < m.rows(); ++i)
    for (Index j = 0; j < m.cols(); ++j) out.push_back(m(i, j));
}
// rows x cols from v[offset ..], row-major.
Mat from_row_major(const std::vector<double>& v, std::size_t offset, Index rows, Index cols) {
  Mat m(rows, cols);
  for (Index i = 0; i < rows; ++i)
    for (Index j = 0; j < cols; ++j) m(i, j) = v[offset + static_cast<std::size_t>(i * cols + j)];
  return m;
}
Vec segment(const std::vector<double>& v, std::size_t offset, std::size_t n) {
  Vec out(static_cast<Index>(n));
  for (std::size_t i = 0; i < n; ++i) out(static_cast<Index>(i)) = v[offset + i];
  return out;
}

}  // namespace

std::uint64_t RawDataset::elements() const {
  std::uint64_t n = 1;
  for (std::uint64_t e : extents) n *= e;
  return n;
}

const DatasetSpec& spec(Ds id) {
  return artifact_schema().datasets[index(id)];
}

std::size_t element_size(DType dtype) {
  switch (dtype) {
    case DType::kInt8:
      return 1;
    case DType::kInt32:
      return 4;
    case DType::kInt64:
    case DType::kFloat64:
      return 8;
    case DType::kString:
      return 0;
  }
  return 0;
}

const char* dtype_name(DType dtype) {
  switch (dtype) {
    case DType::kInt8:
      return "i8";
    case DType::kInt32:
      return "i32";
    case DType::kInt64:
      return "i64";
    case DType::kFloat64:
      return "f64";
    case DType::kString:
      return "string";
  }
  return "?";
}

std::string database_path(const std::string& database) {
  return "/databases/" + database;
}

std::string table_path(const std::string& database, std::size_t table) {
  return database_path(database) + "/tables/" + std::to_string(table);
}

std::string full_path(Ds id, const std::string& database, std::size_t table) {
  return dataset_path(spec(id), database, static_cast<int>(table));
}

std::uint64_t dataset_digest(const RawDataset& d) {
  Fnv1a64 f;
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  f.bytes(d.bytes.data(), d.bytes.size());
#else
  if (d.dtype == DType::kString || d.element_size <= 1) {
    f.bytes(d.bytes.data(), d.bytes.size());
  } else {
    for (std::size_t i = 0; i < d.bytes.size(); i += d.element_size)
      for (std::size_t b = d.element_size; b-- > 0;) f.bytes(d.bytes.data() + i + b, 1);
  }
#endif
  return f.value();
}

std::string format_extents(const std::vector<std::uint64_t>& extents) {
  std::string s = "[";
  for (std::size_t i = 0; i < extents.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(extents[i]);
  }
  return s + "]";
}

std::string format_shape(const DatasetSpec& s) {
  if (s.rank == 0) return "scalar";
  std::string out;
  for (int a = 0; a < s.rank; ++a) {
    if (a) out += " x ";
    out += s.shape[a].text;
  }
  return out;
}

std::string check_scope(Scope scope, const DatasetSet& set, const std::string& database,
                        std::size_t table, int file_minor, DimValues& dims) {
  const ArtifactSchema& schema = artifact_schema();
  for (std::size_t i = 0; i < schema.datasets.size; ++i) {
    const DatasetSpec& s = schema.datasets[i];
    if (s.scope != scope) continue;
    const RawDataset& d = set[i];
    const auto id = static_cast<Ds>(i);
    if (!d.present) {
      if (s.required && s.since_minor <= file_minor)
        return full_path(id, database, table) + ": missing; expected a " + dtype_name(s.dtype) +
               " dataset of shape " + format_shape(s);
      continue;
    }
    if (d.dtype != s.dtype)
      return full_path(id, database, table) + ": expected dtype " + dtype_name(s.dtype) + ", got " +
             dtype_name(d.dtype);
    if (static_cast<int>(d.extents.size()) != s.rank)
      return full_path(id, database, table) + ": expected rank " + std::to_string(s.rank) + " (" +
             format_shape(s) + "), got rank " + std::to_string(d.extents.size());
    std::uint64_t n = 1;
    for (std::uint64_t e : d.extents)
      if (__builtin_mul_overflow(n, e, &n)) n = std::numeric_limits<std::uint64_t>::max();
    if (d.element_size == 0 || n > d.bytes.size() / d.element_size ||
        n * d.element_size != d.bytes.size())
      return full_path(id, database, table) + ": element buffer does not match the extents " +
             format_extents(d.extents);
    if (s.dtype == DType::kFloat64) {
      for (std::uint64_t k = 0; k < n; ++k) {
        double v;
        std::memcpy(&v, d.bytes.data() + k * sizeof v, sizeof v);
        if (!std::isfinite(v)) {
          std::ostringstream os;
          os << full_path(id, database, table) << ": element " << k << " is " << v
             << ", expected a finite value";
          return os.str();
        }
      }
    }
  }

  for (std::size_t i = 0; i < schema.dims.size; ++i) {
    const DimSpec& dm = schema.dims[i];
    if (dm.scope != scope) continue;
    std::int64_t v = 0;
    std::string source;
    if (dm.source == DimSource::kValue || dm.source == DimSource::kSum ||
        dm.source == DimSource::kExtent) {
      const auto id = static_cast<Ds>(dm.dataset);
      const RawDataset& d = set[static_cast<std::size_t>(dm.dataset)];
      source = full_path(id, database, table);
      if (!d.present) return source + ": missing; it defines dimension " + dm.name;
      if (dm.source == DimSource::kValue) {
        if (d.bytes.size() != d.element_size) return source + ": expected one value";
        v = integer_at(d, 0);
      } else if (dm.source == DimSource::kSum) {
        const std::uint64_t n = d.elements();
        for (std::uint64_t k = 0; k < n; ++k) {
          const std::int64_t x = integer_at(d, static_cast<std::size_t>(k));
          if (x < 0)
            return source + ": entry " + std::to_string(k) + " is " + std::to_string(x) +
                   ", expected >= 0";
          if (add_overflow(v, x, &v)) return source + ": the sum overflows";
        }
      } else {
        const std::uint64_t e = d.extents[static_cast<std::size_t>(dm.axis)];
        if (e > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max() / 2))
          return source + ": extent too large";
        v = static_cast<std::int64_t>(e) + dm.offset;
      }
    } else if (dm.source == DimSource::kExpression) {
      if (!evaluate(dm.expr, dims, &v))
        return database_path(database) + ": dimension " + dm.name + " = " + dm.expr.text +
               " overflows";
      source = database_path(database);
    } else {
      continue;  // counted by the reader
    }
    if (v < dm.min) {
      std::string what = source + ": gives " + dm.name + " = " + std::to_string(v) + ", expected " +
                         dm.name + " >= " + std::to_string(dm.min);
      if (dm.source == DimSource::kExtent && dm.offset != 0)
        what += " (" + std::string(dm.name) + " is the extent " +
                (dm.offset < 0 ? std::to_string(dm.offset) : "+" + std::to_string(dm.offset)) + ")";
      return what;
    }
    dims.value[i] = v;
    dims.known[i] = true;
  }

  for (std::size_t i = 0; i < schema.datasets.size; ++i) {
    const DatasetSpec& s = schema.datasets[i];
    const RawDataset& d = set[i];
    if (s.scope != scope || !d.present) continue;
    std::vector<std::uint64_t> expected(static_cast<std::size_t>(s.rank));
    bool match = true;
    for (int a = 0; a < s.rank; ++a) {
      std::int64_t e = 0;
      if (!evaluate(s.shape[a], dims, &e) || e < 0)
        return full_path(static_cast<Ds>(i), database, table) + ": shape expression " +
               s.shape[a].text + " cannot be evaluated";
      expected[static_cast<std::size_t>(a)] = static_cast<std::uint64_t>(e);
      match =
          match && d.extents[static_cast<std::size_t>(a)] == expected[static_cast<std::size_t>(a)];
    }
    if (!match)
      return full_path(static_cast<Ds>(i), database, table) + ": expected shape " +
             format_extents(expected) + " (" + format_shape(s) + "), got " +
             format_extents(d.extents);
  }
  return {};
}

std::string encode(const DatabaseData& db, EncodedDatabase& out) {
  out = EncodedDatabase{};
  out.name = db.name;
  out.model = db.model;
  out.vehicle_name = db.vehicle_name;
  out.problem_hash = hash_hex(problem_hash(db));

  const MpcProblem& p = db.problem;
  const auto nx = static_cast<std::uint64_t>(p.nx), nu = static_cast<std::uint64_t>(p.nu),
             N = static_cast<std::uint64_t>(p.N);
  const auto mx = static_cast<std::uint64_t>(p.state_constraint_count()),
             mu = static_cast<std::uint64_t>(p.input_constraint_count());
  Encoder e(out.datasets);
  e.scalar<std::int32_t>(Ds::kDatabase_problem_nx, p.nx);
  e.scalar<std::int32_t>(Ds::kDatabase_problem_nu, p.nu);
  e.scalar<std::int32_t>(Ds::kDatabase_problem_N, p.N);
  e.scalar<double>(Ds::kDatabase_problem_dt, p.dt);
  e.matrix(Ds::kDatabase_problem_A, {nx, nx}, row_major(p.A));
  e.matrix(Ds::kDatabase_problem_B, {nx, nu}, row_major(p.B));
  std::vector<double> Q, R, Gx, gx, Gu, gu;
  std::vector<std::int32_t> state_counts, input_counts, step, box_index;
  std::vector<std::int8_t> side, box_sign;
  for (std::size_t k = 0; k < N; ++k) {
    append_row_major(Q, p.Q[k]);
    append_row_major(R, p.R[k]);
    append_row_major(Gx, p.Gx[k]);
    append_row_major(Gu, p.Gu[k]);
    for (Index i = 0; i < p.gx[k].size(); ++i) gx.push_back(p.gx[k](i));
    for (Index i = 0; i < p.gu[k].size(); ++i) gu.push_back(p.gu[k](i));
    state_counts.push_back(static_cast<std::int32_t>(p.Gx[k].rows()));
    input_counts.push_back(static_cast<std::int32_t>(p.Gu[k].rows()));
  }
  // Rows in Gamma's order: every state row (by step), then every input row.
  for (const auto* per_step : {&p.state_rows, &p.input_rows})
    for (const std::vector<ConstraintRow>& rows : *per_step)
      for (const ConstraintRow& r : rows) {
        side.push_back(static_cast<std::int8_t>(static_cast<int>(r.side)));
        step.push_back(r.step);
        box_index.push_back(r.box_index);
        box_sign.push_back(static_cast<std::int8_t>(r.box_sign));
      }
  e.matrix(Ds::kDatabase_problem_Q, {N, nx, nx}, Q);
  e.matrix(Ds::kDatabase_problem_R, {N, nu, nu}, R);
  e.vector(Ds::kDatabase_problem_state_row_counts, state_counts);
  e.vector(Ds::kDatabase_problem_input_row_counts, input_counts);
  e.matrix(Ds::kDatabase_problem_Gx, {mx, nx}, Gx);
  e.vector(Ds::kDatabase_problem_gx, gx);
  e.matrix(Ds::kDatabase_problem_Gu, {mu, nu}, Gu);
  e.vector(Ds::kDatabase_problem_gu, gu);
  e.vector(Ds::kDatabase_problem_row_side, side);
  e.vector(Ds::kDatabase_problem_row_step, step);
  e.vector(Ds::kDatabase_problem_row_box_index, box_index);
  e.vector(Ds::kDatabase_problem_row_box_sign, box_sign);

  e.scalar<double>(Ds::kDatabase_vehicle_mass, db.vehicle.mass);
  e.matrix(Ds::kDatabase_vehicle_inertia, {3, 3}, row_major(db.vehicle.inertia));
  e.scalar<double>(Ds::kDatabase_vehicle_gravity, db.vehicle.gravity);

  e.scalar<std::int32_t>(Ds::kDatabase_fallback_horizon, db.fallback.horizon);
  e.scalar<double>(Ds::kDatabase_fallback_slack_weight, db.fallback.slack_weight);
  e.scalar<std::int32_t>(Ds::kDatabase_fallback_max_iterations, db.fallback.max_iterations);
  const ParameterLimits& l = db.limits;
  e.vector(Ds::kDatabase_parameter_limits,
           std::vector<double>{l.reference, l.c, l.uref, l.gx, l.gu});

  std::vector<std::string> names;
  std::vector<double> stats;
  for (const auto& [name, value] : db.statistics) {
    names.push_back(name);
    stats.push_back(value);
  }
  e.strings(Ds::kDatabase_statistics_names, names);
  e.vector(Ds::kDatabase_statistics_values, stats);
  if (!e.error.empty()) return e.error;

  const auto theta = static_cast<std::uint64_t>(p.N * p.nx + p.nx + p.N * p.nu);
  const std::uint64_t bounds = mx + mu;
  out.tables.resize(db.tables.size());
  for (std::size_t t = 0; t < db.tables.size(); ++t) {
    const ControllerTableData& c = db.tables[t];
    const auto entries = static_cast<std::uint64_t>(std::max<std::int64_t>(c.entries(), 0));
    Encoder te(out.tables[t]);
    te.scalar<std::int32_t>(Ds::kTable_table_rows, c.table_rows);
    te.scalar<std::int32_t>(Ds::kTable_table_vars, c.table_vars);
    te.vector(Ds::kTable_mirror, c.mirror);
    te.vector(Ds::kTable_active_offsets, c.active_offsets);
    te.vector(Ds::kTable_active_rows, c.active_rows);
    te.vector(Ds::kTable_matrix_offsets, c.matrix_offsets);
    te.vector(Ds::kTable_matrices, c.matrices);
    te.matrix(Ds::kTable_witness_theta, {entries, theta}, c.witness_theta);
    te.matrix(Ds::kTable_witness_bounds, {entries, bounds}, c.witness_bounds);
    te.vector(Ds::kTable_witness_block, c.witness_block);
    te.vector(Ds::kTable_witness_mirrored, c.witness_mirrored);
    te.vector(Ds::kTable_visits, c.visits);
    te.vector(Ds::kTable_importance, c.importance);
    te.vector(Ds::kTable_phi_from, c.phi_from);
    te.vector(Ds::kTable_phi_to, c.phi_to);
    te.vector(Ds::kTable_phi_count, c.phi_count);
    te.vector(Ds::kTable_omega_offsets, c.omega_offsets);
    te.vector(Ds::kTable_omega, c.omega);
    te.vector(Ds::kTable_cold_order, c.cold_order);
    te.scalar<std::int32_t>(Ds::kTable_candidate_budget, c.candidate_budget);
    te.scalar<std::int32_t>(Ds::kTable_cold_budget, c.cold_budget);
    if (!te.error.empty()) return table_path(db.name, t) + ": " + te.error;
  }
  return {};
}

void decode(const EncodedDatabase& in, DatabaseData& out) {
  const DatasetSet& s = in.datasets;
  auto at = [&](Ds id) -> const RawDataset& { return s[index(id)]; };
  out = DatabaseData{};
  out.name = in.name;
  out.model = in.model;
  out.vehicle_name = in.vehicle_name;

  const int nx = scalar<std::int32_t>(at(Ds::kDatabase_problem_nx));
  const int nu = scalar<std::int32_t>(at(Ds::kDatabase_problem_nu));
  const int N = scalar<std::int32_t>(at(Ds::kDatabase_problem_N));
  const double dt = scalar<double>(at(Ds::kDatabase_problem_dt));
  const std::vector<double> A = values<double>(at(Ds::kDatabase_problem_A));
  const std::vector<double> B = values<double>(at(Ds::kDatabase_problem_B));
  MpcProblem p =
      MpcProblem::create(from_row_major(A, 0, nx, nx), from_row_major(B, 0, nx, nu), N, dt);
  const std::vector<double> Q = values<double>(at(Ds::kDatabase_problem_Q));
  const std::vector<double> R = values<double>(at(Ds::kDatabase_problem_R));
  const std::vector<double> Gx = values<double>(at(Ds::kDatabase_problem_Gx));
  const std::vector<double> gx = values<double>(at(Ds::kDatabase_problem_gx));
  const std::vector<double> Gu = values<double>(at(Ds::kDatabase_problem_Gu));
  const std::vector<double> gu = values<double>(at(Ds::kDatabase_problem_gu));
  const auto state_counts = values<std::int32_t>(at(Ds::kDatabase_problem_state_row_counts));
  const auto input_counts = values<std::int32_t>(at(Ds::kDatabase_problem_input_row_counts));
  const auto side = values<std::int8_t>(at(Ds::kDatabase_problem_row_side));
  const auto step = values<std::int32_t>(at(Ds::kDatabase_problem_row_step));
  const auto box_index = values<std::int32_t>(at(Ds::kDatabase_problem_row_box_index));
  const auto box_sign = values<std::int8_t>(at(Ds::kDatabase_problem_row_box_sign));
  const auto snx = static_cast<std::size_t>(nx), snu = static_cast<std::size_t>(nu);
  std::size_t xrow = 0, urow = 0;
  const std::size_t mx = gx.size();
  auto row = [&](std::size_t r) {
    return ConstraintRow{static_cast<ConstraintSide>(side[r]), step[r], box_index[r], box_sign[r]};
  };
  for (std::size_t k = 0; k < static_cast<std::size_t>(N); ++k) {
    p.Q[k] = from_row_major(Q, k * snx * snx, nx, nx);
    p.R[k] = from_row_major(R, k * snu * snu, nu, nu);
    const auto rx = static_cast<std::size_t>(state_counts[k]);
    const auto ru = static_cast<std::size_t>(input_counts[k]);
    p.Gx[k] = from_row_major(Gx, xrow * snx, static_cast<Index>(rx), nx);
    p.gx[k] = segment(gx, xrow, rx);
    p.Gu[k] = from_row_major(Gu, urow * snu, static_cast<Index>(ru), nu);
    p.gu[k] = segment(gu, urow, ru);
    for (std::size_t i = 0; i < rx; ++i) p.state_rows[k].push_back(row(xrow + i));
    for (std::size_t i = 0; i < ru; ++i) p.input_rows[k].push_back(row(mx + urow + i));
    xrow += rx;
    urow += ru;
  }
  out.problem = std::move(p);

  out.vehicle.mass = scalar<double>(at(Ds::kDatabase_vehicle_mass));
  const std::vector<double> J = values<double>(at(Ds::kDatabase_vehicle_inertia));
  out.vehicle.inertia = from_row_major(J, 0, 3, 3);
  out.vehicle.gravity = scalar<double>(at(Ds::kDatabase_vehicle_gravity));

  out.fallback.horizon = scalar<std::int32_t>(at(Ds::kDatabase_fallback_horizon));
  out.fallback.slack_weight = scalar<double>(at(Ds::kDatabase_fallback_slack_weight));
  out.fallback.max_iterations = scalar<std::int32_t>(at(Ds::kDatabase_fallback_max_iterations));
  // Files of schema 1.0 have no limits: they get the defaults, which bind no recorded tick.
  if (at(Ds::kDatabase_parameter_limits).present) {
    const std::vector<double> l = values<double>(at(Ds::kDatabase_parameter_limits));
    out.limits = ParameterLimits{l[0], l[1], l[2], l[3], l[4]};
  }

  const RawDataset& names = at(Ds::kDatabase_statistics_names);
  const std::vector<double> stats = values<double>(at(Ds::kDatabase_statistics_values));
  for (std::size_t i = 0; i < stats.size(); ++i) {
    const char* b = reinterpret_cast<const char*>(names.bytes.data()) + i * names.element_size;
    std::size_t len = names.element_size;
    while (len > 0 && b[len - 1] == '\0') --len;  // NUL padding
    out.statistics.emplace_back(std::string(b, len), stats[i]);
  }

  out.tables.resize(in.tables.size());
  for (std::size_t t = 0; t < in.tables.size(); ++t) {
    const DatasetSet& ts = in.tables[t];
    auto tat = [&](Ds id) -> const RawDataset& { return ts[index(id)]; };
    ControllerTableData& c = out.tables[t];
    c.table_rows = scalar<std::int32_t>(tat(Ds::kTable_table_rows));
    c.table_vars = scalar<std::int32_t>(tat(Ds::kTable_table_vars));
    c.mirror = values<std::int32_t>(tat(Ds::kTable_mirror));
    c.active_offsets = values<std::int64_t>(tat(Ds::kTable_active_offsets));
    c.active_rows = values<std::int32_t>(tat(Ds::kTable_active_rows));
    c.matrix_offsets = values<std::int64_t>(tat(Ds::kTable_matrix_offsets));
    c.matrices = values<double>(tat(Ds::kTable_matrices));
    c.witness_theta = values<double>(tat(Ds::kTable_witness_theta));
    c.witness_bounds = values<double>(tat(Ds::kTable_witness_bounds));
    c.witness_block = values<std::int32_t>(tat(Ds::kTable_witness_block));
    c.witness_mirrored = values<std::int8_t>(tat(Ds::kTable_witness_mirrored));
    c.visits = values<std::int64_t>(tat(Ds::kTable_visits));
    c.importance = values<double>(tat(Ds::kTable_importance));
    c.phi_from = values<std::int32_t>(tat(Ds::kTable_phi_from));
    c.phi_to = values<std::int32_t>(tat(Ds::kTable_phi_to));
    c.phi_count = values<std::int64_t>(tat(Ds::kTable_phi_count));
    c.omega_offsets = values<std::int64_t>(tat(Ds::kTable_omega_offsets));
    c.omega = values<std::int32_t>(tat(Ds::kTable_omega));
    c.cold_order = values<std::int32_t>(tat(Ds::kTable_cold_order));
    // Files before schema 1.2 record no budgets: 0, derived by Database::create.
    if (tat(Ds::kTable_candidate_budget).present)
      c.candidate_budget = scalar<std::int32_t>(tat(Ds::kTable_candidate_budget));
    if (tat(Ds::kTable_cold_budget).present)
      c.cold_budget = scalar<std::int32_t>(tat(Ds::kTable_cold_budget));
  }
}

}  // namespace epc::io::detail
