#pragma once
// Strict checks of numeric command-line options. CLI11's own conversions wrap "-1" into
// 2^64 - 1 for an unsigned option, saturate "1e23" and "18446744073709551616", read "0x10",
// and let "nan" pass PositiveNumber (nan > 0 and nan <= 0 are both false); these validators
// run on the text before any conversion, so such values fail with exit code 2 and a message
// that quotes at most 40 characters of the value.
#include <CLI/CLI.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "../yaml_reader.hpp"

namespace epc::cli {

namespace detail {

inline std::string quoted(const std::string& s) {
  return "'" + (s.size() > 40 ? s.substr(0, 40) + "..." : s) + "'";
}

}  // namespace detail

/// Exactly the unsigned 64-bit decimal integers, 0 .. 18446744073709551615.
inline CLI::Validator Uint64Decimal() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        bool digits = !s.empty() && s.size() <= 20;
        for (char c : s) digits = digits && c >= '0' && c <= '9';
        errno = 0;
        if (digits) std::strtoull(s.c_str(), nullptr, 10);
        if (!digits || errno == ERANGE)
          return detail::quoted(s) + ": expected a decimal integer in 0..18446744073709551615";
        return {};
      },
      "UINT64");
}

/// A finite decimal number in [lo, hi] (lo excluded when `open_lo`); hi may be infinite.
inline CLI::Validator FiniteNumber(double lo, double hi, bool open_lo = false) {
  const std::string range = std::string(open_lo ? "(" : "[") + compiler::format_number(lo) + ", " +
                            (std::isinf(hi) ? std::string("inf") : compiler::format_number(hi)) +
                            (std::isinf(hi) ? ")" : "]");
  return CLI::Validator(
      [lo, hi, open_lo, range](std::string& s) -> std::string {
        char* end = nullptr;
        errno = 0;
        const double v = s.empty() ? 0.0 : std::strtod(s.c_str(), &end);
        const bool parsed = !s.empty() && end == s.c_str() + s.size() && errno != ERANGE &&
                            std::isfinite(v) && s.find_first_of("xXpP") == std::string::npos;
        if (!parsed || !(open_lo ? v > lo : v >= lo) || !(v <= hi))
          return detail::quoted(s) + ": expected a finite number in " + range;
        return {};
      },
      "NUMBER in " + range);
}

/// A decimal integer (optional sign) in [lo, hi].
inline CLI::Validator IntegerIn(long lo, long hi) {
  const std::string range = std::to_string(lo) + ".." + std::to_string(hi);
  return CLI::Validator(
      [lo, hi, range](std::string& s) -> std::string {
        std::size_t i = !s.empty() && (s[0] == '-' || s[0] == '+') ? 1 : 0;
        bool digits = s.size() > i && s.size() <= 12;
        for (; digits && i < s.size(); ++i) digits = s[i] >= '0' && s[i] <= '9';
        const long v = digits ? std::strtol(s.c_str(), nullptr, 10) : 0;
        if (!digits || v < lo || v > hi)
          return detail::quoted(s) + ": expected an integer in " + range;
        return {};
      },
      "INT in " + range);
}

/// The growth anticipation options of epc simulate and epc report (docs/growth.md; checked
/// further by compiler::set_anticipation).
inline void add_anticipation_options(CLI::App* sub, int& anticipate, int& substeps, int& perturb,
                                     std::vector<double>& sigma) {
  sub->add_option("--anticipate", anticipate,
                  "--grow: after each miss also solve this many prediction steps ahead along its "
                  "plan and store their sets (0: Alg. 1 alone)")
      ->check(IntegerIn(0, 100));
  sub->add_option("--anticipate-substeps", substeps,
                  "--anticipate: solves per prediction step (the step divided evenly)")
      ->check(IntegerIn(1, 100));
  sub->add_option("--perturb", perturb,
                  "--grow: after each miss also solve this many seeded estimate errors about it")
      ->check(IntegerIn(0, 1000));
  sub->add_option("--perturb-sigma", sigma,
                  "--perturb: standard deviations of the estimate errors, one for every state "
                  "or one per state")
      ->delimiter(',');
}

}  // namespace epc::cli
