// The Python module `epc` (docs/python.md): artifacts loaded by epc::io, their databases'
// arrays as read-only numpy views, the runtime's query (one tick or a batch of parameters) and
// parameter formers, and through the compiler library the exploration of `epc build`, the
// flights of `epc simulate` and `epc experiment`, the replay of `epc report`, `epc inspect`'s
// description and `epc validate`'s report. Every function reuses the library the CLI calls;
// the messages of the exceptions are the ones the CLI prints after its "epc <command>: ".
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "epc/compiler/build/build.hpp"
#include "epc/compiler/build/merge.hpp"
#include "epc/compiler/config_error.hpp"
#include "epc/compiler/experiment/experiment.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/compiler/explore/tick_parameters.hpp"
#include "epc/compiler/report/figures.hpp"
#include "epc/compiler/report/markov_json.hpp"
#include "epc/compiler/report/miss_summary.hpp"
#include "epc/compiler/report/report.hpp"
#include "epc/compiler/simulate/simulate.hpp"
#include "epc/compiler/trajectory_csv.hpp"
#include "epc/compiler/validate/artifact.hpp"
#include "epc/compiler/validate/inspect.hpp"
#include "epc/db/database.hpp"
#include "epc/db/query.hpp"
#include "epc/io/artifact.hpp"

namespace py = pybind11;

namespace epc::python {
namespace {

/// Raised as epc.EpcError: a file, config or artifact that cannot be used.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// ---- arrays ---------------------------------------------------------------------------

/// A read-only numpy view of `n` elements at `data` (C order, `shape` multiplying to n), kept
/// alive by `owner`. No copy.
template <class T>
py::array view(const T* data, std::vector<py::ssize_t> shape, py::handle owner) {
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t s = static_cast<py::ssize_t>(sizeof(T));
  for (std::size_t i = shape.size(); i-- > 0;) {
    strides[i] = s;
    s *= shape[i];
  }
  // numpy wants a pointer even for an empty array; a static one stands for an empty vector.
  static const T empty{};
  py::array a(py::dtype::of<T>(), shape, strides, data ? data : &empty, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

template <class T>
py::array view(const std::vector<T>& v, py::handle owner) {
  return view(v.data(), {static_cast<py::ssize_t>(v.size())}, owner);
}

py::array view(const Vec& v, py::handle owner) {
  return view(v.data(), {static_cast<py::ssize_t>(v.size())}, owner);
}

/// A column-major Eigen matrix as a read-only (rows, cols) view with Fortran strides.
py::array view(const Mat& m, py::handle owner) {
  const py::ssize_t r = m.rows(), c = m.cols(), s = sizeof(double);
  static const double empty = 0.0;
  py::array a(py::dtype::of<double>(), {r, c}, {s, s * r}, m.size() ? m.data() : &empty, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

py::array_t<double> vec3_rows(const std::vector<Vec3>& v) {
  py::array_t<double> a({static_cast<py::ssize_t>(v.size()), py::ssize_t{3}});
  auto w = a.mutable_unchecked<2>();
  for (std::size_t k = 0; k < v.size(); ++k)
    for (int i = 0; i < 3; ++i) w(static_cast<py::ssize_t>(k), i) = v[k](i);
  return a;
}

py::array_t<double> vec3(const Vec3& v) {
  py::array_t<double> a(3);
  for (int i = 0; i < 3; ++i) a.mutable_at(i) = v(i);
  return a;
}

template <class T>
py::array_t<T> copy_of(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
  return a;
}

// ---- artifacts and databases ----------------------------------------------------------

py::dict inspection_dict(const compiler::DatabaseInspection& d) {
  py::dict o;
  o["name"] = d.name;
  o["model"] = d.model;
  o["vehicle"] = d.vehicle;
  o["problem_hash"] = d.hash;
  py::dict dims;
  dims["nx"] = d.nx;
  dims["nu"] = d.nu;
  dims["N"] = d.N;
  dims["rows"] = d.rows;
  dims["blocks"] = d.blocks;
  dims["tables"] = static_cast<int>(d.tables.size());
  o["dimensions"] = dims;
  py::list tables;
  for (const compiler::TableInspection& ti : d.tables) {
    py::dict t;
    t["table_rows"] = ti.table_rows;
    t["table_vars"] = ti.table_vars;
    t["symmetric"] = ti.symmetric;
    t["blocks"] = ti.blocks;
    t["entries"] = ti.entries;
    t["oriented"] = ti.oriented;
    py::dict bytes;
    bytes["matrices"] = ti.matrix_bytes;
    bytes["rows"] = ti.row_bytes;
    bytes["witnesses"] = ti.witness_bytes;
    t["bytes"] = bytes;
    t["active_set_sizes"] = ti.active_set_sizes;
    tables.append(t);
  }
  o["tables"] = tables;
  py::list top;
  for (const compiler::Transition& x : d.top_transitions) {
    py::dict t;
    t["table"] = x.table;
    t["from"] = x.from;
    t["to"] = x.to;
    t["count"] = x.count;
    top.append(t);
  }
  o["top_transitions"] = top;
  py::dict stats;
  for (const auto& [name, value] : d.statistics)
    stats[py::str(name)] = std::isfinite(value) ? py::object(py::float_(value)) : py::none();
  o["statistics"] = stats;
  if (!d.error.empty()) o["error"] = d.error;
  return o;
}

/// One table of a database as the Python class epc.Table: a handle on the shared database.
struct Table {
  std::shared_ptr<Database> db;
  int t = 0;
  const ControllerTableData& data() const { return db->table(t); }
};

/// epc.Artifact: the root attributes and the databases of one file.
struct Artifact {
  std::string file;
  std::uint64_t bytes = 0;
  std::string schema_version, generator, created_utc;
  std::vector<std::shared_ptr<Database>> databases;
};

std::shared_ptr<Artifact> load(const std::string& path, bool eform_cache) {
  io::LoadResult loaded = io::read_artifact(path);
  if (!loaded.ok) throw Error(loaded.error);
  auto a = std::make_shared<Artifact>();
  a->file = path;
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  a->bytes = ec ? 0 : static_cast<std::uint64_t>(size);
  a->schema_version = loaded.schema_version;
  a->generator = loaded.generator;
  a->created_utc = loaded.created_utc;
  DatabaseOptions options;
  options.eform_cache = eform_cache;
  for (DatabaseData& d : loaded.databases) {
    std::string error;
    std::unique_ptr<Database> db = Database::create(std::move(d), &error, options);
    if (!db) throw Error(path + ": " + error);
    a->databases.push_back(std::shared_ptr<Database>(std::move(db)));
  }
  return a;
}

py::dict artifact_info(const Artifact& a) {
  py::dict o;
  o["file"] = a.file;
  o["bytes"] = a.bytes;
  o["schema_version"] = a.schema_version;
  o["generator"] = a.generator;
  o["created_utc"] = a.created_utc;
  py::list dbs;
  for (const auto& db : a.databases)
    dbs.append(inspection_dict(compiler::inspect_database(db->data())));
  o["databases"] = dbs;
  return o;
}

/// Where each field of the stacked parameter vector [r, c, uref, gx, gu] lies.
struct Slices {
  int r = 0, c = 0, uref = 0, gx = 0, gu = 0, total = 0;
  explicit Slices(const Database& db) {
    const ParameterLayout& l = db.layout();
    r = l.N * l.nx;
    c = l.nx;
    uref = l.N * l.nu;
    gx = l.mx;
    gu = l.mu;
    total = r + c + uref + gx + gu;
  }
};

// ---- the query ------------------------------------------------------------------------

QueryOptions query_options(const Database& db, const std::string& order, const std::string& form,
                           const std::string& miss, const std::string& warm_start,
                           int candidate_budget, int cold_budget, int max_candidates) {
  QueryOptions q;
  if (order == "markov")
    q.order = QueryOrder::kMarkov;
  else if (order == "scan")
    q.order = QueryOrder::kImportanceScan;
  else if (order == "last_use")
    q.order = QueryOrder::kLastUse;
  else
    throw py::value_error("order: expected 'markov', 'scan' or 'last_use', got '" + order + "'");
  if (form == "compact")
    q.form = LawForm::kCompact;
  else if (form == "eform")
    q.form = LawForm::kEForm;
  else if (form == "uncached")
    q.form = LawForm::kUncached;
  else
    throw py::value_error("form: expected 'compact', 'eform' or 'uncached', got '" + form + "'");
  if (q.form == LawForm::kEForm && !db.has_eform_cache())
    throw py::value_error(
        "form 'eform' needs the cached E matrices: epc.load(path, eform_cache=True)");
  if (miss == "solve")
    q.miss = MissPolicy::kSolve;
  else if (miss == "soft")
    q.miss = MissPolicy::kSoftFallback;
  else
    throw py::value_error("miss: expected 'solve' or 'soft', got '" + miss + "'");
  if (warm_start == "nearest")
    q.warm_start = WarmStart::kNearest;
  else if (warm_start == "most_probable")
    q.warm_start = WarmStart::kMostProbable;
  else if (warm_start == "cold")
    q.warm_start = WarmStart::kCold;
  else
    throw py::value_error("warm_start: expected 'nearest', 'most_probable' or 'cold', got '" +
                          warm_start + "'");
  if (candidate_budget < -1 || cold_budget < -1 || max_candidates < 0)
    throw py::value_error(
        "candidate_budget and cold_budget: -1 (the database's), 0 (none) or k > 0; "
        "max_candidates: 0 (none) or k > 0");
  q.candidate_budget = candidate_budget;
  q.cold_budget = cold_budget;
  q.max_candidates = max_candidates;
  return q;
}

/// epc.QueryResult: what one tick returned.
struct TickResult {
  QueryResult r;
  py::array_t<double> u;
  std::vector<int32_t> controllers;  ///< turned into an array when asked for
};

/// epc.Workspace: a QueryWorkspace with the parameter vectors it copies each tick into (the
/// runtime's query takes MpcParameters, which own their storage).
class Workspace {
 public:
  Workspace(std::shared_ptr<Database> db, const QueryOptions& options)
      : db_(std::move(db)),
        ws_(*db_),
        p_(MpcParameters::nominal(db_->data().problem)),
        options_(options),
        slices_(*db_),
        nu_(db_->data().problem.nu) {}

  const Database& database() const { return *db_; }
  const std::shared_ptr<Database>& shared() const { return db_; }
  int parameter_size() const { return slices_.total; }
  int nu() const { return nu_; }
  int blocks() const { return static_cast<int>(ws_.controllers().size()); }
  const QueryOptions& options() const { return options_; }
  void reset() { ws_.reset(); }
  const std::vector<int>& controllers() const { return ws_.controllers(); }

  /// One tick on the stacked parameters x (parameter_size()); u0 (nu) receives the command.
  /// Does not allocate.
  QueryResult query(const double* x, double* u0) {
    std::memcpy(p_.r.data(), x, sizeof(double) * static_cast<std::size_t>(slices_.r));
    x += slices_.r;
    std::memcpy(p_.c.data(), x, sizeof(double) * static_cast<std::size_t>(slices_.c));
    x += slices_.c;
    std::memcpy(p_.uref.data(), x, sizeof(double) * static_cast<std::size_t>(slices_.uref));
    x += slices_.uref;
    std::memcpy(p_.gx.data(), x, sizeof(double) * static_cast<std::size_t>(slices_.gx));
    x += slices_.gx;
    std::memcpy(p_.gu.data(), x, sizeof(double) * static_cast<std::size_t>(slices_.gu));
    Eigen::Map<Vec> u(u0, nu_);
    return ws_.query(p_, options_, u);
  }

 private:
  std::shared_ptr<Database> db_;
  QueryWorkspace ws_;
  MpcParameters p_;
  QueryOptions options_;
  Slices slices_;
  int nu_;
};

const double* parameters_of(const py::array_t<double, py::array::c_style | py::array::forcecast>& x,
                            int size) {
  if (x.ndim() != 1 || x.shape(0) != size)
    throw py::value_error(
        "parameters: expected a 1-D array of " + std::to_string(size) +
        " values [r, c, uref, gx, gu], got shape " +
        py::str(py::tuple(py::cast(std::vector<py::ssize_t>(x.shape(), x.shape() + x.ndim()))))
            .cast<std::string>());
  return x.data();
}

// ---- references and parameter formers ------------------------------------------------

/// epc.Reference: a reference trajectory of the compiler library (immutable, shared).
struct Reference {
  std::shared_ptr<compiler::Trajectory> traj;
  std::string name;
};

py::dict samples_of(const Reference& ref,
                    const py::array_t<double, py::array::c_style | py::array::forcecast>& t) {
  if (t.ndim() > 1) throw py::value_error("t: expected a number or a 1-D array of times [s]");
  const py::ssize_t n = t.size();
  py::array_t<double> p({n, py::ssize_t{3}}), v({n, py::ssize_t{3}}), a({n, py::ssize_t{3}}),
      j({n, py::ssize_t{3}}), sn({n, py::ssize_t{3}}), yaw(n), yaw_rate(n), yaw_acc(n);
  const double* tp = t.data();
  for (py::ssize_t k = 0; k < n; ++k) {
    const compiler::ReferenceSample s = ref.traj->sample(tp[k]);
    for (int i = 0; i < 3; ++i) {
      p.mutable_at(k, i) = s.p(i);
      v.mutable_at(k, i) = s.v(i);
      a.mutable_at(k, i) = s.a(i);
      j.mutable_at(k, i) = s.j(i);
      sn.mutable_at(k, i) = s.s(i);
    }
    yaw.mutable_at(k) = s.yaw;
    yaw_rate.mutable_at(k) = s.yaw_rate;
    yaw_acc.mutable_at(k) = s.yaw_acc;
  }
  py::dict o;
  o["position"] = p;
  o["velocity"] = v;
  o["acceleration"] = a;
  o["jerk"] = j;
  o["snap"] = sn;
  o["yaw"] = yaw;
  o["yaw_rate"] = yaw_rate;
  o["yaw_acc"] = yaw_acc;
  return o;
}

/// epc.ParameterFormer: the parameters of a tick from the state estimate and a reference,
/// through the one former exploration, replay and the experiments use (TickParameters) with
/// the feedforward the database was built with.
class ParameterFormer {
 public:
  explicit ParameterFormer(std::shared_ptr<Database> db)
      : db_(std::move(db)),
        former_(db_->data(), compiler::recorded_feedforward(db_->data())),
        p_(MpcParameters::nominal(db_->data().problem)),
        x_(former_.state_size()),
        slices_(*db_) {}
  int state_size() const { return former_.state_size(); }
  py::array_t<double> form(const py::array_t<double, py::array::c_style | py::array::forcecast>& x,
                           const Reference& ref, double t) {
    if (x.ndim() != 1 || x.shape(0) != state_size())
      throw py::value_error("x: expected the state estimate, " + std::to_string(state_size()) +
                            " values");
    if (!std::isfinite(t)) throw py::value_error("t: expected a finite time [s]");
    std::memcpy(x_.data(), x.data(), sizeof(double) * static_cast<std::size_t>(state_size()));
    former_.form(x_, *ref.traj, t, p_);
    py::array_t<double> out(slices_.total);
    double* w = out.mutable_data();
    for (const Vec* v : {&p_.r, &p_.c, &p_.uref, &p_.gx, &p_.gu}) {
      std::memcpy(w, v->data(), sizeof(double) * static_cast<std::size_t>(v->size()));
      w += v->size();
    }
    return out;
  }

 private:
  std::shared_ptr<Database> db_;
  compiler::TickParameters former_;
  MpcParameters p_;
  Vec x_;
  Slices slices_;
};

// ---- flights --------------------------------------------------------------------------

py::dict tick_log(const compiler::TrajectoryLog& log) {
  py::dict o;
  o["name"] = log.name;
  o["t"] = copy_of(log.t);
  o["status"] = copy_of(log.status);
  o["candidates"] = copy_of(log.candidates);
  o["budget_misses"] = copy_of(log.budget_misses);
  o["found_by_solve"] = copy_of(log.found_by_solve);
  o["latency_us"] = copy_of(log.latency_us);
  const py::ssize_t ticks = static_cast<py::ssize_t>(log.ticks());
  const py::ssize_t blocks = static_cast<py::ssize_t>(log.controller.size());
  py::array_t<int32_t> ctl({ticks, blocks});
  auto w = ctl.mutable_unchecked<2>();
  for (py::ssize_t b = 0; b < blocks; ++b)
    for (py::ssize_t k = 0; k < ticks; ++k)
      w(k, b) = log.controller[static_cast<std::size_t>(b)][static_cast<std::size_t>(k)];
  o["controllers"] = ctl;
  o["position"] = vec3_rows(log.position);
  o["reference"] = vec3_rows(log.reference);
  o["velocity"] = vec3_rows(log.velocity);
  o["command"] = vec3_rows(log.command);
  o["reference_acceleration"] = copy_of(log.reference_acceleration);
  o["violation"] = copy_of(log.violation);
  o["velocity_ratio"] = copy_of(log.velocity_ratio);
  o["acceleration_ratio"] = copy_of(log.acceleration_ratio);
  return o;
}

/// `epc simulate` through compiler::simulate(), the call the CLI makes, on a circle, a
/// back-and-forth line or a CSV reference, under the exact MPC or a database; the figures it
/// prints, and for a database flight the tick log.
py::dict simulate(const std::string& config, py::object database, const std::string& trajectory,
                  double radius, double speed, double length, double segment_time, double duration,
                  const std::string& plant, std::uint64_t seed, const py::object& reference) {
  using namespace epc::compiler;
  SimulateOptions o;
  o.config = config;
  o.trajectory = trajectory;
  o.radius = radius;
  o.speed = speed;
  o.length = length;
  o.segment_time = segment_time;
  o.duration = duration;
  o.plant = plant;
  o.seed = seed;
  if (py::isinstance<Reference>(reference)) {
    const Reference& r = reference.cast<const Reference&>();
    o.reference = r.traj;
    o.reference_name = r.name;
  } else if (!reference.is_none() && !py::str(reference).cast<std::string>().empty()) {
    o.reference_name = py::str(reference).cast<std::string>();
    o.reference = std::make_shared<CsvTrajectory>(CsvTrajectory::load(o.reference_name));
  }
  if (database.is_none()) {
  } else if (py::isinstance<py::str>(database) || py::hasattr(database, "__fspath__")) {
    o.database = py::str(database).cast<std::string>();
  } else {
    o.flown = database.cast<std::shared_ptr<Database>>();
  }
  SimulateResult r;
  {
    py::gil_scoped_release release;
    r = compiler::simulate(o);
  }
  if (!r.error.empty()) {
    if (r.usage) throw py::value_error(r.error);
    throw Error(r.error);
  }
  py::dict out;
  out["plant"] = r.plant;
  out["rate_hz"] = 1.0 / r.period;
  if (r.mode == SimulateMode::kExact) {
    const FlightExperience& f = r.exact;
    out["controller"] = "exact MPC";
    out["ticks"] = f.ticks;
    out["qp_failures"] = f.qp_failures;
    out["qp_iterations"] = f.qp_iterations;
    out["active_sets"] = r.active_sets;
    out["tracking_rms"] = std::sqrt(f.tracking_sq_sum / static_cast<double>(f.ticks));
    out["max_abs_velocity"] = vec3(f.max_abs_velocity);
    out["saturated_steps"] = f.saturated_steps;
    return out;
  }
  const EvaluationResult& e = r.evaluation;
  out["controller"] = "database";
  out["queries"] = e.queries;
  out["hits"] = e.hits;
  out["coverage"] = e.coverage();
  out["fallbacks"] = e.fallbacks;
  out["last_resort"] = e.last_resort;
  out["rejected"] = e.rejected;
  out["mean_candidates"] = e.mean_candidates();
  out["p99_candidates"] = e.candidates_quantile(0.99);
  out["tracking_rms"] = e.tracking_rms;
  out["max_abs_velocity"] = vec3(e.max_abs_velocity);
  out["log"] = tick_log(r.logs.front());
  return out;
}

// ---- experiments ----------------------------------------------------------------------

/// `epc experiment FILE [--database ID=PATH ...]` through compiler::run_experiment(), the call
/// the CLI makes, with every flight's figures and time series.
py::dict experiment(const std::string& file, const std::map<std::string, std::string>& databases) {
  using namespace epc::compiler;
  ExperimentOptions options;
  options.file = file;
  for (const auto& [id, path] : databases) options.databases.push_back(id + "=" + path);
  ExperimentResult result;
  {
    py::gil_scoped_release release;
    result = run_experiment(options);
  }
  if (result.exit_code != 0) {
    if (result.usage) throw py::value_error(result.error);
    throw Error(result.error);
  }
  const ExperimentSpec& spec = result.spec;
  const std::vector<FlightRecord>& records = result.records;
  py::dict o;
  o["title"] = spec.title;
  o["table"] = result.table;
  py::list flights;
  for (const FlightRecord& r : records) {
    py::dict f;
    f["controller"] = r.controller;
    f["reference"] = r.reference;
    f["ticks"] = r.ticks;
    f["flown_s"] = r.flown_s;
    f["diverged"] = r.diverged;
    f["diverged_at"] = r.diverged_at;
    f["mae"] = vec3(r.mae);
    f["max_error"] = r.max_error;
    f["max_abs_velocity"] = vec3(r.max_abs_velocity);
    f["max_tilt"] = r.max_tilt;
    f["saturated_fraction"] = r.saturated_fraction;
    f["rise_time"] = r.rise_time;
    f["overshoot"] = r.overshoot;
    f["violation_ticks"] = r.violation_ticks;
    f["max_violation"] = r.max_violation;
    f["mean_margin"] = r.mean_margin;
    f["max_margin"] = r.max_margin;
    f["mean_perturbation"] = r.mean_perturbation;
    py::dict st;
    st["ticks"] = r.stats.ticks;
    st["qp_solves"] = r.stats.qp_solves;
    st["qp_failures"] = r.stats.qp_failures;
    st["hits"] = r.stats.hits;
    st["fallbacks"] = r.stats.fallbacks;
    st["max_deviation"] = r.stats.max_deviation;
    st["compared"] = r.stats.compared;
    st["candidates"] = r.stats.candidates;
    st["tick_us"] = copy_of(r.stats.tick_us);
    f["stats"] = st;
    f["t"] = copy_of(r.t);
    f["position"] = vec3_rows(r.p);
    f["reference_position"] = vec3_rows(r.p_ref);
    f["roll"] = copy_of(r.roll);
    f["pitch"] = copy_of(r.pitch);
    f["yaw"] = copy_of(r.yaw);
    flights.append(f);
  }
  o["flights"] = flights;
  return o;
}

// ---- exploration ----------------------------------------------------------------------

/// The exploration layer of `epc build` (report Alg. 3): the config's trajectory families flown
/// and merged in order (Exploration), pruned to the exploration's bound per table, with the plant
/// and feedforward recorded so that replays fly the database as it was built.
std::shared_ptr<Database> explore(const std::string& config, std::uint64_t seed, int threads,
                                  const std::string& output) {
  using namespace epc::compiler;
  if (threads < 1) throw py::value_error("threads: expected an integer >= 1");
  const BuildConfig cfg = load_build_config(config);
  ExplorationSettings settings = cfg.settings;
  settings.seed = seed;
  DatabaseData base = database_data(cfg.project.vehicle, cfg.project.problem);
  base.name = cfg.project.problem.model;
  DatabaseData data;
  {
    py::gil_scoped_release release;
    Exploration ex(base, interleave(cfg.trajectories), make_plants(cfg), settings);
    while (ex.step(threads, 4 * threads)) {
    }
    data = ex.finish();
  }
  record_plant(cfg.plant, data);
  record_feedforward(cfg.project.problem.feedforward, data);
  if (!output.empty()) {
    std::string error;
    if (!io::write_artifact(output, {data}, &error)) throw Error(error);
  }
  std::string error;
  std::unique_ptr<Database> db = Database::create(std::move(data), &error);
  if (!db) throw Error(config + ": " + error);
  return db;
}

// ---- builds ---------------------------------------------------------------------------

py::dict size_point_dict(const compiler::SizePoint& p) {
  py::dict d;
  d["per_table"] = p.per_table;
  d["controllers"] = p.controllers;
  d["bytes"] = p.bytes;
  d["coverage"] = p.coverage();
  return d;
}

/// `epc build` through compiler::build_databases(), the call the CLI makes: the same artifact
/// bytes, the same errors (the CLI's message after its "epc build: ").
py::dict build(compiler::BuildOptions o) {
  compiler::BuildResult r;
  {
    py::gil_scoped_release release;
    r = compiler::build_databases(o);
  }
  if (r.exit_code != 0) throw Error(r.error);
  py::dict d;
  d["output"] = r.output;
  d["name"] = r.database.name;
  d["stop_reason"] = r.stop_reason;
  py::list controllers;
  for (const ControllerTableData& t : r.database.tables) controllers.append(t.entries());
  d["controllers"] = controllers;
  d["trajectories"] = r.figures.trajectories;
  d["ticks"] = r.figures.ticks;
  d["explore_seconds"] = r.figures.explore_seconds;
  d["refine_seconds"] = r.figures.refine_seconds;
  d["total_seconds"] = r.figures.total_seconds;
  d["threads"] = r.figures.threads;
  py::dict statistics;
  for (const auto& s : r.databases.front().statistics) statistics[py::str(s.first)] = s.second;
  d["statistics"] = statistics;
  d["inner"] = r.has_inner ? py::object(py::str(r.inner.database.name)) : py::object(py::none());
  d["evaluated"] = r.evaluated;
  if (r.evaluated) {
    py::dict e;
    e["file"] = r.evaluation_file;
    e["coverage"] = r.evaluation.coverage();
    e["coverage_ci"] = py::make_tuple(r.interval.low, r.interval.high);
    e["trajectories"] = r.interval.trajectories;
    e["queries"] = r.evaluation.queries;
    e["hits"] = r.evaluation.hits;
    e["fallbacks"] = r.evaluation.fallbacks;
    e["set"] = r.evaluation_set;
    e["shared"] = r.shared;
    py::list curve;
    for (const compiler::SizePoint& p : r.size_curve) curve.append(size_point_dict(p));
    e["size_curve"] = curve;
    d["evaluation"] = e;
  } else {
    d["evaluation"] = py::none();
  }
  return d;
}

/// `epc merge` through compiler::merge_databases(), the call the CLI makes.
py::dict merge(const compiler::MergeOptions& o) {
  compiler::MergeResult r;
  {
    py::gil_scoped_release release;
    r = compiler::merge_databases(o);
  }
  if (r.exit_code != 0) throw Error(r.error);
  py::dict d;
  d["output"] = o.output;
  d["inputs"] = r.inputs;
  py::dict controllers;
  for (const DatabaseData& db : r.databases) {
    long n = 0;
    for (const ControllerTableData& t : db.tables) n += static_cast<long>(t.entries());
    controllers[py::str(db.name)] = n;
  }
  d["controllers"] = controllers;
  return d;
}

// ---- reports --------------------------------------------------------------------------

py::object json_value(const std::string& text) {
  return py::module_::import("json").attr("loads")(text);
}

/// The replay of `epc report` through compiler::report_artifact(), the call the CLI makes,
/// without its files, and the parts of its run in report.json that the compiler library
/// computes: summary, markov, misses and the figures of every trajectory, with every tick log.
// What epc.report takes beyond the artifact and the set: the CLI's options of the same names.
struct PyReportOptions {
  std::string config, strategy = "markov", name, compare, compare_strategy, save_grown;
  int threads = 1;
  bool grow = false, from_empty = false;
  long max_controllers = 0;
  double add_latency = 0.0;
  int anticipate = 0, anticipate_substeps = 1, perturb = 0;
  std::vector<double> perturb_sigma;
};

py::dict report(const std::string& artifact, const std::string& eval_file,
                const PyReportOptions& p) {
  using namespace epc::compiler;
  QueryOptions query;
  if (!parse_report_strategy(p.strategy, query))
    throw py::value_error("strategy: expected markov, scan, last-use, eform or uncached, got '" +
                          p.strategy + "'");
  if (p.threads < 1) throw py::value_error("threads: expected an integer >= 1");
  if (p.max_controllers < 0) throw py::value_error("max_controllers: expected an integer >= 0");
  ReportOptions o;
  o.database = artifact;
  o.eval = eval_file;
  o.config = p.config;
  o.strategy = p.strategy;
  o.name = p.name;
  o.threads = p.threads;
  o.compare = p.compare;
  o.compare_strategy = p.compare_strategy;
  o.grow = p.grow;
  o.from_empty = p.from_empty;
  o.max_controllers = p.max_controllers;
  o.add_latency = p.add_latency;
  o.save_grown = p.save_grown;
  o.anticipate = p.anticipate;
  o.anticipate_substeps = p.anticipate_substeps;
  o.perturb = p.perturb;
  o.perturb_sigma = p.perturb_sigma;
  o.figures = false;  // no output folder: the runs only
  ReportResult r;
  struct RunJson {
    std::string summary, markov, misses;
    std::vector<std::string> per;
  };
  std::vector<RunJson> runs;
  {
    py::gil_scoped_release release;
    r = report_artifact(o);
    if (r.exit_code == 0)
      for (const ReportRun& run : r.runs) {
        RunJson j;
        j.summary = to_json(run.total, 0);
        j.markov = markov_json(*run.db, run.logs, 0);
        // A grown run's tick logs name the controllers of each moment's snapshot, so it has
        // no miss explanations (as in report.json).
        if (run.growth_json.empty()) j.misses = misses_json(MissAnalysis(*run.db), run.logs, 0);
        for (const TrajectoryLog& log : run.logs) j.per.push_back(to_json(figures_of(log), 0));
        runs.push_back(std::move(j));
      }
  }
  if (r.exit_code != 0) {
    if (r.usage) throw py::value_error(r.error);
    throw Error(r.error);
  }
  auto run_dict = [&](std::size_t k) {
    const ReportRun& run = r.runs[k];
    const RunJson& j = runs[k];
    const DatabaseData& subject = run.db->data();
    py::dict d;
    d["label"] = run.label;
    d["artifact"] = run.artifact;
    d["evaluation"] = r.evaluation;
    d["plant"] = r.plant;
    d["strategy"] = run.strategy;
    d["database"] = subject.name;
    d["model"] = subject.model;
    d["inner_database"] = run.inner ? py::object(py::str(run.inner->data().name)) : py::none();
    d["controllers"] = run.controllers;
    d["summary"] = json_value(j.summary);
    d["markov"] = json_value(j.markov);
    d["misses"] = j.misses.empty() ? py::object(py::none()) : json_value(j.misses);
    d["growth"] = run.growth_json.empty() ? py::object(py::none()) : json_value(run.growth_json);
    py::list trajectories, tick_logs;
    for (std::size_t i = 0; i < run.logs.size(); ++i) {
      trajectories.append(json_value(j.per[i]));
      tick_logs.append(tick_log(run.logs[i]));
    }
    d["trajectories"] = trajectories;
    d["logs"] = tick_logs;
    return d;
  };
  py::dict d = run_dict(0);
  d["artifact"] = artifact;
  d["strategy"] = p.strategy;
  d["comparison"] = r.runs.size() > 1 ? py::object(run_dict(1)) : py::object(py::none());
  return d;
}

// ---- validation -----------------------------------------------------------------------

const char* verdict_word(compiler::Verdict v) {
  switch (v) {
    case compiler::Verdict::kValid:
      return "valid";
    case compiler::Verdict::kInvalid:
      return "invalid";
    default:
      return "unusable";
  }
}

py::object finite_or_none(double v) {
  return std::isfinite(v) ? py::object(py::float_(v)) : py::none();
}

/// `epc validate --json`'s document for the same arguments.
py::dict validate(const std::string& path, const std::string& config, int samples,
                  std::uint64_t seed) {
  if (samples < 0) throw py::value_error("samples: expected an integer >= 0");
  compiler::ValidateOptions options;
  options.samples = samples;
  options.seed = seed;
  compiler::ValidationReport report;
  bool config_ok = true;
  if (!config.empty()) {
    try {
      options.expected_databases = compiler::config_databases(config);
      options.expected_hash_source = config;
    } catch (const std::exception& e) {
      report.file = path;
      report.verdict = compiler::Verdict::kUnusable;
      report.error = std::string("--config: ") + e.what();
      config_ok = false;
    }
  }
  if (config_ok) {
    py::gil_scoped_release release;
    report = compiler::validate_artifact(path, options);
  }
  py::dict o;
  o["file"] = report.file;
  o["valid"] = report.valid();
  o["verdict"] = verdict_word(report.verdict);
  o["exit_code"] = report.exit_code();
  if (!report.error.empty()) o["error"] = report.error;
  py::list checks;
  for (const compiler::CheckResult& c : report.checks) {
    py::dict d;
    d["name"] = c.name;
    d["passed"] = c.passed;
    d["skipped"] = c.skipped;
    d["checked"] = c.checked;
    d["failed"] = c.failed;
    if (c.worst.present) {
      py::dict w;
      w["database"] = c.worst.database;
      w["table"] = c.worst.table;
      w["entry"] = c.worst.entry;
      w["value"] = finite_or_none(c.worst.value);
      w["limit"] = finite_or_none(c.worst.limit);
      w["detail"] = c.worst.detail;
      d["worst"] = w;
    } else {
      d["worst"] = py::none();
    }
    d["message"] = c.message;
    checks.append(d);
  }
  o["checks"] = checks;
  py::list dbs;
  for (const compiler::DatabaseSummary& s : report.databases) {
    py::dict d;
    d["name"] = s.name;
    d["model"] = s.model;
    d["vehicle"] = s.vehicle;
    d["problem_hash"] = s.hash;
    d["tables"] = s.tables;
    d["entries"] = s.entries;
    d["oriented"] = s.oriented;
    dbs.append(d);
  }
  o["databases"] = dbs;
  return o;
}

/// The per-table arrays exposed as read-only views: name, docstring, getter.
struct TableView {
  const char* name;
  const char* doc;
  std::function<py::array(py::object)> get;
};

template <class T>
std::function<py::array(py::object)> field_view(const std::vector<T> ControllerTableData::*field) {
  return [field](py::object self) { return view(self.cast<const Table&>().data().*field, self); };
}

std::vector<TableView> table_views() {
  using D = ControllerTableData;
  return {
      {"mirror", "(table_rows,) int32: the mirror row of each row; empty if not symmetric.",
       field_view(&D::mirror)},
      {"active_offsets", "(entries + 1,) int64: entry e's rows are active_rows[off[e]:off[e+1]].",
       field_view(&D::active_offsets)},
      {"active_rows", "int32: the active rows of every entry, table-local, law order.",
       field_view(&D::active_rows)},
      {"matrix_offsets", "(entries + 1,) int64: entry e's M_a starts at matrices[off[e]].",
       field_view(&D::matrix_offsets)},
      {"matrices", "float64: M_a of every entry, na x na column-major, concatenated.",
       field_view(&D::matrices)},
      {"witness_block", "(entries,) int32: the block instance each entry was created on.",
       field_view(&D::witness_block)},
      {"witness_mirrored", "(entries,) int8: the orientation it was seen in.",
       field_view(&D::witness_mirrored)},
      {"visits", "(oriented,) int64: visits per oriented controller.", field_view(&D::visits)},
      {"importance", "(oriented,) float64: importance per oriented controller.",
       field_view(&D::importance)},
      {"phi_from", "int32: transitions Phi, from (sorted by (from, to)).",
       field_view(&D::phi_from)},
      {"phi_to", "int32: transitions Phi, to.", field_view(&D::phi_to)},
      {"phi_count", "int64: transitions Phi, counts (> 0).", field_view(&D::phi_count)},
      {"omega_offsets", "(oriented + 1,) int64: Markov ordering offsets.",
       field_view(&D::omega_offsets)},
      {"omega", "int32: successors of o, omega[off[o]:off[o+1]], most frequent first.",
       field_view(&D::omega)},
      {"cold_order", "(oriented,) int32: every oriented controller, most visited first.",
       field_view(&D::cold_order)},
  };
}

}  // namespace
}  // namespace epc::python

PYBIND11_MODULE(_core, m) {
  using namespace epc;
  using namespace epc::python;
  m.doc() =
      "epc: controller databases of Experience-driven Predictive Control from Python.\n\n"
      "load() reads an artifact; Database.workspace() queries it as the onboard runtime does;\n"
      "simulate() flies a reference through the compiler library; validate() is epc validate.";

  // Files, configs and artifacts that cannot be used raise epc.EpcError (a RuntimeError).
  static PyObject* error_type =
      py::register_exception<Error>(m, "EpcError", PyExc_RuntimeError).ptr();
  m.attr("EpcError").attr("__doc__") =
      "A file, config or artifact that cannot be used; the message is the one the CLI prints.";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const compiler::ConfigError& e) {
      PyErr_SetString(error_type, e.what());
    } catch (const compiler::CsvError& e) {
      PyErr_SetString(error_type, e.what());
    }
  });

  py::enum_<QueryStatus>(
      m, "QueryStatus",
      "What answered a tick (epc::QueryStatus, runtime/include/epc/db/query.hpp).")
      .value("DATABASE", QueryStatus::kDatabase, "every block answered by a stored controller")
      .value("FALLBACK", QueryStatus::kFallback, "at least one block answered by a solve")
      .value("LAST_RESORT", QueryStatus::kLastResort, "a block used the clipped unconstrained law")
      .value("REJECTED_INPUT", QueryStatus::kRejectedInput,
             "parameters of the wrong size, non-finite or beyond the limits");

  py::class_<TickResult>(m, "QueryResult", "What one tick of Workspace.query returned.")
      .def_property_readonly(
          "u", [](const TickResult& r) { return r.u; }, "First-step command u0 (nu,), float64.")
      .def_property_readonly("status", [](const TickResult& r) { return r.r.status; })
      .def_property_readonly("candidates_checked",
                             [](const TickResult& r) { return r.r.candidates_checked; })
      .def_property_readonly("blocks_hit", [](const TickResult& r) { return r.r.blocks_hit; })
      .def_property_readonly("blocks", [](const TickResult& r) { return r.r.blocks; })
      .def_property_readonly("blocks_found_by_solve",
                             [](const TickResult& r) { return r.r.blocks_found_by_solve; })
      .def_property_readonly("blocks_solved", [](const TickResult& r) { return r.r.blocks_solved; })
      .def_property_readonly("blocks_soft", [](const TickResult& r) { return r.r.blocks_soft; })
      .def_property_readonly("solves", [](const TickResult& r) { return r.r.solves; })
      .def_property_readonly("solve_iterations",
                             [](const TickResult& r) { return r.r.solve_iterations; })
      .def_property_readonly("fallback_iterations",
                             [](const TickResult& r) { return r.r.fallback_iterations; })
      .def_property_readonly("clamped_bounds",
                             [](const TickResult& r) { return r.r.clamped_bounds; })
      .def_property_readonly(
          "rejected_field",
          [](const TickResult& r) -> py::object {
            return r.r.rejected_field ? py::object(py::str(r.r.rejected_field)) : py::none();
          },
          "For REJECTED_INPUT: which parameter field was bad; None otherwise.")
      .def_property_readonly(
          "controllers", [](const TickResult& r) { return copy_of(r.controllers); },
          "Oriented controller each block used (blocks,), int32; -1 for a solve or fallback.")
      .def("__repr__", [](const TickResult& r) {
        return std::string("<epc.QueryResult ") + to_string(r.r.status) + ", " +
               std::to_string(r.r.candidates_checked) + " candidates>";
      });

  py::class_<Table> table(
      m, "Table",
      "One table of controllers (a class of identical blocks). Array properties are read-only "
      "numpy views of the loaded database, no copy.");
  table.def_property_readonly("index", [](const Table& t) { return t.t; })
      .def_property_readonly("table_rows", [](const Table& t) { return t.data().table_rows; })
      .def_property_readonly("table_vars", [](const Table& t) { return t.data().table_vars; })
      .def_property_readonly("symmetric", [](const Table& t) { return t.data().symmetric(); })
      .def_property_readonly("entries", [](const Table& t) { return t.data().entries(); })
      .def_property_readonly(
          "oriented", [](const Table& t) { return t.data().oriented(); },
          "Oriented controllers: 2 entries for a sign-symmetric table.")
      .def_property_readonly("candidate_budget",
                             [](const Table& t) { return t.db->candidate_budget(t.t); })
      .def_property_readonly("cold_budget", [](const Table& t) { return t.db->cold_budget(t.t); });
  for (const auto& [name, doc, get] : table_views()) table.def_property_readonly(name, get, doc);
  table
      .def_property_readonly(
          "witness_theta",
          [](py::object self) {
            const Table& t = self.cast<const Table&>();
            const py::ssize_t n = t.db->layout().theta_size();
            return view(t.data().witness_theta.data(), {t.data().entries(), n}, self);
          },
          "(entries, theta_size) float64: the stacked [r, c, uref] of each entry's witness tick.")
      .def_property_readonly(
          "witness_bounds",
          [](py::object self) {
            const Table& t = self.cast<const Table&>();
            const py::ssize_t n = t.db->layout().bound_size();
            return view(t.data().witness_bounds.data(), {t.data().entries(), n}, self);
          },
          "(entries, bound_size) float64: the stacked [gx, gu] of each entry's witness tick.")
      .def_property_readonly(
          "importance_order",
          [](py::object self) {
            const Table& t = self.cast<const Table&>();
            return view(t.db->importance_order(t.t), self);
          },
          "(oriented,) int: oriented controllers by decreasing importance (Alg. 1's scan).")
      .def(
          "active_set",
          [](const Table& t, long o) {
            if (o < 0 || o >= t.data().oriented())
              throw py::index_error("oriented controller " + std::to_string(o) + " of table " +
                                    std::to_string(t.t) + ": expected 0.." +
                                    std::to_string(t.data().oriented() - 1));
            const ControllerView c = t.db->controller(t.t, static_cast<int>(o));
            py::array_t<int32_t> rows(c.rows.size);
            for (int i = 0; i < c.rows.size; ++i)
              rows.mutable_at(i) =
                  c.mirrored ? t.data().mirror[static_cast<std::size_t>(c.rows[i])] : c.rows[i];
            return rows;
          },
          py::arg("o"),
          "Active rows (table-local, law order) of oriented controller o, mirror applied for the "
          "mirror image o = 2e + 1 of a symmetric table. A new int32 array.")
      .def(
          "M",
          [](py::object self, long e) {
            const Table& t = self.cast<const Table&>();
            const ControllerTableData& d = t.data();
            if (e < 0 || e >= d.entries())
              throw py::index_error("entry " + std::to_string(e) + " of table " +
                                    std::to_string(t.t) + ": expected 0.." +
                                    std::to_string(d.entries() - 1));
            const auto ue = static_cast<std::size_t>(e);
            const py::ssize_t na = d.active_offsets[ue + 1] - d.active_offsets[ue];
            const double* p = d.matrices.data() + d.matrix_offsets[ue];
            static const double empty = 0.0;
            py::array a(py::dtype::of<double>(), {na, na},
                        {py::ssize_t{8}, static_cast<py::ssize_t>(8 * na)}, na ? p : &empty, self);
            py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
            return a;
          },
          py::arg("e"),
          "M_a = (Gamma_a H^-1 Gamma_a')^-1 of entry e as a read-only (na, na) view (Fortran "
          "order, as stored).")
      .def(
          "transition_matrix",
          [](const Table& t) {
            const ControllerTableData& d = t.data();
            const py::ssize_t n = d.oriented();
            py::array_t<int64_t> a({n, n});
            std::memset(a.mutable_data(), 0, sizeof(int64_t) * static_cast<std::size_t>(n * n));
            auto w = a.mutable_unchecked<2>();
            for (std::size_t k = 0; k < d.phi_count.size(); ++k)
              w(d.phi_from[k], d.phi_to[k]) = d.phi_count[k];
            return a;
          },
          "Dense Phi (oriented, oriented) int64: [from, to] = transitions counted. A new array.")
      .def("__repr__", [](const Table& t) {
        return "<epc.Table " + std::to_string(t.t) + ": " + std::to_string(t.data().entries()) +
               " entries, " + std::to_string(t.data().table_rows) + " rows>";
      });

  py::class_<Database, std::shared_ptr<Database>>(
      m, "Database",
      "An immutable controller database (epc::Database), shared by any number of workspaces.")
      .def_property_readonly("name", [](const Database& d) { return d.data().name; })
      .def_property_readonly("model", [](const Database& d) { return d.data().model; })
      .def_property_readonly("vehicle", [](const Database& d) { return d.data().vehicle_name; })
      .def_property_readonly("nx", [](const Database& d) { return d.layout().nx; })
      .def_property_readonly("nu", [](const Database& d) { return d.layout().nu; })
      .def_property_readonly("N", [](const Database& d) { return d.layout().N; })
      .def_property_readonly("mx", [](const Database& d) { return d.layout().mx; })
      .def_property_readonly("mu", [](const Database& d) { return d.layout().mu; })
      .def_property_readonly("theta_size",
                             [](const Database& d) { return d.layout().theta_size(); })
      .def_property_readonly("bound_size",
                             [](const Database& d) { return d.layout().bound_size(); })
      .def_property_readonly(
          "parameter_size", [](const Database& d) { return Slices(d).total; },
          "Length of a stacked parameter vector [r, c, uref, gx, gu].")
      .def_property_readonly(
          "parameter_slices",
          [](const Database& d) {
            const Slices s(d);
            py::dict o;
            int at = 0;
            const std::pair<const char*, int> fields[] = {
                {"r", s.r}, {"c", s.c}, {"uref", s.uref}, {"gx", s.gx}, {"gu", s.gu}};
            for (const auto& [name, n] : fields) {
              o[name] = py::slice(at, at + n, 1);
              at += n;
            }
            return o;
          },
          "Where r (N nx), c (nx), uref (N nu), gx (mx) and gu (mu) lie in a parameter vector.")
      .def_property_readonly(
          "blocks", [](const Database& d) { return d.blocks().blocks.size(); },
          "Independent blocks of the condensed QP.")
      .def_property_readonly(
          "tables",
          [](const std::shared_ptr<Database>& d) {
            std::vector<Table> out;
            for (int t = 0; t < static_cast<int>(d->data().tables.size()); ++t)
              out.push_back(Table{d, t});
            return out;
          },
          "The tables, in the order the decomposition numbers them.")
      .def_property_readonly("controllers", &Database::controllers,
                             "Oriented controllers over all tables.")
      .def_property_readonly(
          "problem_hash",
          [](const Database& d) { return compiler::inspect_database(d.data()).hash; })
      .def_property_readonly(
          "statistics",
          [](const Database& d) {
            py::dict o;
            for (const auto& [k, v] : d.data().statistics) o[py::str(k)] = v;
            return o;
          },
          "The build statistics recorded in the artifact.")
      .def_property_readonly(
          "safe_input",
          [](py::object self) { return view(self.cast<const Database&>().safe_input(), self); })
      .def_property_readonly(
          "input_lower",
          [](py::object self) { return view(self.cast<const Database&>().input_lower(), self); })
      .def_property_readonly(
          "input_upper",
          [](py::object self) { return view(self.cast<const Database&>().input_upper(), self); })
      .def_property_readonly(
          "H", [](py::object self) { return view(self.cast<const Database&>().mpc().H(), self); },
          "Condensed Hessian (N nu, N nu), read-only view.")
      .def_property_readonly(
          "Gamma",
          [](py::object self) { return view(self.cast<const Database&>().mpc().Gamma(), self); },
          "Condensed constraint matrix (m, N nu), read-only view.")
      .def(
          "nominal_parameters",
          [](const Database& d) {
            const MpcParameters p = MpcParameters::nominal(d.data().problem);
            const Slices s(d);
            py::array_t<double> x(s.total);
            double* w = x.mutable_data();
            for (const Vec* v : {&p.r, &p.c, &p.uref, &p.gx, &p.gu}) {
              std::memcpy(w, v->data(), sizeof(double) * static_cast<std::size_t>(v->size()));
              w += v->size();
            }
            return x;
          },
          "Zero reference, c and uref with the nominal bounds: a parameter vector "
          "(parameter_size,).")
      .def(
          "info",
          [](const Database& d) { return inspection_dict(compiler::inspect_database(d.data())); },
          "What `epc inspect --json` shows of this database (one entry of its 'databases').")
      .def(
          "workspace",
          [](const std::shared_ptr<Database>& d, const std::string& order, const std::string& form,
             const std::string& miss, const std::string& warm_start, int candidate_budget,
             int cold_budget, int max_candidates) {
            return std::make_unique<Workspace>(
                d, query_options(*d, order, form, miss, warm_start, candidate_budget, cold_budget,
                                 max_candidates));
          },
          py::arg("order") = "markov", py::arg("form") = "compact", py::arg("miss") = "solve",
          py::arg("warm_start") = "nearest", py::arg("candidate_budget") = -1,
          py::arg("cold_budget") = -1, py::arg("max_candidates") = 0,
          "A query workspace (epc::QueryWorkspace) with its options (epc::QueryOptions): order "
          "'markov' | 'scan' | 'last_use', form 'compact' | 'eform' | 'uncached', miss 'solve' | "
          "'soft', "
          "warm_start 'nearest' | 'most_probable' | 'cold', budgets -1 = the database's, 0 = none. "
          "One per control thread; allocates here, never in query.")
      .def("__repr__", [](const Database& d) {
        return "<epc.Database '" + d.data().name + "': " + d.data().model + ", " +
               std::to_string(d.data().tables.size()) + " tables, " +
               std::to_string(d.controllers()) + " controllers>";
      });

  py::class_<Workspace>(m, "Workspace",
                        "Per-thread query state: the previous controller of each block (Markov "
                        "order), warm starts, scratch. Sized once from its database.")
      .def_property_readonly("database", [](const Workspace& w) { return w.shared(); })
      .def_property_readonly("parameter_size", &Workspace::parameter_size)
      .def_property_readonly(
          "controllers",
          [](const Workspace& w) {
            return copy_of(std::vector<int32_t>(w.controllers().begin(), w.controllers().end()));
          },
          "Oriented controller each block used on the last tick (-1: solve or fallback).")
      .def("reset", &Workspace::reset, "Forget the previous controllers and warm starts.")
      .def(
          "query",
          [](Workspace& w, const py::array_t<double, py::array::c_style | py::array::forcecast>& x,
             py::object out) {
            const double* params = parameters_of(x, w.parameter_size());
            TickResult r;
            if (out.is_none()) {
              r.u = py::array_t<double>(w.nu());
            } else {
              if (!py::isinstance<py::array_t<double>>(out))
                throw py::value_error("out: expected a float64 numpy array");
              r.u = py::reinterpret_borrow<py::array_t<double>>(out);
              if (r.u.ndim() != 1 || r.u.shape(0) != w.nu() ||
                  !(r.u.flags() & py::array::c_style) || !r.u.writeable())
                throw py::value_error("out: expected a writable contiguous float64 array of " +
                                      std::to_string(w.nu()) + " values");
            }
            r.r = w.query(params, r.u.mutable_data());
            r.controllers.assign(w.controllers().begin(), w.controllers().end());
            return r;
          },
          py::arg("parameters"), py::arg("out") = py::none(),
          "One tick (QueryWorkspace::query) on the stacked parameters [r, c, uref, gx, gu] "
          "(parameter_size,) float64. The command goes into `out` (nu,) when given (no "
          "allocation for it), else into a new array; returns a QueryResult.")
      .def(
          "query_batch",
          [](Workspace& w,
             const py::array_t<double, py::array::c_style | py::array::forcecast>& X) {
            if (X.ndim() != 2 || X.shape(1) != w.parameter_size())
              throw py::value_error("parameters: expected a 2-D array (K, " +
                                    std::to_string(w.parameter_size()) + ")");
            const py::ssize_t K = X.shape(0);
            const int B = w.blocks(), P = w.parameter_size();
            py::array_t<double> u({K, static_cast<py::ssize_t>(w.nu())});
            py::array_t<int32_t> status(K), candidates(K), hit(K);
            py::array_t<int32_t> controllers({K, static_cast<py::ssize_t>(B)});
            const double* x = X.data();
            double* pu = u.mutable_data();
            int32_t* ps = status.mutable_data();
            int32_t* pc = candidates.mutable_data();
            int32_t* ph = hit.mutable_data();
            int32_t* pk = controllers.mutable_data();
            {
              py::gil_scoped_release release;
              for (py::ssize_t k = 0; k < K; ++k) {
                const QueryResult r = w.query(x + k * P, pu + k * w.nu());
                ps[k] = static_cast<int32_t>(r.status);
                pc[k] = r.candidates_checked;
                ph[k] = r.blocks_hit;
                const std::vector<int>& c = w.controllers();
                for (int b = 0; b < B; ++b) pk[k * B + b] = c[static_cast<std::size_t>(b)];
              }
            }
            py::dict o;
            o["u"] = u;
            o["status"] = status;
            o["candidates_checked"] = candidates;
            o["blocks_hit"] = hit;
            o["controllers"] = controllers;
            return o;
          },
          py::arg("parameters"),
          "Ticks on the rows of a (K, parameter_size) array, in order, on this workspace's state "
          "(the same as K calls of query). Returns a dict of arrays: u (K, nu), status (K,) "
          "(QueryStatus values), candidates_checked (K,), blocks_hit (K,), controllers (K, "
          "blocks). The interpreter lock is released for the loop.");

  py::class_<Artifact, std::shared_ptr<Artifact>>(m, "Artifact",
                                                  "One artifact file and its databases.")
      .def_readonly("file", &Artifact::file)
      .def_readonly("bytes", &Artifact::bytes)
      .def_readonly("schema_version", &Artifact::schema_version)
      .def_readonly("generator", &Artifact::generator)
      .def_readonly("created_utc", &Artifact::created_utc)
      .def_property_readonly(
          "databases", [](const Artifact& a) { return a.databases; },
          "The databases, in file order.")
      .def("__len__", [](const Artifact& a) { return a.databases.size(); })
      .def(
          "__getitem__",
          [](const Artifact& a, py::object key) {
            if (py::isinstance<py::int_>(key)) {
              long i = key.cast<long>();
              const long n = static_cast<long>(a.databases.size());
              if (i < 0) i += n;
              if (i < 0 || i >= n)
                throw py::index_error(a.file + ": database index " +
                                      py::str(key).cast<std::string>() + " out of range (" +
                                      std::to_string(n) + " databases)");
              return a.databases[static_cast<std::size_t>(i)];
            }
            const std::string name = key.cast<std::string>();
            for (const auto& d : a.databases)
              if (d->data().name == name) return d;
            throw py::key_error(a.file + ": no database named '" + name + "'");
          },
          py::arg("key"), "A database by index or by name.")
      .def("info", &artifact_info, "What `epc inspect --json` prints, as a dict.")
      .def("__repr__", [](const Artifact& a) {
        return "<epc.Artifact '" + a.file + "': " + std::to_string(a.databases.size()) +
               " databases>";
      });

  py::class_<Reference>(m, "Reference",
                        "A reference trajectory of the compiler library (docs/trajectories.md).")
      .def_static(
          "csv",
          [](const py::object& path, double cutoff_hz) {
            compiler::CsvOptions o;
            o.cutoff_hz = cutoff_hz;
            const std::string p = py::str(path).cast<std::string>();
            return Reference{
                std::make_shared<compiler::CsvTrajectory>(compiler::CsvTrajectory::load(p, o)), p};
          },
          py::arg("path"), py::arg("cutoff_hz") = 0.0,
          "A CSV log (t, px, py, pz, optional derivatives and yaw), smoothed by the minimum-snap\n"
          "spline (cutoff_hz 0: min(1.5 Hz, rate / 10)). Raises EpcError naming file, line and\n"
          "column for a file that cannot be used.")
      .def_static(
          "samples",
          [](const py::array_t<double, py::array::c_style | py::array::forcecast>& t,
             const py::array_t<double, py::array::c_style | py::array::forcecast>& position,
             const py::object& yaw, const std::string& name, double cutoff_hz) {
            const py::ssize_t n = t.size();
            if (t.ndim() != 1 || position.ndim() != 2 || position.shape(0) != n ||
                position.shape(1) != 3)
              throw py::value_error("samples: expected t (n,) and position (n, 3)");
            py::array_t<double, py::array::c_style | py::array::forcecast> y;
            const bool has_yaw = !yaw.is_none();
            if (has_yaw) {
              y = yaw.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
              if (y.ndim() != 1 || y.shape(0) != n)
                throw py::value_error("samples: expected yaw (n,)");
            }
            // The samples as the CSV text they stand for, every number with 17 significant
            // digits (read back bit for bit): one reader, one smoothing, for files and arrays.
            std::string text = has_yaw ? "t,px,py,pz,yaw\n" : "t,px,py,pz\n";
            char buf[32];
            const double* tp = t.data();
            const double* pp = position.data();
            for (py::ssize_t k = 0; k < n; ++k) {
              std::snprintf(buf, sizeof buf, "%.17g", tp[k]);
              text += buf;
              for (int i = 0; i < 3; ++i) {
                std::snprintf(buf, sizeof buf, ",%.17g", pp[3 * k + i]);
                text += buf;
              }
              if (has_yaw) {
                std::snprintf(buf, sizeof buf, ",%.17g", y.data()[k]);
                text += buf;
              }
              text += '\n';
            }
            compiler::CsvOptions o;
            o.cutoff_hz = cutoff_hz;
            return Reference{std::make_shared<compiler::CsvTrajectory>(
                                 compiler::CsvTrajectory::parse(text, name, o)),
                             name};
          },
          py::arg("t"), py::arg("position"), py::arg("yaw") = py::none(),
          py::arg("name") = "samples", py::arg("cutoff_hz") = 0.0,
          "A reference from arrays: times t (n,) [s], positions (n, 3) [m] and optionally yaw\n"
          "(n,) [rad], read and smoothed exactly as the same numbers in a CSV log "
          "(Reference.csv):\n"
          "the same checks (at least 4 rows, time increasing, bounds), with `name` standing for\n"
          "the file in messages.")
      .def_static(
          "circle",
          [](double radius, double speed, double height, double duration) {
            if (!(radius > 0) || !(speed > 0) || !(duration > 0) || !std::isfinite(height))
              throw py::value_error("circle: expected radius, speed and duration > 0");
            return Reference{
                std::make_shared<compiler::CircleTrajectory>(radius, speed, height, duration),
                "circle"};
          },
          py::arg("radius") = 2.0, py::arg("speed") = 2.5, py::arg("height") = 1.0,
          py::arg("duration") = 20.0, "The circle epc simulate flies (radius [m], speed [m/s]).")
      .def_static(
          "line",
          [](double length, double segment_time, double duration) {
            if (!(length > 0) || !(segment_time > 0) || !(duration > 0))
              throw py::value_error("line: expected length, segment_time and duration > 0");
            return Reference{std::make_shared<compiler::BackAndForthLine>(
                                 Vec3(0, 0, 1), Vec3(length, 0, 0), segment_time, duration),
                             "line"};
          },
          py::arg("length") = 4.0, py::arg("segment_time") = 1.2, py::arg("duration") = 20.0,
          "The back-and-forth line epc simulate flies (along x at 1 m height).")
      .def_property_readonly(
          "duration", [](const Reference& r) { return r.traj->duration(); }, "[s]")
      .def_readonly("name", &Reference::name)
      .def("sample", &samples_of, py::arg("t"),
           "The reference at the times t [s] (a 1-D array, or a number: one row): a dict of\n"
           "position, velocity, acceleration, jerk, snap (n, 3) and yaw, yaw_rate, yaw_acc (n,).");

  py::class_<ParameterFormer>(m, "ParameterFormer",
                              "The parameters of one tick from the state estimate and a reference "
                              "(epc::compiler::TickParameters), with the database's feedforward.")
      .def(py::init<std::shared_ptr<Database>>(), py::arg("database"),
           "Raises ValueError for a model other than outer_loop or full_state.")
      .def_property_readonly("state_size", &ParameterFormer::state_size,
                             "6 (outer loop: position, velocity) or 12 (full state).")
      .def("form", &ParameterFormer::form, py::arg("x"), py::arg("reference"), py::arg("t"),
           "The parameter vector [r, c, uref, gx, gu] of the tick at time t [s] for the state\n"
           "estimate x (state_size,) along `reference`, as exploration and replay form it.\n"
           "Workspace.query takes it. Allocates the returned array.");

  m.def(
      "load",
      [](const py::object& path, bool eform_cache) {
        return load(py::str(path).cast<std::string>(), eform_cache);
      },
      py::arg("path"), py::arg("eform_cache") = false,
      "Loads the artifact at `path` (epc::io::read_artifact: header and dataset digests, schema,\n"
      "shapes, finiteness, every table, the problem and its hash) and builds every database\n"
      "(epc::Database::create). eform_cache also forms the report's cached E matrices (for\n"
      "Workspace form='eform'). Raises EpcError with the loader's message, the one `epc inspect`\n"
      "prints: '<file>: <HDF5 path>: <what was expected>'. Allocates; the GIL is held.");

  m.def("simulate", &simulate, py::arg("config"), py::arg("database") = py::none(),
        py::arg("trajectory") = "circle", py::arg("radius") = 2.0, py::arg("speed") = 2.5,
        py::arg("length") = 4.0, py::arg("segment_time") = 1.2, py::arg("duration") = 20.0,
        py::arg("plant") = "", py::arg("seed") = 0, py::arg("reference") = py::none(),
        "One closed-loop flight, as `epc simulate CONFIG` flies it: a circle (radius [m], speed\n"
        "[m/s]) or a back-and-forth line (length [m], segment_time [s]) for `duration` [s], or\n"
        "`reference` (a CSV path or a Reference) for its own duration, through the config's plant "
        "(or\n"
        "`plant`: rigid_body | double_integrator), under the exact MPC (database=None) or a\n"
        "database (an artifact path, whose first database flies, or a Database). Returns the\n"
        "figures epc simulate prints as a dict; a database flight adds 'log', the tick log as a\n"
        "dict of arrays (t, status, candidates, controllers (ticks, blocks), position, reference,\n"
        "velocity, command (ticks, 3), ...). Raises EpcError for a bad config or CSV file with\n"
        "the message the CLI prints.");

  m.def(
      "experiment",
      [](const py::object& file, const std::map<std::string, std::string>& databases) {
        return experiment(py::str(file).cast<std::string>(), databases);
      },
      py::arg("file"), py::arg("databases") = std::map<std::string, std::string>{},
      "`epc experiment FILE [--database ID=PATH ...]` (docs/experiments.md): every reference of\n"
      "the experiment file flown by every controller (exact MPC, database, PD) in the simulator.\n"
      "`databases` maps an epc controller's id to the artifact it queries. Returns 'title',\n"
      "'table' (the tables the CLI prints) and 'flights': per flight its figures, the\n"
      "controller's statistics ('stats': ticks, QP solves, hits, fallbacks, tick_us, ...) and\n"
      "its time series (t, position, reference_position (ticks, 3), roll, pitch, yaw), what\n"
      "--csv writes. Raises EpcError with the CLI's message for a file that cannot be used.");

  m.def(
      "explore",
      [](const py::object& config, std::uint64_t seed, int threads, const py::object& output) {
        return explore(py::str(config).cast<std::string>(), seed, threads,
                       output.is_none() ? std::string() : py::str(output).cast<std::string>());
      },
      py::arg("config"), py::arg("seed") = 0, py::arg("threads") = 1,
      py::arg("output") = py::none(),
      "The exploration of `epc build CONFIG --seed SEED --threads T` (report Alg. 3, through\n"
      "epc::compiler::Exploration): the config's trajectory families flown in closed loop, the\n"
      "exact QP solved every tick, every flight's active sets merged in trajectory order, each\n"
      "table pruned to max_controllers_per_table, Omega and the cold order computed. Returns the\n"
      "Database (and writes it to `output` as an artifact when given). Not the whole build: no\n"
      "refinement, byte budget, inner loop, evaluation, checkpoints or build statistics (the\n"
      "CLI's epc build puts those together); for a config without refinement, max_bytes and\n"
      "inner problem the tables equal epc build's. Raises EpcError for a config that does not "
      "load.");

  m.def(
      "build",
      [](const py::object& config, const py::object& output, int threads, std::uint64_t seed,
         const std::string& shard, const std::string& name, const std::vector<py::object>& refs,
         const py::object& grow, bool resume, const py::object& checkpoint, bool evaluate) {
        if (threads < 0) throw py::value_error("threads: expected an integer >= 0");
        compiler::BuildOptions o;
        o.config = py::str(config).cast<std::string>();
        o.output = py::str(output).cast<std::string>();
        o.threads = threads;
        o.seed = seed;
        o.shard = shard;
        o.name = name;
        for (const py::object& f : refs) o.references.push_back(py::str(f).cast<std::string>());
        if (!grow.is_none()) o.from = py::str(grow).cast<std::string>();
        o.resume = resume;
        if (!checkpoint.is_none()) o.checkpoint = py::str(checkpoint).cast<std::string>();
        o.evaluate = evaluate;
        return build(std::move(o));
      },
      py::arg("config"), py::arg("output"), py::arg("threads") = 0, py::arg("seed") = 0,
      py::arg("shard") = "0/1", py::arg("name") = "",
      py::arg("references") = std::vector<py::object>{}, py::arg("grow_from") = py::none(),
      py::arg("resume") = false, py::arg("checkpoint") = py::none(), py::arg("evaluate") = true,
      "`epc build CONFIG -o OUTPUT [--threads T] [--seed S] [--shard I/N] [--name N]\n"
      "[--add-references F ...] [--from A] [--resume] [--checkpoint C] [--no-evaluation]`\n"
      "through epc::compiler::build_databases(), the call the CLI makes: exploration (with\n"
      "checkpoints), refinement, byte budget, a cascaded build's inner loop, the artifact, the\n"
      "held-out evaluation and its size curve. The artifact has the bytes `epc build` writes for\n"
      "the same arguments (created_utc from SOURCE_DATE_EPOCH when set; threads 0: every core).\n"
      "Returns a dict: output, name, stop_reason, controllers (per table), trajectories, ticks,\n"
      "explore_seconds, refine_seconds, total_seconds, threads, statistics (the outer\n"
      "database's, as written), inner (the inner database's name or None), evaluated and\n"
      "evaluation (file, coverage, coverage_ci, trajectories, queries, hits, fallbacks, set,\n"
      "shared, size_curve; None without evaluation). Raises EpcError with the CLI's message\n"
      "(after its 'epc build: ' or 'epc: ') for input it refuses. Runs without the GIL; it is\n"
      "not interrupted by Ctrl-C (an interrupted CLI build resumes with resume=True).");

  m.def(
      "merge",
      [](const std::vector<py::object>& inputs, const py::object& output, int max_per_table) {
        if (max_per_table < 0) throw py::value_error("max_per_table: expected an integer >= 0");
        compiler::MergeOptions o;
        for (const py::object& f : inputs) o.inputs.push_back(py::str(f).cast<std::string>());
        o.output = py::str(output).cast<std::string>();
        o.max_per_table = max_per_table;
        return merge(o);
      },
      py::arg("inputs"), py::arg("output"), py::arg("max_per_table") = 0,
      "`epc merge INPUTS... -o OUTPUT [--max-per-table K]` through\n"
      "epc::compiler::merge_databases(), the call the CLI makes: the union of databases of the\n"
      "same problem (matched by name), entries deduplicated by active set, visits and Phi\n"
      "summed, Omega and the cold order recomputed; the artifact has `epc merge`'s bytes.\n"
      "Returns a dict: output, inputs, controllers (per database name). Raises EpcError with\n"
      "the CLI's message (after its 'epc merge: ') for inputs that cannot be merged.");

  m.def(
      "report",
      [](const py::object& artifact, const py::object& eval, const py::object& config,
         const std::string& strategy, const std::string& name, int threads,
         const py::object& compare, const py::object& compare_strategy, bool grow, bool from_empty,
         long max_controllers, double add_latency, const py::object& save_grown, int anticipate,
         int anticipate_substeps, int perturb, const std::vector<double>& perturb_sigma) {
        auto text = [](const py::object& x) {
          return x.is_none() ? std::string() : py::str(x).cast<std::string>();
        };
        PyReportOptions p;
        p.config = text(config);
        p.strategy = strategy;
        p.name = name;
        p.threads = threads;
        p.compare = text(compare);
        p.compare_strategy = text(compare_strategy);
        p.grow = grow;
        p.from_empty = from_empty;
        p.max_controllers = max_controllers;
        p.add_latency = add_latency;
        p.save_grown = text(save_grown);
        p.anticipate = anticipate;
        p.anticipate_substeps = anticipate_substeps;
        p.perturb = perturb;
        p.perturb_sigma = perturb_sigma;
        return report(py::str(artifact).cast<std::string>(), py::str(eval).cast<std::string>(), p);
      },
      py::arg("artifact"), py::arg("eval"), py::arg("config") = py::none(),
      py::arg("strategy") = "markov", py::arg("name") = "", py::arg("threads") = 1,
      py::arg("compare") = py::none(), py::arg("compare_strategy") = py::none(),
      py::arg("grow") = false, py::arg("from_empty") = false, py::arg("max_controllers") = 0,
      py::arg("add_latency") = 0.0, py::arg("save_grown") = py::none(), py::arg("anticipate") = 0,
      py::arg("anticipate_substeps") = 1, py::arg("perturb") = 0,
      py::arg("perturb_sigma") = std::vector<double>{},
      "The replay of `epc report ARTIFACT --eval EVAL [--config CONFIG] [--strategy S] [--name\n"
      "N] [--threads T] [--compare B.h5 | --compare-strategy S2] [--grow [--from-empty]\n"
      "[--max-controllers K] [--add-latency S] [--save-grown OUT.h5] [--anticipate J\n"
      "[--anticipate-substeps M]] [--perturb K --perturb-sigma S,...]]` without its report\n"
      "folder, through epc::compiler::report_artifact(), the call the CLI makes: the evaluation\n"
      "set (a YAML evaluation config, one reference CSV or a folder of CSVs) flown under the\n"
      "artifact's database (a cascaded artifact's outer database over its inner one) through\n"
      "the config's plant or the one the artifact records, frozen or growing in flight (Alg. 1,\n"
      "docs/growth.md). Returns a dict with the run's 'summary', 'markov', 'misses' (None for a\n"
      "grown run), 'growth' (None for a frozen one) and per-trajectory figures ('trajectories')\n"
      "as report.json has them (schema/report_v1.md; the summary without 'controllers', a key\n"
      "of its own here, and 'candidate_budget': see Table.candidate_budget), 'logs', the tick\n"
      "log of every trajectory, and 'comparison', the same dict for the compared run or None.\n"
      "Raises EpcError with the CLI's message for a file that cannot be used, ValueError for an\n"
      "option value.");

  m.def(
      "validate",
      [](const py::object& path, const py::object& config, int samples, std::uint64_t seed) {
        return validate(py::str(path).cast<std::string>(),
                        config.is_none() ? std::string() : py::str(config).cast<std::string>(),
                        samples, seed);
      },
      py::arg("path"), py::arg("config") = py::none(), py::arg("samples") = 200,
      py::arg("seed") = 0,
      "`epc validate PATH [--config CONFIG] [--samples K] [--seed S] --json` as a dict: file,\n"
      "valid, verdict ('valid' | 'invalid' | 'unusable'), exit_code (0 | 1 | 2), error, checks,\n"
      "databases. A file that is not usable is a verdict, not an exception.");
}
