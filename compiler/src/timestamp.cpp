#include "epc/compiler/timestamp.hpp"

#include <cstdlib>
#include <ctime>

namespace epc::compiler {

std::string fixed_timestamp() {
  const char* e = std::getenv("SOURCE_DATE_EPOCH");
  if (!e || !*e) return {};
  char* end = nullptr;
  const long long v = std::strtoll(e, &end, 10);
  if (*end != '\0' || v < 0) return {};
  const std::time_t t = static_cast<std::time_t>(v);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace epc::compiler
