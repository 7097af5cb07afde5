// The export's host proof (docs/export.md, "Proof"): a small database exported to C99, compiled
// with the system C compiler under strict warnings (and the sanitizers in a sanitizer build),
// replays more than 20 000 recorded ticks with hits, misses, rejected inputs and resets; the C++
// runtime answers the same ticks. Double: the same decisions, controllers and counters, commands
// within 1e-12. Float: hit/miss decisions equal on at least 99.9 % of the ticks, commands within
// the documented fraction of the command range. The compiled export imports nothing but the
// square root and the absolute value, and has no mutable global state.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>

#include "epc/io/artifact.hpp"
#include "export/export_fixture.hpp"

namespace {

using namespace epc;
using namespace epc::test::exp;

std::string work(const std::string& name) {
  return std::string(EPC_EXPORT_WORK) + "/host_" + name;
}

std::vector<Answer> replay_c(const std::string& dir, int real_size) {
  const Replay& r = replay();
  std::vector<Answer> out;
  EXPECT_EQ(replay_host(dir, r.ticks, real_size, r.db->layout().nu,
                        static_cast<int>(r.db->blocks().blocks.size()), &out),
            "");
  return out;
}

TEST(ExportHost, DoubleEqualsTheRuntime) {
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  const std::string dir = work("double");
  ASSERT_EQ(export_to(*r.db, compiler::ExportPrecision::kDouble, dir), "");
  ASSERT_EQ(compile_host_harness(dir), "");
  const std::vector<Answer> c = replay_c(dir, 8);
  ASSERT_EQ(c.size(), r.ticks.size());
  const Comparison cmp = compare(r.runtime, c);
  print("double export vs runtime", cmp);
  print_differences(r.runtime, c, cmp);
  // The replay exercises every path: hits, fallback solves, rejected ticks.
  EXPECT_GE(cmp.ticks, 20000);
  EXPECT_GT(cmp.database_ticks, cmp.ticks / 2);
  EXPECT_GE(cmp.fallback_ticks, 200);
  EXPECT_GE(cmp.rejected_ticks, 20);
  EXPECT_EQ(cmp.decision_differs, 0);
  EXPECT_EQ(cmp.status_differs, 0);
  EXPECT_EQ(cmp.controllers_differ, 0);
  EXPECT_EQ(cmp.counters_differ, 0);
  EXPECT_LE(cmp.max_abs_error, 1e-12);
}

// The options the runtime gained after the semantics the export's defaults mirror: per-block
// candidate budgets (the database's Markov-derived ones), on the recorded ticks and on random
// ticks far from any flight (full scans cut short, every block missing, fallback solves from
// violated states), in both precisions.
TEST(ExportHost, WithTheDatabaseBudgetsEqualsTheRuntime) {
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  QueryOptions options = export_query_options();
  ASSERT_TRUE(set_budgets(options, -1, -1, 0)) << "the runtime has no candidate budgets";
  std::vector<Tick> ticks = r.ticks;
  const std::vector<Tick> far = stress_ticks(r.db->data().problem, 3000, 7);
  ticks.insert(ticks.end(), far.begin(), far.end());
  const std::vector<Answer> runtime = runtime_answers(*r.db, ticks, options);
  const double range = (r.db->input_upper() - r.db->input_lower()).maxCoeff();
  for (const auto precision :
       {compiler::ExportPrecision::kDouble, compiler::ExportPrecision::kFloat}) {
    const bool single = precision == compiler::ExportPrecision::kFloat;
    const std::string dir = work(single ? "budget_float" : "budget_double");
    ASSERT_EQ(export_to(*r.db, precision, dir), "");
    ASSERT_EQ(compile_host_harness(dir), "");
    std::vector<Answer> c;
    ASSERT_EQ(replay_host(dir, ticks, single ? 4 : 8, r.nu(), r.blocks(), &c, options), "");
    ASSERT_EQ(c.size(), ticks.size());
    const Comparison cmp = compare(runtime, c);
    print(single ? "float export with budgets vs runtime" : "double export with budgets vs runtime",
          cmp);
    EXPECT_GE(cmp.fallback_ticks, 2000);
    if (!single) {
      print_differences(runtime, c, cmp);
      EXPECT_EQ(cmp.status_differs, 0);
      EXPECT_EQ(cmp.controllers_differ, 0);
      EXPECT_EQ(cmp.counters_differ, 0);
      EXPECT_LE(cmp.max_abs_error, 1e-12);
    } else {
      EXPECT_LE(static_cast<double>(cmp.decision_differs), 1e-3 * static_cast<double>(cmp.ticks));
      // docs/export.md, "Precision": the fallback from far-off, violated states within 1e-4 of
      // the command range.
      EXPECT_LE(cmp.max_abs_error_same, 1e-4 * range);
    }
  }
}

// The runtime's default options (QueryOptions{}: the database's Markov-derived budgets, a miss
// answered by the exact QP warm-started from the nearest checked candidate, the soft fallback
// only where that QP is infeasible) against the export's defaults, on the recorded ticks and the
// far-off ones: double identical (statuses, controllers, counters, commands within 1e-12), the
// float exports within their bars.
TEST(ExportHost, RuntimeDefaultsEqualTheRuntime) {
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  const QueryOptions options;  // the runtime's defaults
  ASSERT_EQ(miss_bit(options), 0u) << "the runtime's default miss policy is not the exact solve";
  std::vector<Tick> ticks = r.ticks;
  const std::vector<Tick> far = stress_ticks(r.db->data().problem, 3000, 7);
  ticks.insert(ticks.end(), far.begin(), far.end());
  const std::vector<Answer> runtime = runtime_answers(*r.db, ticks, options);
  const double range = (r.db->input_upper() - r.db->input_lower()).maxCoeff();
  for (int variant = 0; variant < 3; ++variant) {
    const bool single = variant > 0, guarded = variant == 2;
    const std::string dir = work(guarded  ? "defaults_float_guard"
                                 : single ? "defaults_float"
                                          : "defaults_double");
    ASSERT_EQ(
        export_to(*r.db,
                  single ? compiler::ExportPrecision::kFloat : compiler::ExportPrecision::kDouble,
                  dir, guarded),
        "");
    ASSERT_EQ(compile_host_harness(dir), "");
    std::vector<Answer> c;
    ASSERT_EQ(replay_host(dir, ticks, single ? 4 : 8, r.nu(), r.blocks(), &c, options), "");
    ASSERT_EQ(c.size(), ticks.size());
    const Comparison cmp = compare(runtime, c);
    print(guarded  ? "guarded float export, runtime defaults"
          : single ? "float export, runtime defaults"
                   : "double export, runtime defaults",
          cmp);
    // The solve answers most misses from the database: few soft fallbacks remain.
    EXPECT_GT(cmp.database_ticks, cmp.ticks / 2);
    // Commands: absolute error on the recorded ticks, relative (to max(1, |u|)) on all, and
    // the ticks whose command is off by more than 1e-4 of the command range.
    const std::vector<Answer> rec_ref(runtime.begin(),
                                      runtime.begin() + static_cast<long>(r.ticks.size()));
    const std::vector<Answer> rec_got(c.begin(), c.begin() + static_cast<long>(r.ticks.size()));
    const double recorded_error = compare(rec_ref, rec_got).max_abs_error;
    double relative = 0.0;
    long off = 0;
    for (std::size_t t = 0; t < c.size(); ++t) {
      double e = 0.0;
      for (Index i = 0; i < c[t].u0.size(); ++i) {
        const double d = std::abs(runtime[t].u0(i) - c[t].u0(i));
        e = std::max(e, d);
        relative = std::max(relative, d / std::max(1.0, std::abs(runtime[t].u0(i))));
      }
      off += e > 1e-4 * range;
    }
    std::printf(
        "  recorded ticks max |du| %.3g; max relative error %.3g; %ld ticks off by more "
        "than 1e-4 of the range\n",
        recorded_error, relative, off);
    if (!single) {
      print_differences(runtime, c, cmp);
      EXPECT_EQ(cmp.status_differs, 0);
      EXPECT_EQ(cmp.controllers_differ, 0);
      EXPECT_EQ(cmp.counters_differ, 0);
      EXPECT_EQ(cmp.iterations_differ, 0);
      EXPECT_LE(recorded_error, 1e-12);
      // The exact QP's optimum from far-off states carries the solver's rounding (its dot
      // products are not Eigen's): 1.3e-12 on a command of 11.5.
      EXPECT_LE(relative, 1e-12);
    } else {
      EXPECT_LE(static_cast<double>(cmp.decision_differs), 1e-3 * static_cast<double>(cmp.ticks));
      EXPECT_LE(recorded_error, 1e-5 * range);
      // docs/export.md, "The exact solve on a miss": a few far-off ticks whose exact QP is
      // infeasible by less than float's feasibility tolerance solve it in float where the
      // runtime takes the soft fallback (or the other way round).
      EXPECT_LE(static_cast<double>(off), 1e-3 * static_cast<double>(cmp.ticks));
      EXPECT_LE(cmp.max_abs_error_same, 3e-3 * range);
    }
  }
}

// A database that epc build makes from `config` (its database `name`, or the only one), on ticks
// that walk away from its witnesses: the double export identical to the runtime, the plain float
// export's decisions on at least `float_share` of the ticks, the guarded float export's on at
// least 99.9 %.
void replay_built_database(const std::string& label, const std::string& config,
                           const std::string& name, double float_share, std::uint64_t seed) {
  const std::string dir = work(label);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  ASSERT_EQ(run(std::string(EPC_CLI) + " build " EPC_SOURCE_DIR "/datasets/configs/" + config +
                " -o " + dir + "/db.h5 --threads 1 --no-evaluation > " + dir + "/build.log 2>&1"),
            0)
      << file_text(dir + "/build.log");
  io::LoadResult loaded = io::read_artifact(dir + "/db.h5");
  ASSERT_TRUE(loaded.ok) << loaded.error;
  std::size_t index = 0;
  while (!name.empty() && index < loaded.databases.size() && loaded.databases[index].name != name)
    ++index;
  ASSERT_LT(index, loaded.databases.size()) << "no database " << name;
  std::string error;
  const std::unique_ptr<Database> db = Database::create(std::move(loaded.databases[index]), &error);
  ASSERT_TRUE(db) << error;
  const std::vector<Tick> ticks = witness_ticks(*db, 6000, 20, 0.01, seed);
  const std::vector<Answer> runtime = runtime_answers(*db, ticks, export_query_options());
  const int nu = db->layout().nu, blocks = static_cast<int>(db->blocks().blocks.size());
  const double range = (db->input_upper() - db->input_lower()).maxCoeff();
  struct Variant {
    compiler::ExportPrecision precision;
    bool guard;
    const char* name;
  };
  for (const Variant& v : {Variant{compiler::ExportPrecision::kDouble, false, "double"},
                           Variant{compiler::ExportPrecision::kFloat, false, "float"},
                           Variant{compiler::ExportPrecision::kFloat, true, "float_guard"}}) {
    const bool single = v.precision == compiler::ExportPrecision::kFloat;
    const std::string d = dir + "/" + v.name;
    ASSERT_EQ(export_to(*db, v.precision, d, v.guard), "");
    ASSERT_EQ(compile_host_harness(d), "");
    std::vector<Answer> c;
    long rechecks = 0;
    ASSERT_EQ(
        replay_host(d, ticks, single ? 4 : 8, nu, blocks, &c, export_query_options(), &rechecks),
        "");
    const Comparison cmp = compare(runtime, c);
    print((label + " " + v.name + " export vs runtime").c_str(), cmp);
    long checks = 0;
    for (const Answer& a : c) checks += a.candidates;
    std::printf("  max |du| / command range %.3g; %ld checks, %ld decided in double\n",
                cmp.max_abs_error_same / range, checks, rechecks);
    EXPECT_GT(cmp.database_ticks, cmp.ticks / 10);
    EXPECT_GT(cmp.fallback_ticks, cmp.ticks / 10);
    if (!single) {
      print_differences(runtime, c, cmp);
      EXPECT_EQ(cmp.status_differs, 0);
      EXPECT_EQ(cmp.controllers_differ, 0);
      EXPECT_EQ(cmp.counters_differ, 0);
      EXPECT_LE(cmp.max_abs_error, 1e-12);
    } else if (!v.guard) {
      EXPECT_EQ(rechecks, 0);
      EXPECT_GE(static_cast<double>(cmp.ticks - cmp.decision_differs),
                float_share * static_cast<double>(cmp.ticks));
      EXPECT_LE(cmp.max_abs_error_same, 1e-3 * range);
    } else {
      // Guarded checks (docs/export.md, "Guarded checks"): the double runtime's decisions on at
      // least 99.9 % of the ticks, a few of the checks decided in double.
      print_differences(runtime, c, cmp);
      EXPECT_LE(static_cast<double>(cmp.decision_differs), 1e-3 * static_cast<double>(cmp.ticks));
      EXPECT_GT(rechecks, 0);
      EXPECT_LE(cmp.max_abs_error_same, 1e-3 * range);
    }
  }
  // The runtime's default options (budgets, the exact solve on a miss) in double.
  const QueryOptions defaults;
  const std::vector<Answer> runtime_defaults = runtime_answers(*db, ticks, defaults);
  const std::string d = dir + "/double";
  std::vector<Answer> c;
  ASSERT_EQ(replay_host(d, ticks, 8, nu, blocks, &c, defaults), "");
  const Comparison cmp = compare(runtime_defaults, c);
  print((label + " double export vs runtime, runtime defaults").c_str(), cmp);
  print_differences(runtime_defaults, c, cmp);
  EXPECT_EQ(cmp.status_differs, 0);
  EXPECT_EQ(cmp.controllers_differ, 0);
  EXPECT_EQ(cmp.counters_differ, 0);
  EXPECT_EQ(cmp.iterations_differ, 0);
  EXPECT_LE(cmp.max_abs_error, 1e-12);
}

// A full-state database (one coupled block per class, no sign symmetry on every table, a
// 12-state model) built by epc build from the small full-state config. Plain single precision
// is not enough for the 12-state model at the outer loop's bars (docs/export.md, "Precision"):
// about 1 % of these ticks, all next to a region's boundary, fail a check in float that passes
// in double; the guarded export takes the runtime's decisions.
TEST(ExportHost, FullStateDatabaseEqualsTheRuntime) {
  replay_built_database("full_state", "full_state_ci.yaml", "", 0.98, 11);
}

// The inner (attitude) database of the small cascaded build: torques of the 6-state attitude
// model over N = 30, its own tables and fallback.
TEST(ExportHost, InnerLoopDatabaseEqualsTheRuntime) {
  replay_built_database("inner_loop", "cascaded_ci.yaml", "inner_loop", 0.98, 13);
}

TEST(ExportHost, FloatWithinTheDocumentedTolerance) {
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  const std::string dir = work("float");
  ASSERT_EQ(export_to(*r.db, compiler::ExportPrecision::kFloat, dir), "");
  ASSERT_EQ(compile_host_harness(dir), "");
  const std::vector<Answer> c = replay_c(dir, 4);
  ASSERT_EQ(c.size(), r.ticks.size());
  const Comparison cmp = compare(r.runtime, c);
  print("float export vs double runtime", cmp);
  const double range = (r.db->input_upper() - r.db->input_lower()).maxCoeff();
  std::printf("float: max |du| / command range %.3g (same decision %.3g)\n",
              cmp.max_abs_error / range, cmp.max_abs_error_same / range);
  EXPECT_GE(cmp.ticks, 20000);
  EXPECT_LE(static_cast<double>(cmp.decision_differs), 1e-3 * static_cast<double>(cmp.ticks));
  // docs/export.md, "Precision": within 1e-5 of the command range where the decisions agree.
  EXPECT_LE(cmp.max_abs_error_same, 1e-5 * range);
}

}  // namespace

namespace {

// Both precisions: clean under stricter warnings than the contract (conversions, prototypes,
// shadowing, double promotion for float), the header usable from C++, and the objects import
// nothing but sqrt/fabs (sqrtf/fabsf) and define no writable data.
TEST(ExportHost, CompilesCleanlyAndImportsOnlyMath) {
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  for (int variant = 0; variant < 3; ++variant) {
    const bool single = variant > 0, guarded = variant == 2;
    const auto precision =
        single ? compiler::ExportPrecision::kFloat : compiler::ExportPrecision::kDouble;
    const std::string dir = work(guarded  ? "clean_float_guard"
                                 : single ? "clean_float"
                                          : "clean_double");
    ASSERT_EQ(export_to(*r.db, precision, dir, guarded), "");
    const std::string strict = std::string(strict_c_flags()) +
                               " -O2 -fno-pic -Wconversion -Wshadow -Wstrict-prototypes "
                               "-Wmissing-prototypes -Wcast-qual -Wundef" +
                               (single ? " -Wdouble-promotion" : "");
    for (const char* f : {"epcx.c", "epcx_data.c"}) {
      const std::string obj = dir + "/" + std::string(f) + ".o";
      const std::string cmd = std::string(EPC_C_COMPILER) + " " + strict + " -c " + dir + "/" + f +
                              " -o " + obj + " > " + dir + "/cc.log 2>&1";
      ASSERT_EQ(run(cmd), 0) << cmd << "\n" << file_text(dir + "/cc.log");
      // Undefined symbols: the other file's tables, the precision's square root and absolute
      // value, and the memory functions GCC may emit for loops (it requires every freestanding
      // environment to provide them).
      ASSERT_EQ(run("nm -u " + obj + " > " + dir + "/undefined.txt"), 0);
      std::istringstream undefined(file_text(dir + "/undefined.txt"));
      std::string type, name;
      while (undefined >> type >> name)
        EXPECT_TRUE(name == "sqrt" || name == "fabs" || name == "sqrtf" || name == "fabsf" ||
                    name == "memset" || name == "memcpy" || name == "memmove" || name == "epcx_db")
            << f << " imports " << name;
      // Defined symbols: code and read-only data only (no .data, .bss or common symbols;
      // compiled without PIC, so that the tables of pointers are not relocated data).
      ASSERT_EQ(run("nm --defined-only " + obj + " > " + dir + "/defined.txt"), 0);
      std::istringstream defined(file_text(dir + "/defined.txt"));
      std::string line;
      while (std::getline(defined, line)) {
        std::istringstream ls(line);
        std::string addr, t, sym;
        ls >> addr >> t >> sym;
        EXPECT_EQ(std::string("DdBbCcGgSs").find(t), std::string::npos)
            << f << ": writable symbol " << line;
      }
    }
    // The header from C++ (extern "C").
    std::ofstream(dir + "/use.cpp") << "#include \"epcx.h\"\nint main() {\n  static epcx_workspace "
                                       "ws;\n  epcx_workspace_init(&ws);\n  return 0;\n}\n";
    const std::string cxx = std::string(EPC_CXX_COMPILER) +
                            " -std=c++17 -Wall -Wextra -Werror "
                            "-pedantic -fsyntax-only -I" +
                            dir + " " + dir + "/use.cpp > " + dir + "/cxx.log 2>&1";
    EXPECT_EQ(run(cxx), 0) << file_text(dir + "/cxx.log");
  }
}

// epc export end to end: the files equal generate_c_export's, the summary, and the errors
// (exit 2, nothing written).
TEST(ExportCli, WritesTheFilesAndRefusesBadInput) {
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  const std::string dir = work("cli");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  DatabaseData a = r.db->data(), b = r.db->data();
  b.name = "second";
  std::string error;
  ASSERT_TRUE(io::write_artifact(dir + "/one.h5", {a}, &error)) << error;
  ASSERT_TRUE(io::write_artifact(dir + "/two.h5", {a, b}, &error)) << error;
  const std::string epc = EPC_CLI;
  const std::string log = " > " + dir + "/out.txt 2>&1";
  ASSERT_EQ(
      run(epc + " export " + dir + "/one.h5 -o " + dir + "/c --name epcx --precision float" + log),
      0)
      << file_text(dir + "/out.txt");
  EXPECT_NE(file_text(dir + "/out.txt").find("static data"), std::string::npos);
  compiler::ExportOptions o;
  o.name = "epcx";
  o.precision = compiler::ExportPrecision::kFloat;
  compiler::CExport e;
  const std::unique_ptr<Database> loaded = Database::create(a, &error);
  ASSERT_TRUE(loaded) << error;
  ASSERT_TRUE(compiler::generate_c_export(*loaded, o, &e, &error)) << error;
  ASSERT_EQ(e.files.size(), 3u);
  for (const compiler::ExportFile& f : e.files) {
    const std::string written = file_text(dir + "/c/" + f.name);
    // The header names the artifact it came from; the rest is the same text.
    if (f.name == "epcx.h")
      EXPECT_NE(written.find("Source: one.h5, database 'outer'"), std::string::npos);
    else
      EXPECT_EQ(written, f.text) << f.name;
  }
  // Two databases: --database chooses; without it the command refuses.
  EXPECT_EQ(run(epc + " export " + dir + "/two.h5 -o " + dir + "/d" + log), 2);
  EXPECT_NE(file_text(dir + "/out.txt").find("choose one with --database"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir + "/d/epc_db.h"));
  EXPECT_EQ(run(epc + " export " + dir + "/two.h5 -o " + dir + "/d --database second" + log), 0);
  EXPECT_TRUE(std::filesystem::exists(dir + "/d/epc_db_data.c"));
  EXPECT_EQ(run(epc + " export " + dir + "/two.h5 -o " + dir + "/e --database third" + log), 2);
  EXPECT_EQ(run(epc + " export " + dir + "/one.h5 -o " + dir + "/e --name 9lives" + log), 2);
  EXPECT_EQ(run(epc + " export " + dir + "/one.h5 -o " + dir + "/e --name int" + log), 2);
  EXPECT_EQ(run(epc + " export " + dir + "/one.h5 -o " + dir + "/e --precision half" + log), 2);
  EXPECT_EQ(run(epc + " export " + dir + "/one.h5 -o " + dir + "/e --guard" + log), 2);
  EXPECT_NE(file_text(dir + "/out.txt").find("--guard needs --precision float"), std::string::npos);
  ASSERT_EQ(run(epc + " export " + dir + "/one.h5 -o " + dir +
                "/g --name epcx --precision float --guard" + log),
            0)
      << file_text(dir + "/out.txt");
  EXPECT_NE(file_text(dir + "/out.txt").find("guarded checks"), std::string::npos);
  EXPECT_NE(file_text(dir + "/g/epcx.h").find("#define EPCX_GUARD 1"), std::string::npos);
  EXPECT_EQ(run(epc + " export " + dir + "/missing.h5 -o " + dir + "/e" + log), 2);
  EXPECT_EQ(run(epc + " export " + dir + "/one.h5 -o " + dir + "/one.h5" + log), 2);
  EXPECT_FALSE(std::filesystem::exists(dir + "/e"));
}

}  // namespace

namespace {

// runtime/examples/embedded/flight_loop.c against a float export named epc_db: it compiles
// under the strict flags, flies its setpoints without a last resort or a rejected tick, and
// ends next to the setpoint it holds.
TEST(ExportExample, FlightLoopFliesOnTheHost) {
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  const std::string dir = work("example");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  compiler::ExportOptions o;
  o.precision = compiler::ExportPrecision::kFloat;  // the default name, epc_db
  compiler::CExport e;
  std::string error;
  ASSERT_TRUE(compiler::generate_c_export(*r.db, o, &e, &error)) << error;
  ASSERT_TRUE(compiler::write_c_export(e, dir, &error)) << error;
  const std::string cmd = std::string(EPC_C_COMPILER) + " " + strict_c_flags() + " -O2 -I" + dir +
                          " " EPC_SOURCE_DIR "/runtime/examples/embedded/flight_loop.c " + dir +
                          "/epc_db.c " + dir + "/epc_db_data.c -lm -o " + dir + "/flight_loop > " +
                          dir + "/cc.log 2>&1";
  ASSERT_EQ(run(cmd), 0) << cmd << "\n" << file_text(dir + "/cc.log");
  ASSERT_EQ(run(dir + "/flight_loop 1400 > " + dir + "/out.txt 2>&1"), 0)
      << file_text(dir + "/out.txt");
  const std::string out = file_text(dir + "/out.txt");
  std::printf("%s", out.c_str());
  double px = 0, py = 0, pz = 0, sx = 0, sy = 0, sz = 0;
  const std::size_t at = out.find("position (");
  ASSERT_NE(at, std::string::npos);
  ASSERT_EQ(std::sscanf(out.c_str() + at, "position (%lf %lf %lf), setpoint (%lf %lf %lf)", &px,
                        &py, &pz, &sx, &sy, &sz),
            6);
  EXPECT_LT(std::hypot(px - sx, py - sy, pz - sz), 0.05) << out;
}

}  // namespace
