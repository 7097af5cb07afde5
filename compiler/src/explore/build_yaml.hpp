#pragma once
// The YAML blocks a build config shares with the experiment files: `simulator` and `flight`.
#include "../yaml_reader.hpp"
#include "epc/compiler/explore/build_config.hpp"

namespace epc::compiler {

/// A `flight` block over the defaults `f`. Throws ConfigError naming file, line and key.
FlightOptions load_flight(const YamlReader& r, FlightOptions f);
/// A `simulator` block (plant kind, rates, tilt, attitude gains, noise). Throws ConfigError.
PlantConfig load_plant(const YamlReader& r);

}  // namespace epc::compiler
