#pragma once
// The database every exact controller keeps for the ticks its QP cannot solve: no stored
// controllers, so that its query answers with the runtime's soft-constrained fallback.
#include <memory>
#include <string>

#include "epc/db/database.hpp"

namespace epc::compiler {

/// A database of `base`'s problem with no controllers: its query is the runtime's
/// soft-constrained fallback (eq. 2.36-2.37), which flies the ticks an exact QP could not
/// solve. Throws std::invalid_argument, prefixed by `who`, when the problem does not load.
/// Allocates.
std::unique_ptr<Database> fallback_database(const DatabaseData& base, const std::string& who);

}  // namespace epc::compiler
