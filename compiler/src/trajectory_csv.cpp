#include "epc/compiler/trajectory_csv.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <new>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "epc/compiler/config_error.hpp"
#include "epc/io/output_file.hpp"
#include "trajectory_smoothing.hpp"
#include "yaml_reader.hpp"

namespace epc::compiler {
namespace {

// Column layout: channel group (0 position, 1 yaw), derivative order, component.
struct ColumnKind {
  const char* name;
  int group, order, component;
};
constexpr ColumnKind kColumns[] = {
    {"t", -1, 0, 0}, {"px", 0, 0, 0},  {"py", 0, 0, 1},       {"pz", 0, 0, 2},      {"vx", 0, 1, 0},
    {"vy", 0, 1, 1}, {"vz", 0, 1, 2},  {"ax", 0, 2, 0},       {"ay", 0, 2, 1},      {"az", 0, 2, 2},
    {"jx", 0, 3, 0}, {"jy", 0, 3, 1},  {"jz", 0, 3, 2},       {"sx", 0, 4, 0},      {"sy", 0, 4, 1},
    {"sz", 0, 4, 2}, {"yaw", 1, 0, 0}, {"yaw_rate", 1, 1, 0}, {"yaw_acc", 1, 2, 0},
};
constexpr int kKinds = static_cast<int>(sizeof(kColumns) / sizeof(kColumns[0]));
constexpr int kMinRows = 4;

int kind_of(const std::string& name) {
  for (int k = 0; k < kKinds; ++k)
    if (name == kColumns[k].name) return k;
  return -1;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) cells.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') cells.emplace_back();  // a trailing empty cell
  return cells;
}

[[noreturn]] void fail(const std::string& file, int line, const std::string& column,
                       const std::string& what) {
  std::ostringstream os;
  os << file << ":" << line << ": ";
  if (!column.empty()) os << "column '" << column << "': ";
  os << what;
  throw CsvError(os.str());
}

}  // namespace

struct CsvTrajectory::Fit {
  // spline[group][order]: present when the file had that channel.
  std::optional<SmoothingSpline> position[5], yaw[3];
  double t0 = 0;
};

CsvTrajectory::CsvTrajectory() = default;
CsvTrajectory::CsvTrajectory(CsvTrajectory&&) noexcept = default;
CsvTrajectory& CsvTrajectory::operator=(CsvTrajectory&&) noexcept = default;
CsvTrajectory::~CsvTrajectory() = default;

CsvTrajectory CsvTrajectory::load(const std::string& path, const CsvOptions& options) {
  if (const std::string bad = io::check_input_file(path); !bad.empty())
    throw CsvError(path + ": " + bad + " (expected a CSV file)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CsvError(path + ": cannot open the file (expected a readable CSV file)");
  try {
    return read(in, path, options);
  } catch (const std::bad_alloc&) {
    throw CsvError(path + ": not enough memory to read the file (expected at most " +
                   std::to_string(options.limits.max_samples) + " rows)");
  }
}

CsvTrajectory CsvTrajectory::parse(const std::string& text, const std::string& name,
                                   const CsvOptions& options) {
  std::istringstream in(text);
  return read(in, name, options);
}

CsvTrajectory CsvTrajectory::read(std::istream& in, const std::string& name,
                                  const CsvOptions& options) {
  if (!(options.cutoff_hz >= 0) || !std::isfinite(options.cutoff_hz))
    throw CsvError(name + ": cutoff_hz must be a non-negative number");
  const ReferenceLimits& lim = options.limits;
  for (const double v : {lim.max_duration, lim.min_step, lim.max_step, lim.max_position,
                         lim.max_yaw, lim.max_speed, lim.max_acceleration})
    if (!(v > 0) || !std::isfinite(v)) throw CsvError(name + ": limits must be positive numbers");
  if (lim.max_samples < kMinRows || !(lim.min_step <= lim.max_step))
    throw CsvError(name + ": limits need max_samples >= 4 and min_step <= max_step");
  // Largest magnitude of each column kind (time, positions, ... as in kColumns).
  auto bound_of = [&](int k) {
    const ColumnKind& c = kColumns[k];
    if (c.group == 0 && c.order <= 2)
      return c.order == 0 ? lim.max_position
                          : (c.order == 1 ? lim.max_speed : lim.max_acceleration);
    if (c.group == 1 && c.order == 0) return lim.max_yaw;
    return YamlReader::kMaxMagnitude;
  };
  std::string line;
  int line_no = 0, header_line = 0;
  std::vector<std::string> header;
  std::vector<int> kind;  // kColumns index of each file column
  std::vector<std::vector<double>> values(kKinds);
  int last_line = 0;
  std::vector<int> row_line;  // the file line of each row, for the checks after the fit
  while (std::getline(in, line)) {
    ++line_no;
    // A UTF-8 byte order mark (some spreadsheets write one) is not part of the first cell.
    if (line_no == 1 && line.compare(0, 3, "\xef\xbb\xbf") == 0) line.erase(0, 3);
    const std::string stripped = trim(line);
    if (stripped.empty() || stripped[0] == '#') continue;
    const std::vector<std::string> cells = split(stripped);
    if (header.empty()) {
      header_line = line_no;
      header = cells;
      std::vector<int> column_of(kKinds, -1);
      for (std::size_t c = 0; c < cells.size(); ++c) {
        const int k = kind_of(cells[c]);
        if (k < 0) {
          std::string known;
          for (const ColumnKind& ck : kColumns)
            known += std::string(known.empty() ? "" : ", ") + ck.name;
          fail(name, line_no, cells[c], "unknown column (expected one of: " + known + ")");
        }
        if (column_of[k] >= 0)
          fail(name, line_no, cells[c],
               "duplicate column (columns " + std::to_string(column_of[k] + 1) + " and " +
                   std::to_string(c + 1) + ")");
        column_of[k] = static_cast<int>(c);
        kind.push_back(k);
      }
      for (const char* required : {"t", "px", "py", "pz"})
        if (column_of[kind_of(required)] < 0)
          fail(name, line_no, required, "missing required column");
      // Derivatives come in complete triples; yaw rates need the yaw itself.
      for (int k = 0; k < kKinds; ++k) {
        if (column_of[k] < 0 || kColumns[k].group != 0) continue;
        for (int other = 0; other < kKinds; ++other)
          if (kColumns[other].group == 0 && kColumns[other].order == kColumns[k].order &&
              column_of[other] < 0)
            fail(name, line_no, kColumns[other].name,
                 std::string("missing column (") + kColumns[k].name +
                     " is given: derivative columns come as x, y, z triples)");
      }
      if (column_of[kind_of("yaw")] < 0)
        for (const char* rate : {"yaw_rate", "yaw_acc"})
          if (column_of[kind_of(rate)] >= 0)
            fail(name, line_no, rate, "given without a 'yaw' column");
      continue;
    }
    if (static_cast<long>(row_line.size()) >= lim.max_samples)
      fail(name, line_no, "",
           "more than " + std::to_string(lim.max_samples) +
               " rows (the limit max_samples; a family's 'limits' block raises it)");
    if (cells.size() != header.size())
      fail(name, line_no, "",
           "expected " + std::to_string(header.size()) + " cells (as in the header, line " +
               std::to_string(header_line) + "), got " + std::to_string(cells.size()));
    for (std::size_t c = 0; c < cells.size(); ++c) {
      const std::string& cell = cells[c];
      char* end = nullptr;
      errno = 0;
      const double v = cell.empty() ? 0.0 : std::strtod(cell.c_str(), &end);
      if (cell.empty() || end != cell.c_str() + cell.size())
        fail(name, line_no, header[c], "expected a number, got '" + cell + "'");
      if (!std::isfinite(v))
        fail(name, line_no, header[c], "expected a finite number, got '" + cell + "'");
      const int k = kind[c];
      if (!(std::abs(v) <= bound_of(k)))
        fail(name, line_no, header[c],
             "expected a magnitude of at most " + format_number(bound_of(k)) + ", got '" + cell +
                 "'");
      if (kColumns[k].group < 0 && !values[k].empty()) {
        const double prev = values[k].back();
        if (!(v > prev))
          fail(name, line_no, header[c],
               "time must increase strictly (" + cell + " after " + format_number(prev) + ")");
        const double step = v - prev;
        if (!(step >= lim.min_step && step <= lim.max_step))
          fail(name, line_no, header[c],
               "expected a time step in " + format_number(lim.min_step) + ".." +
                   format_number(lim.max_step) + " s (limits min_step, max_step), got " +
                   format_number(step) + " s after " + format_number(prev));
        if (!(v - values[k].front() <= lim.max_duration))
          fail(name, line_no, header[c],
               "the flight lasts more than " + format_number(lim.max_duration) +
                   " s (the limit max_duration)");
      }
      values[k].push_back(v);
    }
    row_line.push_back(line_no);
    last_line = line_no;
  }
  if (header.empty())
    fail(name, std::max(line_no, 1), "", "no header row (expected t,px,py,pz,...)");
  const std::vector<double>& t = values[kind_of("t")];
  const int n = static_cast<int>(t.size());
  if (n < kMinRows)
    fail(name, n > 0 ? last_line : header_line, "t",
         "needs at least " + std::to_string(kMinRows) + " rows, got " + std::to_string(n));

  CsvTrajectory traj;
  traj.columns_ = header;
  traj.rows_ = n;
  traj.duration_ = t.back() - t.front();
  traj.sample_rate_ = (n - 1) / traj.duration_;
  traj.cutoff_hz_ =
      options.cutoff_hz > 0 ? options.cutoff_hz : std::min(1.5, traj.sample_rate_ / 10);
  // Above the Nyquist frequency of the samples there is nothing to keep, and the spline's
  // knot count (8 per cutoff period) would grow without bound.
  if (!(traj.cutoff_hz_ <= traj.sample_rate_ / 2))
    fail(name, header_line, "",
         "cutoff_hz " + format_number(traj.cutoff_hz_) + " Hz is above half the sample rate (" +
             format_number(traj.sample_rate_ / 2) + " Hz)");
  traj.fit_ = std::make_unique<Fit>();
  traj.fit_->t0 = t.front();
  for (int group = 0; group < 2; ++group) {
    for (int order = 0; order < (group == 0 ? 5 : 3); ++order) {
      std::vector<int> comps;
      for (int k = 0; k < kKinds; ++k)
        if (kColumns[k].group == group && kColumns[k].order == order && !values[k].empty())
          comps.push_back(k);
      if (comps.empty()) continue;
      Mat y(n, static_cast<Index>(comps.size()));
      for (std::size_t c = 0; c < comps.size(); ++c)
        for (int i = 0; i < n; ++i) y(i, static_cast<Index>(c)) = values[comps[c]][i];
      if (group == 1 && order == 0) {
        // Unwrap: a logged yaw jumps by 2 pi where it crosses +-pi.
        for (int i = 1; i < n; ++i)
          y(i, 0) = y(i - 1, 0) + std::remainder(y(i, 0) - y(i - 1, 0), 2 * M_PI);
      }
      auto& slot = group == 0 ? traj.fit_->position[order] : traj.fit_->yaw[order];
      slot.emplace(t, y, traj.cutoff_hz_);
      // sample() evaluates every spline on the position's basis.
      if (!traj.fit_->position[0] || !slot->same_knots(*traj.fit_->position[0]))
        throw std::logic_error(name + ": the smoothing splines of one file must share knots");
    }
  }
  // The derivatives the smoothing gives must be a multirotor's too: positions that are in
  // bounds but jump between close samples would otherwise become huge references.
  Vec out(3);
  for (int order = 1; order <= 2; ++order) {
    const double bound = order == 1 ? lim.max_speed : lim.max_acceleration;
    const std::optional<SmoothingSpline>* splines = traj.fit_->position;
    int base = order;
    while (!splines[base]) --base;
    for (int i = 0; i < n; ++i) {
      splines[base]->evaluate(t[static_cast<std::size_t>(i)], order - base, out);
      for (int axis = 0; axis < 3; ++axis)
        if (!(std::abs(out(axis)) <= bound))
          fail(name, row_line[static_cast<std::size_t>(i)], "",
               std::string("the smoothed reference reaches ") + (order == 1 ? "v" : "a") +
                   "xyz"[axis] + " = " + format_number(out(axis)) +
                   (order == 1 ? " m/s (the limit max_speed is "
                               : " m/s^2 (the limit max_acceleration is ") +
                   format_number(bound) + ")");
    }
  }
  return traj;
}

ReferenceSample CsvTrajectory::sample(double t) const {
  const bool hold = !(t >= 0 && t <= duration_);  // NaN holds the start
  const double x = fit_->t0 + (t > duration_ ? duration_ : (t >= 0 ? t : 0.0));
  ReferenceSample r;
  // Each group's derivatives come from the highest given channel at or below them; the orders
  // one spline serves are evaluated in one pass (SmoothingSpline::evaluate_orders). No heap.
  // Every spline of a file is fitted to the same times with the same cutoff: one basis
  // serves them all (SmoothingSpline::same_knots, checked when the file was read).
  double out[(SmoothingSpline::kMaxOrder + 1) * 3];
  SmoothingSpline::Basis basis;
  fit_->position[0]->basis(x, basis);
  auto eval = [&](const std::optional<SmoothingSpline>* splines, int last, double* dst, int width) {
    for (int d = last; d >= 0;) {
      int base = d;
      while (!splines[base]) --base;
      splines[base]->evaluate_orders(basis, 0, d - base, out);
      for (int k = base; k <= d; ++k)
        for (int ch = 0; ch < width; ++ch) dst[k * width + ch] = out[(k - base) * width + ch];
      d = base - 1;
    }
  };
  double pos[5 * 3];
  const int last_p = hold ? 0 : 4;
  eval(fit_->position, last_p, pos, 3);
  Vec3* dst[5] = {&r.p, &r.v, &r.a, &r.j, &r.s};
  for (int d = 0; d <= last_p; ++d) *dst[d] = Vec3(pos[3 * d], pos[3 * d + 1], pos[3 * d + 2]);
  if (fit_->yaw[0]) {
    double yaw[3];
    const int last_y = hold ? 0 : 2;
    eval(fit_->yaw, last_y, yaw, 1);
    double* ydst[3] = {&r.yaw, &r.yaw_rate, &r.yaw_acc};
    for (int d = 0; d <= last_y; ++d) *ydst[d] = yaw[d];
  }
  return r;
}

std::vector<std::string> csv_files_in(const std::string& folder, const std::string& what) {
  namespace fs = std::filesystem;
  std::vector<std::string> files;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().extension() == ".csv") files.push_back(it->path().string());
  if (ec)
    throw ConfigError(folder + ": " + what + ": cannot list the folder (" + ec.message() + ")");
  if (files.empty())
    throw ConfigError(folder + ": " + what +
                      ": expected a CSV file or a folder of CSV files; the folder holds no "
                      ".csv file");
  std::sort(files.begin(), files.end());
  for (const std::string& file : files)
    if (const std::string bad = io::check_input_file(file); !bad.empty())
      throw ConfigError(file + ": " + what + ": " + bad + " (expected a CSV reference log)");
  return files;
}

}  // namespace epc::compiler
