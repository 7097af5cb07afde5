// Row-of-fans wind field (report section 4.3, eq. 4.4-4.12): hand-computed speeds and
// directions in front of and behind the fans, invariance along the fan line, continuity of
// the speed profile, the noise statistics, the drag law, configuration errors, the YAML
// block and the committed experiment file.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "../../compiler/src/sim/wind_yaml.hpp"
#include "epc/compiler/config_error.hpp"
#include "epc/compiler/sim/noise.hpp"
#include "epc/compiler/sim/wind_field.hpp"
#include "support/alloc_counter.hpp"

namespace epc::compiler {
namespace {

const double kSqrtHalf = std::sqrt(0.5);

// heading pi/4, d_b = 5, d_c = 2, d_f = 12, v_max 6, v_min 1:
// k = (1 - 6) / (12 - 2) = -0.5 1/s, b = 6 - 2 k = 7 m/s.
WindConfig diagonal() {
  WindConfig c;
  c.heading = kPi / 4;
  c.fan_distance = 5.0;
  c.v_min = 1.0;
  c.v_max = 6.0;
  c.d_c = 2.0;
  c.d_f = 12.0;
  c.noise_std = 0.0;
  c.drag = Vec3::Constant(0.3);
  return c;
}

void expect_vec_near(const Vec3& a, const Vec3& b, double tol) {
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a(i), b(i), tol) << "component " << i;
}

TEST(WindField, FanLineFromHeadingAndDistance) {
  // Eq. 4.4: s = 5 (cos(pi/4 - pi), sin(pi/4 - pi)) = 5 (-1, -1)/sqrt2 = (-3.5355, -3.5355).
  const WindField f(diagonal());
  expect_vec_near(f.fan_point(), Vec3(-5 * kSqrtHalf, -5 * kSqrtHalf, 0), 1e-12);
  expect_vec_near(f.direction(), Vec3(kSqrtHalf, kSqrtHalf, 0), 1e-15);
  EXPECT_NEAR(f.signed_distance(f.fan_point()), 0.0, 1e-12);
}

TEST(WindField, HandComputedPointsInFrontOfAndBehindTheFans) {
  const WindField f(diagonal());
  const Vec3 along(kSqrtHalf, kSqrtHalf, 0);
  // The origin: d = (0 - s) . (1, 1)/sqrt2 = 2 * 3.5355 / sqrt2 = 5 m in front of the fans,
  // in the ramp: v = 6 + (1 - 6)/(12 - 2) * (5 - 2) = 6 - 1.5 = 4.5 m/s along (1, 1)/sqrt2.
  EXPECT_NEAR(f.signed_distance(Vec3::Zero()), 5.0, 1e-12);
  expect_vec_near(f.mean_velocity(Vec3::Zero()), 4.5 * along, 1e-12);
  // (1, 1): d = 5 + 2/sqrt2 = 5 + sqrt2 = 6.4142; v = 7 - 0.5 * 6.4142 = 3.7929 m/s.
  EXPECT_NEAR(f.signed_distance(Vec3(1, 1, 0)), 5.0 + std::sqrt(2.0), 1e-12);
  expect_vec_near(f.mean_velocity(Vec3(1, 1, 0)), (7.0 - 0.5 * (5.0 + std::sqrt(2.0))) * along,
                  1e-12);
  // (-4, -4): d = 5 - 8/sqrt2 = 5 - 5.6569 = -0.6569, behind the fans: v_max = 6 m/s, still
  // blowing along the heading (the printed eq. 4.11 would reverse it here).
  EXPECT_LT(f.signed_distance(Vec3(-4, -4, 0)), 0.0);
  expect_vec_near(f.mean_velocity(Vec3(-4, -4, 0)), 6.0 * along, 1e-12);
  // (1, -1) lies on the perpendicular through the origin's foot: d = 5, v = 4.5 as at 0.
  expect_vec_near(f.mean_velocity(Vec3(1, -1, 0)), 4.5 * along, 1e-12);
  // (10, 10): d = 5 + 20/sqrt2 = 19.14 >= d_f = 12: v_min = 1 m/s.
  expect_vec_near(f.mean_velocity(Vec3(10, 10, 0)), 1.0 * along, 1e-12);
  // Between the fans and d_c: (-2, -2) has d = 5 - 4/sqrt2 = 2.1716 (ramp, 7 - 1.0858 =
  // 5.9142), (-2.5, -2.5) has d = 5 - 5/sqrt2 = 1.4645 < d_c (6 m/s).
  expect_vec_near(f.mean_velocity(Vec3(-2, -2, 0)),
                  (7.0 - 0.5 * (5.0 - 2 * std::sqrt(2.0))) * along, 1e-12);
  expect_vec_near(f.mean_velocity(Vec3(-2.5, -2.5, 0)), 6.0 * along, 1e-12);
}

TEST(WindField, HeadingPiNeedsNoAngleWrap) {
  // Heading pi (blowing towards -x), d_b = 4: s = 4 (cos 0, sin 0) = (4, 0). The printed
  // test (zeta - h) > 0.01 compares atan(V_Y/V_X) in (-pi/2, pi/2) with pi and would call
  // every point "behind". Here (0, 3): d = (0 - 4) * (-1) = 4, v = 7 - 0.5 * 4 = 5 m/s
  // along -x; (6, 0): d = -2, behind the fans: 6 m/s along -x.
  WindConfig c = diagonal();
  c.heading = kPi;
  c.fan_distance = 4.0;
  const WindField f(c);
  EXPECT_NEAR(f.signed_distance(Vec3(0, 3, 0)), 4.0, 1e-12);
  expect_vec_near(f.mean_velocity(Vec3(0, 3, 0)), Vec3(-5, 0, 0), 1e-12);
  EXPECT_NEAR(f.signed_distance(Vec3(6, 0, 0)), -2.0, 1e-12);
  expect_vec_near(f.mean_velocity(Vec3(6, 0, 0)), Vec3(-6, 0, 0), 1e-12);
  // Headings h and h + 2 pi are the same field.
  c.heading = -kPi;
  const WindField g(c);
  expect_vec_near(g.mean_velocity(Vec3(0, 3, 0)), Vec3(-5, 0, 0), 1e-12);
}

TEST(WindField, InvariantAlongTheFanLineAndInHeight) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-20.0, 20.0);
  for (int trial = 0; trial < 50; ++trial) {
    WindConfig c = diagonal();
    c.heading = u(rng);
    c.fan_distance = std::abs(u(rng)) / 2;
    const WindField f(c);
    // Eq. 4.5: the fan line's direction.
    const Vec3 line(std::cos(c.heading - kPi / 2), std::sin(c.heading - kPi / 2), 0);
    EXPECT_NEAR(line.dot(f.direction()), 0.0, 1e-14);
    const Vec3 p(u(rng), u(rng), u(rng));
    const Vec3 w = f.mean_velocity(p);
    for (double t : {-30.0, -1.0, 0.5, 12.0}) {
      const Vec3 q = p + t * line;
      EXPECT_NEAR(f.signed_distance(q), f.signed_distance(p), 1e-11);
      expect_vec_near(f.mean_velocity(q), w, 1e-11);
    }
    expect_vec_near(f.mean_velocity(Vec3(p.x(), p.y(), p.z() + 17.0)), w, 0.0);
    EXPECT_EQ(w.z(), 0.0);
    EXPECT_NEAR(w.normalized().dot(f.direction()), 1.0, 1e-12);
  }
}

TEST(WindField, SpeedContinuousAtDcAndDf) {
  const WindField f(diagonal());
  const double eps = 1e-9;
  // k d_c + b = v_max and k d_f + b = v_min (eq. 4.6), so both joints are continuous.
  EXPECT_EQ(f.speed_at_distance(2.0 - eps), 6.0);
  EXPECT_NEAR(f.speed_at_distance(2.0), 6.0, 1e-14);
  EXPECT_NEAR(f.speed_at_distance(2.0 + eps), 6.0, 1e-8);
  EXPECT_NEAR(f.speed_at_distance(12.0 - eps), 1.0, 1e-8);
  EXPECT_EQ(f.speed_at_distance(12.0), 1.0);
  EXPECT_EQ(f.speed_at_distance(12.0 + eps), 1.0);
  // Monotone non-increasing through the whole profile, v_max behind the fans.
  double last = f.speed_at_distance(-50.0);
  EXPECT_EQ(last, 6.0);
  for (double d = -50.0; d <= 50.0; d += 0.01) {
    const double v = f.speed_at_distance(d);
    EXPECT_LE(v, last + 1e-14) << "d = " << d;
    last = v;
  }
  // A zero-width core (d_c = 0) still starts at v_max right at the fans.
  WindConfig c = diagonal();
  c.d_c = 0.0;
  const WindField g(c);
  EXPECT_NEAR(g.speed_at_distance(0.0), 6.0, 1e-14);
  EXPECT_EQ(g.speed_at_distance(-1e-12), 6.0);
}

TEST(WindField, NoiseMeanAndStandardDeviation) {
  WindConfig c = diagonal();
  c.noise_std = 0.3;
  const WindField f(c);
  const Vec3 p(0.5, -1.0, 2.0);
  const Vec3 mean = f.mean_velocity(p);
  GaussianNoise rng(12345);
  constexpr int kDraws = 100000;
  Vec3 sum = Vec3::Zero(), sum_sq = Vec3::Zero();
  for (int i = 0; i < kDraws; ++i) {
    const Vec3 e = f.velocity(p, rng) - mean;
    sum += e;
    sum_sq += e.cwiseProduct(e);
  }
  const double n = kDraws;
  // 5-sigma bands: the sample mean has std sigma/sqrt(N) = 9.5e-4 m/s; the sample standard
  // deviation of a normal has std about sigma/sqrt(2N) = 6.7e-4 m/s.
  for (int a = 0; a < 3; ++a) {
    const double m = sum(a) / n;
    const double s = std::sqrt(sum_sq(a) / n - m * m);
    EXPECT_NEAR(m, 0.0, 5 * 0.3 / std::sqrt(n)) << "axis " << a;
    EXPECT_NEAR(s, 0.3, 5 * 0.3 / std::sqrt(2 * n)) << "axis " << a;
  }
}

TEST(WindField, NoiseReproducibleAndZeroNoiseExact) {
  WindConfig c = diagonal();
  c.noise_std = 0.3;
  const WindField f(c);
  GaussianNoise a(99), b(99);
  for (int i = 0; i < 100; ++i)
    EXPECT_EQ(f.velocity(Vec3(1, 2, 3), a), f.velocity(Vec3(1, 2, 3), b));
  // noise_std = 0: exactly the mean field, and the stream is left untouched.
  const WindField quiet(diagonal());
  GaussianNoise r(5), fresh(5);
  EXPECT_EQ(quiet.velocity(Vec3::Zero(), r), quiet.mean_velocity(Vec3::Zero()));
  EXPECT_EQ(r.standard_normal(), fresh.standard_normal());
}

TEST(WindField, IsotropicDragIsRelativeVelocityTimesDOverM) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-8.0, 8.0);
  for (int trial = 0; trial < 100; ++trial) {
    Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    const Mat3 R = q.toRotationMatrix();
    const Vec3 v(u(rng), u(rng), u(rng)), w(u(rng), u(rng), u(rng));
    const double d = 0.3 + std::abs(u(rng)) / 10, m = 3.86;
    // R D R' = d I when D = d I: the attitude drops out.
    expect_vec_near(WindField::drag_acceleration(R, v, w, Vec3::Constant(d), m), -(d / m) * (v - w),
                    1e-12);
  }
}

TEST(WindField, AnisotropicDragInTheBodyFrame) {
  // Yaw of +90 degrees: body x = world y, body y = world -x. R = [0 -1 0; 1 0 0; 0 0 1].
  Mat3 R;
  R << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  const Vec3 v(1, 2, 3), w(0, -2, 1), drag(0.1, 0.4, 1.0);
  const double m = 2.0;
  // v - w = (1, 4, 2); v_rel_B = R' (1, 4, 2) = (4, -1, 2); D v_rel_B / m =
  // (0.1 * 4, 0.4 * -1, 1.0 * 2) / 2 = (0.2, -0.2, 1.0); a = -R (0.2, -0.2, 1.0)
  // = -(0.2, 0.2, 1.0). Check by axis: world x airspeed 1 is body -y (0.4): -0.4 * 1 / 2;
  // world y airspeed 4 is body x (0.1): -0.1 * 4 / 2; z: -1.0 * 2 / 2.
  expect_vec_near(WindField::drag_acceleration(R, v, w, drag, m), Vec3(-0.2, -0.2, -1.0), 1e-15);
  // No airspeed, no drag.
  expect_vec_near(WindField::drag_acceleration(R, w, w, drag, m), Vec3::Zero(), 0.0);
}

TEST(WindField, NothingAllocates) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  WindConfig c = diagonal();
  c.noise_std = 0.3;
  const WindField f(c);
  GaussianNoise rng(1);
  const Mat3 R = Mat3::Identity();
  Vec3 acc = Vec3::Zero();
  epc::test::AllocationCounter counter;
  for (int i = 0; i < 100; ++i) {
    const Vec3 p(0.1 * i, -0.05 * i, 0);
    const Vec3 w = f.velocity(p, rng) + f.mean_velocity(p);
    acc += WindField::drag_acceleration(R, Vec3(1, 0, 0), w, c.drag, 3.86);
    acc(2) += f.signed_distance(p);
  }
  EXPECT_EQ(counter.stop(), 0u);
  EXPECT_TRUE(acc.allFinite());
}

TEST(WindConfig, ErrorsNameTheField) {
  EXPECT_EQ(diagonal().validate(), "");
  const double nan = std::nan("");
  struct Case {
    const char* field;
    void (*spoil)(WindConfig&, double);
  };
  const Case cases[] = {
      {"wind.heading", [](WindConfig& c, double x) { c.heading = x; }},
      {"wind.fan_distance", [](WindConfig& c, double) { c.fan_distance = -1.0; }},
      {"wind.v_max", [](WindConfig& c, double) { c.v_max = -1.0; }},
      {"wind.v_min", [](WindConfig& c, double) { c.v_min = -0.5; }},
      {"wind.v_min", [](WindConfig& c, double) { c.v_min = 7.0; }},  // above v_max
      {"wind.d_c", [](WindConfig& c, double) { c.d_c = -1.0; }},
      {"wind.d_f", [](WindConfig& c, double) { c.d_f = 2.0; }},  // = d_c
      {"wind.d_f", [](WindConfig& c, double) { c.d_f = 1.0; }},  // < d_c
      {"wind.d_f", [](WindConfig& c, double x) { c.d_f = x; }},
      {"wind.noise_std", [](WindConfig& c, double) { c.noise_std = -0.1; }},
      {"wind.drag[1]", [](WindConfig& c, double) { c.drag(1) = -0.3; }},
      {"wind.drag[2]", [](WindConfig& c, double x) { c.drag(2) = x; }},
  };
  for (const Case& k : cases) {
    WindConfig c = diagonal();
    k.spoil(c, nan);
    const std::string e = c.validate();
    EXPECT_EQ(e.rfind(k.field, 0), 0u) << "expected '" << k.field << "' first in: " << e;
    EXPECT_NE(e.find(" must "), std::string::npos) << e;
    EXPECT_THROW(WindField{c}, std::invalid_argument) << k.field;
  }
}

// A YAML document whose wind block has `lines` as its body (two-space indented).
YAML::Node wind_doc(const std::string& lines) {
  return YAML::Load("wind:\n" + lines)["wind"];
}

const char* kGoodBlock =
    "  heading: 0.7853981633974483\n"
    "  fan_distance: 5\n"
    "  v_max: 6\n"
    "  v_min: 1\n"
    "  d_c: 2\n"
    "  d_f: 12\n"
    "  noise_std: 0.3\n"
    "  drag: 0.3\n";

std::string yaml_error(const std::string& lines) {
  try {
    read_wind_config(wind_doc(lines), "w.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return at == std::string::npos ? s : s.replace(at, from.size(), to);
}

TEST(WindYaml, ReadsTheBlock) {
  const WindConfig c = read_wind_config(wind_doc(kGoodBlock), "w.yaml");
  EXPECT_DOUBLE_EQ(c.heading, kPi / 4);
  EXPECT_EQ(c.fan_distance, 5.0);
  EXPECT_EQ(c.v_max, 6.0);
  EXPECT_EQ(c.v_min, 1.0);
  EXPECT_EQ(c.d_c, 2.0);
  EXPECT_EQ(c.d_f, 12.0);
  EXPECT_EQ(c.noise_std, 0.3);
  EXPECT_EQ(c.drag, Vec3::Constant(0.3));
  const WindConfig per_axis =
      read_wind_config(wind_doc(replace(kGoodBlock, "drag: 0.3", "drag: [0.1, 0.2, 0.4]")), "w");
  EXPECT_EQ(per_axis.drag, Vec3(0.1, 0.2, 0.4));
}

TEST(WindYaml, ErrorsNameFileLineAndKey) {
  // Lines: 1 "wind:", 2 heading, 3 fan_distance, 4 v_max, 5 v_min, 6 d_c, 7 d_f, 8 noise, 9 drag.
  std::string e = yaml_error(replace(kGoodBlock, "v_max: 6", "v_max: -6"));
  EXPECT_NE(e.find("w.yaml:4:"), std::string::npos) << e;
  EXPECT_NE(e.find("wind.v_max"), std::string::npos) << e;
  e = yaml_error(replace(kGoodBlock, "d_f: 12", "d_f: 1"));
  EXPECT_NE(e.find("w.yaml:7: wind.d_f must be"), std::string::npos) << e;
  e = yaml_error(replace(kGoodBlock, "v_min: 1", "v_min: 9"));
  EXPECT_NE(e.find("w.yaml:5: wind.v_min must not exceed wind.v_max"), std::string::npos) << e;
  e = yaml_error(replace(kGoodBlock, "  drag: 0.3\n", ""));
  EXPECT_NE(e.find("missing key 'wind.drag'"), std::string::npos) << e;
  e = yaml_error(std::string(kGoodBlock) + "  speed: 3\n");
  EXPECT_NE(e.find("unknown key 'wind.speed'"), std::string::npos) << e;
  e = yaml_error(replace(kGoodBlock, "drag: 0.3", "drag: [0.1, 0.2]"));
  EXPECT_NE(e.find("wind.drag"), std::string::npos) << e;
  e = yaml_error(replace(kGoodBlock, "drag: 0.3", "drag: [0.1, -0.2, 0.3]"));
  EXPECT_NE(e.find("wind.drag[1]"), std::string::npos) << e;
  e = yaml_error(replace(kGoodBlock, "heading: 0.7853981633974483", "heading: north"));
  EXPECT_NE(e.find("wind.heading"), std::string::npos) << e;
  EXPECT_NE(e.find("'north'"), std::string::npos) << e;
}

TEST(WindYaml, CommittedDiagonalExperiment) {
  // datasets/wind/diagonal_6ms.yaml: heading pi/4, fans 6 m upwind, d_c 3, d_f 12, 6 -> 2
  // m/s. At the origin d = 6: v = 6 + (2 - 6)/(12 - 3) * (6 - 3) = 14/3 = 4.667 m/s; on the
  // 2 m-radius circle d spans 4 .. 8 m: 6 - 4/9 = 5.556 up to 6 - 20/9 = 3.778 m/s.
  const WindConfig c = load_wind_config(EPC_SOURCE_DIR "/datasets/wind/diagonal_6ms.yaml");
  const WindField f(c);
  expect_vec_near(f.mean_velocity(Vec3::Zero()), 14.0 / 3 * Vec3(kSqrtHalf, kSqrtHalf, 0), 1e-12);
  EXPECT_NEAR(f.mean_velocity(Vec3(-2 * kSqrtHalf, -2 * kSqrtHalf, 0)).norm(), 6 - 4.0 / 9, 1e-12);
  EXPECT_NEAR(f.mean_velocity(Vec3(2 * kSqrtHalf, 2 * kSqrtHalf, 0)).norm(), 6 - 20.0 / 9, 1e-12);
  EXPECT_EQ(c.noise_std, 0.3);
  EXPECT_EQ(c.drag, Vec3(0.3, 0.3, 0.05));
}

}  // namespace
}  // namespace epc::compiler
