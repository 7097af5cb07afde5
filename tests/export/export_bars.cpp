// The export's measurements on any artifact (docs/RESULTS.md, "Embedded targets"): for an
// outer-loop database the tests' recorded ticks flown on its problem, for any other (full-state,
// attitude) the tests' 6 000 ticks walking away from its witnesses; the C++ runtime's answers in
// double, the float export on the host and on the Cortex-M4F board model, and what each costs.
// Not a test: an opt-in target (cmake --build build/release --target export_bars).
//
//   export_bars ARTIFACT WORKDIR [DATABASE [MODE]]
//
// MODE contains "stress": 3000 independent random ticks far from any flight instead of the
// recorded ones; "budget": the database's Markov-derived candidate budgets (candidate_budget =
// cold_budget = -1), "budgetK": K checks per block (e.g. stress+budget16); "guard": the guarded
// float export too (docs/export.md, "Guarded checks"); "defaults": the runtime's default options
// (QueryOptions{}: the database's budgets, the exact solve on a miss) instead of the soft
// fallback without budgets.
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include "epc/io/artifact.hpp"
#include "export/cortex_m4_run.hpp"
#include "export/export_fixture.hpp"

int main(int argc, char** argv) {
  using namespace epc;
  using namespace epc::test::exp;
  if (argc < 3) {
    std::fprintf(stderr, "usage: export_bars ARTIFACT WORKDIR [DATABASE [MODE]]\n");
    return 2;
  }
  const std::string dir = argv[2];
  io::LoadResult loaded = io::read_artifact(argv[1]);
  if (!loaded.ok) {
    std::fprintf(stderr, "export_bars: %s\n", loaded.error.c_str());
    return 2;
  }
  std::size_t index = 0;
  if (argc > 3 && argv[3][0] != '\0')  // "" or none: the first database
    while (index < loaded.databases.size() && loaded.databases[index].name != argv[3]) ++index;
  if (index == loaded.databases.size()) {
    std::fprintf(stderr, "export_bars: no such database\n");
    return 2;
  }
  std::string error;
  const std::unique_ptr<Database> db = Database::create(std::move(loaded.databases[index]), &error);
  if (!db) {
    std::fprintf(stderr, "export_bars: %s\n", error.c_str());
    return 2;
  }
  const bool outer = db->data().model == "outer_loop";
  const std::string mode = argc > 4 ? argv[4] : "";
  const bool stress = mode.find("stress") != std::string::npos;
  if (stress && !outer) {
    std::fprintf(stderr, "export_bars: stress ticks need an outer-loop database\n");
    return 2;
  }
  const bool guard = mode.find("guard") != std::string::npos;
  QueryOptions options =
      mode.find("defaults") != std::string::npos ? QueryOptions{} : export_query_options();
  const std::size_t b = mode.find("budget");
  if (b != std::string::npos) {
    // "budget": the database's Markov-derived budgets; "budgetK": K checks per block.
    const std::string k = mode.substr(b + 6);
    const int per_block =
        k.empty() || !std::isdigit(static_cast<unsigned char>(k[0])) ? -1 : std::atoi(k.c_str());
    set_budgets(options, per_block, per_block, 0);
  }
  const std::vector<Tick> ticks = stress  ? stress_ticks(db->data().problem, 3000, 7)
                                  : outer ? recorded_ticks(db->data().problem, 24, 900, 2026)
                                          : witness_ticks(*db, 6000, 20, 0.01, 11);
  const std::vector<Answer> runtime = runtime_answers(*db, ticks, options);
  const int nu = db->layout().nu, blocks = static_cast<int>(db->blocks().blocks.size());
  const double range = (db->input_upper() - db->input_lower()).maxCoeff();

  // The export of each precision on the host.
  for (int variant = 0; variant < (guard ? 3 : 2); ++variant) {
    const bool single = variant > 0, guarded = variant == 2;
    const std::string d = dir + (guarded ? "/float_guard" : single ? "/float" : "/double");
    compiler::ExportOptions o;
    o.name = "epcx";
    o.precision = single ? compiler::ExportPrecision::kFloat : compiler::ExportPrecision::kDouble;
    o.guard = guarded;
    compiler::CExport e;
    std::filesystem::create_directories(d);
    if (!compiler::generate_c_export(*db, o, &e, &error) ||
        !compiler::write_c_export(e, d, &error)) {
      std::fprintf(stderr, "export_bars: %s\n", error.c_str());
      return 1;
    }
    std::printf(
        "%s export: %ld oriented controllers, static data %llu bytes (tables %llu, Markov "
        "%llu, blocks %llu, fallback %llu, guard %llu), workspace about %llu bytes\n",
        guarded  ? "guarded float"
        : single ? "float"
                 : "double",
        e.summary.oriented_controllers, static_cast<unsigned long long>(e.summary.data_bytes),
        static_cast<unsigned long long>(e.summary.table_bytes),
        static_cast<unsigned long long>(e.summary.markov_bytes),
        static_cast<unsigned long long>(e.summary.block_bytes),
        static_cast<unsigned long long>(e.summary.fallback_bytes),
        static_cast<unsigned long long>(e.summary.guard_bytes),
        static_cast<unsigned long long>(e.summary.workspace_bytes));
    const std::string c = compile_host_harness(d);
    std::vector<Answer> host;
    long rechecks = 0;
    const std::string rr =
        c.empty() ? replay_host(d, ticks, single ? 4 : 8, nu, blocks, &host, options, &rechecks)
                  : c;
    if (!rr.empty()) {
      std::fprintf(stderr, "export_bars: %s\n", rr.c_str());
      return 1;
    }
    const Comparison cmp = compare(runtime, host);
    print(guarded  ? "host guarded float export vs double runtime"
          : single ? "host float export vs double runtime"
                   : "host double export vs double runtime",
          cmp);
    long checks = 0;
    for (const Answer& a : host) checks += a.candidates;
    std::printf("  decisions equal on %.3f %% of the ticks; %ld checks, %ld decided in double\n",
                100.0 * static_cast<double>(cmp.ticks - cmp.decision_differs) /
                    static_cast<double>(std::max(1L, cmp.ticks)),
                checks, rechecks);
    std::printf("  max |du| / command range %.3g (same decision %.3g)\n", cmp.max_abs_error / range,
                cmp.max_abs_error_same / range);
    if (!single) continue;
    const CortexM4Run m4 = run_cortex_m4(d, nu, blocks, 600);
    if (!m4.error.empty()) {
      std::fprintf(stderr, "export_bars: %s\n", m4.error.c_str());
      return 1;
    }
    long differ = 0;
    for (std::size_t t = 0; t < m4.answers.size() && t < host.size(); ++t)
      differ += m4.answers[t].u0 != host[t].u0 || m4.answers[t].status != host[t].status ||
                m4.answers[t].used != host[t].used;
    const Comparison mc = compare(runtime, m4.answers);
    print("cortex-m4f vs double runtime", mc);
    double max_rel = 0.0;
    for (std::size_t t = 0; t < m4.answers.size(); ++t)
      if ((runtime[t].status == 0) == (m4.answers[t].status == 0))
        for (Index i = 0; i < nu; ++i)
          max_rel = std::max(max_rel, std::abs(m4.answers[t].u0(i) - runtime[t].u0(i)) /
                                          std::max(1.0, std::abs(runtime[t].u0(i))));
    std::printf(
        "%s\n  ticks differing from the host float export: %ld; max relative error "
        "against the double runtime %.3g (max |du| / range %.3g)\n",
        describe(m4, instruction_stats(m4)).c_str(), differ, max_rel,
        mc.max_abs_error_same / range);
  }
  return 0;
}
