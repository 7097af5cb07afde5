// The controller database and its query (Alg. 1, 3, 4): block decomposition, answers
// equal to the exact QP wherever the database answers, identical answers across
// strategies, fallback, bad input, and no allocation on the query path.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <functional>
#include <memory>
#include <random>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/db/query.hpp"
#include "epc/qp/dual_active_set.hpp"
#include "support/alloc_counter.hpp"
#include "support/flights.hpp"

namespace epc {
namespace {

using compiler::BackAndForthLine;
using compiler::CircleTrajectory;
using compiler::ClosedLoopOptions;
using compiler::ClosedLoopResult;
using test::base_data;
using test::fly;
using test::start;

// Training flights: a circle and a back-and-forth line along +x.
DatabaseData trained(int N = 10) {
  test::CircleAndLine f;
  f.N = N;
  return test::circle_and_line_database(f);
}

struct Fixture {
  std::unique_ptr<Database> db;
  ClosedLoopResult held_out;  // parameters and exact commands of unseen flights
};

const Fixture& fixture() {
  static Fixture f = [] {
    Fixture out;
    std::string err;
    DatabaseOptions opt;
    opt.eform_cache = true;
    out.db = Database::create(trained(), &err, opt);
    EXPECT_TRUE(out.db) << err;
    // Held out: a slower circle of another radius and a line along y (mirror of the training
    // line's axis, and the y block shares the x block's table).
    const MpcProblem& p = out.db->data().problem;
    const CircleTrajectory circle(1.5, 1.2, 1.5, 20.0, 0.5, -0.3);
    const BackAndForthLine line(Vec3(0, 1, 1), Vec3(0, -3, 0.5), 1.4, 20.0);
    ClosedLoopResult a = fly(p, circle, start(2.0, -0.3, 1.5), 800);
    ClosedLoopResult b = fly(p, line, start(0, 1, 1), 800);
    for (ClosedLoopResult* r : {&b}) {
      a.parameters.insert(a.parameters.end(), r->parameters.begin(), r->parameters.end());
      a.commands.insert(a.commands.end(), r->commands.begin(), r->commands.end());
      a.active_sets.insert(a.active_sets.end(), r->active_sets.begin(), r->active_sets.end());
    }
    out.held_out = std::move(a);
    return out;
  }();
  return f;
}

TEST(Blocks, OuterLoopSplitsIntoThreeAxesWithTwoSymmetricTables) {
  const DatabaseData d = base_data();
  const CondensedMpc mpc(d.problem);
  const BlockStructure bs = decompose(mpc);
  ASSERT_EQ(bs.blocks.size(), 3u);
  ASSERT_EQ(bs.tables.size(), 2u);
  EXPECT_EQ(bs.blocks[0].table, bs.blocks[1].table) << "x and y are the same problem";
  EXPECT_NE(bs.blocks[0].table, bs.blocks[2].table) << "z has no velocity bound";
  for (const auto& t : bs.tables) EXPECT_FALSE(t.mirror.empty()) << "box rows are +/- pairs";
  for (const auto& b : bs.blocks) {
    EXPECT_EQ(b.vars.size(), 10u);
    for (int v : b.vars) EXPECT_EQ(v % 3, b.vars[0] % 3) << "one axis per block";
  }
  EXPECT_EQ(bs.blocks[0].rows.size(), 40u);  // 20 input rows + 20 velocity rows
  EXPECT_EQ(bs.blocks[2].rows.size(), 20u);
  EXPECT_TRUE(bs.constant_rows.empty());
}

TEST(Blocks, ACouplingRowMergesBlocks) {
  DatabaseData d = base_data();
  Vec a = Vec::Zero(6);
  a(3) = 1.0;
  a(4) = 1.0;  // vx + vy <= 2 on every step couples the x and y axes
  for (int k = 1; k <= d.problem.N; ++k) d.problem.add_state_row(k, a, 2.0);
  const BlockStructure bs = decompose(CondensedMpc(d.problem));
  ASSERT_EQ(bs.blocks.size(), 2u);
  EXPECT_EQ(bs.blocks[0].vars.size(), 20u);
  EXPECT_TRUE(bs.tables[0].mirror.empty()) << "vx + vy <= 2 has no mirror row";
}

TEST(Database, AnswersEqualTheExactQpWhereverItAnswers) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  EXPECT_GT(db.controllers(), 10);
  QueryWorkspace ws(db);
  Vec u0(3);
  int hits = 0;
  for (std::size_t k = 0; k < f.held_out.parameters.size(); ++k) {
    const QueryResult r = ws.query(f.held_out.parameters[k], QueryOptions{}, u0);
    ASSERT_NE(r.status, QueryStatus::kRejectedInput);
    ASSERT_TRUE(u0.allFinite());
    if (r.status != QueryStatus::kDatabase) continue;
    ++hits;
    EXPECT_LT((u0 - f.held_out.commands[k]).cwiseAbs().maxCoeff(), 1e-8) << "tick " << k;
  }
  const double coverage =
      static_cast<double>(hits) / static_cast<double>(f.held_out.parameters.size());
  RecordProperty("coverage", std::to_string(coverage));
  EXPECT_GT(coverage, 0.9) << "held-out coverage of two training flights";
}

TEST(Database, EveryStrategyGivesTheSameAnswer) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  const QueryOrder orders[] = {QueryOrder::kMarkov, QueryOrder::kImportanceScan};
  const LawForm forms[] = {LawForm::kCompact, LawForm::kEForm, LawForm::kUncached};
  std::vector<QueryWorkspace> ws;
  std::vector<QueryOptions> opts;
  for (QueryOrder o : orders)
    for (LawForm fm : forms) {
      ws.emplace_back(db);
      QueryOptions q;
      q.order = o;
      q.form = fm;
      opts.push_back(q);
    }
  Vec ref(3), u0(3);
  long markov_checks = 0, scan_checks = 0, hits = 0;
  for (std::size_t k = 0; k < f.held_out.parameters.size(); ++k) {
    const QueryResult r0 = ws[0].query(f.held_out.parameters[k], opts[0], ref);
    markov_checks += r0.candidates_checked;
    hits += r0.status == QueryStatus::kDatabase;
    for (std::size_t s = 1; s < ws.size(); ++s) {
      const QueryResult r = ws[s].query(f.held_out.parameters[k], opts[s], u0);
      EXPECT_EQ(r.status, r0.status) << "strategy " << s << " tick " << k;
      EXPECT_LT((u0 - ref).cwiseAbs().maxCoeff(), 1e-8) << "strategy " << s << " tick " << k;
      if (opts[s].order == QueryOrder::kImportanceScan && opts[s].form == LawForm::kCompact)
        scan_checks += r.candidates_checked;
    }
  }
  EXPECT_GT(hits, 0);
  EXPECT_LT(markov_checks, scan_checks) << "the Markov order must check fewer candidates";
}

TEST(Database, MirroredControllersAnswerTheOppositeDirection) {
  // Train on a line along +x only; query the same flight along -x. Every stored set is
  // folded onto a canonical orientation, so the mirror images must answer exactly.
  DatabaseBuilder builder(base_data());
  const MpcProblem p = builder.finish().problem;
  const BackAndForthLine fwd(Vec3(0, 0, 1), Vec3(3, 0, 0), 1.5, 10.0);
  const BackAndForthLine back(Vec3(0, 0, 1), Vec3(-3, 0, 0), 1.5, 10.0);
  const ClosedLoopResult train = fly(p, fwd, start(0, 0, 1), 600);
  for (std::size_t k = 0; k < train.parameters.size(); ++k) {
    const auto& a = train.active_sets[k];
    builder.observe(train.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  std::string err;
  auto db = Database::create(builder.finish(), &err);
  ASSERT_TRUE(db) << err;
  const ClosedLoopResult test = fly(p, back, start(0, 0, 1), 600);
  QueryWorkspace ws(*db);
  Vec u0(3);
  int hits = 0;
  for (std::size_t k = 0; k < test.parameters.size(); ++k) {
    if (ws.query(test.parameters[k], QueryOptions{}, u0).status != QueryStatus::kDatabase) continue;
    ++hits;
    EXPECT_LT((u0 - test.commands[k]).cwiseAbs().maxCoeff(), 1e-8) << "tick " << k;
  }
  EXPECT_GT(hits, 590) << "the mirrored flight must be covered";
}

TEST(Database, EmptyDatabaseFallsBackToTheSoftQp) {
  std::string err;
  auto db = Database::create(DatabaseBuilder(base_data()).finish(), &err);
  ASSERT_TRUE(db) << err;
  QueryWorkspace ws(*db);
  // Independent truth: the soft QP of eq. 2.37 on the whole (undecomposed) fallback problem.
  const FallbackProblem& f = db->fallback();
  const CondensedMpc& fm = *f.mpc;
  std::vector<int> soft(static_cast<std::size_t>(fm.mx()));
  for (int i = 0; i < fm.mx(); ++i) soft[static_cast<std::size_t>(i)] = i;
  SoftConstrainedQp full(fm.n(), fm.m(), fm.mx());
  ASSERT_TRUE(full.setup(fm.H(), fm.Gamma(), IndexSpan{soft.data(), fm.mx()},
                         Vec::Constant(fm.mx(), db->data().fallback.slack_weight)));
  const CircleTrajectory circle(2.0, 2.5, 1.0, 20.0);
  const ClosedLoopResult run = fly(db->data().problem, circle, start(2, 0, 1), 300);
  Vec u0(3), h(fm.n()), gamma(fm.m());
  const int Nf = db->data().fallback.horizon;
  for (std::size_t k = 0; k < run.parameters.size(); ++k) {
    const MpcParameters& p = run.parameters[k];
    const QueryResult r = ws.query(p, QueryOptions{}, u0);
    ASSERT_EQ(r.status, QueryStatus::kFallback);
    MpcParameters pf = MpcParameters::nominal(f.problem);
    pf.r = p.r.head(Nf * 6);
    pf.c = p.c;
    pf.uref = p.uref.head(Nf * 3);
    pf.gx = p.gx.head(fm.mx());
    pf.gu = p.gu.head(fm.mu());
    fm.linear_term(pf, h);
    fm.bounds(pf, gamma);
    ASSERT_EQ(full.solve(h, gamma), QpStatus::kOptimal);
    EXPECT_LT((u0 - full.solution().head(3)).cwiseAbs().maxCoeff(), 1e-8) << "tick " << k;
  }
}

TEST(Database, BadInputIsRejectedAndTheCommandStaysFinite) {
  const Fixture& f = fixture();
  QueryWorkspace ws(*f.db);
  Vec u0(3);
  const MpcParameters good = f.held_out.parameters[10];
  ASSERT_NE(ws.query(good, QueryOptions{}, u0).status, QueryStatus::kRejectedInput);
  const Vec last = u0;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<MpcParameters> bad(6, good);
  bad[0].r(3) = nan;
  bad[1].c(0) = inf;
  bad[2].uref(0) = nan;
  bad[3].gx(1) = nan;
  bad[4].r.resize(bad[4].r.size() - 6);  // a reference one step short
  bad[5].gu.resize(2);
  for (std::size_t i = 0; i < bad.size(); ++i) {
    u0.setConstant(nan);
    const QueryResult r = ws.query(bad[i], QueryOptions{}, u0);
    EXPECT_EQ(r.status, QueryStatus::kRejectedInput) << i;
    EXPECT_NE(r.rejected_field, nullptr);
    EXPECT_TRUE(u0.allFinite()) << i;
    EXPECT_EQ(u0, last) << "the last good command is held";
  }
  Vec wrong(4);
  EXPECT_EQ(ws.query(good, QueryOptions{}, wrong).status, QueryStatus::kRejectedInput);
}

TEST(Database, InfeasibleStateBoundsStillGiveAFiniteBoundedCommand) {
  const Fixture& f = fixture();
  QueryWorkspace ws(*f.db);
  Vec u0(3);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> big(-50.0, 50.0);
  for (int i = 0; i < 200; ++i) {
    MpcParameters p = f.held_out.parameters[static_cast<std::size_t>(i)];
    // The vehicle far beyond the velocity bound: the hard QP is infeasible.
    for (Index j = 0; j < p.gx.size(); ++j) p.gx(j) += big(rng);
    for (Index j = 0; j < p.r.size(); ++j) p.r(j) += big(rng);
    const QueryResult r = ws.query(p, QueryOptions{}, u0);
    EXPECT_NE(r.status, QueryStatus::kRejectedInput);
    ASSERT_TRUE(u0.allFinite());
    EXPECT_LE(u0.cwiseAbs().maxCoeff(), 14.6 + 1e-9) << "input bounds are hard";
  }
}

TEST(Database, CandidateCapIsRespected) {
  const Fixture& f = fixture();
  QueryWorkspace ws(*f.db);
  QueryOptions q;
  q.order = QueryOrder::kImportanceScan;
  q.max_candidates = 2;
  Vec u0(3);
  for (std::size_t k = 0; k < 200; ++k) {
    const QueryResult r = ws.query(f.held_out.parameters[k], q, u0);
    EXPECT_LE(r.candidates_checked, 2);
    EXPECT_TRUE(u0.allFinite());
  }
}

TEST(Database, QueriesDoNotAllocateOnAnyStrategyOrTheFallback) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const Fixture& f = fixture();
  std::string err;
  auto empty = Database::create(DatabaseBuilder(base_data()).finish(), &err);
  ASSERT_TRUE(empty) << err;
  std::vector<std::pair<const Database*, QueryOptions>> cases;
  for (QueryOrder o : {QueryOrder::kMarkov, QueryOrder::kImportanceScan})
    for (LawForm fm : {LawForm::kCompact, LawForm::kEForm, LawForm::kUncached}) {
      QueryOptions q;
      q.order = o;
      q.form = fm;
      q.want_plan = true;
      cases.push_back({f.db.get(), q});
    }
  cases.push_back({empty.get(), QueryOptions{}});
  MpcParameters bad = f.held_out.parameters[0];
  bad.c(0) = std::numeric_limits<double>::quiet_NaN();
  for (const auto& c : cases) {
    QueryWorkspace ws(*c.first);
    Vec u0(3);
    long statuses[4] = {0, 0, 0, 0};
    test::AllocationCounter counter;
    for (int rep = 0; rep < 2; ++rep)
      for (const MpcParameters& p : f.held_out.parameters)
        ++statuses[static_cast<int>(ws.query(p, c.second, u0).status)];
    ws.query(bad, c.second, u0);
    EXPECT_EQ(counter.stop(), 0u) << "form " << static_cast<int>(c.second.form);
    EXPECT_GT(statuses[0] + statuses[1], 3000);
  }
}

TEST(Database, CreateRejectsInconsistentTables) {
  DatabaseData d = trained();
  std::string err;
  ASSERT_TRUE(Database::create(d, &err)) << err;
  DatabaseData bad = d;
  bad.tables[0].active_rows[0] = 1000;
  EXPECT_FALSE(Database::create(bad, &err));
  EXPECT_NE(err.find("tables[0].active_rows"), std::string::npos) << err;
  bad = d;
  std::swap(bad.tables[0].cold_order[0], bad.tables[0].cold_order[1]);
  bad.tables[0].cold_order[1] = bad.tables[0].cold_order[0];
  EXPECT_FALSE(Database::create(bad, &err));
  EXPECT_NE(err.find("cold_order"), std::string::npos) << err;
  bad = d;
  ASSERT_FALSE(bad.tables[0].matrices.empty());
  bad.tables[0].matrices[0] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(Database::create(bad, &err));
  EXPECT_NE(err.find("matrices"), std::string::npos) << err;
  bad = d;
  bad.tables.pop_back();
  EXPECT_FALSE(Database::create(bad, &err));
  bad = d;
  bad.fallback.horizon = 0;
  EXPECT_FALSE(Database::create(bad, &err));
  EXPECT_NE(err.find("fallback.horizon"), std::string::npos) << err;
}

// What a forger who recomputes every digest can still store: semantic contradictions that
// the runtime would otherwise act on (the input clip and safe input read the box metadata,
// the law's sign test reads M_a, the fallback's time per tick reads max_iterations).
TEST(Database, CreateRejectsContradictoryProblemsAndCachedMatrices) {
  const DatabaseData d = trained(6);
  std::string err;
  ASSERT_TRUE(Database::create(d, &err)) << err;
  auto refused = [&](const std::function<void(DatabaseData&)>& edit, const std::string& part) {
    DatabaseData bad = d;
    edit(bad);
    std::string e;
    EXPECT_FALSE(Database::create(bad, &e)) << part;
    EXPECT_NE(e.find(part), std::string::npos) << e;
  };
  // Nominal bounds no input (state) satisfies: u <= -14.6 and u >= 14.6.
  refused([](DatabaseData& b) { b.problem.gu[0] = -b.problem.gu[0]; }, "gu[0]: no input u_0");
  refused([](DatabaseData& b) { b.problem.gx[2] = -b.problem.gx[2] - Vec::Ones(4); },
          "gx[3]: no state x_3");
  // Box metadata that contradicts the stored row (+e_0 of u_0).
  ASSERT_EQ(d.problem.input_rows[0][0].box_index, 0);
  ASSERT_EQ(d.problem.input_rows[0][0].box_sign, 1);
  refused([](DatabaseData& b) { b.problem.input_rows[0][0].box_sign = -1; }, "row_box_sign: row");
  refused([](DatabaseData& b) { b.problem.input_rows[0][0].box_index = 1; }, "row_box_index: row");
  refused([](DatabaseData& b) { b.problem.Gu[0](0, 0) = 2.0; }, "row_box_index: row");
  // The discretization: dt outside the documented range, dynamics that are no ZOH model.
  refused([](DatabaseData& b) { b.problem.dt = 1e20; }, "dt: 1e+20 s, expected");
  refused([](DatabaseData& b) { b.problem.A.setZero(); }, "A: singular");
  refused([](DatabaseData& b) { b.problem.B.setZero(); }, "B: all zero");
  // Fallback limits.
  refused([](DatabaseData& b) { b.fallback.max_iterations = 2147483647; },
          "fallback.max_iterations: expected 1..10000");
  refused([](DatabaseData& b) { b.fallback.slack_weight = 1e300; }, "fallback.slack_weight");
  // M_a negated, indefinite and zero (the symmetry check alone passes all three).
  long entry = -1;
  const ControllerTableData& t0 = d.tables[0];
  for (long e = 0; e < t0.entries() && entry < 0; ++e)
    if (t0.active_offsets[static_cast<std::size_t>(e) + 1] -
            t0.active_offsets[static_cast<std::size_t>(e)] >=
        2)
      entry = e;
  ASSERT_GE(entry, 0);
  const auto ue = static_cast<std::size_t>(entry);
  const auto na = static_cast<Index>(t0.active_offsets[ue + 1] - t0.active_offsets[ue]);
  const std::string what =
      "tables[0].matrices: entry " + std::to_string(entry) + " is not positive definite";
  auto edit_m = [&](const std::function<void(Eigen::Map<Mat>)>& f) {
    return [&, f](DatabaseData& b) {
      f(Eigen::Map<Mat>(b.tables[0].matrices.data() + b.tables[0].matrix_offsets[ue], na, na));
    };
  };
  refused(edit_m([](Eigen::Map<Mat> M) { M = -M; }), what);
  refused(edit_m([](Eigen::Map<Mat> M) { M.setZero(); }), what);
  refused(edit_m([](Eigen::Map<Mat> M) {
            Eigen::SelfAdjointEigenSolver<Mat> es(M);
            Vec w = es.eigenvalues();
            w(0) = -w(0);
            M = es.eigenvectors() * w.asDiagonal() * es.eigenvectors().transpose();
          }),
          what);
}

TEST(Database, ProblemHashChangesWithTheProblem) {
  const DatabaseData d = base_data();
  DatabaseData e = d;
  EXPECT_EQ(problem_hash(d), problem_hash(e));
  e.problem.gu[3](0) = 14.5;
  EXPECT_NE(problem_hash(d), problem_hash(e));
  e = d;
  e.vehicle.mass = 3.9;
  EXPECT_NE(problem_hash(d), problem_hash(e));
  e = d;
  e.fallback.horizon = 3;
  EXPECT_NE(problem_hash(d), problem_hash(e));
  EXPECT_EQ(hash_hex(0xabcull), "0000000000000abc");
}

}  // namespace
}  // namespace epc
