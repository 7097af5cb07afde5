// Stochastic references (band-limited random motion) and recorded-style members (a family's
// members as noisy logs through the CSV import): exact derivatives, the start at rest, the
// drawn statistics and the acceleration bound, reproducibility member by member, the log's
// rows, noise and wrapping, and the YAML keys with their errors.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "../../compiler/src/trajectory_yaml.hpp"
#include "epc/compiler/config_error.hpp"
#include "epc/compiler/trajectory_csv.hpp"
#include "epc/compiler/trajectory_family.hpp"
#include "epc/compiler/trajectory_recorded.hpp"
#include "epc/compiler/trajectory_stochastic.hpp"

namespace epc::compiler {
namespace {

TrajectoryFamilySpec stochastic_spec(int count, std::uint64_t seed, double duration) {
  TrajectoryFamilySpec s;
  s.kind = TrajectoryKind::kStochastic;
  s.count = count;
  s.seed = seed;
  s.duration = duration;
  s.height = Range::fixed(2);
  return s;
}

TEST(StochasticTrajectory, DerivativesAreExactAndTheStartIsAtRest) {
  const TrajectoryFamily fam(stochastic_spec(3, 41, 40));
  for (int i = 0; i < 3; ++i) {
    const std::unique_ptr<Trajectory> tr = fam.make(i);
    const ReferenceSample r0 = tr->sample(0);
    EXPECT_NEAR((r0.p - Vec3(0, 0, 2)).norm(), 0, 1e-12) << i;
    EXPECT_LT(r0.v.norm() + r0.a.norm() + r0.j.norm() + r0.s.norm(), 1e-12) << i;
    // Central differences of each derivative against the next, inside the ramp, either
    // side of its end (where the snap has a kink) and in the free motion. Step and
    // tolerance as in test_trajectory.cpp.
    for (double t : {0.7, 1.9, 2.999, 3.001, 17.3, 39.0}) {
      const double e = 1e-5;
      const ReferenceSample m = tr->sample(t - e), p = tr->sample(t + e), c = tr->sample(t);
      auto check = [&](const Vec3& lo, const Vec3& hi, const Vec3& d, const char* name) {
        EXPECT_LT(((hi - lo) / (2 * e) - d).norm(), 1e-6 * (1 + d.norm() + hi.norm()))
            << i << " " << name << " t=" << t;
      };
      check(m.p, p.p, c.v, "v");
      check(m.v, p.v, c.a, "a");
      check(m.a, p.a, c.j, "j");
      check(m.j, p.j, c.s, "s");
    }
  }
}

TEST(StochasticTrajectory, SpeedFollowsTheDrawAndAccelerationTheBound) {
  // Speeds drawn in [3, 3]: the rms horizontal speed of a long flight (after the ramp) is
  // near 3 m/s, unless the acceleration bound scaled the member down.
  TrajectoryFamilySpec s = stochastic_spec(6, 7, 600);
  s.stochastic.speed_lo = s.stochastic.speed_hi = 3;
  s.stochastic.band_lo = 0.05;
  s.stochastic.band_hi = 0.2;
  s.stochastic.max_acceleration = 4;
  const TrajectoryFamily fam(s);
  for (int i = 0; i < fam.count(); ++i) {
    const std::unique_ptr<Trajectory> tr = fam.make(i);
    const std::string d = fam.describe(i);
    const double scale = std::stod(d.substr(d.find("scale=") + 6));
    double sum = 0, peak = 0;
    int n = 0;
    for (double t = 0; t < 600; t += 0.01) {
      const ReferenceSample r = tr->sample(t);
      peak = std::max(peak, r.a.cwiseAbs().maxCoeff());
      if (t < 5) continue;
      sum += r.v.head<2>().squaredNorm();
      ++n;
    }
    EXPECT_LE(scale, 1.0) << d;
    // A multisine of a few components is not ergodic over 600 s: 20 % around the drawn rms.
    EXPECT_NEAR(std::sqrt(sum / n), 3.0 * scale, 0.2 * 3.0 * scale) << d;
    // The bound is checked on a 20 Hz grid; between its points |a| may pass it by a little.
    EXPECT_LE(peak, 4.0 * 1.01) << d;
    if (scale < 1) {
      EXPECT_GT(peak, 4.0 * 0.99) << d;
    }
  }
}

TEST(StochasticTrajectory, MembersAreReproducibleAndIndependentOfTheCount) {
  const TrajectoryFamily a(stochastic_spec(5, 99, 30)), b(stochastic_spec(50, 99, 30));
  const TrajectoryFamily c(stochastic_spec(5, 100, 30));
  for (int i = 0; i < 5; ++i) {
    const ReferenceSample ra = a.make(i)->sample(12.3), rb = b.make(i)->sample(12.3);
    EXPECT_EQ(ra.p, rb.p) << i;
    EXPECT_EQ(ra.s, rb.s) << i;
    EXPECT_GT((ra.p - c.make(i)->sample(12.3).p).norm(), 1e-3) << i;
    if (i > 0) {
      EXPECT_GT((ra.p - a.make(i - 1)->sample(12.3).p).norm(), 1e-3) << i;
    }
  }
}

TEST(StochasticTrajectory, RejectsAnEmptyBand) {
  TrajectoryFamilySpec s = stochastic_spec(1, 1, 10);
  s.stochastic.band_lo = 0;
  EXPECT_THROW(TrajectoryFamily{s}, std::invalid_argument);
  s = stochastic_spec(1, 1, 10);
  s.stochastic.components_lo = 0;
  EXPECT_THROW(TrajectoryFamily{s}, std::invalid_argument);
}

// ---- recorded-style members ---------------------------------------------------------

TEST(RecordedTrajectory, LogHasTheRowsTheNoiseAndWrappedYaw) {
  // A circle facing its velocity: yaw grows through many turns; the log wraps it.
  const CircleTrajectory circle(2.0, 2.0, 1.5, 20, 0, 0, YawMode::kVelocity);
  SplitMix64 rng(5);
  const std::string log = recorded_log(circle, 25, 0.01, 0.02, rng);
  std::istringstream in(log);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "t,px,py,pz,yaw");
  int rows = 0;
  double sum_sq = 0;
  while (std::getline(in, line)) {
    double t, x, y, z, yaw;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf", &t, &x, &y, &z, &yaw), 5) << line;
    EXPECT_NEAR(t, rows / 25.0, 1e-9);
    const ReferenceSample r = circle.sample(t);
    sum_sq += (Vec3(x, y, z) - r.p).squaredNorm();
    EXPECT_GT(yaw, -M_PI);
    EXPECT_LE(yaw, M_PI);
    EXPECT_NEAR(std::remainder(yaw - r.yaw, 2 * M_PI), 0, 0.12) << t;  // 6 sigma
    ++rows;
  }
  EXPECT_EQ(rows, 501);  // 20 s at 25 Hz, both ends
  // Sample standard deviation per axis of 1 503 draws: within 10 % of sigma.
  EXPECT_NEAR(std::sqrt(sum_sq / (3 * rows)), 0.01, 0.001);
}

TEST(RecordedTrajectory, FamilyMemberIsItsLogThroughTheCsvImport) {
  TrajectoryFamilySpec s;
  s.kind = TrajectoryKind::kCircle;
  s.count = 3;
  s.seed = 17;
  s.radius = Range::fixed(3);
  s.speed = {1.0, 2.0};
  s.duration = 30;
  const TrajectoryFamily plain(s);
  s.recorded.enabled = true;
  s.recorded.rate_lo = 10;
  s.recorded.rate_hi = 50;
  s.recorded.position_noise_lo = s.recorded.position_noise_hi = 0.005;
  const TrajectoryFamily recorded(s);
  for (int i = 0; i < 3; ++i) {
    const std::unique_ptr<Trajectory> a = plain.make(i), b = recorded.make(i);
    ASSERT_NE(dynamic_cast<const CsvTrajectory*>(b.get()), nullptr);
    const auto* csv = dynamic_cast<const CsvTrajectory*>(b.get());
    EXPECT_GE(csv->sample_rate(), 10 - 1e-9);
    EXPECT_LE(csv->sample_rate(), 50 + 1e-9);
    EXPECT_NE(recorded.describe(i).find("recorded="), std::string::npos);
    // Slow circles (<= 2 m/s on 3 m): the smoothed log follows the shape it was drawn
    // from (the recorded block does not change the member's own draws), and its velocity
    // is the derivative of the smoothed positions.
    for (double t = 3; t < 27; t += 0.5) {
      EXPECT_LT((a->sample(t).p - b->sample(t).p).norm(), 0.05) << i << " t=" << t;
      EXPECT_LT((a->sample(t).v - b->sample(t).v).norm(), 0.15) << i << " t=" << t;
    }
    // The same member twice: the same log.
    EXPECT_EQ(recorded.make(i)->sample(7.7).a, b->sample(7.7).a);
  }
}

// ---- YAML ---------------------------------------------------------------------------

// A file of this process: CTest runs the cases of this file as parallel processes.
std::string temp_path(const std::string& name) {
  const char* d = std::getenv("TMPDIR");
  return std::string(d ? d : "/tmp") + "/epc_test_stochastic_" + std::to_string(::getpid()) + "_" +
         name;
}

std::vector<TrajectoryFamily> load_text(const std::string& text) {
  const std::string path = temp_path("families.yaml");
  std::ofstream(path) << text;
  const std::string dir = path.substr(0, path.rfind('/'));
  struct Remove {
    std::string path;
    ~Remove() { std::remove(path.c_str()); }
  } remove{path};
  return load_trajectory_families(YamlReader::load(path).at("trajectories"), dir);
}

std::string error_of(const std::string& text) {
  try {
    load_text(text);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(StochasticYaml, ReadsEveryKey) {
  const auto fams = load_text(R"(trajectories:
  - family: stochastic
    count: 3
    seed: 8
    speed: [1, 6]
    vertical_speed: [0, 0.5]
    band: [0.03, 0.4]
    components: [2, 5]
    max_acceleration: 9
    ramp: 2
    height: [1, 3]
    duration: 25
    recorded: {rate: [20, 40], position_noise: 0.002, yaw_noise: [0, 0.01]}
)");
  ASSERT_EQ(fams.size(), 1u);
  const TrajectoryFamilySpec& s = fams[0].spec();
  EXPECT_EQ(s.kind, TrajectoryKind::kStochastic);
  EXPECT_EQ(s.stochastic.speed_lo, 1);
  EXPECT_EQ(s.stochastic.speed_hi, 6);
  EXPECT_EQ(s.stochastic.vertical_hi, 0.5);
  EXPECT_EQ(s.stochastic.band_lo, 0.03);
  EXPECT_EQ(s.stochastic.components_hi, 5);
  EXPECT_EQ(s.stochastic.max_acceleration, 9);
  EXPECT_EQ(s.stochastic.ramp, 2);
  EXPECT_TRUE(s.recorded.enabled);
  EXPECT_EQ(s.recorded.rate_hi, 40);
  EXPECT_EQ(s.recorded.position_noise_lo, 0.002);
  // The log ends at its last row: within one sample (1/20 s) of the duration.
  EXPECT_NEAR(fams[0].make(2)->duration(), 25, 0.05);
}

TEST(StochasticYaml, RecordedLogPastTheCsvLimitsIsAConfigError) {
  // 20 kHz is a step below the CSV import's min_step (1e-4 s): refused at load, with the
  // family's line and key, not as an exception of the CSV reader hours into a build.
  const std::string e =
      error_of("trajectories:\n  - family: circle\n    duration: 2\n    recorded: {rate: 20000}\n");
  EXPECT_NE(e.find("trajectories[0]"), std::string::npos) << e;
  EXPECT_NE(e.find("recorded"), std::string::npos) << e;
}

TEST(StochasticYaml, BadKeysNameTheKey) {
  EXPECT_NE(error_of("trajectories:\n  - family: stochastic\n    band: [0.5, 0.1]\n").find("band"),
            std::string::npos);
  EXPECT_NE(
      error_of("trajectories:\n  - family: stochastic\n    components: 0\n").find("components"),
      std::string::npos);
  EXPECT_NE(error_of("trajectories:\n  - family: stochastic\n    radius: 1\n").find("radius"),
            std::string::npos);
  EXPECT_NE(error_of("trajectories:\n  - family: circle\n    recorded: {rate: 0.5}\n").find("rate"),
            std::string::npos);
  EXPECT_NE(error_of("trajectories:\n  - family: circle\n    recorded: {hz: 10}\n").find("hz"),
            std::string::npos);
  EXPECT_NE(error_of("trajectories:\n  - family: circle\n    recorded: 10\n").find("recorded"),
            std::string::npos);
}

}  // namespace
}  // namespace epc::compiler
