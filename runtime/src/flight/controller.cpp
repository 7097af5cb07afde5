#include "epc/flight/controller.hpp"

namespace epc::flight {

const char* to_string(TickOutcome o) {
  switch (o) {
    case TickOutcome::kOptimal:
      return "optimal";
    case TickOutcome::kFallback:
      return "fallback";
    case TickOutcome::kLastResort:
      return "last resort";
    case TickOutcome::kFailed:
      return "failed";
  }
  return "unknown";
}

}  // namespace epc::flight
