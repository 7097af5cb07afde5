#include "build_inputs.hpp"

#include "epc/compiler/build/build.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"

#include <cstdlib>

namespace epc::compiler {

bool parse_shard(const std::string& s, int& index, int& count) {
  const auto slash = s.find('/');
  if (slash == std::string::npos) return false;
  try {
    std::size_t a = 0, b = 0;
    index = std::stoi(s.substr(0, slash), &a);
    count = std::stoi(s.substr(slash + 1), &b);
    if (a != slash || b != s.size() - slash - 1) return false;
  } catch (...) {
    return false;
  }
  return count >= 1 && index >= 0 && index < count;
}

std::vector<std::string> build_inputs(const BuildConfig& cfg) {
  std::vector<std::string> in{cfg.file, cfg.project.vehicle_file, cfg.project.problem_file,
                              cfg.exploration_file, cfg.inner_problem_file};
  for (const auto& f : cfg.trajectories)
    in.insert(in.end(), f.spec().files.begin(), f.spec().files.end());
  if (cfg.has_evaluation) {
    in.push_back(cfg.evaluation.file);
    for (const auto& f : cfg.evaluation.trajectories)
      in.insert(in.end(), f.spec().files.begin(), f.spec().files.end());
  }
  return in;
}

std::string unusable_outputs(const std::string& output, const std::string& ckpt,
                             std::vector<std::string> inputs) {
  inputs.push_back(ckpt);
  std::string bad = io::check_output_path(output, inputs);
  inputs.back() = output;
  if (bad.empty()) bad = io::check_output_path(ckpt, inputs);
  return bad;
}

std::string load_grown(const BuildOptions& o, const BuildConfig& cfg, const DatabaseData& base,
                       int added_references, GrownFrom& out) {
  if (cfg.has_inner)
    return "--from: a cascaded build (" + o.config +
           " names an inner_problem) is built from the start; --from grows outer-loop and "
           "full-state databases";
  if (added_references == 0 && !cfg.has_refinement)
    return "--from " + o.from +
           ": nothing new to fly: give --add-references logs (or a config with a refinement "
           "block)";
  const io::LoadResult r = io::read_artifact(o.from);
  if (!r.ok) return "--from: " + r.error;
  const DatabaseData* pick = nullptr;
  std::string names;
  for (const DatabaseData& d : r.databases) {
    if (d.name == base.name) pick = &d;
    names += (names.empty() ? "" : ", ") + d.name;
  }
  if (!pick)
    return "--from " + o.from + ": no database named '" + base.name + "' (it holds " + names +
           "; pick one with --name)";
  if (problem_hash(*pick) != problem_hash(base))
    return "--from " + o.from + ": database '" + pick->name +
           "' was built for another vehicle or problem than " + o.config +
           "; grow it with the config it was built with";
  out.tables = pick->tables;
  for (const ControllerTableData& t : out.tables) {
    out.kept.push_back(t.entries());
    out.entries += static_cast<long>(t.entries());
  }
  out.digest = file_digest(o.from);
  return {};
}

}  // namespace epc::compiler
