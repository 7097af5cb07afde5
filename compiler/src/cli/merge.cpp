// `epc merge A.h5 B.h5 ... -o OUT.h5`: the union of databases built for the same problem
// (shards of one build, or builds over different trajectory sets): entries deduplicated by
// active set, visits and Phi summed, Omega and the cold order recomputed. Databases are
// matched by name; every input must hold the same names with the same problem hash.
#include <cstdio>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"
#include "options.hpp"
#include "timestamp.hpp"

namespace epc::cli {
namespace {

struct MergeOptions {
  std::vector<std::string> inputs;
  std::string output;
  int max_per_table = 0;
};
MergeOptions g_merge;

// "A.h5, B.h5 and C.h5": the inputs summed so far.
std::string merged_names(const std::vector<std::string>& inputs, std::size_t upto) {
  std::string s;
  for (std::size_t k = 0; k <= upto && k < inputs.size(); ++k)
    s += (k == 0 ? "" : k == upto ? " and " : ", ") + inputs[k];
  return s;
}

int run_merge(const MergeOptions& o) {
  // Before anything is loaded: the output must be writable and none of the inputs.
  if (const std::string bad = io::check_output_path(o.output, o.inputs); !bad.empty()) {
    std::fprintf(stderr, "epc merge: %s\n", bad.c_str());
    return 2;
  }
  std::vector<io::LoadResult> in;
  for (const std::string& f : o.inputs) {
    in.push_back(io::read_artifact(f));
    if (!in.back().ok) {
      std::fprintf(stderr, "epc merge: %s\n", in.back().error.c_str());
      return 2;
    }
  }
  std::vector<DatabaseData> out;
  for (const DatabaseData& first : in.front().databases) {
    DatabaseBuilder b(first, true);
    const std::uint64_t h = problem_hash(first);
    for (std::size_t k = 1; k < in.size(); ++k) {
      const DatabaseData* other = nullptr;
      for (const DatabaseData& d : in[k].databases)
        if (d.name == first.name) other = &d;
      if (!other) {
        std::fprintf(stderr, "epc merge: %s: no database '%s' (present in %s)\n",
                     o.inputs[k].c_str(), first.name.c_str(), o.inputs.front().c_str());
        return 2;
      }
      if (problem_hash(*other) != h) {
        std::fprintf(stderr,
                     "epc merge: %s: database '%s' was built for another problem (hash %016llx, "
                     "expected %016llx as in %s)\n",
                     o.inputs[k].c_str(), first.name.c_str(),
                     static_cast<unsigned long long>(problem_hash(*other)),
                     static_cast<unsigned long long>(h), o.inputs.front().c_str());
        return 2;
      }
      if (const std::string e = b.absorb(*other); !e.empty()) {
        std::fprintf(stderr, "epc merge: merging %s: database '%s': %s\n",
                     merged_names(o.inputs, k).c_str(), first.name.c_str(), e.c_str());
        return 2;
      }
    }
    if (o.max_per_table > 0) b.evict_to(static_cast<std::size_t>(o.max_per_table), false);
    DatabaseData d = b.finish();
    // Sum the additive exploration counts; the rest of the statistics describe one build.
    d.statistics.clear();
    for (const char* key : {"exploration.trajectories", "exploration.ticks", "exploration.misses",
                            "exploration.qp_failures"}) {
      double sum = 0;
      for (const io::LoadResult& r : in)
        for (const DatabaseData& x : r.databases)
          if (x.name == first.name)
            for (const auto& s : x.statistics)
              if (s.first == key) sum += s.second;
      d.statistics.emplace_back(key, sum);
    }
    d.statistics.emplace_back("merge.inputs", static_cast<double>(in.size()));
    out.push_back(std::move(d));
  }
  for (std::size_t k = 1; k < in.size(); ++k)
    if (in[k].databases.size() != in.front().databases.size()) {
      std::fprintf(stderr, "epc merge: %s holds %zu databases, %s holds %zu\n", o.inputs[k].c_str(),
                   in[k].databases.size(), o.inputs.front().c_str(), in.front().databases.size());
      return 2;
    }
  std::string error;
  io::WriteOptions wo;
  wo.created_utc = fixed_timestamp();
  if (!io::write_artifact(o.output, out, &error, wo)) {
    std::fprintf(stderr, "epc merge: %s\n", error.c_str());
    return 1;
  }
  for (const DatabaseData& d : out) {
    long n = 0;
    for (const auto& t : d.tables) n += static_cast<long>(t.entries());
    std::printf("epc merge: %s: database '%s', %ld controllers from %zu inputs\n", o.output.c_str(),
                d.name.c_str(), n, in.size());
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
