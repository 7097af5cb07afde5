// Markov-chain analysis of a database (report section 3.1): stationary distributions against
// analytic values and dense solves, closed classes against a transitive closure, expected
// candidates against the query's ordering rule written out and against a simulation of the
// chain, and a real database against the candidates its own flights need.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <random>

#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/report/markov.hpp"
#include "support/flights.hpp"

namespace epc::compiler {
namespace {

using Phi = std::map<std::pair<int, int>, int64_t>;

// A table of n oriented controllers (not symmetric) with the given counts, ordered the way
// DatabaseBuilder::finish() orders them: Omega by decreasing count, cold order by visits.
ControllerTableData make_table(int n, const Phi& phi, const std::vector<int64_t>& visits) {
  ControllerTableData tb;
  tb.active_offsets.assign(static_cast<std::size_t>(n) + 1, 0);
  tb.matrix_offsets.assign(static_cast<std::size_t>(n) + 1, 0);
  tb.visits = visits;
  tb.importance.assign(visits.begin(), visits.end());
  std::vector<std::vector<std::pair<int64_t, int>>> succ(static_cast<std::size_t>(n));
  for (const auto& kv : phi) {
    tb.phi_from.push_back(kv.first.first);
    tb.phi_to.push_back(kv.first.second);
    tb.phi_count.push_back(kv.second);
    succ[static_cast<std::size_t>(kv.first.first)].push_back({kv.second, kv.first.second});
  }
  for (auto& s : succ) {
    std::sort(s.begin(), s.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
    for (const auto& e : s) tb.omega.push_back(e.second);
    tb.omega_offsets.push_back(static_cast<int64_t>(tb.omega.size()));
  }
  tb.cold_order.resize(static_cast<std::size_t>(n));
  std::iota(tb.cold_order.begin(), tb.cold_order.end(), 0);
  std::stable_sort(tb.cold_order.begin(), tb.cold_order.end(),
                   [&](int a, int b) { return visits[a] > visits[b]; });
  return tb;
}

TableChainAnalysis analyse(const ControllerTableData& tb) {
  DatabaseData d;
  d.tables.push_back(tb);
  return analyse_chain(d).tables.at(0);
}

// ---- independent references: dense P, dense solves, the ordering rule written out ----

Vec restart_distribution(const ControllerTableData& tb) {
  const int n = static_cast<int>(tb.oriented());
  Vec q(n);
  for (int i = 0; i < n; ++i) q(i) = static_cast<double>(tb.visits[i]);
  if (q.sum() == 0) q.setOnes();
  return q / q.sum();
}

// P = F + r q': F the Phi part (counts over max(transitions, visits) of the row), r the
// restart probability of each row (the ticks without a successor; 1 for a dead end).
struct Dense {
  Mat F;
  Vec r, q;
  Mat P() const { return F + r * q.transpose(); }
};

Dense dense_chain(const ControllerTableData& tb) {
  const int n = static_cast<int>(tb.oriented());
  Dense d{Mat::Zero(n, n), Vec::Ones(n), restart_distribution(tb)};
  for (std::size_t k = 0; k < tb.phi_from.size(); ++k)
    d.F(tb.phi_from[k], tb.phi_to[k]) += static_cast<double>(tb.phi_count[k]);
  for (int j = 0; j < n; ++j) {
    const double out = d.F.row(j).sum();
    if (out == 0) continue;
    const double total = std::max(out, static_cast<double>(tb.visits[j]));
    d.F.row(j) /= total;
    d.r(j) = (total - out) / total;
  }
  return d;
}

Mat dense_p(const ControllerTableData& tb) {
  return dense_chain(tb).P();
}

// The Abel limit (1 - a) q' (I - a P)^-1 for a -> 1 equals the Cesaro limit of q' P^k: the
// long-run distribution of the chain started from q, reducible or not.
// Its error is linear in 1 - a, so two values of a extrapolate (Richardson) to O((1 - a)^2).
Vec abel_limit(const ControllerTableData& tb, double h) {
  const Mat P = dense_p(tb);
  const int n = static_cast<int>(P.rows());
  auto at = [&](double one_minus_a) -> Vec {
    const Mat A = (Mat::Identity(n, n) - (1 - one_minus_a) * P).transpose();
    return A.fullPivLu().solve(one_minus_a * restart_distribution(tb));
  };
  return 2 * at(h) - at(2 * h);
}

// Boolean transitive closure (Floyd-Warshall) of P > 0.
std::vector<std::vector<char>> reach(const Mat& P) {
  const int n = static_cast<int>(P.rows());
  std::vector<std::vector<char>> r(n, std::vector<char>(n, 0));
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) r[i][j] = P(i, j) > 0 || i == j;
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < n; ++i)
      if (r[i][k])
        for (int j = 0; j < n; ++j) r[i][j] = r[i][j] || r[k][j];
  return r;
}

std::vector<std::vector<int>> closed_classes_by_closure(const Mat& P) {
  const int n = static_cast<int>(P.rows());
  const auto r = reach(P);
  std::vector<std::vector<int>> out;
  std::vector<char> done(n, 0);
  for (int i = 0; i < n; ++i) {
    if (done[i]) continue;
    std::vector<int> cls;
    bool closed = true;
    for (int j = 0; j < n; ++j) {
      if (r[i][j] && r[j][i]) cls.push_back(j), done[j] = 1;
      if (r[i][j] && !r[j][i]) closed = false;
    }
    if (closed) out.push_back(cls);
  }
  return out;
}

// The order in which QueryWorkspace::query checks candidates after controller j, and the
// number checked to reach i: Omega(j), then the cold order, a repeated candidate skipped.
int markov_rank(const ControllerTableData& tb, int j, int i) {
  std::vector<int> seen;
  auto visit = [&](int o) {
    if (std::find(seen.begin(), seen.end(), o) != seen.end()) return false;
    seen.push_back(o);
    return o == i;
  };
  for (int64_t k = tb.omega_offsets[j]; k < tb.omega_offsets[j + 1]; ++k)
    if (visit(tb.omega[k])) return static_cast<int>(seen.size());
  for (int o : tb.cold_order)
    if (visit(o)) return static_cast<int>(seen.size());
  ADD_FAILURE() << "controller " << i << " is never checked";
  return 0;
}

std::vector<int> importance_order(const ControllerTableData& tb) {
  std::vector<int> ord(tb.oriented());
  std::iota(ord.begin(), ord.end(), 0);
  std::stable_sort(ord.begin(), ord.end(),
                   [&](int a, int b) { return tb.importance[a] > tb.importance[b]; });
  return ord;
}

int scan_rank(const std::vector<int>& order, int i) {
  return static_cast<int>(std::find(order.begin(), order.end(), i) - order.begin()) + 1;
}

// A restart is a flight's first tick: the query has no previous controller.
int cold_rank(const ControllerTableData& tb, int i) {
  return scan_rank(std::vector<int>(tb.cold_order.begin(), tb.cold_order.end()), i);
}

// sum_j pi_j sum_i P(j, i) rank_j(i) with dense P.
void dense_expectations(const ControllerTableData& tb, const std::vector<double>& pi,
                        double* markov, double* scan) {
  const Dense d = dense_chain(tb);
  const auto ord = importance_order(tb);
  *markov = *scan = 0;
  for (int j = 0; j < d.F.rows(); ++j)
    for (int i = 0; i < d.F.cols(); ++i) {
      if (pi[j] == 0) continue;
      const double restart = d.r(j) * d.q(i);
      *markov += pi[j] * (d.F(j, i) * markov_rank(tb, j, i) + restart * cold_rank(tb, i));
      *scan += pi[j] * (d.F(j, i) + restart) * scan_rank(ord, i);
    }
}

// A random chain: dead ends with probability `dead`, otherwise 1-4 successors with counts
// 1-20; visits 0-max_visits (visits beyond a row's transitions are flight ends: restarts);
// `absorbing` controllers (3, 10, 17, ...) with only a self-transition. `path`
// adds j -> j+1 everywhere and makes the last controller a dead end: every controller then reaches
// the restart, which reaches every visited one.
ControllerTableData random_table(std::mt19937& rng, int n, double dead, bool path,
                                 int max_visits = 50, int absorbing = 0) {
  std::uniform_int_distribution<int> node(0, n - 1), degree(1, 4), count(1, 20),
      visit(0, max_visits);
  std::bernoulli_distribution is_dead(dead);
  Phi phi;
  for (int j = 0; j < n; ++j) {
    if (j % 7 == 3 && j / 7 < absorbing) {  // only a self-transition
      phi[{j, j}] += count(rng);
      continue;
    }
    if ((path && j == n - 1) || is_dead(rng)) continue;
    if (path) phi[{j, j + 1}] += count(rng);
    for (int k = degree(rng); k > 0; --k) phi[{j, node(rng)}] += count(rng);
  }
  std::vector<int64_t> visits(n);
  for (auto& v : visits) v = path ? 1 + visit(rng) : visit(rng);
  return make_table(n, phi, visits);
}

// ---- analytic chains ----

TEST(Markov, TwoStateChain) {
  // P = [3/4 1/4; 1/2 1/2]: pi = (b, a) / (a + b) with a = 1/4, b = 1/2.
  // Visits equal the transitions out: no flight ends, P is Phi row-normalized.
  const auto tb = make_table(2, {{{0, 0}, 3}, {{0, 1}, 1}, {{1, 0}, 2}, {{1, 1}, 2}}, {4, 4});
  const TableChainAnalysis r = analyse(tb);
  ASSERT_EQ(r.stationary.size(), 2u);
  EXPECT_NEAR(r.stationary[0], 2.0 / 3, 1e-14);
  EXPECT_NEAR(r.stationary[1], 1.0 / 3, 1e-14);
  EXPECT_LT(r.residual, 1e-14);
  // Omega(0) = Omega(1) = [0, 1] (a tie goes to the lower id).
  EXPECT_NEAR(r.expected_candidates_markov, 2.0 / 3 * 1.25 + 1.0 / 3 * 1.5, 1e-14);
  EXPECT_NEAR(r.expected_candidates_scan, 2.0 / 3 * 1 + 1.0 / 3 * 2, 1e-14);
  EXPECT_EQ(r.recurrent_classes, (std::vector<std::vector<int>>{{0, 1}}));
  EXPECT_TRUE(r.transient.empty());
  EXPECT_TRUE(r.never_entered.empty());
}

TEST(Markov, ThreeStateChainWithADeadEnd) {
  // 0 -> 1 -> 2, and 2 (a flight's last controller) restarts from q = (1, 1, 2) / 4.
  // pi0 = pi2 / 4, pi1 = pi0 + pi2 / 4: pi = (1, 2, 4) / 7.
  const auto tb = make_table(3, {{{0, 1}, 1}, {{1, 2}, 1}}, {1, 1, 2});
  const TableChainAnalysis r = analyse(tb);
  ASSERT_EQ(r.stationary.size(), 3u);
  EXPECT_NEAR(r.stationary[0], 1.0 / 7, 1e-14);
  EXPECT_NEAR(r.stationary[1], 2.0 / 7, 1e-14);
  EXPECT_NEAR(r.stationary[2], 4.0 / 7, 1e-14);
  // Cold order [2, 0, 1]: after 2 the query needs 1, 2 or 3 checks (q-weighted 7/4).
  EXPECT_NEAR(r.expected_candidates_markov, 3.0 / 7 + 4.0 / 7 * 1.75, 1e-14);
  EXPECT_NEAR(r.expected_candidates_scan, (4.0 * 1 + 1.0 * 2 + 2.0 * 3) / 7, 1e-14);
  EXPECT_EQ(r.recurrent_classes, (std::vector<std::vector<int>>{{0, 1, 2}}));
  EXPECT_EQ(r.never_entered, std::vector<int>{0});  // only ever a chain start
}

TEST(Markov, AFlightEndingOnASelfTransitionRestarts) {
  // 0 -> 1, then 1 holds for three ticks and the flight ends: visits (1, 4), one tick of 1
  // without a successor. P(1, .) = 3/4 e_1 + 1/4 q with q = (1, 4) / 5, so P(1, 0) = 1/20 and
  // pi = (1, 20) / 21 (Phi alone would make 1 absorbing).
  const auto tb = make_table(2, {{{0, 1}, 1}, {{1, 1}, 3}}, {1, 4});
  const TableChainAnalysis r = analyse(tb);
  ASSERT_EQ(r.stationary.size(), 2u);
  EXPECT_NEAR(r.stationary[0], 1.0 / 21, 1e-14);
  EXPECT_NEAR(r.stationary[1], 20.0 / 21, 1e-14);
  EXPECT_LT(r.residual, 1e-14);
  EXPECT_EQ(r.recurrent_classes, (std::vector<std::vector<int>>{{0, 1}}));
  EXPECT_EQ(r.never_entered, std::vector<int>{0});
  // From 1: Omega(1) = [1] for the 3/4 that follow Phi; a restart (a new flight) checks the
  // cold order [1, 0]: 1 for 1 (prob 4/5), 2 for 0 (1/5).
  const double from1 = 0.75 * 1 + 0.25 * (0.8 * 1 + 0.2 * 2);
  EXPECT_NEAR(r.expected_candidates_markov, 1.0 / 21 * 1 + 20.0 / 21 * from1, 1e-14);
  EXPECT_NEAR(r.expected_candidates_scan, 1.0 / 21 * 2 + 20.0 / 21 * 1, 1e-14);
}

TEST(Markov, TwoClosedClassesAndTransients) {
  // {0, 1} and {4} are closed; 2 <-> 3 leaks into 4; 5 is never entered and leads to {0, 1},
  // to 2 and to the dead end 6, which restarts uniformly. Absorption into {0, 1} from the
  // restart: h6 = (2 + h5 + h6) / 7, h5 = (1 + h6) / 3, so a = h6 = 7/17.
  const Phi phi{{{0, 1}, 1}, {{1, 0}, 1}, {{2, 3}, 1}, {{3, 2}, 1}, {{3, 4}, 1},
                {{4, 4}, 1}, {{5, 0}, 1}, {{5, 2}, 1}, {{5, 6}, 1}};
  const auto tb = make_table(7, phi, std::vector<int64_t>(7, 1));
  const TableChainAnalysis r = analyse(tb);
  EXPECT_EQ(r.recurrent_classes, (std::vector<std::vector<int>>{{0, 1}, {4}}));
  EXPECT_EQ(r.transient, (std::vector<int>{2, 3, 5, 6}));
  EXPECT_EQ(r.never_entered, std::vector<int>{5});
  const std::vector<double> expect{7.0 / 34, 7.0 / 34, 0, 0, 10.0 / 17, 0, 0};
  ASSERT_EQ(r.stationary.size(), expect.size());
  for (std::size_t i = 0; i < expect.size(); ++i) EXPECT_NEAR(r.stationary[i], expect[i], 1e-14);
  EXPECT_LT(r.residual, 1e-14);
  EXPECT_NEAR(r.expected_candidates_markov, 1.0, 1e-14);  // every class member is its Omega head
  EXPECT_NEAR(r.expected_candidates_scan, 121.0 / 34, 1e-13);
  // The same long-run distribution from an independent limit.
  const Vec abel = abel_limit(tb, 1e-7);
  for (std::size_t i = 0; i < expect.size(); ++i) EXPECT_NEAR(abel(i), expect[i], 1e-7);
}

TEST(Markov, EmptyTable) {
  DatabaseData d;
  d.tables.emplace_back();
  const ChainAnalysis a = analyse_chain(d);
  ASSERT_EQ(a.tables.size(), 1u);
  EXPECT_EQ(a.tables[0].controllers, 0);
  EXPECT_TRUE(a.tables[0].stationary.empty());
  EXPECT_EQ(a.tables[0].residual, 0);
}

// ---- random chains against dense references ----

TEST(Markov, RandomChainsMatchDenseReferences) {
  std::mt19937 rng(20240611);
  int reducible = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const int n = 2 + trial;
    // A third with a path to a dead end (irreducible on the visited controllers), a third
    // without restarts (Phi alone: often several closed classes), a third in between.
    const auto tb = trial % 3 == 1 ? random_table(rng, n, 0.0, false, 1, 1 + trial % 4)
                                   : random_table(rng, n, 0.1, trial % 3 == 0);
    const TableChainAnalysis r = analyse(tb);
    SCOPED_TRACE("trial " + std::to_string(trial));
    ASSERT_EQ(r.controllers, n);
    ASSERT_EQ(r.stationary.size(), static_cast<std::size_t>(n));
    EXPECT_LT(r.residual, 1e-12);
    EXPECT_NEAR(std::accumulate(r.stationary.begin(), r.stationary.end(), 0.0), 1.0, 1e-12);

    const Mat P = dense_p(tb);
    const auto classes = closed_classes_by_closure(P);
    EXPECT_EQ(r.recurrent_classes, classes);
    std::vector<char> in_class(n, 0);
    for (const auto& c : classes)
      for (int i : c) in_class[i] = 1;
    std::vector<int> transient;
    for (int i = 0; i < n; ++i)
      if (!in_class[i]) transient.push_back(i);
    EXPECT_EQ(r.transient, transient);
    for (int i : transient) EXPECT_EQ(r.stationary[i], 0.0);
    reducible += classes.size() > 1 ? 1 : 0;

    const Vec abel = abel_limit(tb, 1e-7);
    for (int i = 0; i < n; ++i) EXPECT_NEAR(r.stationary[i], abel(i), 1e-7) << "controller " << i;
    if (classes.size() == 1) {  // one closed class: pi' (P - I) = 0, sum = 1 is unique
      Mat A = (P - Mat::Identity(n, n)).transpose();
      A.row(n - 1).setOnes();
      Vec b = Vec::Zero(n);
      b(n - 1) = 1;
      const Vec pi = A.fullPivLu().solve(b);
      for (int i = 0; i < n; ++i) EXPECT_NEAR(r.stationary[i], pi(i), 1e-12);
    }
    double markov = 0, scan = 0;
    dense_expectations(tb, r.stationary, &markov, &scan);
    EXPECT_NEAR(r.expected_candidates_markov, markov, 1e-12 * markov);
    EXPECT_NEAR(r.expected_candidates_scan, scan, 1e-12 * scan);
    EXPECT_GE(r.expected_candidates_markov, 1.0 - 1e-12);
  }
  EXPECT_GT(reducible, 3);  // the set exercises the mixture over classes
}

// ---- expectations against a simulation of the chain ----

struct Simulated {
  double markov = 0, scan = 0, markov_error = 0, scan_error = 0;
};

// Flies the chain: from j draw i ~ P(j, .) and count what the query checks to reach i. The
// standard errors come from batch means (successive ticks are correlated).
Simulated simulate(const ControllerTableData& tb, std::mt19937& rng, long steps) {
  const Dense d = dense_chain(tb);
  const int n = static_cast<int>(d.F.rows());
  std::vector<std::discrete_distribution<int>> follow;  // Phi part, given no restart
  for (int j = 0; j < n; ++j) {
    std::vector<double> row(static_cast<std::size_t>(n), 0.0);
    for (int i = 0; i < n; ++i) row[i] = d.F(j, i);
    if (d.r(j) == 1) row[0] = 1;  // never drawn
    follow.emplace_back(row.begin(), row.end());
  }
  std::discrete_distribution<int> restart(d.q.data(), d.q.data() + n);
  std::uniform_real_distribution<double> u01(0, 1);
  const auto ord = importance_order(tb);
  // One tick: the next controller and the candidates the query checks to reach it.
  int j = restart(rng);
  auto tick = [&](int* markov, int* scan) {
    const bool restarts = u01(rng) < d.r(j);
    const int i = restarts ? restart(rng) : follow[j](rng);
    *markov = restarts ? cold_rank(tb, i) : markov_rank(tb, j, i);
    *scan = scan_rank(ord, i);
    j = i;
  };
  const int batches = 100;
  const long per = steps / batches;
  std::vector<double> bm(batches, 0), bs(batches, 0);
  int m = 0, sc = 0;
  for (long k = 0; k < 10000; ++k) tick(&m, &sc);  // burn-in
  for (int b = 0; b < batches; ++b)
    for (long k = 0; k < per; ++k) {
      tick(&m, &sc);
      bm[b] += m;
      bs[b] += sc;
    }
  Simulated s;
  auto stats = [&](std::vector<double>& v, double* mean, double* err) {
    for (double& x : v) x /= static_cast<double>(per);
    *mean = std::accumulate(v.begin(), v.end(), 0.0) / batches;
    double var = 0;
    for (double x : v) var += (x - *mean) * (x - *mean);
    *err = std::sqrt(var / (batches - 1) / batches);
  };
  stats(bm, &s.markov, &s.markov_error);
  stats(bs, &s.scan, &s.scan_error);
  return s;
}

TEST(Markov, ExpectedCandidatesMatchASimulationOfTheQuery) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 4; ++trial) {
    ControllerTableData tb = random_table(rng, 25, 0.05, true);
    if (trial >= 2) {
      // Stored orders that are not the frequency orders: the rank follows what is stored,
      // repeated candidates included (checked once).
      std::shuffle(tb.cold_order.begin(), tb.cold_order.end(), rng);
      for (int j = 0; j < 25; ++j)
        std::reverse(tb.omega.begin() + tb.omega_offsets[j],
                     tb.omega.begin() + tb.omega_offsets[j + 1]);
      tb.omega.insert(tb.omega.begin() + tb.omega_offsets[1], tb.cold_order.back());
      for (std::size_t k = 1; k < tb.omega_offsets.size(); ++k) ++tb.omega_offsets[k];
      tb.omega.insert(tb.omega.begin() + tb.omega_offsets[1], tb.omega[0]);
      for (std::size_t k = 1; k < tb.omega_offsets.size(); ++k) ++tb.omega_offsets[k];
    }
    const TableChainAnalysis r = analyse(tb);
    ASSERT_EQ(r.recurrent_classes.size(), 1u);
    const Simulated s = simulate(tb, rng, 400000);
    std::printf("trial %d: markov %.4f (simulated %.4f +- %.4f), scan %.4f (%.4f +- %.4f)\n", trial,
                r.expected_candidates_markov, s.markov, s.markov_error, r.expected_candidates_scan,
                s.scan, s.scan_error);
    EXPECT_NEAR(r.expected_candidates_markov, s.markov, 5 * s.markov_error + 1e-9);
    EXPECT_NEAR(r.expected_candidates_scan, s.scan, 5 * s.scan_error + 1e-9);
  }
}

// ---- scale ----

TEST(Markov, LargeSparseChain) {
  // Controllers of a flight database are regions of parameter space, and transitions link
  // neighbouring regions: successors are drawn near the controller's id, as in a real table.
  const int n = 20000;
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> offset(-40, 40), count(1, 50), visit(1, 100);
  std::bernoulli_distribution dead(0.01);
  ControllerTableData tb;
  tb.active_offsets.assign(n + 1, 0);
  tb.omega_offsets.clear();
  tb.omega_offsets.push_back(0);
  for (int j = 0; j < n; ++j) {
    std::vector<std::pair<int64_t, int>> s;
    if (!dead(rng)) {
      std::map<int, int64_t> row;
      for (int k = 0; k < 5; ++k) row[std::clamp(j + offset(rng), 0, n - 1)] += count(rng);
      for (const auto& kv : row) {
        tb.phi_from.push_back(j);
        tb.phi_to.push_back(kv.first);
        tb.phi_count.push_back(kv.second);
        s.push_back({kv.second, kv.first});
      }
      std::sort(s.begin(), s.end(), [](auto a, auto b) {
        return a.first != b.first ? a.first > b.first : a.second < b.second;
      });
    }
    for (const auto& e : s) tb.omega.push_back(e.second);
    tb.omega_offsets.push_back(static_cast<int64_t>(tb.omega.size()));
    tb.visits.push_back(visit(rng));
  }
  tb.importance.assign(tb.visits.begin(), tb.visits.end());
  tb.cold_order.resize(n);
  std::iota(tb.cold_order.begin(), tb.cold_order.end(), 0);
  std::stable_sort(tb.cold_order.begin(), tb.cold_order.end(),
                   [&](int a, int b) { return tb.visits[a] > tb.visits[b]; });
  const auto t0 = std::chrono::steady_clock::now();
  const TableChainAnalysis r = analyse(tb);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "%d controllers, %zu transitions: analysed in %.1f ms, residual %.2e, "
      "%zu closed classes, expected candidates %.3f (scan %.1f)\n",
      n, tb.phi_from.size(), ms, r.residual, r.recurrent_classes.size(),
      r.expected_candidates_markov, r.expected_candidates_scan);
  ASSERT_EQ(r.stationary.size(), static_cast<std::size_t>(n));
  EXPECT_LT(r.residual, 1e-10);
  EXPECT_NEAR(std::accumulate(r.stationary.begin(), r.stationary.end(), 0.0), 1.0, 1e-10);
}

// ---- a real database ----

TEST(Markov, PredictsTheCandidatesOfTheExploredFlights) {
  ExplorationSettings st;
  st.flight.settle_time = 0.5;
  st.flight.initial_position_offset = st.flight.initial_velocity_offset = 0;
  st.seed = 7;
  Exploration ex(test::base_data(), test::small_source(6), double_integrator_plants(0.01), st);
  while (ex.step(2, 4)) {
  }
  const DatabaseData d = ex.finish();
  const ChainAnalysis a = analyse_chain(d);
  ASSERT_EQ(a.tables.size(), d.tables.size());
  for (const TableChainAnalysis& t : a.tables) {
    EXPECT_LT(t.residual, 1e-10) << "table " << t.table;
    EXPECT_GE(t.expected_candidates_markov, 1.0);
    std::printf(
        "table %d: %d controllers, %zu closed classes, %zu transient, %zu never "
        "entered, expected candidates %.3f (scan %.3f)\n",
        t.table, t.controllers, t.recurrent_classes.size(), t.transient.size(),
        t.never_entered.size(), t.expected_candidates_markov, t.expected_candidates_scan);
  }
  std::string error;
  const auto db = Database::create(d, &error);
  ASSERT_TRUE(db) << error;
  // Per tick the query checks every block: the prediction is the sum of their tables'.
  double markov = 0, scan = 0;
  const auto& blocks = db->blocks().blocks;
  for (const auto& b : blocks) {
    markov += a.tables[b.table].expected_candidates_markov;
    scan += a.tables[b.table].expected_candidates_scan;
  }
  EvaluationOptions eo;
  eo.flight = st.flight;
  eo.threads = 2;
  const EvaluationResult rm =
      evaluate_database(*db, test::small_source(6), *double_integrator_plants(0.01), eo);
  eo.query.order = QueryOrder::kImportanceScan;
  const EvaluationResult rs =
      evaluate_database(*db, test::small_source(6), *double_integrator_plants(0.01), eo);
  const double nb = static_cast<double>(blocks.size());
  std::printf(
      "candidates per hit per block: markov predicted %.3f measured %.3f, "
      "scan predicted %.3f measured %.3f (%zu blocks, coverage %.3f)\n",
      markov / nb, rm.mean_candidates() / nb, scan / nb, rs.mean_candidates() / nb, blocks.size(),
      rm.coverage());
  // The flights replay the chain that counted Phi, up to ties and flight starts.
  EXPECT_GE(rm.coverage(), 0.99);
  EXPECT_LT(rm.mean_candidates(), 2.0 * markov);
  EXPECT_GT(rm.mean_candidates(), 0.5 * markov);
  EXPECT_LT(rs.mean_candidates(), 2.0 * scan);
  EXPECT_GT(rs.mean_candidates(), 0.5 * scan);
}

}  // namespace
}  // namespace epc::compiler
