#pragma once
// Trajectory families from YAML: a sequence of mappings, one per family, each naming its
// `family` kind and that kind's parameters (docs/trajectories.md lists every key). Every
// error is a ConfigError naming the file, the line and the key.
#include <string>
#include <vector>

#include "epc/compiler/trajectory_family.hpp"
#include "yaml_reader.hpp"

namespace epc::compiler {

/// Parses the sequence `seq`; csv file names are relative to `base_dir` (the YAML file's
/// folder) unless absolute, and must name readable files. Ranges are a number (fixed) or
/// [lo, hi] with lo <= hi; counts are positive; speeds, durations, periods, radii and
/// times are positive.
std::vector<TrajectoryFamily> load_trajectory_families(const YamlReader& seq,
                                                       const std::string& base_dir);

}  // namespace epc::compiler
