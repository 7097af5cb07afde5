// LWPR (report section 4.1.1, eq. 4.1-4.2): fits of known nonlinear functions from noisy
// samples, adaptation after the function changes, the incremental PLS of one field against
// batch least squares, creating and pruning fields within the fixed pool, no allocation in
// update() and predict(), snapshots, configuration errors and non-finite observations.
//
// Every random stream is a std::mt19937_64 with a fixed seed. The bounds were chosen from
// the measured values (stated next to each) with a margin of about 1.5x.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "epc/learn/luenberger.hpp"
#include "epc/learn/lwpr.hpp"
#include "epc/snapshot/learner_snapshot.hpp"
#include "support/alloc_counter.hpp"
#include "support/trials.hpp"

namespace epc {
namespace {

using Function = std::function<Vec(const Vec&)>;

// The sanitizer builds train the fits on an eighth of the samples (support/trials.hpp): they
// look for memory and undefined-behaviour errors on the same paths, and the accuracy bounds
// below hold for the full count only.
constexpr bool kFullCount = test::trials(8) == 8;

Vec uniform_point(std::mt19937_64& rng, int n, double half_width) {
  std::uniform_real_distribution<double> u(-half_width, half_width);
  Vec z(n);
  for (int i = 0; i < n; ++i) z(i) = u(rng);
  return z;
}

// Trains on count noisy samples of f drawn uniformly from the box [-half_width, half_width]^n.
void train(Lwpr& learner, const Function& f, std::mt19937_64& rng, int count, double noise,
           double half_width = 1.0) {
  std::normal_distribution<double> e(0.0, noise);
  for (int k = 0; k < count; ++k) {
    const Vec z = uniform_point(rng, learner.input_size(), half_width);
    Vec p = f(z);
    for (Index i = 0; i < p.size(); ++i) p(i) += e(rng);
    learner.update(z, p);
  }
}

// RMSE per output against the noise-free f on 1000 held-out points of the unit box.
Vec held_out_rmse(const Lwpr& learner, const Function& f) {
  std::mt19937_64 rng(424242);
  Vec sum = Vec::Zero(learner.output_size());
  Vec out(learner.output_size());
  const int count = 1000;
  for (int k = 0; k < count; ++k) {
    const Vec z = uniform_point(rng, learner.input_size(), 1.0);
    learner.predict(z, out);
    sum.array() += (out - f(z)).array().square();
  }
  return (sum / count).cwiseSqrt();
}

// Independent comparison: the RMSE of the best global affine fit (batch least squares on
// 5000 noise-free samples), i.e. what a learner that cannot represent the nonlinearity gets.
double affine_fit_rmse(const Function& f, int n) {
  std::mt19937_64 rng(99);
  const int count = 5000;
  Mat X(count, n + 1);
  Vec y(count);
  for (int k = 0; k < count; ++k) {
    const Vec z = uniform_point(rng, n, 1.0);
    X.row(k).head(n) = z.transpose();
    X(k, n) = 1.0;
    y(k) = f(z)(0);
  }
  const Vec theta = X.colPivHouseholderQr().solve(y);
  return std::sqrt((X * theta - y).squaredNorm() / count);
}

LwprConfig config_2d(int outputs) {
  LwprConfig c;
  c.input_size = 2;
  c.output_size = outputs;
  c.init_d = 25.0;  // kernel width 0.2 on the unit box
  c.alpha = 250.0;
  return c;
}

// --- fitting known functions (eq. 4.1, 4.2) ------------------------------------------------

Vec two_functions(const Vec& z) {
  Vec p(2);
  p << std::sin(2.0 * z(0)) + 0.5 * z(1) * z(1), 0.5 * z(0) - z(1) + 0.3 * z(0) * z(1);
  return p;
}

// 20000 samples with noise sigma 0.05 on [-1, 1]^2, each output learned by its own fields.
// Measured RMSE against the true function: 0.023 and 0.0044; the best affine fit of the
// first output has 0.22.
TEST(Lwpr, FitsATwoInputFunctionPerOutput) {
  Lwpr learner(config_2d(2));
  std::mt19937_64 rng(1);
  train(learner, two_functions, rng, test::trials(20000), 0.05);
  const Vec rmse = held_out_rmse(learner, two_functions);
  ASSERT_TRUE(rmse.allFinite());
  if (!kFullCount) return;
  EXPECT_LT(rmse(0), 0.035);
  EXPECT_LT(rmse(1), 0.007);
  const double affine =
      affine_fit_rmse([](const Vec& z) -> Vec { return two_functions(z).head(1); }, 2);
  EXPECT_GT(affine, 0.2);
  EXPECT_LT(rmse(0), 0.2 * affine);
  EXPECT_GT(learner.field_count(0), 5);
  EXPECT_LE(learner.field_count(0), learner.config().max_fields);
}

Vec three_of_nine(const Vec& z) {
  Vec p(1);
  p << std::sin(2.0 * z(0)) + 0.5 * z(1) * z(1) - 0.5 * z(2);
  return p;
}

// Nine inputs of which three matter, 20000 samples with noise sigma 0.05 on [-1, 1]^9.
// Measured RMSE 0.089 with 192 fields; the best affine fit has 0.22.
TEST(Lwpr, FitsANineInputFunctionOfThreeInputs) {
  LwprConfig c;
  c.input_size = 9;
  c.output_size = 1;
  c.init_d = 1.0;
  c.alpha = 250.0;
  Lwpr learner(c);
  std::mt19937_64 rng(2);
  train(learner, three_of_nine, rng, test::trials(20000), 0.05);
  const double rmse = held_out_rmse(learner, three_of_nine)(0);
  ASSERT_TRUE(std::isfinite(rmse));
  if (!kFullCount) return;
  EXPECT_LT(rmse, 0.135);
  EXPECT_LT(rmse, 0.6 * affine_fit_rmse(three_of_nine, 9));
}

// --- adaptation --------------------------------------------------------------------------

Vec before_change(const Vec& z) {
  return Vec::Constant(1, std::sin(2.0 * z(0)) + 0.5 * z(1) * z(1));
}
Vec after_change(const Vec& z) {
  return Vec::Constant(1, 0.8 * std::cos(1.5 * z(1)) - 0.6 * z(0));
}

// 10000 samples of one function, then it changes: with forgetting for a changing world
// (lambda from 0.99 to 0.999) the error on the new function is measured 1.25 at the change
// and 0.023 after 5000 samples of it (0.020 on the old one before; noise sigma 0.05).
TEST(Lwpr, AdaptsAfterTheFunctionChanges) {
  LwprConfig c = config_2d(1);
  c.init_lambda = 0.99;
  c.final_lambda = 0.999;
  Lwpr learner(c);
  std::mt19937_64 rng(3);
  train(learner, before_change, rng, 10000, 0.05);
  EXPECT_LT(held_out_rmse(learner, before_change)(0), 0.03);
  EXPECT_GT(held_out_rmse(learner, after_change)(0), 1.0);
  train(learner, after_change, rng, 5000, 0.05);
  EXPECT_LT(held_out_rmse(learner, after_change)(0), 0.035);
}

// --- the incremental PLS of one field against batch least squares -------------------------

struct Samples {
  Mat X;  // one row per observation, with a trailing column of ones
  Vec y;
};

// One field that weights every point 1 (D = 1e-14 I on the unit box, so w = 1 to 1e-13)
// and forgets nothing (lambda = 1), with a fixed metric and all n projections.
Lwpr one_field(int n) {
  LwprConfig c;
  c.input_size = n;
  c.output_size = 1;
  c.init_d = 1e-14;
  c.alpha = 0.0;
  c.init_lambda = 1.0;
  c.final_lambda = 1.0;
  c.init_projections = n;
  c.max_fields = 1;
  return Lwpr(c);
}

// Feeds count observations of y = a'z + b + noise; returns the ones the field's statistics
// hold (every observation but the first, which only places the field).
Samples feed_linear(Lwpr& learner, std::mt19937_64& rng, int count, double noise) {
  const int n = learner.input_size();
  Vec a(n);
  for (int i = 0; i < n; ++i) a(i) = 0.7 - 0.45 * i;
  std::normal_distribution<double> e(0.0, noise);
  Samples s{Mat(count - 1, n + 1), Vec(count - 1)};
  for (int k = 0; k < count; ++k) {
    const Vec z = uniform_point(rng, n, 1.0);
    const Vec p = Vec::Constant(1, a.dot(z) + 0.25 + e(rng));
    learner.update(z, p);
    if (k == 0) continue;
    s.X.row(k - 1).head(n) = z.transpose();
    s.X(k - 1, n) = 1.0;
    s.y(k - 1) = p(0);
  }
  return s;
}

// Batch least squares on the same samples: the largest difference of the field's prediction
// from the batch fit on 100 held-out points.
double gap_to_batch_fit(const Lwpr& learner, const Samples& s) {
  const int n = learner.input_size();
  const Vec theta = s.X.colPivHouseholderQr().solve(s.y);
  std::mt19937_64 rng(77);
  double gap = 0.0;
  Vec out(1);
  for (int k = 0; k < 100; ++k) {
    const Vec z = uniform_point(rng, n, 1.0);
    learner.predict(z, out);
    gap = std::max(gap, std::abs(out(0) - (theta.head(n).dot(z) + theta(n))));
  }
  return gap;
}

// Exact parts: the local model's origin and offset are the batch means of the inputs and
// outputs (every least-squares fit with an offset passes through that point; measured gap
// 1e-15), and one input of a noise-free line is fitted exactly by its single projection
// (measured 1e-12).
TEST(Lwpr, OneFieldPlsIsExactWhereBatchLeastSquaresIsDetermined) {
  Lwpr noisy = one_field(3);
  std::mt19937_64 rng(4);
  const Samples s = feed_linear(noisy, rng, 2000, 0.1);
  const Vec mean_z = s.X.leftCols(3).colwise().mean().transpose();
  Vec out(1);
  noisy.predict(mean_z, out);
  EXPECT_NEAR(out(0), s.y.mean(), 1e-10);

  Lwpr line = one_field(1);
  const Samples l = feed_linear(line, rng, 200, 0.0);
  EXPECT_EQ(line.projection_count(0, 0), 1);
  EXPECT_LT(gap_to_batch_fit(line, l), 1e-9);
}

// With three inputs and noise (sigma 0.1) the incremental PLS is not the batch fit of the
// same data: each observation enters the statistics projected on the directions of its
// time, which converge as data accumulate. Its fit converges to the batch least-squares fit:
// measured largest gaps 0.071 after 1000 and 0.0075 after 16000 observations.
TEST(Lwpr, OneFieldPlsConvergesToTheBatchLeastSquaresFit) {
  std::mt19937_64 rng(5);
  Lwpr early = one_field(3);
  const double early_gap = gap_to_batch_fit(early, feed_linear(early, rng, 1000, 0.1));
  Lwpr late = one_field(3);
  const double late_gap = gap_to_batch_fit(late, feed_linear(late, rng, 16000, 0.1));
  EXPECT_EQ(late.field_count(0), 1);
  EXPECT_EQ(late.projection_count(0, 0), 3);
  EXPECT_LT(early_gap, 0.11);
  EXPECT_LT(late_gap, 0.012);
  EXPECT_LT(late_gap, 0.25 * early_gap);
}

// --- creating and pruning fields --------------------------------------------------------

// Fields are created where no field is activated above w_gen: the wider the data, the more
// fields, up to the pool; beyond it new fields are refused and counted. Measured 1, 18 and
// 60 fields (804 refused) for the half-widths 0.1, 1 and 3.
TEST(Lwpr, FieldCountGrowsWithTheSpreadOfTheDataUpToThePool) {
  LwprConfig c = config_2d(1);
  c.alpha = 0.0;  // fixed widths: the count depends on the spread alone
  c.max_fields = 60;
  const Function f = [](const Vec& z) { return Vec::Constant(1, z.sum()); };
  int counts[3];
  long refused[3];
  const double half_widths[3] = {0.1, 1.0, 3.0};
  for (int i = 0; i < 3; ++i) {
    Lwpr learner(c);
    std::mt19937_64 rng(6);
    train(learner, f, rng, 3000, 0.0, half_widths[i]);
    counts[i] = learner.field_count(0);
    refused[i] = learner.refused_fields();
  }
  EXPECT_LE(counts[0], 2);
  EXPECT_GT(counts[1], 10);
  EXPECT_LT(counts[1], 60);
  EXPECT_EQ(refused[1], 0);
  EXPECT_EQ(counts[2], 60);
  EXPECT_GT(refused[2], 0);
}

// Fields with w_gen 0.95 and w_prune 0.9 in one input with D = 1.
LwprConfig crowded() {
  LwprConfig c;
  c.input_size = 1;
  c.output_size = 1;
  c.init_d = 1.0;
  c.alpha = 0.0;
  c.w_gen = 0.95;
  c.w_prune = 0.9;
  return c;
}

void observe(Lwpr& learner, double z, double p) {
  learner.update(Vec::Constant(1, z), Vec::Constant(1, p));
}

// A field at 0 and one at 0.35 (where the first is activated 0.94 <= w_gen); a point
// between them activates both at 0.985 > w_prune: one of the duplicates goes.
TEST(Lwpr, PrunesADuplicateField) {
  Lwpr learner(crowded());
  observe(learner, 0.0, 1.0);
  observe(learner, 0.35, 1.0);
  EXPECT_EQ(learner.field_count(0), 2);
  EXPECT_EQ(learner.pruned_fields(), 0);
  observe(learner, 0.175, 1.0);
  EXPECT_EQ(learner.field_count(0), 1);
  EXPECT_EQ(learner.pruned_fields(), 1);
  // The slot is free again: a field far away is created without refusal.
  observe(learner, 5.0, 1.0);
  EXPECT_EQ(learner.field_count(0), 2);
  EXPECT_EQ(learner.refused_fields(), 0);
}

// Of two overlapping fields the one with the smaller leave-one-out error stays. Field A (at
// 0) learns pure noise (sigma 0.5) on [-0.3, 0.3]; field B (at 0.5) learns the line
// y = 3 + z on [0.5, 0.6], which A also sees and cannot fit. A point at 0.25 activates both
// at 0.97: A goes, and the prediction at A's centre is B's line.
TEST(Lwpr, PruningKeepsTheFieldWithTheSmallerError) {
  Lwpr learner(crowded());
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> near_a(-0.3, 0.3), near_b(0.5, 0.6);
  std::normal_distribution<double> noise(0.0, 0.5);
  observe(learner, 0.0, 0.0);
  for (int k = 0; k < 300; ++k) observe(learner, near_a(rng), noise(rng));
  ASSERT_EQ(learner.field_count(0), 1);
  observe(learner, 0.5, 3.5);
  for (int k = 0; k < 300; ++k) {
    const double z = near_b(rng);
    observe(learner, z, 3.0 + z);
  }
  ASSERT_EQ(learner.field_count(0), 2);
  ASSERT_EQ(learner.pruned_fields(), 0);
  observe(learner, 0.25, 3.25);
  EXPECT_EQ(learner.field_count(0), 1);
  EXPECT_EQ(learner.pruned_fields(), 1);
  Vec out(1);
  learner.predict(Vec::Zero(1), out);
  EXPECT_NEAR(out(0), 3.0, 1e-6);
}

// --- no allocation --------------------------------------------------------------------------

// A multirotor-like stream with the default configuration (z = position, velocity,
// acceleration command; p = an acceleration perturbation).
Vec flight_like_point(std::mt19937_64& rng) {
  Vec z = uniform_point(rng, 9, 1.0);
  z.head(3) *= 3.0;
  z.segment(3, 3) *= 2.0;
  z.tail(3) *= 3.0;
  return z;
}
Vec perturbation(const Vec& z) {
  Vec p(3);
  p << 0.5 * std::sin(z(0)) - 0.2 * z(3), 0.03 * z(1) * z(6) - 0.1 * z(4),
      0.4 * std::cos(0.5 * z(2)) + 0.05 * z(8);
  return p;
}

// Tick k of a flight at 50 Hz along a circle of radius 2 m at 2 m/s, 1 m up with a slow
// vertical oscillation, with noise of 0.05 on every entry of z.
Vec circle_point(int k, std::mt19937_64& rng) {
  const double t = 0.02 * k;
  const double c = std::cos(t), s = std::sin(t), cz = std::cos(0.2 * t), sz = std::sin(0.2 * t);
  Vec z(9);
  z << 2.0 * c, 2.0 * s, 1.0 + 0.3 * sz, -2.0 * s, 2.0 * c, 0.06 * cz, -2.0 * c, -2.0 * s,
      -0.012 * sz;
  return z + 0.05 * uniform_point(rng, 9, 1.0);
}

// One wide field in three inputs of very different spread, learning z1 + 10 z2 + 100 z3:
// the first projection (along the covariance of z and y) misses the narrow inputs, so the
// later ones pay off and a third is added after about 5000 observations.
LwprConfig growing() {
  LwprConfig c;
  c.input_size = 3;
  c.output_size = 1;
  c.init_d = 0.01;
  c.alpha = 0.0;
  c.max_fields = 4;
  return c;
}

int most_projections(const Lwpr& learner) {
  int most = 0;
  for (int i = 0; i < learner.output_size(); ++i)
    for (int k = 0; k < learner.field_count(i); ++k)
      most = std::max(most, learner.projection_count(i, k));
  return most;
}

// The observations are made before counting; inside the counted scope only update(),
// predict() and reset() run, on paths that create fields, add projections and prune.
TEST(Lwpr, UpdateAndPredictDoNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const int count = 6000;
  std::mt19937_64 rng(9);
  std::vector<Vec> z(count), p(count), s(count), s2(count), g(count), gy(count);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (std::size_t k = 0; k < z.size(); ++k) {
    z[k] = flight_like_point(rng);
    p[k] = perturbation(z[k]);
    s[k] = Vec::Constant(1, u(rng));
    s2[k] = s[k].array().square();
    g[k] = Vec(3);
    g[k] << u(rng), 0.1 * u(rng), 0.01 * u(rng);
    gy[k] = Vec::Constant(1, g[k](0) + 10.0 * g[k](1) + 100.0 * g[k](2));
  }
  Lwpr learner{LwprConfig{}};
  Lwpr pruning(crowded());
  Lwpr projecting(growing());
  Vec out(3), out1(1);
  test::AllocationCounter counter;
  for (std::size_t k = 0; k < z.size(); ++k) {
    learner.update(z[k], p[k]);
    learner.predict(z[k], out);
    pruning.update(s[k], s2[k]);
    pruning.predict(s[k], out1);
    projecting.update(g[k], gy[k]);
    projecting.predict(g[k], out1);
  }
  const int fields = learner.field_count(0);
  learner.reset();
  learner.predict(z[0], out);
  EXPECT_EQ(counter.stop(), 0u);
  EXPECT_GT(fields, 10);
  EXPECT_GT(pruning.pruned_fields(), 0);
  EXPECT_GT(most_projections(projecting), projecting.config().init_projections);
}

// --- snapshots ------------------------------------------------------------------------------

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("epc_test_lwpr_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

std::string runtime_error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no std::runtime_error)";
}

// Trained once; every test takes a copy.
Lwpr trained_flight_learner() {
  static const Lwpr trained = [] {
    LwprConfig c;
    c.input_scale = Vec::Ones(9);
    c.input_scale.tail(3).setConstant(2.0);  // accelerations in units of 2 m/s^2
    c.diagonal_metric = false;               // the full metric: every entry of M travels
    Lwpr learner(c);
    std::mt19937_64 rng(10);
    for (int k = 0; k < 3000; ++k) {
      const Vec z = circle_point(k, rng);
      learner.update(z, perturbation(z));
    }
    return learner;
  }();
  return trained;
}

// A snapshot is written like every other output: a file or symlink planted at the old fixed
// temporary name is neither followed nor left changed, and a FIFO given as a snapshot to load
// is refused at once instead of blocking the reader.
TEST(Lwpr, SnapshotsFollowTheOutputAndInputRules) {
  const std::string path = temp_path("planted");
  const std::string victim = temp_path("victim");
  { std::ofstream(victim) << "precious\n"; }
  std::filesystem::create_symlink(victim, path + ".tmp");
  save_snapshot(trained_flight_learner(), path);
  std::ifstream in(victim);
  const std::string kept((std::istreambuf_iterator<char>(in)), {});
  EXPECT_EQ(kept, "precious\n");
  Lwpr loaded;
  load_snapshot(path, loaded);
  EXPECT_EQ(loaded.updates(), trained_flight_learner().updates());
  std::filesystem::remove(path + ".tmp");
  std::filesystem::remove(path);
  std::filesystem::remove(victim);

  const std::string fifo = temp_path("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string e = runtime_error_of([&] { load_snapshot(fifo, loaded); });
  std::filesystem::remove(fifo);
  EXPECT_NE(e.find(fifo), std::string::npos) << e;
  EXPECT_NE(e.find("FIFO"), std::string::npos) << e;
  // An output that is a directory is refused with its name.
  const std::string dir = temp_path("dir");
  std::filesystem::create_directory(dir);
  const std::string d = runtime_error_of([&] { save_snapshot(trained_flight_learner(), dir); });
  std::filesystem::remove(dir);
  EXPECT_NE(d.find(dir), std::string::npos) << d;
}

// The loaded learner predicts bit for bit the same, and keeps learning the same way (the
// whole state travels, not only what prediction reads).
TEST(Lwpr, SnapshotRoundTripsBitForBit) {
  Lwpr learner = trained_flight_learner();
  ASSERT_GT(learner.field_count(0), 5);
  const std::string path = temp_path("round_trip");
  save_snapshot(learner, path);
  Lwpr loaded;
  load_snapshot(path, loaded);
  std::filesystem::remove(path);
  EXPECT_EQ(loaded.check(), "");
  EXPECT_EQ(loaded.updates(), learner.updates());
  for (int i = 0; i < 3; ++i) EXPECT_EQ(loaded.field_count(i), learner.field_count(i));

  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> tick(0, 3000);
  Vec a(3), b(3);
  auto expect_same = [&](const char* when) {
    for (int k = 0; k < 100; ++k) {
      const Vec z = circle_point(tick(rng), rng);
      learner.predict(z, a);
      loaded.predict(z, b);
      for (int i = 0; i < 3; ++i) ASSERT_EQ(a(i), b(i)) << when << " point " << k;
    }
  };
  expect_same("after loading");
  for (int k = 0; k < 500; ++k) {
    const Vec z = circle_point(3000 + k, rng);
    learner.update(z, perturbation(z));
    loaded.update(z, perturbation(z));
  }
  expect_same("after further learning");
}

TEST(Lwpr, LoadedSnapshotDoesNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const std::string path = temp_path("no_alloc");
  save_snapshot(trained_flight_learner(), path);
  Lwpr loaded;
  load_snapshot(path, loaded);
  std::filesystem::remove(path);
  std::mt19937_64 rng(12);
  std::vector<Vec> z(500), p(500);
  for (std::size_t k = 0; k < z.size(); ++k) {
    z[k] = circle_point(3000 + static_cast<int>(k), rng);
    p[k] = perturbation(z[k]);
  }
  Vec out(3);
  test::AllocationCounter counter;
  for (std::size_t k = 0; k < z.size(); ++k) {
    loaded.update(z[k], p[k]);
    loaded.predict(z[k], out);
  }
  EXPECT_EQ(counter.stop(), 0u);
}

// A learner saved before any data (even a default-constructed one) loads as an untrained,
// usable learner.
TEST(Lwpr, UntrainedSnapshotLoadsAsAnUntrainedLearner) {
  for (const Lwpr& saved : {Lwpr(), Lwpr(LwprConfig{})}) {
    const std::string path = temp_path("untrained");
    save_snapshot(saved, path);
    Lwpr loaded;
    load_snapshot(path, loaded);
    std::filesystem::remove(path);
    EXPECT_EQ(loaded.check(), "");
    EXPECT_EQ(loaded.field_count(2), 0);
    Vec out = Vec::Ones(3);
    loaded.predict(Vec::Zero(9), out);
    EXPECT_EQ(out, Vec::Zero(3));
  }
}

TEST(Lwpr, CorruptTruncatedOrForeignSnapshotsNameTheFile) {
  const std::string good = temp_path("good");
  save_snapshot(trained_flight_learner(), good);
  std::string text;
  {
    std::ifstream in(good);
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  std::filesystem::remove(good);
  Lwpr target;

  const std::string truncated = temp_path("truncated");
  std::ofstream(truncated) << text.substr(0, text.size() / 2);
  std::string what = runtime_error_of([&] { load_snapshot(truncated, target); });
  EXPECT_NE(what.find(truncated), std::string::npos) << what;
  std::filesystem::remove(truncated);

  // A valid header line followed by something that is not an archive.
  const std::string corrupt = temp_path("corrupt");
  std::ofstream(corrupt) << text.substr(0, text.find('\n') + 1) << "garbage 1 2 3\n";
  what = runtime_error_of([&] { load_snapshot(corrupt, target); });
  EXPECT_NE(what.find(corrupt), std::string::npos) << what;
  std::filesystem::remove(corrupt);

  const std::string foreign = temp_path("foreign");
  LuenbergerConfig lc;
  lc.gain = Vec::Constant(1, 0.5);
  save_snapshot(LuenbergerObserver(lc), foreign);
  what = runtime_error_of([&] { load_snapshot(foreign, target); });
  EXPECT_NE(what.find(foreign), std::string::npos) << what;
  EXPECT_NE(what.find("luenberger"), std::string::npos) << what;
  std::filesystem::remove(foreign);

  const std::string missing = temp_path("missing");
  what = runtime_error_of([&] { load_snapshot(missing, target); });
  EXPECT_NE(what.find(missing), std::string::npos) << what;
  EXPECT_NE(target.check(), "");  // the failed loads left the target as it was: empty
}

// --- configuration ------------------------------------------------------------------------

TEST(Lwpr, ConfigErrorsNameTheField) {
  auto error_of = [](const std::function<void(LwprConfig&)>& edit) -> std::string {
    LwprConfig c;
    edit(c);
    try {
      Lwpr learner(c);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_EQ(error_of([](LwprConfig& c) { c.init_d = -1.0; }),
            "lwpr.init_d: expected a positive value");
  EXPECT_EQ(error_of([](LwprConfig& c) { c.input_size = 0; }).rfind("lwpr.input_size:", 0), 0u);
  EXPECT_EQ(
      error_of([](LwprConfig& c) { c.input_scale = Vec::Ones(4); }).rfind("lwpr.input_scale:", 0),
      0u);
  EXPECT_EQ(error_of([](LwprConfig& c) {
              c.input_scale = Vec::Ones(9);
              c.input_scale(2) = 0.0;
            }),
            "lwpr.input_scale[2]: expected a positive finite value");
  EXPECT_EQ(error_of([](LwprConfig& c) { c.alpha = NAN; }).rfind("lwpr.alpha:", 0), 0u);
  EXPECT_EQ(error_of([](LwprConfig& c) { c.w_gen = 1.0; }).rfind("lwpr.w_gen:", 0), 0u);
  EXPECT_EQ(error_of([](LwprConfig& c) { c.w_prune = 0.0; }).rfind("lwpr.w_prune:", 0), 0u);
  EXPECT_EQ(error_of([](LwprConfig& c) {
              c.activation_cutoff = 0.2;
            }).rfind("lwpr.activation_cutoff:", 0),
            0u);
  EXPECT_EQ(error_of([](LwprConfig& c) { c.final_lambda = 0.5; }).rfind("lwpr.final_lambda:", 0),
            0u);
  EXPECT_EQ(error_of([](LwprConfig& c) { c.max_fields = 0; }).rfind("lwpr.max_fields:", 0), 0u);
  EXPECT_EQ(
      error_of([](LwprConfig& c) { c.max_projections = 10; }).rfind("lwpr.max_projections:", 0),
      0u);
  EXPECT_EQ(error_of([](LwprConfig&) {}), "(accepted)");

  const Lwpr defaults{LwprConfig{}};
  EXPECT_EQ(defaults.name(), std::string("lwpr"));
  EXPECT_EQ(defaults.config().max_projections, 9);
  EXPECT_EQ(defaults.config().input_scale, Vec::Ones(9));
  EXPECT_EQ(defaults.check(), "");
  EXPECT_NE(Lwpr().check(), "");
}

// --- non-finite observations and the empty learner ------------------------------------------

TEST(Lwpr, PredictsZeroBeforeAnyDataAndIgnoresNonFiniteObservations) {
  Lwpr learner{LwprConfig{}};
  std::mt19937_64 rng(13);
  Vec out = Vec::Constant(3, 7.0);
  learner.predict(flight_like_point(rng), out);
  EXPECT_EQ(out, Vec::Zero(3));

  const Vec probe = flight_like_point(rng);
  for (int k = 0; k < 500; ++k) {
    const Vec z = probe + 0.3 * uniform_point(rng, 9, 1.0);
    learner.update(z, perturbation(z));
  }
  Vec before(3), after(3);
  learner.predict(probe, before);
  EXPECT_NE(before, Vec::Zero(3));
  const long updates = learner.updates();
  Vec bad_z = probe, bad_p = perturbation(probe);
  bad_z(4) = NAN;
  learner.update(bad_z, bad_p);
  bad_z(4) = INFINITY;
  learner.update(bad_z, bad_p);
  bad_p(1) = -INFINITY;
  learner.update(probe, bad_p);
  learner.update(probe, Vec::Constant(3, NAN));
  EXPECT_EQ(learner.updates(), updates);
  learner.predict(probe, after);
  EXPECT_EQ(after, before);
  EXPECT_EQ(learner.check(), "");

  // A non-finite query gives zeros, never NaN.
  learner.predict(bad_z, after);
  EXPECT_EQ(after, Vec::Zero(3));
  learner.reset();
  learner.predict(probe, after);
  EXPECT_EQ(after, Vec::Zero(3));
  EXPECT_EQ(learner.updates(), 0);
  EXPECT_EQ(learner.field_count(0), 0);
}

}  // namespace
}  // namespace epc
