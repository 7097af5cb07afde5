#pragma once
// The `feedforward:` block of a problem config or of an experiment controller.
#include "epc/control/full_state_parameters.hpp"
#include "yaml_reader.hpp"

namespace epc::compiler {

/// Reads {input, state, thrust_limit, along_plan} over `defaults` (what the block leaves out keeps
/// its value). Throws ConfigError naming file, line and key for an unknown key or a thrust limit
/// that is not a positive number.
FeedforwardSwitch read_feedforward(const YamlReader& r, FeedforwardSwitch defaults);

}  // namespace epc::compiler
