#include "epc/compiler/control/fallback_database.hpp"

#include <stdexcept>
#include <utility>

#include "epc/db/builder.hpp"

namespace epc::compiler {

std::unique_ptr<Database> fallback_database(const DatabaseData& base, const std::string& who) {
  DatabaseData empty = base;
  empty.tables.clear();
  {
    DatabaseBuilder b(empty);
    empty = b.finish();
  }
  std::string error;
  std::unique_ptr<Database> db = Database::create(std::move(empty), &error);
  if (!db) throw std::invalid_argument(who + ": " + error);
  return db;
}

}  // namespace epc::compiler
