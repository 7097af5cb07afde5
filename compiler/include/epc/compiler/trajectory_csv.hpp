#pragma once
// Reference trajectories read from CSV files (recorded or externally planned flights).
//
// Format (docs/trajectories.md): lines starting with '#' and blank lines are ignored; the
// first other line is the header; then one row per sample. SI units, world frame, z up.
// Required columns t, px, py, pz; optional vx vy vz, ax ay az, jx jy jz, sx sy sz (each a
// complete triple), yaw, yaw_rate, yaw_acc (the rates only with yaw), in any order. Time
// strictly increasing; at least 4 rows. A UTF-8 byte order mark before the header is
// skipped. Rows, time steps, duration and magnitudes are bounded (ReferenceLimits): a file
// past a bound is refused with its line, never read into memory without end.
//
// Every channel goes through the same minimum-snap smoothing spline (degree 7, see
// compiler/src/trajectory_smoothing.hpp for the filter it acts as); a derivative that the
// file lacks is the exact derivative of the smoothed next-lower channel it has: a log with
// positions only gives v, a, j, s as derivatives of the smoothed position. Never raw finite
// differences of the samples. Yaw is unwrapped (each step taken the short way round) before
// smoothing.
//
// Time is shifted so that the first row is t = 0. Before 0 and after duration() the
// trajectory holds the smoothed first / last position and yaw at rest.
#include <istream>
#include <stdexcept>
#include <string>
#include <vector>

#include "epc/compiler/trajectory.hpp"

namespace epc::compiler {

/// A CSV reference that cannot be used. The message names the file, the 1-based line and the
/// column: "flight.csv:17: column 'px': expected a number, got 'abc'".
class CsvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CsvOptions {
  /// Half-power cutoff of the smoothing [Hz]; 0 picks min(1.5 Hz, sample rate / 10), i.e.
  /// keeps the motion a multirotor reference has (well below 1.5 Hz for the report's
  /// flights) and removes the sensor noise above it.
  double cutoff_hz = 0;
  /// Rows, spacing, duration and magnitudes a file may have (ReferenceLimits).
  ReferenceLimits limits;
};

class CsvTrajectory final : public Trajectory {
 public:
  /// Reads and smooths `path`. Throws CsvError (file, line, column) for a bad file, and for
  /// one that does not fit in memory.
  static CsvTrajectory load(const std::string& path, const CsvOptions& options = {});
  /// The same from text in memory; `name` stands for the file in messages.
  static CsvTrajectory parse(const std::string& text, const std::string& name,
                             const CsvOptions& options = {});

  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

  int rows() const { return rows_; }
  /// Mean sample rate of the file [Hz] and the cutoff used [Hz].
  double sample_rate() const { return sample_rate_; }
  double cutoff_hz() const { return cutoff_hz_; }
  /// The columns the file had, in file order.
  const std::vector<std::string>& columns() const { return columns_; }

  CsvTrajectory(CsvTrajectory&&) noexcept;
  CsvTrajectory& operator=(CsvTrajectory&&) noexcept;
  ~CsvTrajectory() override;

 private:
  struct Fit;
  CsvTrajectory();
  static CsvTrajectory read(std::istream& in, const std::string& name, const CsvOptions& options);

  std::unique_ptr<Fit> fit_;
  std::vector<std::string> columns_;
  int rows_ = 0;
  double duration_ = 0, sample_rate_ = 0, cutoff_hz_ = 0;
};

/// The reference logs of a folder: every entry named *.csv, sorted by name (so the order is
/// deterministic), each of which must be a regular file -- a FIFO or folder of that name is
/// refused by name, not skipped. Throws ConfigError naming `folder` (and `what`, the option or
/// key that named it) when it cannot be listed, holds no .csv entry, or one is not a file.
std::vector<std::string> csv_files_in(const std::string& folder, const std::string& what);

}  // namespace epc::compiler
