#pragma once
// Shared by the export tests (docs/export.md, "Proof"): a small outer-loop database whose
// replay has hits and misses, recorded ticks, the tick and result files of harness.c, the C++
// runtime's answers to the same ticks, and their comparison.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/compiler/export/c_export.hpp"
#include "epc/compiler/trajectory.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"
#include "export/runtime_semantics.hpp"

namespace epc::test::exp {

/// One recorded tick: the query's parameters, and whether the workspace is reset first.
struct Tick {
  MpcParameters p;
  bool reset = false;
};

/// What one query answered (C export or C++ runtime).
struct Answer {
  Vec u0;
  int status = 0;
  int candidates = 0;
  int blocks_hit = 0;
  int fallback_iterations = 0;
  int clamped = 0;
  int rejected = -1;        ///< 0 r, 1 c, 2 uref, 3 gx, 4 gu, -1 none
  std::vector<int> used;    ///< controller per block, -1 after a miss
  std::uint32_t count = 0;  ///< target counter ticks of the query (0 on the host)
};

/// The default outer-loop database grown from six short flights: it covers the slow circles
/// and lines well and the fast, far-off ones of recorded_ticks() partly (hits and misses).
inline DatabaseData small_database_data() {
  using namespace compiler;
  const ProjectConfig cfg = load_project_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  DatabaseData d = database_data(cfg.vehicle, cfg.problem);
  d.name = "outer";
  DatabaseBuilder b(d);
  ClosedLoopOptions o;
  o.steps = 600;
  o.control_period = 0.01;
  std::vector<std::unique_ptr<Trajectory>> flights;
  flights.push_back(std::make_unique<CircleTrajectory>(2.0, 2.0, 1.0, 10.0));
  flights.push_back(std::make_unique<CircleTrajectory>(1.0, 1.0, 0.5, 10.0));
  flights.push_back(std::make_unique<BackAndForthLine>(Vec3(0, 0, 0), Vec3(1, -0.5, 1), 1.5, 10.0));
  flights.push_back(std::make_unique<BackAndForthLine>(Vec3(0, 0, 1), Vec3(3, 2, 0.5), 2.0, 10.0));
  flights.push_back(std::make_unique<LemniscateTrajectory>(2.0, 6.0, 1.0, 10.0));
  flights.push_back(std::make_unique<CircleTrajectory>(3.0, 2.5, 1.5, 10.0));
  for (const auto& f : flights) {
    Vec x0 = Vec::Zero(6);
    x0.head(3) = f->sample(0.0).p;
    const ClosedLoopResult r = run_outer_loop_mpc(d.problem, *f, x0, o);
    b.break_chain();
    for (std::size_t k = 0; k < r.parameters.size(); ++k)
      b.observe(r.parameters[k],
                IndexSpan{r.active_sets[k].data(), static_cast<int>(r.active_sets[k].size())});
  }
  return b.finish();
}

inline std::unique_ptr<Database> small_database() {
  std::string error;
  auto db = Database::create(small_database_data(), &error);
  if (!db) std::fprintf(stderr, "small_database: %s\n", error.c_str());
  return db;
}

/// `flights` flights of `steps` ticks (100 Hz) under the exact MPC: circles, lines, figure
/// eights and steps of growing size and speed from offset starts, some with tightened input
/// bounds (robust margins), followed by hostile ticks mixed in: a non-finite or oversized
/// entry, looser input bounds, and resets. Deterministic in `seed`.
inline std::vector<Tick> recorded_ticks(const MpcProblem& p, int flights, int steps,
                                        std::uint64_t seed) {
  using namespace compiler;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<Tick> ticks;
  ClosedLoopOptions o;
  o.steps = steps;
  o.control_period = 0.01;
  for (int i = 0; i < flights; ++i) {
    const double size = 0.5 + 4.0 * u01(rng), speed = 0.5 + 3.0 * u01(rng);
    const double height = 2.0 * u01(rng) - 1.0;
    std::unique_ptr<Trajectory> traj;
    switch (i % 4) {
      case 0:
        traj = std::make_unique<CircleTrajectory>(size, speed, height, 20.0);
        break;
      case 1:
        traj = std::make_unique<BackAndForthLine>(
            Vec3(0, 0, height), Vec3(size, -0.6 * size, 0.4 * size), 0.5 + size / speed, 20.0);
        break;
      case 2:
        traj = std::make_unique<LemniscateTrajectory>(size, 2.0 + 10.0 / speed, height, 20.0);
        break;
      default: {
        std::vector<StepSetpoint> sp;
        for (int k = 0; k < 5; ++k) {
          StepSetpoint s;
          s.t = 2.0 * k;
          s.p = Vec3(size * (2 * u01(rng) - 1), size * (2 * u01(rng) - 1), 2 * u01(rng) - 1);
          sp.push_back(s);
        }
        traj = std::make_unique<StepTrajectory>(sp, 20.0);
      }
    }
    Vec x0 = Vec::Zero(6);
    x0.head(3) = traj->sample(0.0).p + Vec3(2 * u01(rng) - 1, 2 * u01(rng) - 1, 0.5 * u01(rng));
    const ClosedLoopResult r = run_outer_loop_mpc(p, *traj, x0, o);
    // A third of the flights with tightened input bounds (a robust margin of up to 15 %).
    const bool tighten = i % 3 == 2;
    const double margin = 0.15 * u01(rng);
    for (std::size_t k = 0; k < r.parameters.size(); ++k) {
      Tick t;
      t.p = r.parameters[k];
      if (tighten) t.p.gu *= 1.0 - margin;
      t.reset = k == 0 && i % 5 == 4;
      ticks.push_back(std::move(t));
    }
  }
  // Hostile ticks, at fixed strides so that every kind occurs.
  for (std::size_t k = 0; k < ticks.size(); ++k) {
    MpcParameters& q = ticks[k].p;
    if (k % 997 == 500) q.r(static_cast<Index>(k % static_cast<std::size_t>(q.r.size()))) = NAN;
    if (k % 1499 == 700) q.gx(0) = 1e12;
    if (k % 1999 == 900) q.uref(1) = INFINITY;
    if (k % 701 == 300) q.gu(k % 2) += 1.0;  // looser than nominal: clamped
    if (k % 3001 == 1500) ticks[k].reset = true;
  }
  return ticks;
}

// Independent random ticks far from the recorded flights: positions up to 30 m from the
// reference, velocities up to 4 m/s (beyond the 1.65 m/s bound: the state rows start violated),
// input bounds tightened by up to 40 %. No Markov order helps and many blocks miss: the
// worst-case cost of a query.
inline std::vector<Tick> stress_ticks(const MpcProblem& p, int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
  std::vector<Tick> ticks;
  MpcParameters th = MpcParameters::nominal(p);
  const Vec gu = th.gu;
  for (int k = 0; k < count; ++k) {
    Vec x(6);
    x << 30 * u(rng), 30 * u(rng), 30 * u(rng), 4 * u(rng), 4 * u(rng), 4 * u(rng);
    const Vec3 target(30 * u(rng), 30 * u(rng), 30 * u(rng));
    for (int s = 0; s < p.N; ++s) {
      th.r.segment<3>(6 * s) = target - x.head<3>();
      th.r.segment<3>(6 * s + 3) = -x.tail<3>();
    }
    th.uref.setZero();
    th.c.noalias() = p.A * x;
    th.c -= x;
    p.deviation_state_bounds(x, th.gx);
    th.gu = gu * (1.0 - 0.4 * u01(rng));
    Tick t;
    t.p = th;
    ticks.push_back(t);
  }
  return ticks;
}

/// Ticks for any database, whatever its model: runs of `run` ticks that start at the witness
/// (the parameters a controller was created at) of a random stored entry and walk away from it
/// by a relative step of `step` per tick on every entry of theta and of the bounds (hits near
/// the witnesses, misses further out). Deterministic in `seed`.
inline std::vector<Tick> witness_ticks(const Database& db, int count, int run, double step,
                                       std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const ParameterLayout& L = db.layout();
  const int ts = L.theta_size(), gs = L.bound_size();
  std::vector<std::pair<const double*, const double*>> witnesses;
  for (const ControllerTableData& tb : db.data().tables)
    for (int64_t e = 0; e < tb.entries(); ++e)
      witnesses.emplace_back(tb.witness_theta.data() + e * ts, tb.witness_bounds.data() + e * gs);
  std::vector<Tick> ticks;
  if (witnesses.empty()) return ticks;
  std::uniform_int_distribution<std::size_t> pick(0, witnesses.size() - 1);
  MpcParameters p = MpcParameters::nominal(db.data().problem);
  Vec theta(ts), g(gs);
  for (int k = 0; k < count; ++k) {
    if (k % run == 0) {
      const auto& w = witnesses[pick(rng)];
      theta = Eigen::Map<const Vec>(w.first, ts);
      g = Eigen::Map<const Vec>(w.second, gs);
    } else {
      for (Index i = 0; i < ts; ++i) theta(i) += step * (0.1 + std::abs(theta(i))) * n01(rng);
      for (Index i = 0; i < gs; ++i) g(i) += step * (0.1 + std::abs(g(i))) * n01(rng);
    }
    p.r = theta.head(L.N * L.nx);
    p.c = theta.segment(L.N * L.nx, L.nx);
    p.uref = theta.tail(L.N * L.nu);
    p.gx = g.head(L.mx);
    p.gu = g.tail(L.mu);
    Tick t;
    t.p = p;
    t.reset = k % (50 * run) == 0;
    ticks.push_back(std::move(t));
  }
  return ticks;
}

inline int field_index(const char* rejected) {
  if (!rejected) return -1;
  const std::string s = rejected;
  const char* names[5] = {"reference", "c:", "uref", "gx", "gu"};
  for (int f = 0; f < 5; ++f)
    if (s.rfind(names[f], 0) == 0) return f;
  return 99;
}

/// The C++ runtime's answers to `ticks`, in order, in one workspace.
inline std::vector<Answer> runtime_answers(const Database& db, const std::vector<Tick>& ticks,
                                           const QueryOptions& options) {
  QueryWorkspace ws(db);
  std::vector<Answer> out;
  Vec u0(db.layout().nu);
  for (const Tick& t : ticks) {
    if (t.reset) ws.reset();
    const QueryResult r = ws.query(t.p, options, u0);
    Answer a;
    a.u0 = u0;
    a.status = static_cast<int>(r.status);
    a.candidates = r.candidates_checked;
    a.blocks_hit = r.blocks_hit;
    a.fallback_iterations = r.fallback_iterations;
    a.clamped = r.clamped_bounds;
    a.rejected = field_index(r.rejected_field);
    a.used = ws.controllers();
    out.push_back(std::move(a));
  }
  return out;
}

template <class T>
void put(std::ofstream& f, T v) {
  f.write(reinterpret_cast<const char*>(&v), sizeof v);
}

/// The tick file of harness.c, reals of `real_size` bytes (4 or 8).
inline bool write_ticks(const std::string& path, const std::vector<Tick>& ticks, int real_size,
                        const QueryOptions& options = export_query_options()) {
  std::ofstream f(path, std::ios::binary);
  if (ticks.empty()) return false;
  const MpcParameters& p0 = ticks.front().p;
  const auto params = static_cast<std::uint32_t>(p0.r.size() + p0.c.size() + p0.uref.size() +
                                                 p0.gx.size() + p0.gu.size());
  const std::uint32_t header[8] = {
      0x54435045u,
      1u,
      static_cast<std::uint32_t>(real_size),
      static_cast<std::uint32_t>(ticks.size()),
      params,
      static_cast<std::uint32_t>(p0.uref.size() / (p0.r.size() / p0.c.size())),
      (static_cast<std::uint32_t>(options.max_candidates) & 0xFFFFu) | miss_bit(options),
      budgets(options)};
  f.write(reinterpret_cast<const char*>(header), sizeof header);
  for (const Tick& t : ticks) {
    put(f, static_cast<std::uint32_t>(t.reset ? 1 : 0));
    for (const Vec* v : {&t.p.r, &t.p.c, &t.p.uref, &t.p.gx, &t.p.gu})
      for (Index i = 0; i < v->size(); ++i) {
        if (real_size == 4)
          put(f, static_cast<float>((*v)(i)));
        else
          put(f, (*v)(i));
      }
  }
  return static_cast<bool>(f);
}

/// Reads the result file of harness.c; `calibration` receives the counter ticks of the
/// 20000-instruction loop and of an empty measurement.
inline bool read_results(const std::string& path, int real_size, int nu, int blocks,
                         std::vector<Answer>* out, std::uint32_t calibration[2] = nullptr,
                         std::uint32_t* stack_bytes = nullptr, long* rechecks = nullptr) {
  std::ifstream f(path, std::ios::binary);
  std::uint32_t h[8];
  if (!f.read(reinterpret_cast<char*>(h), sizeof h)) return false;
  if (h[0] != 0x52435045u || h[2] != static_cast<std::uint32_t>(real_size) ||
      h[4] != static_cast<std::uint32_t>(nu) || h[5] != static_cast<std::uint32_t>(blocks))
    return false;
  if (calibration) {
    calibration[0] = h[6];
    calibration[1] = h[7];
  }
  out->clear();
  for (std::uint32_t t = 0; t < h[3]; ++t) {
    Answer a;
    a.u0.resize(nu);
    for (int i = 0; i < nu; ++i) {
      if (real_size == 4) {
        float x;
        f.read(reinterpret_cast<char*>(&x), 4);
        a.u0(i) = static_cast<double>(x);
      } else {
        f.read(reinterpret_cast<char*>(&a.u0(i)), 8);
      }
    }
    std::vector<std::int32_t> ints(static_cast<std::size_t>(6 + blocks));
    f.read(reinterpret_cast<char*>(ints.data()),
           static_cast<std::streamsize>(ints.size() * sizeof(std::int32_t)));
    f.read(reinterpret_cast<char*>(&a.count), sizeof a.count);
    if (!f) return false;
    a.status = ints[0];
    a.candidates = ints[1];
    a.blocks_hit = ints[2];
    a.fallback_iterations = ints[3];
    a.clamped = ints[4];
    a.rejected = ints[5];
    a.used.assign(ints.begin() + 6, ints.end());
    out->push_back(std::move(a));
  }
  std::uint32_t trailer[3];
  if (!f.read(reinterpret_cast<char*>(trailer), sizeof trailer) || trailer[0] != 0x53435045u)
    return false;
  if (stack_bytes) *stack_bytes = trailer[1];
  if (rechecks) *rechecks = static_cast<long>(trailer[2]);
  return true;
}

/// Where two replays agree and differ.
struct Comparison {
  long ticks = 0;
  long database_ticks = 0;          ///< of the reference: answered by stored controllers
  long fallback_ticks = 0;          ///< of the reference: a block went to the fallback QP
  long last_resort_ticks = 0;       ///< of the reference
  long rejected_ticks = 0;          ///< of the reference
  long status_differs = 0;          ///< a different QueryStatus
  long decision_differs = 0;        ///< database vs not: the hit/miss decision
  long controllers_differ = 0;      ///< same status, another controller in some block
  long counters_differ = 0;         ///< candidates, blocks hit, clamped bounds or the field
  long iterations_differ = 0;       ///< fallback add/drop steps
  double max_abs_error = 0.0;       ///< over all ticks and inputs
  double max_abs_error_same = 0.0;  ///< over ticks with the same decision
  double max_abs_error_hit = 0.0;   ///< over ticks both answered from the database
  double max_abs_error_fallback = 0.0;
  long first_difference = -1;  ///< first tick with another status, controller or counter
};

inline Comparison compare(const std::vector<Answer>& ref, const std::vector<Answer>& got) {
  Comparison c;
  c.ticks = static_cast<long>(std::min(ref.size(), got.size()));
  for (std::size_t t = 0; t < static_cast<std::size_t>(c.ticks); ++t) {
    const Answer& a = ref[t];
    const Answer& b = got[t];
    c.database_ticks += a.status == 0;
    c.fallback_ticks += a.status == 1;
    c.last_resort_ticks += a.status == 2;
    c.rejected_ticks += a.status == 3;
    c.status_differs += a.status != b.status;
    const bool decision_same = (a.status == 0) == (b.status == 0);
    c.decision_differs += !decision_same;
    c.controllers_differ += a.status == b.status && a.used != b.used;
    c.counters_differ += a.candidates != b.candidates || a.blocks_hit != b.blocks_hit ||
                         a.clamped != b.clamped || a.rejected != b.rejected;
    c.iterations_differ += a.fallback_iterations != b.fallback_iterations;
    if (c.first_difference < 0 && (a.status != b.status || a.used != b.used ||
                                   a.candidates != b.candidates || a.rejected != b.rejected))
      c.first_difference = static_cast<long>(t);
    const double e = (a.u0 - b.u0).cwiseAbs().maxCoeff();
    c.max_abs_error = std::max(c.max_abs_error, e);
    if (decision_same) c.max_abs_error_same = std::max(c.max_abs_error_same, e);
    if (a.status == 0 && b.status == 0) c.max_abs_error_hit = std::max(c.max_abs_error_hit, e);
    if (a.status == 1 && b.status == 1)
      c.max_abs_error_fallback = std::max(c.max_abs_error_fallback, e);
  }
  return c;
}

inline void print(const char* what, const Comparison& c) {
  std::printf(
      "%s: %ld ticks (reference: %ld database, %ld fallback, %ld last resort, %ld rejected); "
      "status differs %ld, hit/miss differs %ld, controllers differ %ld, counters differ %ld, "
      "fallback iterations differ %ld; max |du| %.3g (same decision %.3g, both hits %.3g, both "
      "fallback %.3g)\n",
      what, c.ticks, c.database_ticks, c.fallback_ticks, c.last_resort_ticks, c.rejected_ticks,
      c.status_differs, c.decision_differs, c.controllers_differ, c.counters_differ,
      c.iterations_differ, c.max_abs_error, c.max_abs_error_same, c.max_abs_error_hit,
      c.max_abs_error_fallback);
}

inline std::string describe(const Answer& a) {
  std::string s = "status " + std::to_string(a.status) + ", checked " +
                  std::to_string(a.candidates) + ", hit " + std::to_string(a.blocks_hit) +
                  ", fallback steps " + std::to_string(a.fallback_iterations) + ", rejected " +
                  std::to_string(a.rejected) + ", controllers";
  for (int u : a.used) s += " " + std::to_string(u);
  char buf[128];
  for (Index i = 0; i < a.u0.size(); ++i) {
    std::snprintf(buf, sizeof buf, " %.17g", a.u0(i));
    s += (i == 0 ? ", u0" : "") + std::string(buf);
  }
  return s;
}

/// The first ticks (up to `count`) from the first difference on, side by side.
inline void print_differences(const std::vector<Answer>& ref, const std::vector<Answer>& got,
                              const Comparison& c, int count = 4) {
  if (c.first_difference < 0) return;
  for (long t = std::max(0L, c.first_difference - 1);
       t < std::min(c.ticks, c.first_difference + count); ++t)
    std::printf("  tick %ld\n    reference %s\n    export    %s\n", t,
                describe(ref[static_cast<std::size_t>(t)]).c_str(),
                describe(got[static_cast<std::size_t>(t)]).c_str());
}

/// The database and ticks both export tests replay, and the runtime's answers (built once per
/// test process).
struct Replay {
  std::unique_ptr<Database> db;
  std::vector<Tick> ticks;
  std::vector<Answer> runtime;
  int nu() const { return db->layout().nu; }
  int blocks() const { return static_cast<int>(db->blocks().blocks.size()); }
};

inline const Replay& replay() {
  static const Replay r = [] {
    Replay x;
    x.db = small_database();
    if (x.db) {
      x.ticks = recorded_ticks(x.db->data().problem, 24, 900, 2026);
      x.runtime = runtime_answers(*x.db, x.ticks, export_query_options());
    }
    return x;
  }();
  return r;
}

/// Runs a shell command; its exit status (-1 when it could not run).
inline int run(const std::string& command) {
  const int rc = std::system(command.c_str());
  if (rc == -1) return -1;
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
}

/// Generates the export of `db` named epcx into `dir` (created), with guarded checks when
/// `guard` (float only). Empty or why not.
inline std::string export_to(const Database& db, compiler::ExportPrecision precision,
                             const std::string& dir, bool guard = false) {
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  compiler::ExportOptions o;
  o.name = "epcx";
  o.precision = precision;
  o.provenance = "tests/export";
  o.guard = guard;
  compiler::CExport e;
  std::string error;
  if (!compiler::generate_c_export(db, o, &e, &error)) return error;
  if (!compiler::write_c_export(e, dir, &error)) return error;
  return {};
}

/// The warning flags every export must compile cleanly with.
inline const char* strict_c_flags() {
  return "-std=c99 -Wall -Wextra -Werror -pedantic";
}

inline std::string file_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// Compiles harness.c with the export in `dir` into dir/harness with the system C compiler
/// (and the sanitizers in a sanitizer build). Empty, or the command and its output.
inline std::string compile_host_harness(const std::string& dir) {
  std::string flags = std::string(strict_c_flags()) + " -O2 -ffp-contract=off";
#ifdef EPC_SANITIZED
  flags += " -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer";
#endif
  const std::string cmd = std::string(EPC_C_COMPILER) + " " + flags + " -I" + dir + " " +
                          EPC_SOURCE_DIR "/tests/export/harness.c " + dir + "/epcx.c " + dir +
                          "/epcx_data.c -lm -o " + dir + "/harness > " + dir + "/compile.log 2>&1";
  if (run(cmd) == 0) return {};
  return "compile failed: " + cmd + "\n" + file_text(dir + "/compile.log");
}

/// Writes the ticks into dir/ticks.bin, runs dir/harness on them, reads dir/results.bin.
/// Empty, or what failed.
inline std::string replay_host(const std::string& dir, const std::vector<Tick>& ticks,
                               int real_size, int nu, int blocks, std::vector<Answer>* out,
                               const QueryOptions& options = export_query_options(),
                               long* rechecks = nullptr) {
  if (!write_ticks(dir + "/ticks.bin", ticks, real_size, options)) return "cannot write the ticks";
  if (run(dir + "/harness " + dir + "/ticks.bin " + dir + "/results.bin") != 0)
    return "the harness failed";
  if (!read_results(dir + "/results.bin", real_size, nu, blocks, out, nullptr, nullptr, rechecks))
    return "cannot read the results";
  return {};
}

}  // namespace epc::test::exp
