#pragma once
// SOURCE_DATE_EPOCH (the reproducible-builds convention) fixes an artifact's created_utc,
// the only time-dependent bytes of the file.
#include <cstdlib>
#include <ctime>
#include <string>

namespace epc::cli {

/// "YYYY-MM-DDTHH:MM:SSZ" of SOURCE_DATE_EPOCH, or empty (the current time) when unset or
/// not a non-negative integer.
inline std::string fixed_timestamp() {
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

}  // namespace epc::cli
