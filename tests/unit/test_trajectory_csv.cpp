// CSV references: derivatives recovered from sampled (and noisy) positions against the
// analytic truth, every malformed-file case with its line and column, and the YAML family
// loader's errors.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <random>
#include <string>

#include "../../compiler/src/trajectory_smoothing.hpp"
#include "../../compiler/src/trajectory_yaml.hpp"
#include "epc/compiler/trajectory_csv.hpp"
#include "epc/compiler/trajectory_family.hpp"

namespace epc::compiler {
namespace {

// A folder of this process: CTest runs the cases of this file as parallel processes, and
// they write files of the same names ("bad.yaml").
struct TempDir {
  std::string path;
  TempDir() {
    const char* d = std::getenv("TMPDIR");
    path = std::string(d ? d : "/tmp") + "/epc_test_traj_" + std::to_string(::getpid());
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};
std::string temp_dir() {
  static const TempDir dir;  // removed at exit
  return dir.path;
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = temp_dir() + "/epc_test_traj_" + name;
  std::ofstream(path) << text;
  return path;
}

// Gaussian noise from the project's own generator (Box-Muller), reproducible everywhere.
double gauss(SplitMix64& rng) {
  const double u = 1.0 - rng.uniform(), v = rng.uniform();
  return std::sqrt(-2 * std::log(u)) * std::cos(2 * M_PI * v);
}

// A circle (R = 2 m, 2 m/s, so 1 rad/s: a = 2 m/s^2, 0.16 Hz) sampled at `rate` Hz for 20 s
// as positions (+ yaw facing the velocity, logged wrapped) with noise sigma [m] / 5 sigma
// [rad].
std::string circle_csv(double rate, double sigma, std::uint64_t seed) {
  const CircleTrajectory truth(2, 2, 1, 20, 0, 0, YawMode::kVelocity);
  SplitMix64 rng(seed);
  std::ostringstream os;
  os.precision(9);
  os << "# synthetic circle\nt,px,py,pz,yaw\n";
  for (int k = 0; k <= static_cast<int>(20 * rate); ++k) {
    const double t = k / rate;
    const ReferenceSample r = truth.sample(t);
    const double nx = gauss(rng), ny = gauss(rng), nz = gauss(rng), nyaw = gauss(rng);
    os << t << "," << r.p(0) + sigma * nx << "," << r.p(1) + sigma * ny << ","
       << r.p(2) + sigma * nz << "," << std::remainder(r.yaw + 5 * sigma * nyaw, 2 * M_PI) << "\n";
  }
  return os.str();
}

struct Errors {
  double p = 0, v = 0, a = 0, j = 0, s = 0, yaw = 0, yaw_rate = 0;
};

// Largest deviation from the truth over [margin, duration - margin].
Errors max_errors(const Trajectory& csv, const Trajectory& truth, double margin) {
  Errors e;
  for (double t = margin; t <= csv.duration() - margin; t += 0.005) {
    const ReferenceSample a = csv.sample(t), b = truth.sample(t);
    e.p = std::max(e.p, (a.p - b.p).norm());
    e.v = std::max(e.v, (a.v - b.v).norm());
    e.a = std::max(e.a, (a.a - b.a).norm());
    e.j = std::max(e.j, (a.j - b.j).norm());
    e.s = std::max(e.s, (a.s - b.s).norm());
    e.yaw = std::max(e.yaw, std::abs(std::remainder(a.yaw - b.yaw, 2 * M_PI)));
    e.yaw_rate = std::max(e.yaw_rate, std::abs(a.yaw_rate - b.yaw_rate));
  }
  return e;
}

TEST(CsvTrajectory, CircleAt50HzWithoutNoiseGivesTheAnalyticDerivatives) {
  const CsvTrajectory csv = CsvTrajectory::parse(circle_csv(50, 0, 1), "circle.csv");
  const CircleTrajectory truth(2, 2, 1, 20, 0, 0, YawMode::kVelocity);
  EXPECT_EQ(csv.rows(), 1001);
  EXPECT_NEAR(csv.sample_rate(), 50, 1e-9);
  EXPECT_DOUBLE_EQ(csv.cutoff_hz(), 1.5);
  // 0.16 Hz is far inside the pass band; what remains is mostly the boundary effect (near
  // the ends the penalty pulls the fit towards a cubic) decaying into the interior. Measured
  // with a margin of 1 s: 5e-6 m, 8e-5 m/s, 6e-4 m/s^2, 4e-3 m/s^3, i.e. relative errors
  // 3e-6, 4e-5, 3e-4, 2e-3 of the signal; the bounds leave a factor 2-4.
  const Errors e = max_errors(csv, truth, 1.0);
  EXPECT_LT(e.p, 2e-5);
  EXPECT_LT(e.v, 2e-4);
  EXPECT_LT(e.a, 2e-3);
  EXPECT_LT(e.j, 2e-2);
  EXPECT_LT(e.yaw, 1e-5);
  EXPECT_LT(e.yaw_rate, 1e-4);
  // Even at the ends the error stays small next to the signal (|v| = 2, |a| = 2).
  const Errors ends = max_errors(csv, truth, 0.0);
  EXPECT_LT(ends.v, 0.05);
  EXPECT_LT(ends.a, 0.5);
}

TEST(CsvTrajectory, NoisyCircleAt50HzGivesSmoothBoundedDerivatives) {
  // sigma = 3 mm (a motion-capture log is better, an onboard estimate comparable). Through a
  // filter of cutoff f_c the noise in derivative d has an rms of about
  // sigma (2 pi f_c)^d sqrt(2 f_c / rate): 0.0035 m/s on v, 0.03 m/s^2 on a at 1.5 Hz;
  // the bounds allow about 5 such standard deviations at the maximum over 3 600 samples.
  const CsvTrajectory csv = CsvTrajectory::parse(circle_csv(50, 0.003, 7), "noisy.csv");
  const CircleTrajectory truth(2, 2, 1, 20, 0, 0, YawMode::kVelocity);
  const Errors e = max_errors(csv, truth, 1.0);
  EXPECT_LT(e.p, 0.005);
  EXPECT_LT(e.v, 0.03);
  EXPECT_LT(e.a, 0.25);
  EXPECT_LT(e.yaw, 0.02);
  EXPECT_LT(e.yaw_rate, 0.15);
  // Raw central differences of the same samples would give noise sigma sqrt(2) / (2 dt)
  // = 0.1 m/s on v and sigma sqrt(6) / dt^2 = 18 m/s^2 on a: the smoother is what makes
  // the log usable for feedforward.
  EXPECT_LT(e.s, 20.0);
}

TEST(CsvTrajectory, DerivativesAreExactDerivativesOfTheSmoothedPosition) {
  const CsvTrajectory csv = CsvTrajectory::parse(circle_csv(20, 0.003, 3), "noisy20.csv");
  const double e = 1e-5;
  for (double t = 0.013; t < csv.duration(); t += 0.731) {
    const ReferenceSample m = csv.sample(t - e), p = csv.sample(t + e), c = csv.sample(t);
    EXPECT_LT(((p.p - m.p) / (2 * e) - c.v).norm(), 1e-6 * (1 + c.v.norm())) << t;
    EXPECT_LT(((p.v - m.v) / (2 * e) - c.a).norm(), 1e-6 * (1 + c.a.norm())) << t;
    EXPECT_LT(((p.a - m.a) / (2 * e) - c.j).norm(), 1e-6 * (1 + c.j.norm())) << t;
    EXPECT_LT(((p.j - m.j) / (2 * e) - c.s).norm(), 1e-5 * (1 + c.s.norm())) << t;
    EXPECT_NEAR((p.yaw - m.yaw) / (2 * e), c.yaw_rate, 1e-6 * (1 + std::abs(c.yaw_rate)));
    EXPECT_NEAR((p.yaw_rate - m.yaw_rate) / (2 * e), c.yaw_acc, 1e-6 * (1 + std::abs(c.yaw_acc)));
  }
}

// The one-pass evaluation against de Boor's algorithm (The NURBS Book, A3.1) run on each
// derivative's own coefficients, at random times (inside, at and beyond the ends) of a noisy
// three-channel fit: every order 0..4 agrees to rounding, and a sub-range of orders gives the
// same numbers as the whole range.
TEST(SmoothingSpline, OnePassEvaluationEqualsDeBoorAtEveryOrder) {
  std::mt19937_64 rng(4242);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<double> t;
  for (int i = 0; i < 400; ++i) t.push_back(0.3 + 0.02 * i);
  Mat y(400, 3);
  for (int i = 0; i < 400; ++i)
    for (int ch = 0; ch < 3; ++ch)
      y(i, ch) = std::sin((ch + 1) * t[static_cast<std::size_t>(i)]) + noise(rng);
  const SmoothingSpline spline(t, y, 2.0);
  constexpr int P = SmoothingSpline::kDegree;
  std::uniform_real_distribution<double> when(0.0, 8.8);
  double all[5 * 3], sub[2 * 3];
  for (int trial = 0; trial < 2000; ++trial) {
    const double x0 = trial == 0 ? t.front() : trial == 1 ? t.back() : when(rng);
    spline.evaluate_orders(x0, 0, SmoothingSpline::kMaxOrder, all);
    const double x = std::clamp(x0, t.front(), t.back());
    const int m = spline.interval(x);
    for (int d = 0; d <= SmoothingSpline::kMaxOrder; ++d) {
      const int q = P - d;
      const Mat& c = spline.coefficients(d);
      double scale = 0;
      for (int i = 0; i < c.rows(); ++i) scale = std::max(scale, c.row(i).cwiseAbs().maxCoeff());
      for (int ch = 0; ch < 3; ++ch) {
        double db[P + 1];
        for (int j = 0; j <= q; ++j) db[j] = c(j + m - q, ch);
        for (int r = 1; r <= q; ++r)
          for (int j = q; j >= r; --j) {
            const double lo = spline.knot(j + m - q), hi = spline.knot(j + 1 + m - r);
            const double alpha = (x - lo) / (hi - lo);
            db[j] = (1 - alpha) * db[j - 1] + alpha * db[j];
          }
        EXPECT_NEAR(all[d * 3 + ch], db[q], 1e-12 * scale) << "t " << x0 << " order " << d;
      }
    }
    spline.evaluate_orders(x0, 2, 3, sub);
    for (int k = 0; k < 6; ++k) EXPECT_EQ(sub[k], all[6 + k]);
  }
}

TEST(CsvTrajectory, HoldsItsEndsAtRestAndShiftsTimeToTheFirstRow) {
  const std::string text = "t,px,py,pz\n10,0,0,1\n10.5,1,0,1\n11,2,0,1\n11.5,3,0,1\n12,4,0,1\n";
  const CsvTrajectory csv = CsvTrajectory::parse(text, "shift.csv");
  EXPECT_DOUBLE_EQ(csv.duration(), 2.0);
  const ReferenceSample mid = csv.sample(1.0);
  EXPECT_NEAR(mid.p(0), 2.0, 1e-6);  // a straight line passes through the smoother
  EXPECT_NEAR(mid.v(0), 2.0, 1e-6);
  for (double t : {2.0 + 1e-9, 3.0, 1e6}) {
    const ReferenceSample r = csv.sample(t);
    EXPECT_EQ(r.p, csv.sample(2.0).p);
    EXPECT_EQ(r.v.norm() + r.a.norm() + r.j.norm() + r.s.norm(), 0.0);
  }
  EXPECT_EQ(csv.sample(-1).p, csv.sample(0).p);
  EXPECT_EQ(csv.sample(-1).v.norm(), 0.0);
}

TEST(CsvTrajectory, GivenDerivativeColumnsAreUsedAndHigherOnesDerivedFromThem) {
  // Inconsistent on purpose: the v column says 1 m/s while the positions stand still. v
  // must follow its column and a (missing) be the derivative of that column (0); p stays.
  std::ostringstream os;
  os << "vx,vy,vz,t,px,py,pz\n";
  for (int k = 0; k < 50; ++k) os << "1,0,0," << k * 0.1 << ",0,0,1\n";
  const CsvTrajectory csv = CsvTrajectory::parse(os.str(), "given.csv");
  const ReferenceSample r = csv.sample(2.0);
  EXPECT_NEAR(r.v(0), 1.0, 1e-9);
  EXPECT_NEAR(r.a.norm(), 0.0, 1e-9);
  EXPECT_NEAR(r.p(0), 0.0, 1e-9);
}

TEST(CsvTrajectory, ExampleFlightsLoadWithSmoothDerivativesCloseToTheirPath) {
  // The synthetic logs of scripts/make_example_flights.py: figure eight, half-length 2 m,
  // period 8 s (|a| up to about 2.5 m/s^2), noise 3 mm. Compared with the noise-free path.
  const LemniscateTrajectory eight(2.0, 8.0, 1.2, 20, 0.5, -0.3, YawMode::kVelocity);
  for (const char* name : {"synthetic_flight_20hz.csv", "synthetic_flight_100hz.csv"}) {
    const CsvTrajectory csv =
        CsvTrajectory::load(std::string(EPC_SOURCE_DIR "/datasets/trajectories/") + name);
    EXPECT_NEAR(csv.duration(), 20.0, 1e-9) << name;
    double ev = 0, ea = 0, eyaw = 0, smax = 0;
    for (double t = 1; t <= 19; t += 0.01) {
      const ReferenceSample a = csv.sample(t), b = eight.sample(t);
      ev = std::max(ev, (a.v - b.v).head<2>().norm());
      ea = std::max(ea, (a.a - b.a).head<2>().norm());
      eyaw = std::max(eyaw, std::abs(std::remainder(a.yaw - b.yaw, 2 * M_PI)));
      smax = std::max(smax, a.s.norm());
    }
    // The path's snap is at most (2 pi / 8 * 2)^4 = 5.9 m/s^4 in y; its content at 0.25 Hz
    // loses (0.25 / 1.5)^8 of its amplitude. Bounds as in the noisy circle test (20 Hz
    // data has a cutoff of 1.5 Hz too, with fewer samples, hence more noise per sample).
    EXPECT_LT(ev, 0.05) << name;
    EXPECT_LT(ea, 0.4) << name;
    EXPECT_LT(eyaw, 0.03) << name;
    EXPECT_LT(smax, 30) << name;
  }
}

// Parsing `text` must fail with a message containing every piece of `expected`.
void expect_csv_error(const std::string& text, std::initializer_list<const char*> expected) {
  try {
    CsvTrajectory::parse(text, "bad.csv");
    ADD_FAILURE() << "no error for:\n" << text;
  } catch (const CsvError& e) {
    for (const char* piece : expected)
      EXPECT_NE(std::string(e.what()).find(piece), std::string::npos)
          << "'" << piece << "' not in: " << e.what();
  }
}

TEST(CsvTrajectory, BadFilesNameTheLineAndTheColumn) {
  const std::string rows = "0,0,0,1\n0.1,0,0,1\n0.2,0,0,1\n0.3,0,0,1\n";
  expect_csv_error("t,px,py\n0,0,0\n", {"bad.csv:1:", "column 'pz'", "missing required"});
  expect_csv_error("t,px,py,px\n" + rows,
                   {"bad.csv:1:", "column 'px'", "duplicate", "columns 2 and 4"});
  expect_csv_error("t,px,py,pz,speed\n", {"bad.csv:1:", "column 'speed'", "unknown column"});
  expect_csv_error("# comment\n\nt,px,py,pz\n0,0,0,1\n0.1,0,0,1\n0.1,0,0,1\n",
                   {"bad.csv:6:", "column 't'", "increase strictly"});
  expect_csv_error("t,px,py,pz\n0,0,0,1\n0.1,0,nan,1\n", {"bad.csv:3:", "column 'py'", "finite"});
  expect_csv_error("t,px,py,pz\n0,0,0,1\n0.1,inf,0,1\n", {"bad.csv:3:", "column 'px'", "finite"});
  expect_csv_error("t,px,py,pz\n0,0,0,1\n0.1,0,0,abc\n",
                   {"bad.csv:3:", "column 'pz'", "expected a number, got 'abc'"});
  expect_csv_error("t,px,py,pz\n0,0,0,1\n0.1,0,0,1,7\n",
                   {"bad.csv:3:", "expected 4 cells", "got 5"});
  expect_csv_error("t,px,py,pz\n0,0,0,1\n0.1,0,0\n", {"bad.csv:3:", "expected 4 cells", "got 3"});
  expect_csv_error("t,px,py,pz\n0,0,0,1\n0.1,0,,1\n", {"bad.csv:3:", "column 'py'", "got ''"});
  expect_csv_error("t,px,py,pz\n0,0,0,1\n0.1,0,0,1\n0.2,0,0,1\n",
                   {"bad.csv:4:", "column 't'", "at least 4 rows, got 3"});
  expect_csv_error("t,px,py,pz,vx,vz\n", {"bad.csv:1:", "column 'vy'", "triples"});
  expect_csv_error("t,px,py,pz,yaw_rate\n", {"bad.csv:1:", "column 'yaw_rate'", "'yaw'"});
  expect_csv_error("# only a comment\n", {"bad.csv:1:", "no header"});
  try {
    CsvTrajectory::load("/nonexistent/flight.csv");
    ADD_FAILURE();
  } catch (const CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/flight.csv"), std::string::npos);
  }
}

TEST(CsvTrajectory, UnwrapsYawBeforeSmoothing) {
  // Yaw turning at 1 rad/s through +-pi several times, logged wrapped.
  std::ostringstream os;
  os.precision(12);
  os << "t,px,py,pz,yaw\n";
  for (int k = 0; k <= 400; ++k)
    os << k * 0.05 << ",0,0,1," << std::remainder(1.0 * k * 0.05, 2 * M_PI) << "\n";
  const CsvTrajectory csv = CsvTrajectory::parse(os.str(), "spin.csv");
  for (double t = 1; t < 19; t += 0.1) {
    EXPECT_NEAR(csv.sample(t).yaw_rate, 1.0, 1e-5) << t;
    EXPECT_NEAR(std::remainder(csv.sample(t).yaw - t, 2 * M_PI), 0.0, 1e-5) << t;
  }
}

// ---- YAML families ----------------------------------------------------------------------

std::vector<TrajectoryFamily> load_yaml(const std::string& name, const std::string& text) {
  const std::string path = write_temp(name, text);
  return load_trajectory_families(YamlReader::load(path).at("trajectories"), temp_dir());
}

TEST(TrajectoryYaml, LoadsEveryFamilyKind) {
  const std::string csv_path = write_temp("flight_a.csv", circle_csv(20, 0.001, 5));
  const std::string text = R"(trajectories:
  - family: circle
    count: 20
    seed: 11
    radius: [0.5, 3.0]
    speed: [0.5, 2.5]
    height: [0.5, 2.0]
    yaw_mode: velocity
    duration: 20
  - family: random_waypoints
    count: 4
    seed: 12
    waypoints: [4, 10]
    box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3]}
    max_speed: 2.5
    max_acceleration: 6
    duration: 30
  - family: line
    count: 3
    length: [1, 4]
    direction: [0, 3.14]
    segment_time: 1.5
    start_x: 1
  - family: polynomial
    waypoints: [[0, 0, 1], [4, 0, 1, 1.57], [4, 4, 2]]
    segment_times: [2, 3]
  - family: step
    count: 2
    steps: [2, 5]
    hold: [1, 2]
    box: {x: [-1, 1], y: [-1, 1], z: [1, 2]}
  - family: lemniscate
    size: [1, 2]
    period: 8
  - family: csv
    files: [epc_test_traj_flight_a.csv]
    cutoff_hz: 1.0
)";
  const std::vector<TrajectoryFamily> fams = load_yaml("families.yaml", text);
  ASSERT_EQ(fams.size(), 7u);
  EXPECT_EQ(fams[0].count(), 20);
  EXPECT_EQ(fams[0].spec().seed, 11u);
  EXPECT_EQ(fams[0].spec().radius.lo, 0.5);
  EXPECT_EQ(fams[0].spec().radius.hi, 3.0);
  EXPECT_EQ(fams[0].spec().yaw_mode, YawMode::kVelocity);
  EXPECT_EQ(fams[1].spec().box.z.hi, 3.0);
  EXPECT_EQ(fams[1].spec().waypoints.hi, 10);
  EXPECT_EQ(fams[2].spec().center_x.lo, 1.0);
  EXPECT_EQ(fams[3].spec().polynomial_waypoints[1].yaw.value_or(0), 1.57);
  EXPECT_FALSE(fams[3].spec().polynomial_waypoints[2].yaw.has_value());
  EXPECT_EQ(fams[6].spec().files.at(0), csv_path);
  EXPECT_EQ(fams[6].spec().csv.cutoff_hz, 1.0);
  for (const TrajectoryFamily& f : fams)
    for (int i = 0; i < f.count(); ++i) {
      const auto tr = f.make(i);
      ASSERT_TRUE(tr) << f.describe(i);
      EXPECT_GT(tr->duration(), 0) << f.describe(i);
    }
  // random_waypoints: at least the requested duration, and inside the bounds.
  EXPECT_GE(fams[1].make(0)->duration(), 30);
}

// Loading must fail with a ConfigError that contains every piece of `expected`.
void expect_yaml_error(const std::string& body, std::initializer_list<const char*> expected) {
  try {
    load_yaml("bad.yaml", "trajectories:\n" + body);
    ADD_FAILURE() << "no error for:\n" << body;
  } catch (const ConfigError& e) {
    for (const char* piece : expected)
      EXPECT_NE(std::string(e.what()).find(piece), std::string::npos)
          << "'" << piece << "' not in: " << e.what();
  }
}

TEST(TrajectoryYaml, ErrorsNameFileLineAndKey) {
  expect_yaml_error("  - family: circle\n    radus: 2\n",
                    {"bad.yaml:3:", "unknown key 'trajectories[0].radus'", "radius"});
  expect_yaml_error("  - family: circle\n    radius: [3, 1]\n",
                    {"bad.yaml:3:", "'trajectories[0].radius'", "lo <= hi"});
  expect_yaml_error("  - family: circle\n    speed: -1\n",
                    {"bad.yaml:3:", "'trajectories[0].speed'", "positive"});
  expect_yaml_error("  - family: circle\n    count: 0\n",
                    {"bad.yaml:3:", "'trajectories[0].count'", "positive integer"});
  expect_yaml_error("  - family: circle\n    duration: 0\n",
                    {"bad.yaml:3:", "'trajectories[0].duration'", "positive"});
  expect_yaml_error("  - family: spiral\n", {"bad.yaml:2:", "'trajectories[0].family'", "spiral"});
  expect_yaml_error("  - family: circle\n  - family: line\n    length: [1, 2, 3]\n",
                    {"bad.yaml:4:", "'trajectories[1].length'", "[lo, hi]"});
  expect_yaml_error("  - family: random_waypoints\n    waypoints: [1, 5]\n",
                    {"bad.yaml:3:", "'trajectories[0].waypoints'", ">= 2"});
  expect_yaml_error("  - family: random_waypoints\n    box: {x: [0, 1], w: [0, 1]}\n",
                    {"bad.yaml:3:", "'trajectories[0].box.w'"});
  expect_yaml_error("  - family: polynomial\n    waypoints: [[0, 0, 1], [1, 1]]\n",
                    {"bad.yaml:3:", "'trajectories[0].waypoints[1]'", "[x, y, z]"});
  expect_yaml_error(
      "  - family: polynomial\n    waypoints: [[0, 0, 1], [1, 1, 1]]\n    segment_times: [1, 2]\n",
      {"bad.yaml:4:", "'trajectories[0].segment_times'", "1 numbers"});
  expect_yaml_error("  - family: csv\n    files: [missing.csv]\n",
                    {"bad.yaml:3:", "'trajectories[0].files[0]'", "missing.csv"});
  expect_yaml_error("  - family: csv\n    files: [a.csv]\n    count: 3\n",
                    {"bad.yaml:4:", "unknown key 'trajectories[0].count'"});
  expect_yaml_error("  - family: circle\n    seed: -4\n",
                    {"bad.yaml:3:", "'trajectories[0].seed'", "non-negative integer"});
  expect_yaml_error("  - family: circle\n    yaw_mode: north\n",
                    {"bad.yaml:3:", "'trajectories[0].yaw_mode'", "'velocity'"});
}

// `rows` rows t = k * step, px = value at row `at` (0 elsewhere), py = pz = 0.
std::string rows_csv(int rows, double step, int at = -1, const std::string& value = "0") {
  std::ostringstream os;
  os.precision(17);
  os << "t,px,py,pz\n";
  for (int k = 0; k < rows; ++k) os << k * step << "," << (k == at ? value : "0") << ",0,0\n";
  return os.str();
}

// One px = 1e300 cell gave infinite reference accelerations (and a 300-digit error); a
// 1e-300 s step a non-finite simulator state; samples 1e7 s apart a flight of years. Each
// is refused at its line and column, with numbers in short form.
TEST(CsvTrajectory, LimitsOnValuesStepsAndDurationNameTheLine) {
  expect_csv_error(rows_csv(10, 0.1, 4, "1e300"),
                   {"bad.csv:6:", "column 'px'", "at most 10000", "got '1e300'"});
  expect_csv_error("t,px,py,pz,yaw\n0,0,0,0,0\n0.1,0,0,0,1e5\n", {"bad.csv:3:", "column 'yaw'"});
  expect_csv_error("t,px,py,pz,vx,vy,vz\n0,0,0,0,0,0,0\n0.1,0,0,0,0,500,0\n",
                   {"bad.csv:3:", "column 'vy'", "at most 100"});
  expect_csv_error("t,px,py,pz\n0,0,0,0\n1e-300,0,0,0\n",
                   {"bad.csv:3:", "column 't'", "time step in 0.0001..10 s", "1e-300"});
  expect_csv_error("t,px,py,pz\n0,0,0,0\n1e7,0,0,0\n", {"bad.csv:3:", "column 't'", "1e+07"});
  // 400 rows 9.5 s apart: every step allowed, the flight (3790.5 s) not.
  expect_csv_error(rows_csv(400, 9.5), {"bad.csv:381:", "more than 3600 s"});
  // Positions in bounds whose smoothed derivative is not a multirotor's: a 9 km step between
  // samples 1 ms apart (9 km in one step).
  std::string jump = "t,px,py,pz\n";
  for (int k = 0; k < 200; ++k)
    jump += std::to_string(k * 0.001) + "," + (k < 100 ? "0" : "9000") + ",0,0\n";
  expect_csv_error(jump, {"bad.csv:", "the smoothed reference reaches v", "max_speed"});
  // A strictly decreasing time prints the earlier time in short form.
  expect_csv_error("t,px,py,pz\n0.1234567890123,0,0,0\n0.1,0,0,0\n",
                   {"bad.csv:3:", "0.1 after 0.123457"});
}

// The row limit is checked while reading, before anything grows with the row count; raising
// it (CsvOptions::limits, a family's limits block) lets the same file through.
TEST(CsvTrajectory, RowLimitIsCheckedWhileReading) {
  CsvOptions small;
  small.limits.max_samples = 50;
  const std::string text = rows_csv(51, 0.01);
  try {
    CsvTrajectory::parse(text, "rows.csv", small);
    ADD_FAILURE() << "51 rows read under a limit of 50";
  } catch (const CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("rows.csv:52: more than 50 rows"), std::string::npos)
        << e.what();
  }
  small.limits.max_samples = 51;
  EXPECT_EQ(CsvTrajectory::parse(text, "rows.csv", small).rows(), 51);
  EXPECT_EQ(ReferenceLimits{}.max_samples, 1000000);
}

// A UTF-8 byte order mark before the header is skipped, not read as part of "t".
TEST(CsvTrajectory, ByteOrderMarkIsSkipped) {
  const CsvTrajectory c = CsvTrajectory::parse("\xef\xbb\xbf" + rows_csv(8, 0.1), "bom.csv");
  EXPECT_EQ(c.rows(), 8);
  EXPECT_EQ(c.columns().front(), "t");
}

// A cutoff above half the sample rate has nothing to keep, and would make a spline with a
// knot count unrelated to the data.
TEST(CsvTrajectory, CutoffAboveNyquistIsRefused) {
  CsvOptions o;
  o.cutoff_hz = 1e6;
  try {
    CsvTrajectory::parse(rows_csv(10, 0.1), "fast.csv", o);
    ADD_FAILURE();
  } catch (const CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("above half the sample rate (5 Hz)"), std::string::npos)
        << e.what();
  }
}

// A family's duration past limits.max_duration fails at its key before anything is flown;
// a planned family whose plan flies longer fails at the family; the limits block raises the
// bound; counts are bounded.
TEST(TrajectoryYaml, DurationsAndCountsAreBounded) {
  expect_yaml_error("  - family: circle\n    duration: 1e9\n",
                    {"bad.yaml:3:", "'trajectories[0].duration'", "at most 3600 s"});
  expect_yaml_error("  - family: circle\n    duration: 3601\n",
                    {"bad.yaml:3:", "'trajectories[0].duration'"});
  expect_yaml_error("  - family: step\n    steps: 3\n    hold: 2000\n",
                    {"bad.yaml:2:", "'trajectories[0]'", "flies 6000 s", "max_duration"});
  expect_yaml_error("  - family: circle\n    count: 2000000000\n",
                    {"bad.yaml:3:", "'trajectories[0].count'", "at most 100000"});
  expect_yaml_error("  - family: circle\n    limits: {max_sped: 1}\n",
                    {"bad.yaml:3:", "unknown key 'trajectories[0].limits.max_sped'"});
  expect_yaml_error(
      "  - family: csv\n    files: [a.csv]\n    limits: {min_step: 1, max_step: 0.5}\n",
      {"bad.yaml:4:", "'trajectories[0].limits'", "min_step <= max_step"});
  const std::vector<TrajectoryFamily> fams = load_yaml(
      "long.yaml",
      "trajectories:\n  - family: circle\n    duration: 7200\n    limits: {max_duration: 7200}\n");
  EXPECT_EQ(fams.at(0).make(0)->duration(), 7200);
  EXPECT_EQ(fams.at(0).spec().limits.max_duration, 7200);
}

// A csv family passes its limits to the reader: a file over the family's row limit fails.
TEST(TrajectoryYaml, CsvFamilyLimitsReachTheReader) {
  write_temp("rows_60.csv", rows_csv(60, 0.01));
  const std::vector<TrajectoryFamily> fams =
      load_yaml("csvlim.yaml",
                "trajectories:\n  - family: csv\n    files: [epc_test_traj_rows_60.csv]\n"
                "    limits: {max_samples: 40}\n");
  EXPECT_EQ(fams.at(0).spec().csv.limits.max_samples, 40);
  EXPECT_THROW(fams.at(0).make(0), CsvError);
}

}  // namespace
}  // namespace epc::compiler
