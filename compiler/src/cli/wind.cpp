// `epc wind-field --config FILE.yaml`: the row-of-fans wind field of report section 4.3
// (eq. 4.4-4.11) sampled on an xy grid, as CSV on stdout or, with --out, in a file written
// whole (a temporary renamed into place) so a reader never sees half a grid. Without --seed
// the mean field is written; with it, each grid point gets one noisy sample of eq. 4.11
// drawn from that seed, row by row, so the same seed gives the same file.
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

#include "../sim/wind_yaml.hpp"
#include "commands.hpp"
#include "epc/compiler/sim/noise.hpp"
#include "epc/compiler/sim/wind_field.hpp"
#include "epc/io/output_file.hpp"
#include "options.hpp"

namespace epc::cli {
namespace {

struct WindOptions {
  std::string config;
  std::string x_range = "-10,10";
  std::string y_range = "-10,10";
  double step = 0.5;
  std::string out;
  std::int64_t seed = -1;  // < 0: the mean field
};
WindOptions g_wind;

// A grid larger than this is almost certainly a unit slip (a step in mm, a range in km).
constexpr double kMaxGridPoints = 1e7;

struct Range {
  double lo = 0.0;
  double hi = 0.0;
};

// "LO,HI" (or "LO:HI") with finite LO <= HI.
bool parse_range(const char* option, const std::string& text, Range& r) {
  const std::size_t sep = text.find_first_of(",:");
  bool ok = sep != std::string::npos && sep > 0 && sep + 1 < text.size();
  if (ok) {
    const std::string a = text.substr(0, sep), b = text.substr(sep + 1);
    char* end_a = nullptr;
    char* end_b = nullptr;
    r.lo = std::strtod(a.c_str(), &end_a);
    r.hi = std::strtod(b.c_str(), &end_b);
    ok = end_a == a.c_str() + a.size() && end_b == b.c_str() + b.size() && std::isfinite(r.lo) &&
         std::isfinite(r.hi) && r.lo <= r.hi;
  }
  if (!ok)
    std::fprintf(stderr,
                 "epc wind-field: %s '%s': expected LO,HI in m with LO <= HI (e.g. %s=-5,5)\n",
                 option, text.c_str(), option);
  return ok;
}

// Grid points from lo to hi inclusive: the last one is dropped only if hi is not reached
// within a billionth of a step, so -5,5 with step 0.1 gives 101 points despite rounding.
std::size_t points(const Range& r, double step) {
  return static_cast<std::size_t>(std::floor((r.hi - r.lo) / step + 1e-9)) + 1;
}

// %.10g: ten significant digits keep the CSV readable and exact far below the noise.
void write_rows(std::FILE* f, const compiler::WindField& field, const Range& xr, const Range& yr,
                double step, std::int64_t seed) {
  compiler::GaussianNoise rng(static_cast<std::uint64_t>(seed < 0 ? 0 : seed));
  std::fprintf(f, "x,y,signed_distance,wind_x,wind_y,wind_z,speed\n");
  const std::size_t nx = points(xr, step), ny = points(yr, step);
  for (std::size_t j = 0; j < ny; ++j) {
    const double y = yr.lo + static_cast<double>(j) * step;
    for (std::size_t i = 0; i < nx; ++i) {
      const double x = xr.lo + static_cast<double>(i) * step;
      const Vec3 p(x, y, 0.0);
      const Vec3 w = seed < 0 ? field.mean_velocity(p) : field.velocity(p, rng);
      std::fprintf(f, "%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g\n", x, y, field.signed_distance(p),
                   w.x(), w.y(), w.z(), w.norm());
    }
  }
}

int write_file(const WindOptions& o, const compiler::WindField& field, const Range& xr,
               const Range& yr) {
  auto give_up = [&](const std::string& why) {
    std::fprintf(stderr, "epc wind-field: --out %s; nothing written\n", why.c_str());
    return 2;
  };
  io::OutputFile out(o.out);  // removes its temporary on every early return
  if (std::string e = out.open(); !e.empty()) return give_up(e);
  // Streamed through stdio on a duplicate of the temporary's descriptor: the grid can be
  // large; the temporary itself is synced and renamed by commit().
  const int fd = ::dup(out.fd());
  std::FILE* f = fd >= 0 ? ::fdopen(fd, "wb") : nullptr;
  if (!f) {
    if (fd >= 0) ::close(fd);
    return give_up(o.out + ": cannot write: " + std::strerror(errno));
  }
  write_rows(f, field, xr, yr, o.step, o.seed);
  const bool write_failed = std::ferror(f) != 0 || std::fflush(f) != 0;
  const int err = errno;
  if (std::fclose(f) != 0 || write_failed)
    return give_up(o.out + ": cannot write: " + std::strerror(err));
  if (std::string e = out.commit(); !e.empty()) return give_up(e);
  return 0;
}

int run_wind(const WindOptions& o) {
  Range xr, yr;
  if (!parse_range("--x-range", o.x_range, xr) || !parse_range("--y-range", o.y_range, yr))
    return 2;
  if (!(std::isfinite(o.step) && o.step > 0)) {
    std::fprintf(stderr, "epc wind-field: --step %g: expected a positive grid step in m\n", o.step);
    return 2;
  }
  const double n =
      (std::floor((xr.hi - xr.lo) / o.step) + 1) * (std::floor((yr.hi - yr.lo) / o.step) + 1);
  if (!(n <= kMaxGridPoints)) {
    std::fprintf(stderr,
                 "epc wind-field: the grid would have %.3g points (at most %.0f); expected a "
                 "larger --step or smaller ranges\n",
                 n, kMaxGridPoints);
    return 2;
  }
  if (!o.out.empty())
    if (const std::string bad = io::check_output_path(o.out, {o.config}); !bad.empty()) {
      std::fprintf(stderr, "epc wind-field: --out %s; nothing written\n", bad.c_str());
      return 2;
    }
  // The config is read (and any error raised) before anything is written.
  const compiler::WindField field(compiler::load_wind_config(o.config));
  if (o.out.empty()) {
    write_rows(stdout, field, xr, yr, o.step, o.seed);
    return std::fflush(stdout) == 0 ? 0 : 1;
  }
  return write_file(o, field, xr, yr);
}

}  // namespace

void register_wind_field(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "wind-field", "Sample the row-of-fans wind field (report section 4.3) on an xy grid as CSV");
  sub->add_option("--config", g_wind.config, "YAML file with a top-level `wind:` block")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--x-range", g_wind.x_range, "Grid x extent LO,HI in m (e.g. -5,5)")
      ->capture_default_str();
  sub->add_option("--y-range", g_wind.y_range, "Grid y extent LO,HI in m (e.g. -5,5)")
      ->capture_default_str();
  sub->add_option("--step", g_wind.step, "Grid spacing in m")
      ->check(FiniteNumber(0, 1e6, true))
      ->capture_default_str();
  sub->add_option("-o,--out", g_wind.out, "CSV file to write (default: stdout)");
  sub->add_option("--seed", g_wind.seed,
                  "Add the eq. 4.11 noise, one sample per point from this seed (default: the "
                  "mean field)")
      ->check(IntegerIn(0, 999999999999));
  sub->callback([] { set_command([] { return run_wind(g_wind); }); });
}

}  // namespace epc::cli
