// The affine controller of an active set (eq. 2.31-2.35) against the QP solver, and
// its two forms (compact, E matrices) against each other.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include "epc/compiler/config.hpp"
#include "epc/control/affine_law.hpp"
#include "epc/qp/dual_active_set.hpp"
#include "support/alloc_counter.hpp"

namespace epc {
namespace {

MpcProblem outer_loop_problem(int N) {
  using namespace epc::compiler;
  const VehicleConfig v = load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  const ProblemConfig c =
      load_problem_config(EPC_SOURCE_DIR "/datasets/problems/benchmark_double_integrator.yaml");
  return build_problem(c, v.params, N);
}

// Parameters of a plausible tick: the vehicle at some velocity, the reference moving
// along a straight line at another velocity, some offset, feedforward acceleration.
MpcParameters random_tick(const MpcProblem& p, std::mt19937& rng) {
  // |vx|, |vy| of the vehicle stay within reach of the 1.65 m/s bound (the hard-constrained
  // QP is infeasible beyond it: that case belongs to the soft fallback).
  std::uniform_real_distribution<double> vel(-3.0, 3.0), vxy(-1.7, 1.7), off(-1.5, 1.5),
      acc(-4.0, 4.0);
  MpcParameters th = MpcParameters::nominal(p);
  Vec3 v0(vxy(rng), vxy(rng), vel(rng)), vr(vel(rng), vel(rng), vel(rng));
  Vec3 p_off(off(rng), off(rng), off(rng)), a_ff(acc(rng), acc(rng), acc(rng));
  // Deviation coordinates about the current state x0 = [0, v0]: c = (A - I) x0.
  Vec x0 = Vec::Zero(6);
  x0.tail(3) = v0;
  th.c = (p.A - Mat::Identity(6, 6)) * x0;
  p.deviation_state_bounds(x0, th.gx);
  for (int k = 0; k < p.N; ++k) {
    const double t = (k + 1) * p.dt;
    th.r.segment(k * 6, 3) = p_off + vr * t;
    th.r.segment(k * 6 + 3, 3) = vr - v0;
    th.uref.segment(k * 3, 3) = a_ff;
  }
  return th;
}

std::vector<int> to_vector(IndexSpan s) {
  return std::vector<int>(s.begin(), s.end());
}

class AffineLaw : public ::testing::TestWithParam<int> {};

TEST_P(AffineLaw, PassesAtTheSolversActiveSetAndReproducesTheOptimum) {
  const MpcProblem p = outer_loop_problem(GetParam());
  const CondensedMpc mpc(p);
  const ParametricQp qp(mpc);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  ASSERT_TRUE(solver.setup(mpc.H(), mpc.Gamma()));
  LawWorkspace ws(qp);
  const KktTolerances tol;
  std::mt19937 rng(1000 + GetParam());
  Vec h(mpc.n()), gamma(mpc.m());
  int constrained = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const MpcParameters th = random_tick(p, rng);
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    ASSERT_EQ(solver.solve(h, gamma), QpStatus::kOptimal);
    const std::vector<int> a = to_vector(solver.active_set());
    constrained += a.empty() ? 0 : 1;

    CompactLaw law;
    ASSERT_TRUE(law.build(qp, a));
    qp.prepare(th, ws);
    const LawCheck ck = law.check(qp, tol, ws);
    EXPECT_TRUE(ck.applies) << "trial " << trial << " worst " << ck.worst;
    law.plan(qp, ws);
    EXPECT_LT((ws.U - solver.solution()).cwiseAbs().maxCoeff(), 1e-8) << "trial " << trial;
    // The multipliers are the solver's on the active rows.
    for (std::size_t i = 0; i < a.size(); ++i)
      EXPECT_NEAR(ws.lambda(static_cast<Index>(i)), solver.multipliers()(a[i]), 1e-7);

    EFormLaw elaw;
    ASSERT_TRUE(elaw.build(qp, a));
    EXPECT_TRUE(elaw.check(qp, tol, ws).applies);
    EXPECT_LT((ws.U - solver.solution()).cwiseAbs().maxCoeff(), 1e-8);
  }
  EXPECT_GT(constrained, 200) << "the sampled ticks should mostly hit constraints";
}

TEST_P(AffineLaw, WhereverTheCheckPassesTheCommandIsTheQpOptimum) {
  const MpcProblem p = outer_loop_problem(GetParam());
  const CondensedMpc mpc(p);
  const ParametricQp qp(mpc);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  ASSERT_TRUE(solver.setup(mpc.H(), mpc.Gamma()));
  LawWorkspace ws(qp);
  const KktTolerances tol;
  std::mt19937 rng(2000 + GetParam());
  Vec h(mpc.n()), gamma(mpc.m());

  // A library of laws from distinct optimal active sets.
  std::set<std::vector<int>> seen;
  std::vector<CompactLaw> library;
  std::vector<MpcParameters> witness;
  for (int i = 0; i < 300 && library.size() < 60; ++i) {
    const MpcParameters th = random_tick(p, rng);
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    ASSERT_EQ(solver.solve(h, gamma), QpStatus::kOptimal);
    const std::vector<int> a = to_vector(solver.active_set());
    if (!seen.insert(a).second) continue;
    library.emplace_back();
    ASSERT_TRUE(library.back().build(qp, a));
    witness.push_back(th);
  }
  ASSERT_GT(library.size(), 20u);

  // Queries near the witnesses, at several distances, so that checks pass inside
  // regions and on both sides of their boundaries.
  std::uniform_int_distribution<std::size_t> pick(0, witness.size() - 1);
  std::uniform_real_distribution<double> scale_pick(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  int passes = 0, queries_hit = 0;
  for (int trial = 0; trial < 500; ++trial) {
    MpcParameters th = witness[pick(rng)];
    const double sc = 0.3 * scale_pick(rng) * scale_pick(rng);
    for (Index i = 0; i < th.r.size(); ++i) th.r(i) += sc * noise(rng);
    for (Index i = 0; i < th.uref.size(); ++i) th.uref(i) += sc * noise(rng);
    for (Index i = 0; i < th.c.size(); ++i) th.c(i) += 0.02 * sc * noise(rng);
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    ASSERT_EQ(solver.solve(h, gamma), QpStatus::kOptimal);
    qp.prepare(th, ws);
    bool hit = false;
    for (const CompactLaw& law : library) {
      if (!law.check(qp, tol, ws).applies) continue;
      ++passes;
      hit = true;
      law.plan(qp, ws);
      EXPECT_LT((ws.U - solver.solution()).cwiseAbs().maxCoeff(), 1e-8) << "trial " << trial;
    }
    queries_hit += hit ? 1 : 0;
  }
  EXPECT_GT(passes, 250) << "the property must be exercised, not vacuous";
  RecordProperty("queries_hit", queries_hit);
}

TEST_P(AffineLaw, CompactAndEFormAgree) {
  const MpcProblem p = outer_loop_problem(GetParam());
  const CondensedMpc mpc(p);
  const ParametricQp qp(mpc);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  ASSERT_TRUE(solver.setup(mpc.H(), mpc.Gamma()));
  LawWorkspace ws(qp);
  // Accept everything, so both forms evaluate lambda and U in full for any theta.
  KktTolerances open;
  open.primal = open.dual = 1e300;
  std::mt19937 rng(3000 + GetParam());
  Vec h(mpc.n()), gamma(mpc.m()), lam_c(mpc.n()), U_c(mpc.n());
  for (int trial = 0; trial < 200; ++trial) {
    MpcParameters th = random_tick(p, rng);
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    ASSERT_EQ(solver.solve(h, gamma), QpStatus::kOptimal);
    const std::vector<int> a = to_vector(solver.active_set());
    CompactLaw law;
    EFormLaw elaw;
    ASSERT_TRUE(law.build(qp, a));
    ASSERT_TRUE(elaw.build(qp, a));
    // Evaluate both at a different parameter, where the set need not be optimal.
    th = random_tick(p, rng);
    std::uniform_real_distribution<double> tighten(0.5, 1.0);
    for (Index i = 0; i < th.gx.size(); ++i) th.gx(i) *= tighten(rng);
    qp.prepare(th, ws);
    law.check(qp, open, ws);
    law.plan(qp, ws);
    const Index na = static_cast<Index>(a.size());
    lam_c.head(na) = ws.lambda.head(na);
    U_c = ws.U;
    elaw.check(qp, open, ws);
    const double scale = 1.0 + U_c.cwiseAbs().maxCoeff();
    EXPECT_LT((ws.U - U_c).cwiseAbs().maxCoeff(), 1e-10 * scale) << "trial " << trial;
    if (na > 0) {
      const double lscale = 1.0 + lam_c.head(na).cwiseAbs().maxCoeff();
      EXPECT_LT((ws.lambda.head(na) - lam_c.head(na)).cwiseAbs().maxCoeff(), 1e-10 * lscale);
    }
    const IndexSpan as{a.data(), static_cast<int>(a.size())};
    uncached_check(qp, as, open, ws);
    EXPECT_LT((ws.U - U_c).cwiseAbs().maxCoeff(), 1e-10 * scale) << "uncached, trial " << trial;
    if (na > 0) {
      const double lscale = 1.0 + lam_c.head(na).cwiseAbs().maxCoeff();
      EXPECT_LT((ws.lambda.head(na) - lam_c.head(na)).cwiseAbs().maxCoeff(), 1e-10 * lscale);
    }
    Vec u0(p.nu);
    law.check(qp, open, ws);
    law.first_input(qp, ws, u0);
    EXPECT_LT((u0 - U_c.head(p.nu)).cwiseAbs().maxCoeff(), 1e-12 * scale);
  }
}

// On a region boundary a row is weakly active. Walking theta along a line until an active
// row's multiplier reaches zero, both the set with the row and the set without it must
// pass the check there and give the same plan (the QP solution is continuous); a little
// further only the smaller set passes.
TEST_P(AffineLaw, TiesAtRegionBoundariesAreAcceptedByBothNeighbours) {
  const MpcProblem p = outer_loop_problem(GetParam());
  const CondensedMpc mpc(p);
  const ParametricQp qp(mpc);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  ASSERT_TRUE(solver.setup(mpc.H(), mpc.Gamma()));
  LawWorkspace ws(qp);
  const KktTolerances tol;
  std::mt19937 rng(4000 + GetParam());
  std::normal_distribution<double> noise(0.0, 1.0);
  Vec h(mpc.n()), gamma(mpc.m());
  int boundaries = 0;
  for (int trial = 0; trial < 300 && boundaries < 40; ++trial) {
    const MpcParameters th0 = random_tick(p, rng);
    mpc.linear_term(th0, h);
    mpc.bounds(th0, gamma);
    ASSERT_EQ(solver.solve(h, gamma), QpStatus::kOptimal);
    const std::vector<int> a = to_vector(solver.active_set());
    if (a.empty()) continue;
    CompactLaw big;
    ASSERT_TRUE(big.build(qp, a));
    // Direction in the reference: lambda_a is affine in theta along it.
    MpcParameters dir = th0;
    for (Index i = 0; i < dir.r.size(); ++i) dir.r(i) = noise(rng);
    dir.c.setZero();
    dir.uref.setZero();
    auto at = [&](double t) {
      MpcParameters th = th0;
      th.r += t * dir.r;
      return th;
    };
    qp.prepare(th0, ws);
    big.check(qp, tol, ws);
    const Vec lam0 = ws.lambda.head(static_cast<Index>(a.size()));
    qp.prepare(at(1.0), ws);
    big.check(qp, KktTolerances{1e300, 1e300}, ws);
    const Vec slope = ws.lambda.head(static_cast<Index>(a.size())) - lam0;
    // The first multiplier to reach zero along +t.
    double t_star = 1e300;
    std::size_t leaving = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      const Index ii = static_cast<Index>(i);
      if (slope(ii) < -1e-9 && -lam0(ii) / slope(ii) < t_star) {
        t_star = -lam0(ii) / slope(ii);
        leaving = i;
      }
    }
    if (t_star > 1e299) continue;
    const MpcParameters th = at(t_star);
    // Nothing else may change before t_star for the boundary to be the one between these two
    // sets: both must be optimal there, which the solver confirms.
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    ASSERT_EQ(solver.solve(h, gamma), QpStatus::kOptimal);
    std::vector<int> small = a;
    small.erase(small.begin() + static_cast<std::ptrdiff_t>(leaving));
    CompactLaw small_law;
    ASSERT_TRUE(small_law.build(qp, small));
    qp.prepare(th, ws);
    const bool big_ok = big.check(qp, tol, ws).applies;
    if (!big_ok) continue;  // another row became violated first: not this boundary
    big.plan(qp, ws);
    const Vec U_big = ws.U;
    const LawCheck small_ck = small_law.check(qp, tol, ws);
    EXPECT_TRUE(small_ck.applies) << "trial " << trial << " worst " << small_ck.worst;
    small_law.plan(qp, ws);
    EXPECT_LT((ws.U - U_big).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_LT((ws.U - solver.solution()).cwiseAbs().maxCoeff(), 1e-8);
    // Past the boundary the multiplier of the leaving row is negative: the larger set fails.
    const double beyond = t_star + 1e-3 * std::max(1.0, t_star);
    qp.prepare(at(beyond), ws);
    EXPECT_FALSE(big.check(qp, tol, ws).applies);
    ++boundaries;
  }
  EXPECT_GE(boundaries, 20) << "the boundary property must be exercised";
}

// The lazy path of the runtime query (U_unc only, then slacks, bounds and primal rows on
// demand, mirror rows from their twin's product, chained rows from their predecessor's)
// against the eager one (every slack up front) and against a dense reference check.
// `polytopic` adds general state rows: rows with no structure, a row and its exact
// negation (a mirror pair the decomposition does not know about), and a row that is
// another plus a sparse term.
void expect_lazy_equals_eager(const MpcProblem& p, unsigned seed) {
  const CondensedMpc mpc(p);
  const ParametricQp qp(mpc);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  ASSERT_TRUE(solver.setup(mpc.H(), mpc.Gamma()));
  LawWorkspace eager(qp), lazy(qp);
  const KktTolerances tol;
  std::mt19937 rng(seed);
  Vec h(mpc.n()), gamma(mpc.m());
  const Index m = qp.m();

  // Mirror pairs are symmetric, exact negations of Gamma and Gtheta rows.
  int pairs = 0;
  for (int i = 0; i < qp.m(); ++i) {
    const int q = qp.mirror_row(i);
    if (q < 0) continue;
    EXPECT_EQ(qp.mirror_row(q), i);
    EXPECT_TRUE(qp.Gamma().row(q) == -qp.Gamma().row(i)) << "row " << i;
    EXPECT_TRUE(qp.Gtheta().row(q) == -qp.Gtheta().row(i)) << "row " << i;
    pairs += q > i ? 1 : 0;
  }
  ::testing::Test::RecordProperty("mirror_pairs", pairs);

  std::vector<CompactLaw> library;
  std::set<std::vector<int>> seen;
  int agree = 0, passes = 0, mirrored_checked = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const MpcParameters th = random_tick(p, rng);
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    if (solver.solve(h, gamma) != QpStatus::kOptimal) continue;
    const std::vector<int> a = to_vector(solver.active_set());
    if (seen.insert(a).second && library.size() < 80) {
      library.emplace_back();
      ASSERT_TRUE(library.back().build(qp, a));
    }
    qp.prepare(th, eager);
    qp.unconstrained_optimum(eager.theta, eager.g, lazy);
    ASSERT_TRUE(lazy.U_unc == eager.U_unc) << "U_unc bitwise, trial " << trial;
    for (int i = 0; i < qp.m(); ++i) {
      ASSERT_EQ(qp.bound(i, eager.theta, eager.g), eager.gamma(i)) << "row " << i;
      ASSERT_EQ(qp.slack(i, lazy), eager.s(i)) << "row " << i;
      // s_q = -s_p - gamma_p - gamma_q for a mirror pair (derived, not computed).
      const int q = qp.mirror_row(i);
      if (q < 0) continue;
      const double scale =
          1.0 + std::abs(eager.s(i)) + std::abs(eager.gamma(i)) + std::abs(eager.gamma(q));
      EXPECT_NEAR(eager.s(q), -eager.s(i) - eager.gamma(i) - eager.gamma(q), 1e-14 * scale);
      ++mirrored_checked;
    }
    for (const CompactLaw& law : library) {
      const IndexSpan rows{law.active().data(), static_cast<int>(law.active().size())};
      const LawCheck ce = compact_check(qp, rows, law.M(), tol, eager);
      const LawCheck cl = compact_check_lazy(qp, rows, law.M().data(), tol, lazy);
      ASSERT_EQ(ce.applies, cl.applies);
      ASSERT_EQ(ce.worst, cl.worst);
      const Index na = rows.size;
      ASSERT_TRUE(eager.lambda.head(na) == lazy.lambda.head(na));
      if (ce.applies) {
        ASSERT_TRUE(eager.U == lazy.U) << "plan bitwise";
      }
      // Dense reference: lambda = M s_a, U = U_unc - W_a lambda, v = Gamma U - gamma on
      // every inactive row, no early exit, no structure.
      Vec sa(na), lam(na);
      for (Index k = 0; k < na; ++k) sa(k) = eager.s(rows[static_cast<int>(k)]);
      lam = law.M() * sa;
      Vec U = eager.U_unc;
      for (Index k = 0; k < na; ++k) U -= lam(k) * qp.W().col(rows[static_cast<int>(k)]);
      const Vec v = qp.Gamma() * U - eager.gamma;
      double dual = lam.size() ? (-lam).maxCoeff() : -1e300, primal = -1e300;
      std::vector<char> act(static_cast<std::size_t>(m), 0);
      for (int r : rows) act[static_cast<std::size_t>(r)] = 1;
      for (Index i = 0; i < m; ++i)
        if (!act[static_cast<std::size_t>(i)]) primal = std::max(primal, v(i));
      const bool ref = dual <= tol.dual && primal <= tol.primal;
      // Away from ties (a margin well above rounding) the verdicts must agree.
      if (std::abs(dual - tol.dual) > 1e-10 && std::abs(primal - tol.primal) > 1e-10) {
        EXPECT_EQ(ce.applies, ref) << "trial " << trial << " dual " << dual << " primal " << primal;
        ++agree;
      }
      if (ce.applies) {
        ++passes;
        EXPECT_LT((eager.U - U).cwiseAbs().maxCoeff(), 1e-12);
        EXPECT_LT((eager.U - solver.solution()).cwiseAbs().maxCoeff(), 1e-8);
      }
    }
  }
  EXPECT_GT(agree, 1000);
  EXPECT_GT(passes, 50) << "passing checks must be exercised";
  ::testing::Test::RecordProperty("mirrored_checked", mirrored_checked);
}

TEST_P(AffineLaw, LazySlacksAndChecksEqualTheEagerOnes) {
  const MpcProblem p = outer_loop_problem(GetParam());
  {
    // Every box row of the benchmark problem (input box, |vx|, |vy|) has its mirror.
    const ParametricQp qp{CondensedMpc(p)};
    for (int i = 0; i < qp.m(); ++i) EXPECT_GE(qp.mirror_row(i), 0) << "row " << i;
  }
  expect_lazy_equals_eager(p, 3000 + static_cast<unsigned>(GetParam()));
}

TEST_P(AffineLaw, LazyPathOnGeneralPolytopicRows) {
  MpcProblem p = outer_loop_problem(GetParam());
  std::mt19937 rng(77 + GetParam());
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 1; k <= p.N; k += 3) {
    Vec a(6);
    for (Index i = 0; i < 6; ++i) a(i) = u(rng);
    a.head(3) *= 0.1;             // mostly on velocities: reachable, sometimes binding
    p.add_state_row(k, a, 1.5);   // no structure
    p.add_state_row(k, -a, 1.5);  // its exact negation: a mirror pair of general rows
    Vec b = Vec::Zero(6);
    b(3) = 0.7;
    b(5) = -0.4;
    p.add_state_row(k, b, 1.4);  // sparse, shares columns with the box rows
  }
  const ParametricQp qp{CondensedMpc(p)};
  int unpaired = 0;
  for (int i = 0; i < qp.m(); ++i) unpaired += qp.mirror_row(i) < 0 ? 1 : 0;
  EXPECT_GT(unpaired, 0) << "the sparse rows have no mirror";
  expect_lazy_equals_eager(p, 4000 + static_cast<unsigned>(GetParam()));
}

INSTANTIATE_TEST_SUITE_P(Horizon, AffineLaw, ::testing::Values(10, 20));

// A problem without constraints: the blocks have no rows, the unconstrained law is the whole
// answer and equals -H^-1 h of the condensed problem (a direct Cholesky solve).
TEST(AffineLawBuild, BlocksWithoutRowsGiveTheUnconstrainedOptimum) {
  const MpcProblem full = outer_loop_problem(10);
  MpcProblem p = MpcProblem::create(full.A, full.B, full.N, full.dt);
  p.Q = full.Q;
  p.R = full.R;
  ASSERT_EQ(p.validate(), "");
  const CondensedMpc mpc(p);
  ASSERT_EQ(mpc.m(), 0);
  const ParametricQp qp(mpc);
  EXPECT_EQ(qp.m(), 0);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd;
  MpcParameters th = MpcParameters::nominal(p);
  for (Index i = 0; i < th.r.size(); ++i) th.r(i) = nd(rng);
  for (Index i = 0; i < th.c.size(); ++i) th.c(i) = 0.1 * nd(rng);
  for (Index i = 0; i < th.uref.size(); ++i) th.uref(i) = nd(rng);
  Vec h(mpc.n());
  mpc.linear_term(th, h);
  const Vec expect = -mpc.H().llt().solve(h);
  LawWorkspace ws(qp);
  qp.prepare(th, ws);
  EXPECT_LT((ws.U_unc - expect).cwiseAbs().maxCoeff(), 1e-10 * (1 + expect.cwiseAbs().maxCoeff()));
  CompactLaw law;
  EXPECT_TRUE(law.build(qp, {}));
}

TEST(AffineLawBuild, RejectsDependentOrMalformedSets) {
  const MpcProblem p = outer_loop_problem(10);
  const CondensedMpc mpc(p);
  const ParametricQp qp(mpc);
  const auto& rows = mpc.rows();
  // Upper and lower bound of the same input: rows e_i and -e_i are linearly dependent.
  int up = -1, lo = -1;
  for (int i = 0; i < static_cast<int>(rows.size()); ++i) {
    if (rows[i].side != ConstraintSide::kInput || rows[i].step != 0 || rows[i].box_index != 0)
      continue;
    (rows[i].box_sign > 0 ? up : lo) = i;
  }
  ASSERT_GE(up, 0);
  ASSERT_GE(lo, 0);
  CompactLaw law;
  EFormLaw elaw;
  std::vector<int> dep{std::min(up, lo), std::max(up, lo)};
  EXPECT_FALSE(law.build(qp, dep));
  EXPECT_FALSE(elaw.build(qp, dep));
  EXPECT_FALSE(law.build(qp, {5, 5}));    // repeated
  EXPECT_FALSE(law.build(qp, {-1}));      // out of range
  EXPECT_FALSE(law.build(qp, {qp.m()}));  // out of range
  EXPECT_TRUE(law.build(qp, {}));         // the unconstrained law
}

TEST(AffineLawBuild, ChecksAndCommandsDoNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const MpcProblem p = outer_loop_problem(10);
  const CondensedMpc mpc(p);
  const ParametricQp qp(mpc);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  ASSERT_TRUE(solver.setup(mpc.H(), mpc.Gamma()));
  std::mt19937 rng(5);
  std::vector<MpcParameters> ticks;
  std::vector<CompactLaw> laws;
  std::vector<EFormLaw> elaws;
  Vec h(mpc.n()), gamma(mpc.m());
  for (int i = 0; i < 50; ++i) {
    ticks.push_back(random_tick(p, rng));
    mpc.linear_term(ticks.back(), h);
    mpc.bounds(ticks.back(), gamma);
    ASSERT_EQ(solver.solve(h, gamma), QpStatus::kOptimal);
    laws.emplace_back();
    elaws.emplace_back();
    ASSERT_TRUE(laws.back().build(qp, to_vector(solver.active_set())));
    ASSERT_TRUE(elaws.back().build(qp, to_vector(solver.active_set())));
  }
  LawWorkspace ws(qp);
  Vec u0(p.nu);
  const KktTolerances tol;
  int applied = 0;
  test::AllocationCounter counter;
  for (const MpcParameters& th : ticks) {
    qp.prepare(th, ws);
    qp.unconstrained_optimum(ws.theta, ws.g, ws);  // the lazy path: bitwise the same state
    for (std::size_t j = 0; j < laws.size(); ++j) {
      if (laws[j].check(qp, tol, ws).applies) {
        laws[j].first_input(qp, ws, u0);
        laws[j].plan(qp, ws);
        ++applied;
      }
      compact_check_lazy(
          qp, IndexSpan{laws[j].active().data(), static_cast<int>(laws[j].active().size())},
          laws[j].M().data(), tol, ws);
      elaws[j].check(qp, tol, ws);
      const auto& a = laws[j].active();
      uncached_check(qp, IndexSpan{a.data(), static_cast<int>(a.size())}, tol, ws);
    }
  }
  EXPECT_EQ(counter.stop(), 0u);
  EXPECT_GE(applied, 50);
}

// The stacked layout of parametric_qp.hpp, theta = [r; c; uref] and g = [gx; gu], written out by
// hand for a small layout: stack() puts each member there and unstack() takes it back.
TEST(ParameterLayout, UnstackIsTheInverseOfStack) {
  const ParameterLayout l{2, 1, 3, 4, 2};  // nx, nu, N, mx, mu
  MpcParameters p;
  p.r = Vec::LinSpaced(6, 1.0, 6.0);
  p.c = Vec::LinSpaced(2, 10.0, 11.0);
  p.uref = Vec::LinSpaced(3, 20.0, 22.0);
  p.gx = Vec::LinSpaced(4, 30.0, 33.0);
  p.gu = Vec::LinSpaced(2, 40.0, 41.0);
  Vec theta(l.theta_size()), g(l.bound_size());
  l.stack(p, theta, g);
  Vec expected_theta(11), expected_g(6);
  expected_theta << 1, 2, 3, 4, 5, 6, 10, 11, 20, 21, 22;
  expected_g << 30, 31, 32, 33, 40, 41;
  EXPECT_EQ(theta, expected_theta);
  EXPECT_EQ(g, expected_g);
  MpcParameters q;
  l.unstack(expected_theta, expected_g, q);
  EXPECT_EQ(q.r, p.r);
  EXPECT_EQ(q.c, p.c);
  EXPECT_EQ(q.uref, p.uref);
  EXPECT_EQ(q.gx, p.gx);
  EXPECT_EQ(q.gu, p.gu);
}

}  // namespace
}  // namespace epc
