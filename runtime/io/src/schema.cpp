#include "epc/io/schema.hpp"

namespace epc::io {

std::string dataset_path(const DatasetSpec& spec, const std::string& database, int table) {
  switch (spec.scope) {
    case Scope::kFile:
      return std::string("/") + spec.path;
    case Scope::kDatabase:
      return "/databases/" + database + "/" + spec.path;
    case Scope::kTable:
      return "/databases/" + database + "/tables/" + std::to_string(table) + "/" + spec.path;
  }
  return spec.path;
}

}  // namespace epc::io
