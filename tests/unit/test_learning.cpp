// Learning mode (report Alg. 1 lines 15-23, Alg. 3): the database grows online from the
// misses of the control thread, every answer it gives stays the exact MPC command, tables
// stay within their maximum size, the rings drop rather than block, and the control thread
// never allocates. Also the builder's eviction and the SPSC ring on their own.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <numeric>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/learning.hpp"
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
using std::chrono::milliseconds;
using test::base_data;
using test::fly;
using test::start;

constexpr milliseconds kFlushTimeout{60000};

// The empty database of the outer-loop problem: tables that match its block structure.
DatabaseData empty_database() {
  return DatabaseBuilder(base_data()).finish();
}

void append(ClosedLoopResult& to, const ClosedLoopResult& from) {
  to.parameters.insert(to.parameters.end(), from.parameters.begin(), from.parameters.end());
  to.active_sets.insert(to.active_sets.end(), from.active_sets.begin(), from.active_sets.end());
  to.commands.insert(to.commands.end(), from.commands.begin(), from.commands.end());
}

// A flight that saturates inputs and the velocity bound: a fast line along x, then a circle.
ClosedLoopResult training_flight(const MpcProblem& p) {
  ClosedLoopResult run =
      fly(p, BackAndForthLine(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.5, 20.0), start(0, 0, 1), 900);
  append(run, fly(p, CircleTrajectory(2.0, 2.0, 1.0, 20.0), start(2, 0, 1), 900));
  return run;
}

// Further flights with other active sets: a line along y with a climb, a tilted circle.
ClosedLoopResult other_flight(const MpcProblem& p) {
  ClosedLoopResult run =
      fly(p, BackAndForthLine(Vec3(0, 1, 1), Vec3(0, -3, 1.5), 1.2, 20.0), start(0, 1, 1), 900);
  append(run, fly(p, CircleTrajectory(1.5, 1.2, 1.5, 20.0, 0.5, -0.3), start(2, -0.3, 1.5), 900));
  return run;
}

// Independent truth: the full condensed QP, solved cold at every tick.
class ExactMpc {
 public:
  explicit ExactMpc(const MpcProblem& p)
      : mpc_(p), qp_(mpc_.n(), mpc_.m()), h_(mpc_.n()), gamma_(mpc_.m()) {
    ok_ = qp_.setup(mpc_.H(), mpc_.Gamma());
  }
  bool ok() const { return ok_; }
  /// First input of the optimum (nu), or NaN when the QP is not optimal.
  Vec first_input(const MpcParameters& p) {
    mpc_.linear_term(p, h_);
    mpc_.bounds(p, gamma_);
    if (qp_.solve(h_, gamma_) != QpStatus::kOptimal)
      return Vec::Constant(mpc_.nu(), std::numeric_limits<double>::quiet_NaN());
    return qp_.solution().head(mpc_.nu());
  }

 private:
  CondensedMpc mpc_;
  DualActiveSetQp qp_;
  Vec h_, gamma_;
  bool ok_ = false;
};

std::vector<Vec> exact_commands(const MpcProblem& p, const std::vector<MpcParameters>& params) {
  ExactMpc exact(p);
  EXPECT_TRUE(exact.ok());
  std::vector<Vec> out;
  for (const MpcParameters& q : params) out.push_back(exact.first_input(q));
  return out;
}

std::vector<int> entry_rows(const ControllerTableData& tb, int64_t e) {
  const auto es = static_cast<std::size_t>(e);
  return std::vector<int>(tb.active_rows.begin() + tb.active_offsets[es],
                          tb.active_rows.begin() + tb.active_offsets[es + 1]);
}

int64_t entry_visits(const ControllerTableData& tb, int64_t e) {
  const int per = tb.symmetric() ? 2 : 1;
  int64_t v = 0;
  for (int k = 0; k < per; ++k) v += tb.visits[static_cast<std::size_t>(per * e + k)];
  return v;
}

// One pass of the control thread over recorded parameters: database answers are compared
// with the exact commands.
struct PassResult {
  long hits = 0;
  long misses = 0;
  double worst_error = 0.0;  // over database answers
};

PassResult run_pass(LearningController& lc, const std::vector<MpcParameters>& params,
                    const std::vector<Vec>& exact) {
  PassResult out;
  Vec u0(3);
  for (std::size_t k = 0; k < params.size(); ++k) {
    const QueryResult r = lc.query(params[k], QueryOptions{}, u0);
    EXPECT_NE(r.status, QueryStatus::kRejectedInput);
    EXPECT_TRUE(u0.allFinite());
    if (r.status != QueryStatus::kDatabase) {
      ++out.misses;
      continue;
    }
    ++out.hits;
    out.worst_error = std::max(out.worst_error, (u0 - exact[k]).cwiseAbs().maxCoeff());
  }
  return out;
}

// ---- SpscRing ---------------------------------------------------------------------------

TEST(SpscRing, KeepsOrderAcrossWrapAroundAndRefusesWhenFull) {
  SpscRing<int> ring(5);
  EXPECT_EQ(ring.capacity(), 5u);
  int next_in = 0, next_out = 0;
  for (int round = 0; round < 7; ++round) {
    // Fill to capacity: exactly `capacity` pushes succeed, the next one is refused unwritten.
    while (ring.try_push([&](int& slot) { slot = next_in; })) ++next_in;
    EXPECT_EQ(ring.size(), 5u);
    bool called = false;
    EXPECT_FALSE(ring.try_push([&](int&) { called = true; }));
    EXPECT_FALSE(called);
    // Take a varying number out, in order.
    for (int i = 0; i < 1 + round % 5; ++i) {
      int v = -1;
      ASSERT_TRUE(ring.try_pop([&](int& slot) { v = slot; }));
      EXPECT_EQ(v, next_out++);
    }
  }
  int v = -1;
  while (ring.try_pop([&](int& slot) { v = slot; })) EXPECT_EQ(v, next_out++);
  EXPECT_EQ(next_out, next_in);
  EXPECT_TRUE(ring.empty());
}

// ---- DatabaseBuilder::evict_to ------------------------------------------------------------

TEST(DatabaseBuilder, EvictToKeepsTheMostVisitedEntriesAndRenumbersEverything) {
  DatabaseBuilder builder(base_data());
  const MpcProblem p = builder.finish().problem;
  const ClosedLoopResult run = training_flight(p);
  for (std::size_t k = 0; k < run.parameters.size(); ++k) {
    const auto& a = run.active_sets[k];
    builder.observe(run.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  const DatabaseData before = builder.finish();
  const std::size_t K = 5;
  std::size_t expected_removed = 0;
  for (const auto& tb : before.tables)
    expected_removed += static_cast<std::size_t>(std::max<int64_t>(0, tb.entries() - 5));
  ASSERT_GT(expected_removed, 0u) << "the flight must fill a table beyond K";

  EXPECT_EQ(builder.evict_to(K), expected_removed);
  const DatabaseData after = builder.finish();
  std::string err;
  ASSERT_TRUE(Database::create(after, &err)) << err;

  for (std::size_t t = 0; t < before.tables.size(); ++t) {
    const ControllerTableData& b = before.tables[t];
    const ControllerTableData& a = after.tables[t];
    const int per = b.symmetric() ? 2 : 1;
    // Reference: fewest visits go first, ties the lowest id; survivors keep their order.
    std::vector<int64_t> order(static_cast<std::size_t>(b.entries()));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int64_t x, int64_t y) {
      const int64_t vx = entry_visits(b, x), vy = entry_visits(b, y);
      return vx != vy ? vx < vy : x < y;
    });
    const std::size_t drop = order.size() > K ? order.size() - K : 0;
    std::vector<int64_t> survivors(order.begin() + static_cast<std::ptrdiff_t>(drop), order.end());
    std::sort(survivors.begin(), survivors.end());
    ASSERT_EQ(a.entries(), static_cast<int64_t>(survivors.size())) << "table " << t;
    std::vector<int> new_oriented(static_cast<std::size_t>(b.oriented()), -1);
    for (std::size_t i = 0; i < survivors.size(); ++i) {
      const int64_t e = survivors[i];
      const auto ni = static_cast<int64_t>(i);
      EXPECT_EQ(entry_rows(a, ni), entry_rows(b, e)) << "table " << t << " entry " << e;
      EXPECT_EQ(a.witness_block[i], b.witness_block[static_cast<std::size_t>(e)]);
      EXPECT_EQ(a.witness_mirrored[i], b.witness_mirrored[static_cast<std::size_t>(e)]);
      const std::size_t ts = static_cast<std::size_t>(b.witness_theta.size() / order.size());
      for (std::size_t j = 0; j < ts; ++j)
        EXPECT_EQ(a.witness_theta[i * ts + j],
                  b.witness_theta[static_cast<std::size_t>(e) * ts + j]);
      for (int k = 0; k < per; ++k) {
        new_oriented[static_cast<std::size_t>(per * e + k)] = per * static_cast<int>(i) + k;
        EXPECT_EQ(a.visits[static_cast<std::size_t>(per * ni + k)],
                  b.visits[static_cast<std::size_t>(per * e + k)]);
      }
      // Every dropped entry was visited at most as often as any survivor.
      for (std::size_t d = 0; d < drop; ++d)
        EXPECT_LE(entry_visits(b, order[d]), entry_visits(b, e));
    }
    // Phi: exactly the transitions between survivors, with their counts, in the new ids.
    std::map<std::pair<int, int>, int64_t> expected_phi, got_phi;
    for (std::size_t i = 0; i < b.phi_from.size(); ++i) {
      const int f = new_oriented[static_cast<std::size_t>(b.phi_from[i])];
      const int to = new_oriented[static_cast<std::size_t>(b.phi_to[i])];
      if (f >= 0 && to >= 0) expected_phi[{f, to}] = b.phi_count[i];
    }
    for (std::size_t i = 0; i < a.phi_from.size(); ++i)
      got_phi[{a.phi_from[i], a.phi_to[i]}] = a.phi_count[i];
    EXPECT_EQ(got_phi, expected_phi) << "table " << t;
    EXPECT_FALSE(got_phi.empty());
  }

  // After an eviction, the most visited of the entries added since is admitted even when
  // older entries have more visits; the others compete by visits. A second flight adds new
  // sets to the full tables; a naive one-at-a-time removal gives the expected survivors.
  const ClosedLoopResult more = other_flight(p);
  for (std::size_t k = 0; k < more.parameters.size(); ++k) {
    const auto& a = more.active_sets[k];
    builder.observe(more.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  const DatabaseData grown = builder.finish();
  builder.evict_to(K);
  const DatabaseData second = builder.finish();
  ASSERT_TRUE(Database::create(second, &err)) << err;
  int admitted_checked = 0;
  for (std::size_t t = 0; t < grown.tables.size(); ++t) {
    const ControllerTableData& g = grown.tables[t];
    const int64_t mark = after.tables[t].entries();
    int64_t exempt = -1;
    for (int64_t e = mark; e < g.entries(); ++e)
      if (exempt < 0 || entry_visits(g, e) >= entry_visits(g, exempt)) exempt = e;
    std::vector<char> alive(static_cast<std::size_t>(g.entries()), 1);
    for (int64_t left = g.entries(); left > static_cast<int64_t>(K); --left) {
      int64_t victim = -1;
      for (int64_t e = 0; e < g.entries(); ++e) {
        if (!alive[static_cast<std::size_t>(e)] || e == exempt) continue;
        if (victim < 0 || entry_visits(g, e) < entry_visits(g, victim)) victim = e;
      }
      if (victim < 0) victim = exempt;
      alive[static_cast<std::size_t>(victim)] = 0;
    }
    std::vector<std::vector<int>> expected, got;
    for (int64_t e = 0; e < g.entries(); ++e)
      if (alive[static_cast<std::size_t>(e)]) expected.push_back(entry_rows(g, e));
    for (int64_t e = 0; e < second.tables[t].entries(); ++e)
      got.push_back(entry_rows(second.tables[t], e));
    EXPECT_EQ(got, expected) << "table " << t;
    // Count the tables where visits alone would have removed the admitted entry.
    long more_visited = 0;
    for (int64_t e = 0; e < g.entries(); ++e)
      if (exempt >= 0 && e != exempt && entry_visits(g, e) > entry_visits(g, exempt))
        ++more_visited;
    if (exempt >= 0 && more_visited >= static_cast<long>(K)) {
      ++admitted_checked;
      EXPECT_TRUE(alive[static_cast<std::size_t>(exempt)]);
    }
  }
  EXPECT_GT(admitted_checked, 0) << "a table where only the admission keeps a new entry";

  EXPECT_FALSE(builder.add_visits(0, 1 << 20));
  EXPECT_FALSE(builder.add_transition(0, 0, 1 << 20));
  EXPECT_FALSE(builder.add_transition(7, 0, 0));
  EXPECT_FALSE(builder.add_visits(0, 0, 0));
}

// ---- LearningController -----------------------------------------------------------------

TEST(LearningController, RejectsBadOptionsAndBadInitialData) {
  std::string err;
  LearningOptions opt;
  opt.miss_capacity = 0;
  EXPECT_FALSE(LearningController::create(empty_database(), opt, &err));
  EXPECT_NE(err.find("miss_capacity"), std::string::npos) << err;
  DatabaseData bad = empty_database();
  bad.fallback.horizon = 0;
  EXPECT_FALSE(LearningController::create(bad, LearningOptions{}, &err));
  EXPECT_NE(err.find("fallback.horizon"), std::string::npos) << err;
}

TEST(LearningController, GrowsFromAnEmptyDatabaseAlongARepeatedFlight) {
  const DatabaseData base = empty_database();
  const ClosedLoopResult flight = training_flight(base.problem);
  ASSERT_EQ(flight.failures, 0);
  const std::vector<Vec> exact = exact_commands(base.problem, flight.parameters);
  for (std::size_t k = 0; k < exact.size(); ++k)  // two solvers, warm and cold, agree
    ASSERT_LT((exact[k] - flight.commands[k]).cwiseAbs().maxCoeff(), 1e-8) << k;

  LearningOptions opt;
  opt.miss_capacity = flight.parameters.size();  // nothing is dropped: the pass is exact
  std::string err;
  auto lc = LearningController::create(base, opt, &err);
  ASSERT_TRUE(lc) << err;
  EXPECT_EQ(lc->database().controllers(), 0);

  const PassResult first = run_pass(*lc, flight.parameters, exact);
  ASSERT_TRUE(lc->flush(kFlushTimeout));
  const PassResult second = run_pass(*lc, flight.parameters, exact);
  ASSERT_TRUE(lc->flush(kFlushTimeout));

  const double n = static_cast<double>(flight.parameters.size());
  RecordProperty("coverage_first_pass", std::to_string(static_cast<double>(first.hits) / n));
  RecordProperty("coverage_second_pass", std::to_string(static_cast<double>(second.hits) / n));
  EXPECT_LT(first.worst_error, 1e-8);
  EXPECT_LT(second.worst_error, 1e-8);
  EXPECT_GT(first.misses, 0);
  EXPECT_LE(10 * second.misses, first.misses) << "the second pass must miss far less";
  EXPECT_GE(static_cast<double>(second.hits) / n, 0.99);

  const LearningStatistics s = lc->statistics();
  EXPECT_EQ(s.queries, 2 * flight.parameters.size());
  EXPECT_EQ(s.misses_dropped, 0u);
  EXPECT_EQ(s.misses_queued, static_cast<std::uint64_t>(first.misses + second.misses));
  EXPECT_EQ(s.misses_solved, s.misses_queued);
  EXPECT_EQ(s.solve_failures, 0u);
  EXPECT_GT(s.controllers_added, 0u);
  EXPECT_EQ(s.controllers_evicted, 0u);
  EXPECT_GE(s.snapshots_published, 1u);
  EXPECT_GE(s.snapshots_adopted, 1u);
  EXPECT_GT(s.solve_ns, 0u) << "the worker's solves are timed";
  EXPECT_GT(s.publish_ns, 0u) << "and its snapshots";
  EXPECT_TRUE(lc->last_error().empty()) << lc->last_error();

  // The grown database is an artifact's content: it validates and answers on its own.
  const std::shared_ptr<const Database> grown = lc->snapshot();
  ASSERT_TRUE(grown);
  EXPECT_EQ(static_cast<std::uint64_t>(grown->data().tables[0].entries() +
                                       grown->data().tables[1].entries()),
            s.controllers_added);
  auto reloaded = Database::create(grown->data(), &err);
  ASSERT_TRUE(reloaded) << err;
  EXPECT_EQ(reloaded->controllers(), grown->controllers());
  EXPECT_EQ(reloaded->hash(), grown->hash());
  QueryWorkspace ws(*reloaded);
  Vec u0(3);
  long hits = 0;
  for (std::size_t k = 0; k < flight.parameters.size(); ++k) {
    if (ws.query(flight.parameters[k], QueryOptions{}, u0).status != QueryStatus::kDatabase)
      continue;
    ++hits;
    EXPECT_LT((u0 - exact[k]).cwiseAbs().maxCoeff(), 1e-8) << "tick " << k;
  }
  EXPECT_GE(static_cast<double>(hits) / n, 0.99);
  lc->stop();
  EXPECT_FALSE(lc->running());
}

TEST(LearningController, CountsEveryTickOnceInVisitsAndTransitions) {
  // Alg. 3: a tick is one visit per block, and one Phi count per block whose previous tick
  // was answered by a controller of the same snapshot.
  const DatabaseData base = empty_database();
  const ClosedLoopResult flight = training_flight(base.problem);
  LearningOptions opt;
  opt.miss_capacity = 2 * flight.parameters.size();
  opt.transition_capacity = 8 * flight.parameters.size();
  std::string err;
  auto lc = LearningController::create(base, opt, &err);
  ASSERT_TRUE(lc) << err;
  const int blocks = 3;
  int64_t expected_visits = 0, expected_phi = 0;
  Vec u0(3);
  for (int pass = 0; pass < 2; ++pass) {
    for (const MpcParameters& p : flight.parameters) {
      std::vector<int> previous = lc->workspace().controllers();
      const std::uint64_t adopted = lc->statistics().snapshots_adopted;
      lc->query(p, QueryOptions{}, u0);
      if (lc->statistics().snapshots_adopted != adopted) previous.assign(blocks, -1);
      expected_visits += blocks;
      for (int o : previous) expected_phi += o >= 0 ? 1 : 0;
    }
    ASSERT_TRUE(lc->flush(kFlushTimeout));
  }
  const LearningStatistics s = lc->statistics();
  ASSERT_EQ(s.misses_dropped + s.transitions_dropped + s.solve_failures + s.stale_records, 0u);
  const std::shared_ptr<const Database> db = lc->snapshot();
  int64_t visits = 0, phi = 0;
  for (const ControllerTableData& tb : db->data().tables) {
    visits = std::accumulate(tb.visits.begin(), tb.visits.end(), visits);
    phi = std::accumulate(tb.phi_count.begin(), tb.phi_count.end(), phi);
    // The ordering follows the counts: the cold order is by visits.
    for (std::size_t i = 1; i < tb.cold_order.size(); ++i)
      EXPECT_GE(tb.visits[static_cast<std::size_t>(tb.cold_order[i - 1])],
                tb.visits[static_cast<std::size_t>(tb.cold_order[i])]);
  }
  EXPECT_EQ(visits, expected_visits);
  EXPECT_EQ(phi, expected_phi);
}

TEST(LearningController, EvictionKeepsEveryPublishedTableWithinItsMaximumSize) {
  const DatabaseData base = empty_database();
  ClosedLoopResult flight = training_flight(base.problem);
  append(flight, other_flight(base.problem));
  const std::vector<Vec> exact = exact_commands(base.problem, flight.parameters);

  // The unbounded reference: visits of every canonical active set over the whole flight.
  DatabaseBuilder reference(base);
  for (std::size_t k = 0; k < flight.parameters.size(); ++k) {
    const auto& a = flight.active_sets[k];
    reference.observe(flight.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  const DatabaseData unbounded = reference.finish();

  const std::size_t K = 6;
  LearningOptions opt;
  opt.max_table_entries = K;
  opt.miss_capacity = flight.parameters.size();
  std::string err;
  auto lc = LearningController::create(base, opt, &err);
  ASSERT_TRUE(lc) << err;
  Vec u0(3);
  double worst = 0.0;
  long hits = 0;
  for (int pass = 0; pass < 3; ++pass) {
    for (std::size_t k = 0; k < flight.parameters.size(); ++k) {
      const QueryResult r = lc->query(flight.parameters[k], QueryOptions{}, u0);
      for (const ControllerTableData& tb : lc->database().data().tables)
        ASSERT_LE(tb.entries(), static_cast<int64_t>(K)) << "pass " << pass << " tick " << k;
      if (r.status != QueryStatus::kDatabase) continue;
      ++hits;
      worst = std::max(worst, (u0 - exact[k]).cwiseAbs().maxCoeff());
    }
    ASSERT_TRUE(lc->flush(kFlushTimeout));
  }
  const LearningStatistics s = lc->statistics();
  EXPECT_LT(worst, 1e-8);
  EXPECT_GT(hits, 0);
  EXPECT_GT(s.controllers_evicted, 0u);
  EXPECT_LE(s.largest_table_published, K);
  EXPECT_EQ(s.publish_failures, 0u);
  EXPECT_TRUE(lc->last_error().empty()) << lc->last_error();

  // Phi and Omega of the bounded database are consistent (create validates every id).
  const std::shared_ptr<const Database> db = lc->snapshot();
  ASSERT_TRUE(Database::create(db->data(), &err)) << err;
  // The most visited active set of each table, by a wide margin, survives the churn.
  for (std::size_t t = 0; t < unbounded.tables.size(); ++t) {
    const ControllerTableData& u = unbounded.tables[t];
    std::vector<int64_t> v;
    for (int64_t e = 0; e < u.entries(); ++e) v.push_back(entry_visits(u, e));
    const auto top = static_cast<int64_t>(std::max_element(v.begin(), v.end()) - v.begin());
    std::set<std::vector<int>> kept;
    const ControllerTableData& b = db->data().tables[t];
    for (int64_t e = 0; e < b.entries(); ++e) kept.insert(entry_rows(b, e));
    EXPECT_TRUE(kept.count(entry_rows(u, top)))
        << "table " << t << ": the set visited " << v[static_cast<std::size_t>(top)] << " of "
        << flight.parameters.size() << " ticks was evicted";
  }
}

TEST(LearningController, AFullMissRingDropsAndCountsWithoutBlocking) {
  const DatabaseData base = empty_database();
  const ClosedLoopResult flight = training_flight(base.problem);
  LearningOptions opt;
  opt.miss_capacity = 16;
  std::string err;
  auto lc = LearningController::create(base, opt, &err);
  ASSERT_TRUE(lc) << err;
  lc->pause_worker();
  EXPECT_FALSE(lc->flush(milliseconds(10))) << "a paused worker cannot flush";
  Vec u0(3);
  double slowest = 0.0;
  const std::size_t ticks = 400;
  for (std::size_t k = 0; k < ticks; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const QueryResult r = lc->query(flight.parameters[k], QueryOptions{}, u0);
    const auto t1 = std::chrono::steady_clock::now();
    slowest = std::max(slowest, std::chrono::duration<double>(t1 - t0).count());
    ASSERT_EQ(r.status, QueryStatus::kFallback) << "nothing can be learned while paused";
  }
  LearningStatistics s = lc->statistics();
  EXPECT_EQ(s.misses_queued, 16u);
  EXPECT_EQ(s.misses_dropped, ticks - 16);
  EXPECT_EQ(s.misses_solved, 0u);
  EXPECT_LT(slowest, 0.1) << "a query must never wait for the worker";

  lc->resume_worker();
  ASSERT_TRUE(lc->flush(kFlushTimeout));
  s = lc->statistics();
  EXPECT_EQ(s.misses_solved, 16u);
  EXPECT_GT(s.controllers_added, 0u);
  lc->query(flight.parameters[0], QueryOptions{}, u0);
  EXPECT_GT(lc->database().controllers(), 0) << "the queued misses were learned";
}

TEST(LearningController, QueriesDoNotAllocateWhileGrowingOrSwappingSnapshots) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const DatabaseData base = empty_database();
  ClosedLoopResult flight = training_flight(base.problem);
  append(flight, other_flight(base.problem));
  // The Markov query with visit eviction, and Alg. 1 (last-use order and eviction, the soft
  // intermediate control on a miss).
  for (const bool alg1 : {false, true}) {
    SCOPED_TRACE(alg1 ? "Alg. 1" : "Markov");
    LearningOptions opt;
    if (alg1) opt.eviction = LearningOptions::Eviction::kLeastRecentlyUsed;
    QueryOptions q;
    if (alg1) {
      q.order = QueryOrder::kLastUse;
      q.miss = MissPolicy::kSoftFallback;
    }
    opt.max_table_entries = 10;  // eviction and renumbering on the way
    opt.miss_capacity = 64;
    opt.transition_capacity = 1024;
    std::string err;
    auto lc = LearningController::create(base, opt, &err);
    ASSERT_TRUE(lc) << err;
    MpcParameters bad = flight.parameters[0];
    bad.c(0) = std::numeric_limits<double>::quiet_NaN();
    Vec u0(3);
    const std::size_t chunk = flight.parameters.size() / 4;
    std::uint64_t swaps = 0, queued = 0, dropped = 0;
    for (int round = 0; round < 4; ++round) {
      // The worker learns from the previous round and leaves a snapshot pending; then it is
      // parked, because the counter sees every thread's allocations.
      ASSERT_TRUE(lc->flush(kFlushTimeout));
      lc->pause_worker();
      const LearningStatistics before = lc->statistics();
      test::AllocationCounter counter;
      for (int rep = 0; rep < 2; ++rep)
        for (std::size_t k = static_cast<std::size_t>(round) * chunk;
             k < static_cast<std::size_t>(round + 1) * chunk; ++k)
          lc->query(flight.parameters[k], q, u0);
      lc->query(bad, q, u0);
      EXPECT_EQ(counter.stop(), 0u) << "round " << round;
      const LearningStatistics after = lc->statistics();
      swaps += after.snapshots_adopted - before.snapshots_adopted;
      queued += after.misses_queued - before.misses_queued;
      dropped += after.misses_dropped + after.transitions_dropped - before.misses_dropped -
                 before.transitions_dropped;
      lc->resume_worker();
    }
    EXPECT_GE(swaps, 3u) << "the counted queries must include snapshot swaps";
    EXPECT_GT(queued, 0u);
    EXPECT_GT(dropped, 0u) << "and full rings";
    EXPECT_GT(lc->statistics().controllers_evicted, 0u);
  }
}

TEST(LearningController, GrowsAnExistingDatabaseAndKeepsItsControllers) {
  // Start from a database trained on one flight; learning keeps every stored controller
  // (no bound) and adds those of a new flight.
  DatabaseBuilder builder(base_data());
  const MpcProblem p = builder.finish().problem;
  const ClosedLoopResult train = training_flight(p);
  for (std::size_t k = 0; k < train.parameters.size(); ++k) {
    const auto& a = train.active_sets[k];
    builder.observe(train.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  const DatabaseData initial = builder.finish();
  std::string err;
  auto lc = LearningController::create(initial, LearningOptions{}, &err);
  ASSERT_TRUE(lc) << err;
  const long initial_controllers = lc->database().controllers();
  const ClosedLoopResult more = other_flight(p);
  const std::vector<Vec> exact = exact_commands(p, more.parameters);
  const PassResult first = run_pass(*lc, more.parameters, exact);
  ASSERT_TRUE(lc->flush(kFlushTimeout));
  const PassResult second = run_pass(*lc, more.parameters, exact);
  EXPECT_LT(std::max(first.worst_error, second.worst_error), 1e-8);
  EXPECT_LE(second.misses, first.misses);
  const std::shared_ptr<const Database> grown = lc->snapshot();
  EXPECT_GE(grown->controllers(), initial_controllers);
  for (std::size_t t = 0; t < initial.tables.size(); ++t)
    for (int64_t e = 0; e < initial.tables[t].entries(); ++e)
      EXPECT_EQ(entry_rows(grown->data().tables[t], e), entry_rows(initial.tables[t], e))
          << "ids of stored controllers are kept";
}

TEST(LearningController, StopIsIdempotentAndQueriesContinueAfterIt) {
  const DatabaseData base = empty_database();
  const ClosedLoopResult flight = training_flight(base.problem);
  std::string err;
  auto lc = LearningController::create(base, LearningOptions{}, &err);
  ASSERT_TRUE(lc) << err;
  Vec u0(3);
  for (std::size_t k = 0; k < 200; ++k) lc->query(flight.parameters[k], QueryOptions{}, u0);
  lc->stop();
  lc->stop();
  EXPECT_FALSE(lc->running());
  EXPECT_FALSE(lc->flush(milliseconds(10)));
  lc->pause_worker();  // returns at once: nothing to park
  for (std::size_t k = 200; k < 400; ++k) {
    const QueryResult r = lc->query(flight.parameters[k], QueryOptions{}, u0);
    EXPECT_NE(r.status, QueryStatus::kRejectedInput);
    EXPECT_TRUE(u0.allFinite());
  }
  EXPECT_EQ(lc->statistics().queries, 400u);
}

// ---- Alg. 1's importance: last use, and eviction of the least important -----------------

TEST(DatabaseBuilder, LastUseEvictionKeepsTheMostRecentlyUsedEntries) {
  DatabaseBuilder builder(base_data());
  const MpcProblem p = builder.finish().problem;
  const ClosedLoopResult run = training_flight(p);
  for (std::size_t k = 0; k < run.parameters.size(); ++k) {
    const auto& a = run.active_sets[k];
    builder.observe(run.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
  }
  builder.use_last_use_importance();
  const DatabaseData prior = builder.finish();
  // The stored entries rank below any use, in the order of their visits.
  for (const ControllerTableData& tb : prior.tables)
    for (std::size_t o = 0; o < tb.importance.size(); ++o) {
      EXPECT_GE(tb.importance[o], 0.0);
      EXPECT_LT(tb.importance[o], 1.0);
      for (std::size_t q = 0; q < tb.importance.size(); ++q)
        if (tb.visits[o] < tb.visits[q]) {
          EXPECT_LT(tb.importance[o], tb.importance[q]);
        }
    }
  EXPECT_FALSE(builder.set_last_use(0, 1 << 20, 5.0));
  EXPECT_FALSE(builder.set_last_use(9, 0, 5.0));
  EXPECT_FALSE(builder.set_last_use(0, 0, std::numeric_limits<double>::infinity()));

  // Seeded random uses (each controller used at several random times, some never), then an
  // eviction to K: the survivors are the K entries whose later orientation was used last.
  std::mt19937_64 rng(2024);
  const std::size_t K = 4;
  std::vector<std::vector<double>> last(prior.tables.size());
  int full = 0;  // tables the eviction must cut
  for (std::size_t t = 0; t < prior.tables.size(); ++t) {
    last[t] = prior.tables[t].importance;
    const int O = static_cast<int>(prior.tables[t].oriented());
    full += prior.tables[t].entries() > static_cast<int64_t>(K);
    for (int use = 0; use < 3 * O; ++use) {
      const int o = std::uniform_int_distribution<int>(0, O - 1)(rng);
      const double time = std::uniform_int_distribution<int>(1, 1000)(rng);
      ASSERT_TRUE(builder.set_last_use(static_cast<int>(t), o, time));
      last[t][static_cast<std::size_t>(o)] = std::max(last[t][static_cast<std::size_t>(o)], time);
    }
  }
  ASSERT_GT(full, 0) << "the flight must fill a table beyond K";
  const DatabaseData used = builder.finish();
  for (std::size_t t = 0; t < used.tables.size(); ++t)
    EXPECT_EQ(used.tables[t].importance, last[t]) << "finish() reports the last uses";
  builder.evict_to(K);
  const DatabaseData after = builder.finish();
  std::string err;
  ASSERT_TRUE(Database::create(after, &err)) << err;
  for (std::size_t t = 0; t < used.tables.size(); ++t) {
    const ControllerTableData& b = used.tables[t];
    const int per = b.symmetric() ? 2 : 1;
    auto entry_time = [&](int64_t e) {
      double v = -1.0;
      for (int k = 0; k < per; ++k) v = std::max(v, last[t][static_cast<std::size_t>(per * e + k)]);
      return v;
    };
    // Reference: remove the least recent one at a time (ties the lowest id), K times fewer.
    std::vector<char> alive(static_cast<std::size_t>(b.entries()), 1);
    for (int64_t left = b.entries(); left > static_cast<int64_t>(K); --left) {
      int64_t victim = -1;
      for (int64_t e = 0; e < b.entries(); ++e)
        if (alive[static_cast<std::size_t>(e)] &&
            (victim < 0 || entry_time(e) < entry_time(victim)))
          victim = e;
      alive[static_cast<std::size_t>(victim)] = 0;
    }
    std::vector<std::vector<int>> expected, got;
    std::vector<double> expected_importance;
    for (int64_t e = 0; e < b.entries(); ++e)
      if (alive[static_cast<std::size_t>(e)]) {
        expected.push_back(entry_rows(b, e));
        for (int k = 0; k < per; ++k)
          expected_importance.push_back(last[t][static_cast<std::size_t>(per * e + k)]);
      }
    for (int64_t e = 0; e < after.tables[t].entries(); ++e)
      got.push_back(entry_rows(after.tables[t], e));
    EXPECT_EQ(got, expected) << "table " << t;
    EXPECT_EQ(after.tables[t].importance, expected_importance) << "table " << t;
  }
  // The Database's importance order (where the last-use scan starts) is the last-use order.
  auto db = Database::create(after, &err);
  ASSERT_TRUE(db) << err;
  for (int t = 0; t < static_cast<int>(after.tables.size()); ++t) {
    const auto& ord = db->importance_order(t);
    for (std::size_t i = 1; i < ord.size(); ++i)
      EXPECT_GE(
          after.tables[static_cast<std::size_t>(t)]
              .importance[static_cast<std::size_t>(ord[i - 1])],
          after.tables[static_cast<std::size_t>(t)].importance[static_cast<std::size_t>(ord[i])]);
  }
}

TEST(LearningController, LeastRecentlyUsedEvictionFollowsAReferenceOfAlg1) {
  // The worker is flushed after every tick, so that each tick queries the snapshot that holds
  // everything before it: the growth is then a deterministic sequence that a plain reference
  // of Alg. 1 reproduces from the exact active sets alone. Per table a list of canonical
  // (active rows, orientation) keys in id order with their last-use times; a tick is a hit
  // when every block's key is stored (the unbudgeted last-use scan then finds it), and then
  // sets their times (line 10); otherwise a miss (line 15): each block's key is added if new
  // and gets the time (line 22), and a table beyond K loses its least recently used entries,
  // ties the lowest id (lines 19-20).
  const DatabaseData base = empty_database();
  ClosedLoopResult flight = training_flight(base.problem);
  append(flight, other_flight(base.problem));
  const std::size_t n = 2400;  // the line, the circle's start, the y line
  ASSERT_GE(flight.parameters.size(), n);
  const std::vector<Vec> exact = exact_commands(
      base.problem, std::vector<MpcParameters>(flight.parameters.begin(),
                                               flight.parameters.begin() + static_cast<long>(n)));
  const std::size_t K = 5;
  LearningOptions opt;
  opt.max_table_entries = K;
  opt.eviction = LearningOptions::Eviction::kLeastRecentlyUsed;
  opt.publish_interval = milliseconds(0);
  std::string err;
  auto lc = LearningController::create(base, opt, &err);
  ASSERT_TRUE(lc) << err;

  // Each tick's key per block, through a builder of its own (canonical rows, orientation).
  DatabaseBuilder keys(base);
  using Key = std::pair<std::vector<int>, int>;
  std::vector<std::vector<Key>> tick_keys;
  const auto& blocks = keys.blocks().blocks;
  for (std::size_t k = 0; k < n; ++k) {
    const auto& a = flight.active_sets[k];
    std::vector<int> oriented;
    keys.observe(flight.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())}, &oriented);
    std::vector<Key> per_block;
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const ControllerTableData& tb = keys.data().tables[static_cast<std::size_t>(blocks[b].table)];
      const int per = tb.symmetric() ? 2 : 1;
      ASSERT_GE(oriented[b], 0);
      per_block.push_back({entry_rows(tb, oriented[b] / per), oriented[b] % per});
    }
    tick_keys.push_back(std::move(per_block));
  }
  struct RefEntry {
    std::vector<int> rows;
    double time[2] = {0.0, 0.0};
  };
  std::vector<std::vector<RefEntry>> ref(base.tables.size());
  auto find = [&](int t, const std::vector<int>& rows) {
    auto& v = ref[static_cast<std::size_t>(t)];
    for (std::size_t i = 0; i < v.size(); ++i)
      if (v[i].rows == rows) return static_cast<int>(i);
    return -1;
  };

  QueryOptions q;
  q.order = QueryOrder::kLastUse;
  q.miss = MissPolicy::kSoftFallback;  // Alg. 1 line 16: the intermediate control
  Vec u0(3);
  long hits = 0, misses = 0, evictions = 0;
  double worst = 0.0;  // the grown database's answers against the exact QP
  for (std::size_t k = 0; k < n; ++k) {
    const double now = static_cast<double>(k + 1);
    bool hit = true;
    for (std::size_t b = 0; b < blocks.size(); ++b)
      hit = hit && find(blocks[b].table, tick_keys[k][b].first) >= 0;
    const QueryResult r = lc->query(flight.parameters[k], q, u0);
    ASSERT_EQ(r.status == QueryStatus::kDatabase, hit) << "tick " << k;
    if (hit) worst = std::max(worst, (u0 - exact[k]).cwiseAbs().maxCoeff());
    hits += hit;
    misses += !hit;
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const int t = blocks[b].table;
      int e = find(t, tick_keys[k][b].first);
      if (e < 0) {
        ref[static_cast<std::size_t>(t)].push_back(RefEntry{tick_keys[k][b].first, {0.0, 0.0}});
        e = static_cast<int>(ref[static_cast<std::size_t>(t)].size()) - 1;
      }
      ref[static_cast<std::size_t>(t)][static_cast<std::size_t>(e)].time[tick_keys[k][b].second] =
          now;
    }
    for (auto& v : ref)
      while (v.size() > K) {
        std::size_t victim = 0;
        for (std::size_t i = 1; i < v.size(); ++i)
          if (std::max(v[i].time[0], v[i].time[1]) < std::max(v[victim].time[0], v[victim].time[1]))
            victim = i;
        v.erase(v.begin() + static_cast<std::ptrdiff_t>(victim));
        ++evictions;
      }
    ASSERT_TRUE(lc->flush(kFlushTimeout));
  }
  // The next tick adopts the last snapshot; compare it, entry by entry, with the reference.
  lc->query(flight.parameters[n - 1], q, u0);
  const Database& db = lc->database();
  for (std::size_t t = 0; t < ref.size(); ++t) {
    const ControllerTableData& tb = db.table(static_cast<int>(t));
    const int per = tb.symmetric() ? 2 : 1;
    ASSERT_EQ(tb.entries(), static_cast<int64_t>(ref[t].size())) << "table " << t;
    for (std::size_t e = 0; e < ref[t].size(); ++e) {
      EXPECT_EQ(entry_rows(tb, static_cast<int64_t>(e)), ref[t][e].rows) << "table " << t;
      for (int k = 0; k < per; ++k)
        EXPECT_EQ(tb.importance[static_cast<std::size_t>(per * static_cast<int>(e) + k)],
                  ref[t][e].time[k])
            << "table " << t << " entry " << e;
    }
  }
  const LearningStatistics s = lc->statistics();
  EXPECT_LT(worst, 1e-9);
  EXPECT_EQ(s.stale_records, 0u);
  EXPECT_EQ(s.controllers_evicted, static_cast<std::uint64_t>(evictions));
  EXPECT_GT(evictions, 10);
  EXPECT_GT(hits, 1000);
  EXPECT_GT(misses, 20);
  EXPECT_LE(s.largest_table_published, K);
}

}  // namespace
}  // namespace epc
