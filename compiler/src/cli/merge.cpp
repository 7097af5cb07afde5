// `epc merge A.h5 B.h5 ... -o OUT.h5`: the union of databases built for the same problem
// (shards of one build, or builds over different trajectory sets): entries deduplicated by
// active set, visits and Phi summed, Omega and the cold order recomputed. Databases are
// matched by name; every input must hold the same names with the same problem hash. The merge
// is compiler::merge_databases(); this file parses and prints.
#include <cstdio>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/compiler/build/merge.hpp"
#include "options.hpp"

namespace epc::cli {
namespace {

compiler::MergeOptions g_merge;

int run_merge(const compiler::MergeOptions& o) {
  const compiler::MergeResult r = compiler::merge_databases(o);
  if (r.exit_code != 0) {
    std::fprintf(stderr, "epc merge: %s\n", r.error.c_str());
    return r.exit_code;
  }
  for (const DatabaseData& d : r.databases) {
    long n = 0;
    for (const auto& t : d.tables) n += static_cast<long>(t.entries());
    std::printf("epc merge: %s: database '%s', %ld controllers from %d inputs\n", o.output.c_str(),
                d.name.c_str(), n, r.inputs);
  }
  return 0;
}

}  // namespace

void register_merge(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "merge", "Merge databases of the same problem (deduplicate, sum visits and Phi)");
  sub->add_option("inputs", g_merge.inputs, "Artifacts to merge, in order")
      ->required()
      ->expected(2, 1 << 20)
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output", g_merge.output, "Artifact to write")->required();
  sub->add_option("--max-per-table", g_merge.max_per_table,
                  "Keep at most this many entries per table (most visited)")
      ->check(IntegerIn(0, 2147483647));
  sub->callback([] { set_command([] { return run_merge(g_merge); }); });
}

}  // namespace epc::cli
