#pragma once
// One text per Ipopt return status, for the messages of every Ipopt-based solve (the reference
// QP solver, the gain fit of epc tune).
#include <coin/IpReturnCodes.hpp>

namespace epc::compiler {

/// A short lower-case description of `status` ("solve succeeded", "maximum iterations
/// exceeded", ...); "ipopt failed" for the rest. Static storage, never null.
const char* ipopt_status_text(Ipopt::ApplicationReturnStatus status);

}  // namespace epc::compiler
