// Miss explanations of `epc report` (compiler/include/epc/compiler/explore/miss_analysis.hpp):
// the nearest stored controller of a block that missed, its failed rows and their names,
// checked against cases where the failing row is known, against the runtime's own law
// (CompactLaw) and the dense QP matrices, against the query's verdicts on a flight, and the
// replay's miss records against its tick logs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <set>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/explore/cascaded_plants.hpp"
#include "epc/compiler/explore/miss_analysis.hpp"
#include "epc/compiler/explore/replay.hpp"
#include "epc/compiler/report/miss_summary.hpp"
#include "epc/control/affine_law.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"
#include "epc/qp/dual_active_set.hpp"
#include "support/flights.hpp"

namespace epc {
namespace {

using compiler::ControllerViolation;
using compiler::MissAnalysis;

constexpr double kTol = 1e-9;  // the query's default KKT tolerances

// The block holding decision variable v (u_0[v] is variable v).
int block_of_variable(const Database& db, int v) {
  const auto& blocks = db.blocks().blocks;
  for (std::size_t b = 0; b < blocks.size(); ++b)
    if (std::find(blocks[b].vars.begin(), blocks[b].vars.end(), v) != blocks[b].vars.end())
      return static_cast<int>(b);
  return -1;
}

// Parameters with the z reference `dz` above the vehicle at every predicted step.
MpcParameters z_step(const MpcProblem& p, double dz) {
  MpcParameters th = MpcParameters::nominal(p);
  for (int k = 0; k < p.N; ++k) th.r(k * p.nx + 2) = dz;
  return th;
}

// The exact optimal active set of the full condensed QP at th.
std::vector<int> optimal_active_set(const Database& db, const MpcParameters& th) {
  const CondensedMpc& mpc = db.mpc();
  DualActiveSetQp qp(mpc.n(), mpc.m());
  EXPECT_TRUE(qp.setup(mpc.H(), mpc.Gamma()));
  Vec h(mpc.n()), gamma(mpc.m());
  mpc.linear_term(th, h);
  mpc.bounds(th, gamma);
  EXPECT_EQ(qp.solve(h, gamma), QpStatus::kOptimal);
  const IndexSpan a = qp.active_set();
  return std::vector<int>(a.begin(), a.end());
}

std::unique_ptr<Database> database_of(const std::vector<MpcParameters>& ticks) {
  DatabaseBuilder builder(test::base_data());
  std::string error;
  std::unique_ptr<Database> probe = Database::create(builder.finish(), &error);
  EXPECT_TRUE(probe) << error;
  for (const MpcParameters& th : ticks) {
    const std::vector<int> a = optimal_active_set(*probe, th);
    builder.observe(th, IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  std::unique_ptr<Database> db = Database::create(builder.finish(), &error);
  EXPECT_TRUE(db) << error;
  return db;
}

// A database of one tick at rest (the unconstrained law of every block) asked to climb 30 m:
// the z block misses, and what fails is the input bound on az, with the amounts of the
// unconstrained optimum's slack computed here from the dense condensed problem.
TEST(ReportMisses, AKnownInputBoundRowFailsWithTheSlackOfTheUnconstrainedOptimum) {
  const auto db = database_of({MpcParameters::nominal(test::base_data().problem)});
  ASSERT_TRUE(db);
  const MpcProblem& p = db->data().problem;
  const MissAnalysis analysis(*db);
  const MpcParameters th = z_step(p, 30.0);

  // The query itself: the z block has no answer, x and y do.
  QueryWorkspace ws(*db);
  Vec u(p.nu);
  const QueryResult r = ws.query(th, QueryOptions{}, u);
  EXPECT_EQ(r.status, QueryStatus::kFallback);
  const int bz = block_of_variable(*db, 2);
  ASSERT_GE(bz, 0);
  for (int b = 0; b < static_cast<int>(db->blocks().blocks.size()); ++b)
    EXPECT_EQ(ws.controllers()[static_cast<std::size_t>(b)] < 0, b == bz) << "block " << b;

  // Independent truth: s = Gamma U_unc - gamma of the whole condensed QP, U_unc = -H^-1 h.
  const CondensedMpc& mpc = db->mpc();
  Vec h(mpc.n()), gamma(mpc.m());
  mpc.linear_term(th, h);
  mpc.bounds(th, gamma);
  const Vec s = mpc.Gamma() * Vec(-mpc.H().ldlt().solve(h)) - gamma;
  std::set<int> expected;
  for (int row : db->blocks().blocks[static_cast<std::size_t>(bz)].rows)
    if (s(row) > kTol) expected.insert(row);
  ASSERT_FALSE(expected.empty());

  const ControllerViolation near = analysis.nearest(bz, th);
  ASSERT_GE(near.controller, 0);
  EXPECT_TRUE(near.active.empty());  // the only stored law: no row active
  EXPECT_GT(near.worst, kTol);
  EXPECT_FALSE(near.applies(analysis.tolerances()));
  std::set<int> got;
  for (const auto& v : near.rows) {
    EXPECT_FALSE(v.dual);
    EXPECT_NEAR(v.amount, s(v.row), 1e-9 * std::max(1.0, std::abs(s(v.row))));
    got.insert(v.row);
  }
  EXPECT_EQ(got, expected);
  // Largest first, and the largest is the first input's upper bound (the step asks for the
  // most acceleration at once), named by the row metadata.
  for (std::size_t i = 1; i < near.rows.size(); ++i)
    EXPECT_GE(near.rows[i - 1].amount, near.rows[i].amount);
  const int top = near.rows.front().row;
  EXPECT_EQ(analysis.row_kind(top), "az upper");
  EXPECT_EQ(analysis.row_name(top), "az <= 14.6 at u_0");
  EXPECT_EQ(analysis.row_step(top), 0);
  EXPECT_NEAR(near.worst, s(top), 1e-9 * std::abs(s(top)));
  // The reference acceleration is not what fails here (the reference is a step): the
  // figure is only a figure of the tick.
  EXPECT_TRUE(analysis.acceleration_use(Vec3(0, 0, 7.3)).bounded());
  EXPECT_NEAR(analysis.acceleration_use(Vec3(0, 0, 7.3)).ratio, 0.5, 1e-12);

  // x and y are answered by the stored law: it applies there.
  for (int b = 0; b < static_cast<int>(db->blocks().blocks.size()); ++b) {
    if (b == bz) continue;
    const ControllerViolation v =
        analysis.violation(b, ws.controllers()[static_cast<std::size_t>(b)], th);
    EXPECT_TRUE(v.rows.empty());
    EXPECT_LE(v.worst, kTol);
  }
}

// The reverse: a database that only knows the climb (az on its upper bound) asked to hover.
// Its active rows then have negative multipliers: the failures are dual, on the az rows it
// holds active (the upper ones, or the lower ones of its mirror image: a tie, both as far).
TEST(ReportMisses, ALawWhoseBoundShouldBeReleasedFailsOnItsMultipliers) {
  const MpcProblem base = test::base_data().problem;
  const auto db = database_of({z_step(base, 30.0)});
  ASSERT_TRUE(db);
  const MissAnalysis analysis(*db);
  const int bz = block_of_variable(*db, 2);
  const MpcParameters hover = MpcParameters::nominal(db->data().problem);
  const ControllerViolation near = analysis.nearest(bz, hover);
  ASSERT_GE(near.controller, 0);
  ASSERT_FALSE(near.active.empty());
  ASSERT_FALSE(near.rows.empty());
  EXPECT_GT(near.worst, kTol);
  long dual = 0;
  std::set<std::string> kinds;
  for (const auto& v : near.rows)
    if (v.dual) {
      ++dual;
      kinds.insert(analysis.row_kind(v.row));
      EXPECT_NE(std::find(near.active.begin(), near.active.end(), v.row), near.active.end());
    }
  EXPECT_GT(dual, 0);
  ASSERT_EQ(kinds.size(), 1u);
  EXPECT_TRUE(*kinds.begin() == "az upper" || *kinds.begin() == "az lower") << *kinds.begin();
  for (int row : near.active) EXPECT_EQ(analysis.row_kind(row), *kinds.begin());
  // The query agrees that nothing stored applies to the z block at hover.
  QueryWorkspace ws(*db);
  Vec u(db->data().problem.nu);
  ws.query(hover, QueryOptions{}, u);
  EXPECT_LT(ws.controllers()[static_cast<std::size_t>(bz)], 0);
}

// A trained database on a held-out flight: wherever a block hits, the controller the query used
// satisfies every condition (worst <= tolerance); wherever it misses, the nearest controller
// fails some (worst > 0) and no stored controller is nearer. The failed amounts agree with the
// runtime's CompactLaw plan evaluated on the dense Gamma.
TEST(ReportMisses, AgreesWithTheQueryAndTheRuntimeLawOnAFlight) {
  const MpcProblem base = test::base_data().problem;
  DatabaseBuilder builder(test::base_data());
  const compiler::CircleTrajectory circle(2.0, 2.5, 1.0, 8.0);
  const auto train = test::fly(base, circle, test::start(2, 0, 1), 400);
  for (std::size_t k = 0; k < train.parameters.size(); ++k) {
    const auto& a = train.active_sets[k];
    builder.observe(train.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  std::string error;
  const auto db = Database::create(builder.finish(), &error);
  ASSERT_TRUE(db) << error;
  const MissAnalysis analysis(*db);
  // Held out: a faster line, which runs into the velocity bound the circle never reached.
  const compiler::BackAndForthLine line(Vec3(0, 0, 1), Vec3(4, 1, 0.5), 2.0, 8.0);
  const auto held = test::fly(base, line, test::start(0, 0, 1), 600);
  QueryWorkspace ws(*db);
  Vec u(base.nu);
  long hits = 0, misses = 0;
  for (std::size_t k = 0; k < held.parameters.size(); k += 3) {
    const MpcParameters& th = held.parameters[k];
    ws.query(th, QueryOptions{}, u);
    for (int b = 0; b < static_cast<int>(db->blocks().blocks.size()); ++b) {
      const int used = ws.controllers()[static_cast<std::size_t>(b)];
      if (used >= 0) {
        ++hits;
        const ControllerViolation v = analysis.violation(b, used, th);
        EXPECT_LE(v.worst, kTol + 1e-12) << "tick " << k << " block " << b;
        EXPECT_TRUE(v.applies(analysis.tolerances()));
        continue;
      }
      ++misses;
      const ControllerViolation near = analysis.nearest(b, th);
      ASSERT_GE(near.controller, 0);
      EXPECT_GT(near.worst, 0.0) << "tick " << k << " block " << b;
      EXPECT_FALSE(near.rows.empty());
      const int t = db->blocks().blocks[static_cast<std::size_t>(b)].table;
      for (int o = 0; o < db->table(t).oriented(); ++o)
        EXPECT_GE(analysis.violation(b, o, th).worst, near.worst);
      // The runtime's own law for the nearest active set: its plan on the dense rows.
      const ParametricQp& qp = db->block_qp(b);
      const auto& rows = db->blocks().blocks[static_cast<std::size_t>(b)].rows;
      std::vector<int> local;
      for (int g : near.active)
        local.push_back(
            static_cast<int>(std::lower_bound(rows.begin(), rows.end(), g) - rows.begin()));
      CompactLaw law;
      ASSERT_TRUE(law.build(qp, local));
      LawWorkspace lw(qp);
      qp.prepare(th, lw);
      law.check(qp, KktTolerances{}, lw);
      law.plan(qp, lw);
      const Vec v = qp.Gamma() * lw.U - lw.gamma;
      for (const auto& f : near.rows) {
        const int i =
            static_cast<int>(std::lower_bound(rows.begin(), rows.end(), f.row) - rows.begin());
        const auto& order = law.active();  // lw.lambda is in the law's row order
        const auto pos = std::find(order.begin(), order.end(), i);
        EXPECT_EQ(f.dual, pos != order.end());
        const double truth = f.dual ? -lw.lambda(pos - order.begin()) : v(i);
        EXPECT_NEAR(f.amount, truth, 1e-9 * std::max(1.0, std::abs(truth)));
      }
    }
  }
  EXPECT_GT(hits, 0);
  EXPECT_GT(misses, 0) << "the held-out flight should leave the training region";
}

// The replay's miss records against its own tick logs: one per tick not answered, one block
// entry per block whose controller is -1 on that tick; the summary's per-block counts are the
// same recount.
TEST(ReportMisses, ReplayRecordsEveryMissOfTheTickLogs) {
  const MpcProblem base = test::base_data().problem;
  DatabaseBuilder builder(test::base_data());
  const compiler::CircleTrajectory circle(1.0, 1.0, 1.0, 4.0);
  const auto train = test::fly(base, circle, test::start(1, 0, 1), 300);
  for (std::size_t k = 0; k < train.parameters.size(); ++k) {
    const auto& a = train.active_sets[k];
    builder.observe(train.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  std::string error;
  const auto db = Database::create(builder.finish(), &error);
  ASSERT_TRUE(db) << error;
  const auto plants = compiler::double_integrator_plants(0.01);
  compiler::ReplayOptions ro;
  ro.flight.settle_time = 0.5;
  ro.explain_misses = true;
  const auto logs = compiler::replay(*db, test::small_source(4), *plants, ro);
  long ticks_missed = 0;
  std::vector<long> per_block(db->blocks().blocks.size(), 0);
  for (const auto& log : logs) {
    ASSERT_EQ(log.velocity_ratio.size(), log.ticks());
    std::size_t next = 0;
    for (std::size_t k = 0; k < log.ticks(); ++k) {
      if (log.status[k] == static_cast<int>(QueryStatus::kDatabase)) continue;
      ++ticks_missed;
      ASSERT_LT(next, log.misses.size());
      const auto& m = log.misses[next++];
      EXPECT_EQ(m.tick, static_cast<int>(k));
      EXPECT_NEAR(m.position_error, (log.position[k] - log.reference[k]).norm(), 1e-12);
      std::vector<int> missed;
      for (std::size_t b = 0; b < log.controller.size(); ++b)
        if (log.controller[b][k] < 0) missed.push_back(static_cast<int>(b));
      std::vector<int> explained;
      for (const auto& b : m.blocks) {
        explained.push_back(b.block);
        EXPECT_GT(b.worst, 0.0);
      }
      EXPECT_EQ(explained, missed) << "tick " << k;
      for (int b : missed) ++per_block[static_cast<std::size_t>(b)];
    }
    EXPECT_EQ(next, log.misses.size());
  }
  EXPECT_GT(ticks_missed, 0);
  const MissAnalysis analysis(*db);
  const compiler::MissSummary s = compiler::summarize_misses(analysis, logs);
  EXPECT_EQ(s.ticks, ticks_missed);
  EXPECT_EQ(s.by_block, per_block);
  long primary = 0;
  for (const auto& k : s.by_kind) primary += k.primary;
  long block_misses = 0;
  for (long c : per_block) block_misses += c;
  EXPECT_EQ(primary, block_misses);  // every nearest controller fails some row
}

// Which databases of an artifact a report flies: a cascaded artifact outer over inner by
// default, a named outer database alone (with a note), never an inner-loop database.
TEST(ReportSelection, CascadedByDefaultAndNeverAnInnerLoopAlone) {
  auto db = [](const char* name, const char* model) {
    DatabaseData d;
    d.name = name;
    d.model = model;
    return d;
  };
  const std::vector<DatabaseData> cascaded{db("outer_loop", "outer_loop"),
                                           db("inner_loop", "inner_loop")};
  auto s = compiler::select_report_databases(cascaded, "");
  EXPECT_EQ(s.subject, 0);
  EXPECT_EQ(s.inner, 1);
  EXPECT_TRUE(s.error.empty() && s.note.empty());
  // The inner database listed first changes nothing.
  s = compiler::select_report_databases({cascaded[1], cascaded[0]}, "");
  EXPECT_EQ(s.subject, 1);
  EXPECT_EQ(s.inner, 0);
  s = compiler::select_report_databases(cascaded, "outer_loop");
  EXPECT_EQ(s.subject, 0);
  EXPECT_EQ(s.inner, -1);
  EXPECT_NE(s.note.find("attitude PD"), std::string::npos) << s.note;
  s = compiler::select_report_databases(cascaded, "inner_loop");
  EXPECT_EQ(s.subject, -1);
  EXPECT_NE(s.error.find("'inner_loop' is an inner-loop"), std::string::npos) << s.error;
  s = compiler::select_report_databases({cascaded[1]}, "");
  EXPECT_EQ(s.subject, -1);
  EXPECT_NE(s.error.find("only inner-loop"), std::string::npos) << s.error;
  s = compiler::select_report_databases(cascaded, "nope");
  EXPECT_NE(s.error.find("no database named 'nope'"), std::string::npos) << s.error;
  s = compiler::select_report_databases({db("full_state", "full_state")}, "");
  EXPECT_EQ(s.subject, 0);
  EXPECT_EQ(s.inner, -1);
}

}  // namespace
}  // namespace epc
