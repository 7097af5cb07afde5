// The bounded tick (docs/runtime.md, "The budget" and "A miss"): the Markov-derived candidate
// budget against a brute-force replay of the query order, checks that never exceed it, hits that
// are byte-identical to the unbounded query's, misses answered with the exact MPC optimum (an
// independent cold solve of the whole undecomposed QP), the soft fallback where the exact QP is
// infeasible (an independent soft solve), the budget after a reset, and no allocation on any
// of these paths.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <memory>
#include <random>

#include "epc/compiler/closed_loop.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"
#include "epc/qp/dual_active_set.hpp"
#include "epc/qp/soft_qp.hpp"
#include "support/alloc_counter.hpp"
#include "support/flights.hpp"

namespace epc {
namespace {

using compiler::BackAndForthLine;
using compiler::CircleTrajectory;
using compiler::ClosedLoopResult;
using test::base_data;
using test::fly;
using test::start;

void observe(DatabaseBuilder& b, const ClosedLoopResult& run) {
  b.break_chain();
  for (std::size_t k = 0; k < run.parameters.size(); ++k) {
    const auto& a = run.active_sets[k];
    b.observe(run.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
}

struct Fixture {
  std::unique_ptr<Database> db;
  ClosedLoopResult held_out;  // exact-MPC flights the training did not cover everywhere
};

// Trained on a slow circle and a line along x; held out: a fast circle of another radius
// (velocity bounds on both axes, transitions the training never saw) and a line along y.
const Fixture& fixture() {
  static Fixture f = [] {
    Fixture out;
    DatabaseBuilder b(base_data());
    const MpcProblem p = b.finish().problem;
    observe(b, fly(p, CircleTrajectory(2.0, 1.5, 1.0, 20.0), start(2, 0, 1), 1200));
    observe(
        b, fly(p, BackAndForthLine(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.5, 20.0), start(0, 0, 1), 1200));
    DatabaseOptions opt;
    opt.eform_cache = true;
    std::string err;
    out.db = Database::create(b.finish(), &err, opt);
    EXPECT_TRUE(out.db) << err;
    ClosedLoopResult a =
        fly(p, CircleTrajectory(2.5, 3.2, 1.5, 20.0, 0.4, -0.2), start(2.5, -0.2, 1.5), 900);
    const ClosedLoopResult c =
        fly(p, BackAndForthLine(Vec3(0, 1, 1), Vec3(1, -3.5, 0.5), 1.2, 20.0), start(0, 1, 1), 900);
    a.parameters.insert(a.parameters.end(), c.parameters.begin(), c.parameters.end());
    a.commands.insert(a.commands.end(), c.commands.begin(), c.commands.end());
    a.active_sets.insert(a.active_sets.end(), c.active_sets.begin(), c.active_sets.end());
    out.held_out = std::move(a);
    return out;
  }();
  return f;
}

// The naive reference of derive_candidate_budgets: every recorded transition j -> i replayed
// through the query's own candidate sequence (Omega(j), then the cold order without repeats),
// the count-weighted share found within K checks.
int brute_force_budget(const ControllerTableData& tb, double coverage) {
  const int O = static_cast<int>(tb.oriented());
  std::map<int, double> at;  // checks needed -> weight
  double total = 0;
  for (std::size_t p = 0; p < tb.phi_from.size(); ++p) {
    const int j = tb.phi_from[p], i = tb.phi_to[p];
    std::vector<int> seq;
    std::vector<char> seen(static_cast<std::size_t>(O), 0);
    for (int64_t k = tb.omega_offsets[static_cast<std::size_t>(j)];
         k < tb.omega_offsets[static_cast<std::size_t>(j) + 1]; ++k) {
      const int o = tb.omega[static_cast<std::size_t>(k)];
      if (!seen[static_cast<std::size_t>(o)]) seq.push_back(o);
      seen[static_cast<std::size_t>(o)] = 1;
    }
    for (int o : tb.cold_order)
      if (!seen[static_cast<std::size_t>(o)]) seq.push_back(o);
    const int checks = static_cast<int>(std::find(seq.begin(), seq.end(), i) - seq.begin()) + 1;
    at[checks] += static_cast<double>(tb.phi_count[p]);
    total += static_cast<double>(tb.phi_count[p]);
  }
  double acc = 0;
  for (const auto& [checks, w] : at) {
    acc += w;
    if (acc >= coverage * total * (1 - 1e-12)) return checks;
  }
  return O;
}

TEST(CandidateBudget, EqualsABruteForceReplayOfTheQueryOrder) {
  const Fixture& f = fixture();
  const DatabaseData& d = f.db->data();
  for (std::size_t t = 0; t < d.tables.size(); ++t) {
    const ControllerTableData& tb = d.tables[t];
    ASSERT_FALSE(tb.phi_from.empty());
    for (double q : {0.5, 0.9, 0.99, 0.999, 1.0}) {
      const CandidateBudget b = derive_candidate_budgets(tb, q);
      EXPECT_EQ(b.markov, brute_force_budget(tb, q)) << "table " << t << " coverage " << q;
      EXPECT_GE(b.markov_share, q * (1 - 1e-12));
      EXPECT_EQ(b.cold, b.markov);
    }
    // The database uses the derived budgets where the data records none.
    EXPECT_EQ(f.db->candidate_budget(static_cast<int>(t)), derive_candidate_budgets(tb).markov);
  }
  // An Omega that omits a recorded successor: it is reached in the cold order.
  ControllerTableData tb = d.tables[0];
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    ControllerTableData t2 = tb;
    t2.omega.clear();
    t2.omega_offsets.assign(1, 0);
    for (int o = 0; o < static_cast<int>(tb.oriented()); ++o) {
      for (int64_t k = tb.omega_offsets[static_cast<std::size_t>(o)];
           k < tb.omega_offsets[static_cast<std::size_t>(o) + 1]; ++k)
        if (rng() % 3 != 0) t2.omega.push_back(tb.omega[static_cast<std::size_t>(k)]);
      t2.omega_offsets.push_back(static_cast<int64_t>(t2.omega.size()));
    }
    for (double q : {0.9, 0.999})
      EXPECT_EQ(derive_candidate_budgets(t2, q).markov, brute_force_budget(t2, q)) << trial;
  }
}

TEST(CandidateBudget, RecordedBudgetsAreUsedAndOverridable) {
  const Fixture& f = fixture();
  DatabaseData d = f.db->data();
  record_candidate_budgets(d);
  for (const ControllerTableData& tb : d.tables) {
    EXPECT_EQ(tb.candidate_budget, derive_candidate_budgets(tb).markov);
    EXPECT_EQ(tb.cold_budget, derive_candidate_budgets(tb).cold);
  }
  d.tables[0].candidate_budget = 3;
  d.tables[0].cold_budget = 2;
  std::string err;
  auto db = Database::create(d, &err);
  ASSERT_TRUE(db) << err;
  EXPECT_EQ(db->candidate_budget(0), 3);
  EXPECT_EQ(db->cold_budget(0), 2);
  d.tables[0].candidate_budget = -1;
  EXPECT_FALSE(Database::create(d, &err));
  EXPECT_NE(err.find("candidate_budget"), std::string::npos) << err;
}

// Candidates the budgets allow on one tick: per block its table's budget (after a reset, or
// while a block has not been answered since, its cold budget), or the explicit one.
int allowed(const Database& db, const QueryOptions& q) {
  int n = 0;
  for (const auto& b : db.blocks().blocks) {
    const int markov = q.candidate_budget > 0 ? q.candidate_budget : db.candidate_budget(b.table);
    const int cold = q.cold_budget > 0 ? q.cold_budget : db.cold_budget(b.table);
    n += std::max(markov, cold);
  }
  return n;
}

TEST(BoundedTick, ChecksNeverExceedTheBudget) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  for (int budget : {-1, 1, 3}) {
    QueryWorkspace ws(db);
    QueryOptions q;
    q.candidate_budget = budget;
    q.cold_budget = budget;
    Vec u0(3);
    long solves = 0;
    for (std::size_t k = 0; k < f.held_out.parameters.size(); ++k) {
      if (k % 97 == 0) ws.reset();
      const QueryResult r = ws.query(f.held_out.parameters[k], q, u0);
      EXPECT_LE(r.candidates_checked, allowed(db, q)) << "budget " << budget << " tick " << k;
      solves += r.solves;
    }
    EXPECT_GT(solves, 0) << "budget " << budget << ": the held-out flights miss";
  }
}

// Every database answer of the bounded query is the unbounded query's to the bit, for each law
// form, and a bounded miss that the unbounded query answers from the database is found by the
// solve (the same stored law) wherever its law's check passes.
TEST(BoundedTick, HitsAreByteIdenticalToTheUnboundedQuery) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  for (LawForm form : {LawForm::kCompact, LawForm::kEForm, LawForm::kUncached}) {
    QueryOptions bounded;
    bounded.form = form;
    bounded.candidate_budget = 2;  // small: many ticks go past it
    QueryOptions unbounded = bounded;
    unbounded.candidate_budget = 0;
    unbounded.miss = MissPolicy::kSoftFallback;
    QueryWorkspace wb(db), wu(db);
    Vec ub(3), uu(3);
    long both = 0, found = 0, same_controllers = 0;
    for (std::size_t k = 0; k < f.held_out.parameters.size(); ++k) {
      const QueryResult rb = wb.query(f.held_out.parameters[k], bounded, ub);
      const QueryResult ru = wu.query(f.held_out.parameters[k], unbounded, uu);
      found += rb.blocks_found_by_solve;
      if (rb.status != QueryStatus::kDatabase || ru.status != QueryStatus::kDatabase) continue;
      ++both;
      if (wb.controllers() != wu.controllers()) continue;  // a tie on a region boundary
      ++same_controllers;
      EXPECT_EQ(std::memcmp(ub.data(), uu.data(), 3 * sizeof(double)), 0)
          << "form " << static_cast<int>(form) << " tick " << k;
    }
    EXPECT_GT(found, 0) << "the budget of 2 must send some hits to the solve";
    EXPECT_GT(both, 300);
    EXPECT_GE(same_controllers, both - both / 100) << "ties are rare";
  }
}

// A tick the database does not hold is answered with the exact MPC optimum: an independent cold
// solve of the whole condensed QP (no decomposition, no warm start, no lookup).
TEST(BoundedTick, AMissGivesTheExactOptimum) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  const CondensedMpc& mpc = db.mpc();
  DualActiveSetQp full(mpc.n(), mpc.m());
  ASSERT_TRUE(full.setup(mpc.H(), mpc.Gamma()));
  Vec h(mpc.n()), gamma(mpc.m()), u0(3);
  for (WarmStart w : {WarmStart::kNearest, WarmStart::kMostProbable, WarmStart::kCold}) {
    QueryWorkspace ws(db);
    QueryOptions q;
    q.warm_start = w;
    long solved = 0;
    for (std::size_t k = 0; k < f.held_out.parameters.size(); ++k) {
      const MpcParameters& p = f.held_out.parameters[k];
      const QueryResult r = ws.query(p, q, u0);
      ASSERT_NE(r.status, QueryStatus::kLastResort) << "tick " << k;
      if (r.blocks_solved == 0 && r.blocks_found_by_solve == 0) continue;
      ASSERT_EQ(r.blocks_soft, 0) << "the exact QP is feasible on these flights";
      solved += r.blocks_solved;
      mpc.linear_term(p, h);
      mpc.bounds(p, gamma);
      ASSERT_EQ(full.solve(h, gamma), QpStatus::kOptimal);
      EXPECT_LT((u0 - full.solution().head(3)).cwiseAbs().maxCoeff(), 1e-7)
          << "warm " << static_cast<int>(w) << " tick " << k;
      EXPECT_LT((u0 - f.held_out.commands[k]).cwiseAbs().maxCoeff(), 1e-7) << "tick " << k;
    }
    EXPECT_GT(solved, 20) << "warm " << static_cast<int>(w);
  }
}

// Where the exact QP is infeasible (the state far beyond the velocity bound) the block takes the
// soft-constrained fallback of eq. 2.36-2.37: the command equals an independent soft solve of the
// whole fallback problem, and the input box holds.
TEST(BoundedTick, AnInfeasibleExactQpTakesTheSoftFallback) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  const FallbackProblem& fb = db.fallback();
  const CondensedMpc& fm = *fb.mpc;
  std::vector<int> soft(static_cast<std::size_t>(fm.mx()));
  for (int i = 0; i < fm.mx(); ++i) soft[static_cast<std::size_t>(i)] = i;
  SoftConstrainedQp full(fm.n(), fm.m(), fm.mx());
  ASSERT_TRUE(full.setup(fm.H(), fm.Gamma(), IndexSpan{soft.data(), fm.mx()},
                         Vec::Constant(fm.mx(), db.data().fallback.slack_weight)));
  const int Nf = db.data().fallback.horizon;
  QueryWorkspace ws(db);
  Vec u0(3), h(fm.n()), gamma(fm.m());
  long soft_blocks = 0;
  for (std::size_t k = 0; k < 400; ++k) {
    MpcParameters p = f.held_out.parameters[k];
    // 3 m/s beyond the x velocity bound: no input in the box brings v_x(1) inside it.
    Vec x = Vec::Zero(6);
    x(3) = 1.65 + 3.0;
    db.data().problem.deviation_state_bounds(x, p.gx);
    const QueryResult r = ws.query(p, QueryOptions{}, u0);
    ASSERT_EQ(r.status, QueryStatus::kFallback) << "tick " << k;
    ASSERT_GE(r.blocks_soft, 1) << "tick " << k;
    soft_blocks += r.blocks_soft;
    MpcParameters pf = MpcParameters::nominal(fb.problem);
    pf.r = p.r.head(Nf * 6);
    pf.c = p.c;
    pf.uref = p.uref.head(Nf * 3);
    pf.gx = p.gx.head(fm.mx());
    pf.gu = p.gu.head(fm.mu());
    fm.linear_term(pf, h);
    fm.bounds(pf, gamma);
    ASSERT_EQ(full.solve(h, gamma), QpStatus::kOptimal);
    // The x axis is the soft one; the others are whatever their blocks answered.
    EXPECT_LT(std::abs(u0(0) - full.solution()(0)), 1e-8) << "tick " << k;
    EXPECT_LE(u0.cwiseAbs().maxCoeff(), 14.6 + 1e-9);
  }
  EXPECT_GE(soft_blocks, 400);
}

// The query's layout holds every oriented controller once, with the rows, successors and M_a of
// the table's own arrays (bitwise), in chains along Omega.
TEST(BoundedTick, PackedLayoutHoldsTheTableInMarkovChains) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  for (int t = 0; t < static_cast<int>(db.data().tables.size()); ++t) {
    const ControllerTableData& tb = db.table(t);
    const PackedTable& pt = db.packed(t);
    const int O = static_cast<int>(tb.oriented());
    ASSERT_EQ(static_cast<int>(pt.order.size()), O);
    std::vector<int> sorted(pt.order.begin(), pt.order.end());
    std::sort(sorted.begin(), sorted.end());
    for (int o = 0; o < O; ++o) ASSERT_EQ(sorted[static_cast<std::size_t>(o)], o);
    std::vector<char> placed(static_cast<std::size_t>(O), 0);
    for (std::size_t k = 0; k < pt.order.size(); ++k) {
      const int o = pt.order[k];
      const ControllerView v = db.controller(t, o);
      const int32_t* rec = pt.ints.data() + pt.head[static_cast<std::size_t>(o)];
      ASSERT_EQ(rec[0], v.rows.size);
      for (int i = 0; i < v.rows.size; ++i)
        EXPECT_EQ(rec[3 + i],
                  v.mirrored ? tb.mirror[static_cast<std::size_t>(v.rows[i])] : v.rows[i]);
      const int64_t s0 = tb.omega_offsets[static_cast<std::size_t>(o)];
      ASSERT_EQ(rec[1], tb.omega_offsets[static_cast<std::size_t>(o) + 1] - s0);
      for (int i = 0; i < rec[1]; ++i)
        EXPECT_EQ(rec[3 + rec[0] + i], tb.omega[static_cast<std::size_t>(s0 + i)]);
      // An empty active set has no M_a (its pointer may be null, which memcmp must not see).
      if (v.rows.size > 0)
        EXPECT_EQ(std::memcmp(pt.mats.data() + rec[2], v.M,
                              sizeof(double) * v.rows.size * v.rows.size),
                  0);
      // The next record continues the chain: o's most frequent successor not yet placed, or,
      // when o has none, a new chain.
      placed[static_cast<std::size_t>(o)] = 1;
      int next = -1;
      for (int i = 0; i < rec[1] && next < 0; ++i)
        if (!placed[static_cast<std::size_t>(rec[3 + rec[0] + i])]) next = rec[3 + rec[0] + i];
      if (next >= 0 && k + 1 < pt.order.size()) {
        EXPECT_EQ(pt.order[k + 1], next) << k;
      }
    }
  }
}

TEST(BoundedTick, NoPathAllocates) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const Fixture& f = fixture();
  const Database& db = *f.db;
  std::vector<QueryOptions> cases;
  for (WarmStart w : {WarmStart::kNearest, WarmStart::kMostProbable, WarmStart::kCold})
    for (int budget : {-1, 1, 0})
      for (MissPolicy m : {MissPolicy::kSolve, MissPolicy::kSoftFallback}) {
        QueryOptions q;
        q.warm_start = w;
        q.candidate_budget = budget;
        q.cold_budget = budget;
        q.miss = m;
        q.want_plan = true;
        cases.push_back(q);
      }
  for (const QueryOptions& q : cases) {
    QueryWorkspace ws(db);
    Vec u0(3);
    MpcParameters p = f.held_out.parameters[0];
    long solved = 0, found = 0, soft = 0;
    test::AllocationCounter count;
    for (std::size_t k = 0; k < f.held_out.parameters.size(); k += 3) {
      p.r = f.held_out.parameters[k].r;  // same sizes: no allocation
      p.c = f.held_out.parameters[k].c;
      p.gx = f.held_out.parameters[k].gx;
      if (k % 50 == 0) ws.reset();
      if (k % 40 == 0) p.gx.array() -= 3.0;  // an infeasible exact QP now and then
      const QueryResult r = ws.query(p, q, u0);
      solved += r.blocks_solved;
      found += r.blocks_found_by_solve;
      soft += r.blocks_soft;
    }
    EXPECT_EQ(count.stop(), 0u);
    EXPECT_GT(soft, 0);
    if (q.miss == MissPolicy::kSolve) {
      EXPECT_GT(solved, 0);
      if (q.candidate_budget == 1) {
        EXPECT_GT(found, 0);
      }
    }
  }
}

}  // namespace
}  // namespace epc
