// The importance order of report Alg. 1 (line 10: a controller's importance is the time of its
// last use, the table is kept sorted by it) as the query keeps it: a move-to-front list per
// table in the workspace. Checked against a straightforward reference (a vector, erase and
// insert at the front, and the times) on seeded random sequences of ticks, for the list, the
// times, the least important controller and the number of candidates the scan checks; the
// answers on hits against the Markov order and the static importance scan; no allocation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <random>

#include "epc/compiler/closed_loop.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"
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

struct Fixture {
  std::unique_ptr<Database> db;
  std::vector<MpcParameters> pool;  // parameters of flights the database was not built from
};

const Fixture& fixture() {
  static Fixture f = [] {
    DatabaseBuilder builder(base_data());
    const MpcProblem p = builder.finish().problem;
    const CircleTrajectory circle(2.0, 2.0, 1.0, 20.0);
    const BackAndForthLine line(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.5, 20.0);
    for (const auto& run :
         {fly(p, circle, start(2, 0, 1), 1000), fly(p, line, start(0, 0, 1), 1000)}) {
      builder.break_chain();
      for (std::size_t k = 0; k < run.parameters.size(); ++k) {
        const auto& a = run.active_sets[k];
        builder.observe(run.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
      }
    }
    Fixture out;
    std::string err;
    out.db = Database::create(builder.finish(), &err);
    EXPECT_TRUE(out.db) << err;
    const CircleTrajectory c2(1.5, 1.4, 1.5, 20.0, 0.5, -0.3);
    const BackAndForthLine l2(Vec3(0, 1, 1), Vec3(0, -3, 0.5), 1.3, 20.0);
    for (const auto& run :
         {fly(p, c2, start(2.0, -0.3, 1.5), 600), fly(p, l2, start(0, 1, 1), 600)})
      out.pool.insert(out.pool.end(), run.parameters.begin(), run.parameters.end());
    return out;
  }();
  return f;
}

// Alg. 1 line 10 written the obvious way: per table a vector, most recent first; a hit sets
// the time and moves the controller to the front by erase and insert.
struct ReferenceImportance {
  std::vector<std::vector<int>> order;
  std::vector<std::vector<std::uint64_t>> time;
  std::uint64_t clock = 0;

  explicit ReferenceImportance(const Database& db) {
    for (int t = 0; t < static_cast<int>(db.data().tables.size()); ++t) {
      order.push_back(db.importance_order(t));
      time.emplace_back(order.back().size(), 0);
    }
  }
  int position(int t, int o) const {
    const auto& v = order[static_cast<std::size_t>(t)];
    return static_cast<int>(std::find(v.begin(), v.end(), o) - v.begin());
  }
  void hit(int t, int o) {
    auto& v = order[static_cast<std::size_t>(t)];
    v.erase(std::find(v.begin(), v.end(), o));
    v.insert(v.begin(), o);
    time[static_cast<std::size_t>(t)][static_cast<std::size_t>(o)] = clock;
  }
};

std::vector<int> workspace_order(const QueryWorkspace& ws, int t) {
  std::vector<int> out;
  for (int o = ws.recency_first(t); o >= 0; o = ws.recency_next(t, o)) {
    out.push_back(o);
    if (out.size() > 1u << 20) break;  // a cycle would never end
  }
  return out;
}

// A seeded sequence of ticks: runs of consecutive held-out parameters from random places
// (hits, with the controllers changing along the flight), parameters pushed far off (misses),
// and the odd non-finite one (rejected: neither a tick of the clock nor a hit).
struct TickSource {
  std::mt19937_64 rng;
  const std::vector<MpcParameters>& pool;
  std::size_t at = 0;
  int run_left = 0;
  explicit TickSource(std::uint64_t seed, const std::vector<MpcParameters>& p)
      : rng(seed), pool(p) {}
  MpcParameters next() {
    if (run_left == 0) {
      at = std::uniform_int_distribution<std::size_t>(0, pool.size() - 1)(rng);
      run_left = std::uniform_int_distribution<int>(1, 60)(rng);
    }
    --run_left;
    MpcParameters p = pool[at];
    at = (at + 1) % pool.size();
    const double u = std::uniform_real_distribution<double>(0, 1)(rng);
    if (u < 0.05) {
      std::normal_distribution<double> big(0.0, 3.0);
      for (Index j = 0; j < p.r.size(); ++j) p.r(j) += big(rng);
    } else if (u < 0.07) {
      p.c(1) = std::numeric_limits<double>::quiet_NaN();
    }
    return p;
  }
};

TEST(LastUseOrder, FollowsAReferenceOnRandomTickSequences) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  ASSERT_GT(db.controllers(), 20);
  const QueryOrder orders[] = {QueryOrder::kMarkov, QueryOrder::kImportanceScan,
                               QueryOrder::kLastUse};
  long hits = 0, moves = 0, predicted_checks = 0;
  for (std::uint64_t seed = 1; seed <= 24; ++seed) {
    QueryWorkspace ws(db);
    ReferenceImportance ref(db);
    TickSource src(seed, f.pool);
    std::mt19937_64 pick(seed * 7919);
    Vec u0(3);
    for (int k = 0; k < 300; ++k) {
      const MpcParameters p = src.next();
      QueryOptions q;
      // Mostly the order under test; sometimes another, whose hits must count the same.
      q.order = orders[std::uniform_int_distribution<int>(0, 5)(pick) < 4 ? 2 : k % 2];
      const std::vector<std::vector<int>> before = ref.order;
      const QueryResult r = ws.query(p, q, u0);
      if (r.status != QueryStatus::kRejectedInput) ++ref.clock;
      long expect_checks = 0;
      for (int b = 0; b < static_cast<int>(db.blocks().blocks.size()); ++b) {
        const int t = db.blocks().blocks[static_cast<std::size_t>(b)].table;
        const int o = ws.controllers()[static_cast<std::size_t>(b)];
        if (r.status == QueryStatus::kRejectedInput) continue;
        if (o < 0) {
          expect_checks += db.table(t).oriented();  // the scan found none: it checked them all
          continue;
        }
        expect_checks += ref.position(t, o) + 1;  // the first that applies, in last-use order
        moves += ref.position(t, o) != 0;
        ref.hit(t, o);
        ++hits;
      }
      if (q.order == QueryOrder::kLastUse && r.status != QueryStatus::kRejectedInput) {
        EXPECT_EQ(r.blocks_found_by_solve, 0) << "an unbudgeted scan checks every candidate";
        EXPECT_EQ(r.candidates_checked, expect_checks) << "seed " << seed << " tick " << k;
        ++predicted_checks;
      }
      ASSERT_EQ(ws.ticks(), ref.clock);
      for (int t = 0; t < static_cast<int>(ref.order.size()); ++t) {
        const auto& want = ref.order[static_cast<std::size_t>(t)];
        ASSERT_EQ(workspace_order(ws, t), want) << "seed " << seed << " tick " << k;
        ASSERT_EQ(ws.least_recent(t), want.empty() ? -1 : want.back());
        for (std::size_t i = 0; i < want.size(); ++i) {
          const std::uint64_t tw =
              ref.time[static_cast<std::size_t>(t)][static_cast<std::size_t>(want[i])];
          ASSERT_EQ(ws.last_use(t, want[i]), tw);
          // The property Alg. 1 asks for: the table sorted by importance, most recent first.
          if (i > 0) {
            ASSERT_LE(tw,
                      ref.time[static_cast<std::size_t>(t)][static_cast<std::size_t>(want[i - 1])]);
          }
        }
      }
    }
  }
  EXPECT_GT(hits, 10000);
  EXPECT_GT(moves, 500) << "the sequences must reorder the tables, not only confirm the head";
  EXPECT_GT(predicted_checks, 4000);
}

TEST(LastUseOrder, HitsAnswerLikeTheOtherOrdersToTheBit) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  QueryWorkspace markov(db), scan(db), last(db);
  QueryOptions qm, qs, ql;
  qm.order = QueryOrder::kMarkov;
  qm.candidate_budget = 0;  // unbudgeted: every order can reach every stored controller
  qm.cold_budget = 0;
  qs.order = QueryOrder::kImportanceScan;
  ql.order = QueryOrder::kLastUse;
  Vec um(3), us(3), ul(3);
  long both = 0, same_controllers = 0, last_checks = 0, scan_checks = 0;
  for (const MpcParameters& p : f.pool) {
    const QueryResult rm = markov.query(p, qm, um);
    const QueryResult rs = scan.query(p, qs, us);
    const QueryResult rl = last.query(p, ql, ul);
    ASSERT_EQ(rl.status, rs.status);
    ASSERT_EQ(rl.status, rm.status);
    if (rl.status != QueryStatus::kDatabase) continue;
    ++both;
    last_checks += rl.candidates_checked;
    scan_checks += rs.candidates_checked;
    if (last.controllers() == markov.controllers() && last.controllers() == scan.controllers()) {
      ++same_controllers;
      EXPECT_EQ(std::memcmp(ul.data(), um.data(), sizeof(double) * 3), 0);
      EXPECT_EQ(std::memcmp(ul.data(), us.data(), sizeof(double) * 3), 0);
    } else {
      // Two stored laws both optimal: a parameter on a region boundary; they agree to rounding.
      EXPECT_LT((ul - um).cwiseAbs().maxCoeff(), 1e-9);
      EXPECT_LT((ul - us).cwiseAbs().maxCoeff(), 1e-9);
    }
  }
  EXPECT_GT(both, static_cast<long>(f.pool.size() / 2));
  EXPECT_GE(same_controllers, both * 99 / 100);
  // Along a flight the last controller is usually the next one, which the last-use order
  // tries first and the static scan does not.
  EXPECT_LT(last_checks * 2, scan_checks);
}

TEST(LastUseOrder, ResetKeepsItAndResetImportanceRestoresTheStoredOrder) {
  const Fixture& f = fixture();
  const Database& db = *f.db;
  QueryWorkspace ws(db);
  QueryOptions q;
  q.order = QueryOrder::kLastUse;
  Vec u0(3);
  for (const MpcParameters& p : f.pool) ws.query(p, q, u0);
  const int t = db.blocks().blocks[0].table;
  const std::vector<int> used = workspace_order(ws, t);
  ASSERT_NE(used, db.importance_order(t)) << "the held-out flights must have moved something";
  ws.reset();
  EXPECT_EQ(workspace_order(ws, t), used) << "experience outlives a mode switch";
  EXPECT_EQ(ws.ticks(), f.pool.size());
  ws.reset_importance();
  for (int tt = 0; tt < static_cast<int>(db.data().tables.size()); ++tt) {
    EXPECT_EQ(workspace_order(ws, tt), db.importance_order(tt));
    for (int o : db.importance_order(tt)) EXPECT_EQ(ws.last_use(tt, o), 0u);
  }
  EXPECT_EQ(ws.ticks(), 0u);
}

TEST(LastUseOrder, EmptyTablesFallBackAndHaveNoList) {
  std::string err;
  auto empty = Database::create(DatabaseBuilder(base_data()).finish(), &err);
  ASSERT_TRUE(empty) << err;
  QueryWorkspace ws(*empty);
  QueryOptions q;
  q.order = QueryOrder::kLastUse;
  Vec u0(3);
  const QueryResult r = ws.query(fixture().pool[0], q, u0);
  EXPECT_EQ(r.status, QueryStatus::kFallback);
  EXPECT_EQ(r.candidates_checked, 0);
  EXPECT_TRUE(u0.allFinite());
  for (int t = 0; t < static_cast<int>(empty->data().tables.size()); ++t) {
    EXPECT_EQ(ws.recency_first(t), -1);
    EXPECT_EQ(ws.least_recent(t), -1);
  }
}

TEST(LastUseOrder, QueriesDoNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const Fixture& f = fixture();
  QueryWorkspace ws(*f.db);
  QueryOptions q;
  q.order = QueryOrder::kLastUse;
  q.want_plan = true;
  TickSource src(99, f.pool);
  std::vector<MpcParameters> ticks;
  for (int k = 0; k < 600; ++k) ticks.push_back(src.next());  // hits, misses and rejections
  Vec u0(3);
  long statuses[4] = {0, 0, 0, 0};
  test::AllocationCounter counter;
  for (const MpcParameters& p : ticks) ++statuses[static_cast<int>(ws.query(p, q, u0).status)];
  ws.reset();
  ws.reset_importance();
  ws.query(ticks[0], q, u0);
  EXPECT_EQ(counter.stop(), 0u);
  EXPECT_GT(statuses[0], 100) << "hits";
  EXPECT_GT(statuses[1], 5) << "misses";
  EXPECT_GT(statuses[3], 2) << "rejected";
}

}  // namespace
}  // namespace epc
