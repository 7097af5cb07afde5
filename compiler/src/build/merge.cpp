#include "epc/compiler/build/merge.hpp"

#include <cstdio>
#include <utility>

#include "epc/compiler/build/build.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"

namespace epc::compiler {
namespace {

// "A.h5, B.h5 and C.h5": the inputs summed so far.
std::string merged_names(const std::vector<std::string>& inputs, std::size_t upto) {
  std::string s;
  for (std::size_t k = 0; k <= upto && k < inputs.size(); ++k)
    s += (k == 0 ? "" : k == upto ? " and " : ", ") + inputs[k];
  return s;
}

MergeResult failed(int code, std::string error) {
  MergeResult r;
  r.exit_code = code;
  r.error = std::move(error);
  return r;
}

}  // namespace

MergeResult merge_databases(const MergeOptions& o) {
  // Before anything is loaded: the output must be writable and none of the inputs.
  if (const std::string bad = io::check_output_path(o.output, o.inputs); !bad.empty())
    return failed(2, bad);
  if (o.inputs.empty()) return failed(2, "no artifacts to merge");
  std::vector<io::LoadResult> in;
  for (const std::string& f : o.inputs) {
    in.push_back(io::read_artifact(f));
    if (!in.back().ok) return failed(2, in.back().error);
  }
  MergeResult r;
  r.inputs = static_cast<int>(in.size());
  for (const DatabaseData& first : in.front().databases) {
    DatabaseBuilder b(first, true);
    const std::uint64_t h = problem_hash(first);
    for (std::size_t k = 1; k < in.size(); ++k) {
      const DatabaseData* other = nullptr;
      for (const DatabaseData& d : in[k].databases)
        if (d.name == first.name) other = &d;
      if (!other)
        return failed(2, o.inputs[k] + ": no database '" + first.name + "' (present in " +
                             o.inputs.front() + ")");
      if (problem_hash(*other) != h) {
        char hashes[96];
        std::snprintf(hashes, sizeof hashes, "(hash %016llx, expected %016llx as in ",
                      static_cast<unsigned long long>(problem_hash(*other)),
                      static_cast<unsigned long long>(h));
        return failed(2, o.inputs[k] + ": database '" + first.name +
                             "' was built for another problem " + hashes + o.inputs.front() + ")");
      }
      if (const std::string e = b.absorb(*other); !e.empty())
        return failed(
            2, "merging " + merged_names(o.inputs, k) + ": database '" + first.name + "': " + e);
    }
    if (o.max_per_table > 0) b.evict_to(static_cast<std::size_t>(o.max_per_table), false);
    DatabaseData d = b.finish();
    // Sum the additive exploration counts; the rest of the statistics describe one build.
    d.statistics.clear();
    for (const char* key : {"exploration.trajectories", "exploration.ticks", "exploration.misses",
                            "exploration.qp_failures"}) {
      double sum = 0;
      for (const io::LoadResult& l : in)
        for (const DatabaseData& x : l.databases)
          if (x.name == first.name)
            for (const auto& s : x.statistics)
              if (s.first == key) sum += s.second;
      d.statistics.emplace_back(key, sum);
    }
    d.statistics.emplace_back("merge.inputs", static_cast<double>(in.size()));
    r.databases.push_back(std::move(d));
  }
  for (std::size_t k = 1; k < in.size(); ++k)
    if (in[k].databases.size() != in.front().databases.size())
      return failed(2, o.inputs[k] + " holds " + std::to_string(in[k].databases.size()) +
                           " databases, " + o.inputs.front() + " holds " +
                           std::to_string(in.front().databases.size()));
  std::string error;
  io::WriteOptions wo;
  wo.created_utc = o.created_utc.empty() ? fixed_timestamp() : o.created_utc;
  if (!io::write_artifact(o.output, r.databases, &error, wo)) return failed(1, error);
  return r;
}

}  // namespace epc::compiler
