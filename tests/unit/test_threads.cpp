// Concurrency: one immutable Database shared read-only by several control threads, each
// with its own QueryWorkspace, answers every thread bitwise as a single-threaded run does;
// the learning worker runs alongside a control thread flying in closed loop and a reader
// taking snapshots. Built and run under ThreadSanitizer by scripts/test.sh (label threads).
#include <gtest/gtest.h>

#include "support/flights.hpp"

#include <atomic>
#include <cstring>
#include <memory>
#include <thread>
#include <vector>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/learning.hpp"
#include "epc/db/query.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc {
namespace {

using compiler::BackAndForthLine;
using compiler::CircleTrajectory;
using compiler::ClosedLoopOptions;
using compiler::ClosedLoopResult;
using test::base_data;
using test::fly;
using test::start;

// Trained on a circle and a line along x (as the database tests do).
std::unique_ptr<Database> trained_database() {
  std::string err;
  auto db = Database::create(test::circle_and_line_database(), &err);
  EXPECT_TRUE(db) << err;
  return db;
}

// Everything a query leaves behind, for a bitwise comparison.
struct Trace {
  std::vector<double> commands;  // nu per tick
  std::vector<int> statuses, candidates, controllers;
};

void run_flight(const Database& db, const std::vector<MpcParameters>& params, Trace& out) {
  QueryWorkspace ws(db);
  Vec u0(db.layout().nu);
  for (const MpcParameters& p : params) {
    const QueryResult r = ws.query(p, QueryOptions{}, u0);
    out.commands.insert(out.commands.end(), u0.data(), u0.data() + u0.size());
    out.statuses.push_back(static_cast<int>(r.status));
    out.candidates.push_back(r.candidates_checked);
    out.controllers.insert(out.controllers.end(), ws.controllers().begin(), ws.controllers().end());
  }
}

TEST(Threads, ASharedDatabaseAnswersEveryThreadBitwiseAsASingleThreadedRun) {
  const std::unique_ptr<Database> db = trained_database();
  ASSERT_TRUE(db);
  const MpcProblem& p = db->data().problem;
  // Held-out flights, one per control thread; they mix hits and fallbacks.
  const std::vector<ClosedLoopResult> flights = {
      fly(p, CircleTrajectory(1.5, 1.2, 1.5, 20.0, 0.5, -0.3), start(2.0, -0.3, 1.5), 800),
      fly(p, BackAndForthLine(Vec3(0, 1, 1), Vec3(0, -3, 0.5), 1.4, 20.0), start(0, 1, 1), 800),
      fly(p, CircleTrajectory(2.5, 2.4, 0.5, 20.0), start(2.5, 0, 0.5), 800),
      fly(p, BackAndForthLine(Vec3(1, 1, 1), Vec3(-2, 2, -0.5), 1.1, 20.0), start(1, 1, 1), 800)};
  const std::size_t threads = flights.size();
  std::vector<Trace> reference(threads);
  for (std::size_t i = 0; i < threads; ++i) run_flight(*db, flights[i].parameters, reference[i]);

  const int repeats = 3;
  std::vector<std::vector<Trace>> got(threads, std::vector<Trace>(repeats));
  std::atomic<int> ready{0};
  std::vector<std::thread> pool;
  for (std::size_t i = 0; i < threads; ++i)
    pool.emplace_back([&, i] {
      // Start together so that the threads really overlap.
      ready.fetch_add(1);
      while (ready.load() < static_cast<int>(threads)) std::this_thread::yield();
      for (int r = 0; r < repeats; ++r)
        run_flight(*db, flights[i].parameters, got[i][static_cast<std::size_t>(r)]);
    });
  for (std::thread& t : pool) t.join();

  long hits = 0, fallbacks = 0;
  for (std::size_t i = 0; i < threads; ++i) {
    for (int st : reference[i].statuses) (st == 0 ? hits : fallbacks) += 1;
    for (int r = 0; r < repeats; ++r) {
      const Trace& g = got[i][static_cast<std::size_t>(r)];
      const Trace& ref = reference[i];
      ASSERT_EQ(g.commands.size(), ref.commands.size());
      EXPECT_EQ(
          std::memcmp(g.commands.data(), ref.commands.data(), ref.commands.size() * sizeof(double)),
          0)
          << "thread " << i << " repeat " << r << ": commands differ in some bit";
      EXPECT_EQ(g.statuses, ref.statuses) << "thread " << i;
      EXPECT_EQ(g.candidates, ref.candidates) << "thread " << i;
      EXPECT_EQ(g.controllers, ref.controllers) << "thread " << i;
    }
  }
  EXPECT_GT(hits, 0);
  EXPECT_GT(fallbacks, 0) << "the fallback path must be exercised concurrently too";
}

// Independent truth: the full condensed QP, solved cold.
class ExactMpc {
 public:
  explicit ExactMpc(const MpcProblem& p)
      : mpc_(p), qp_(mpc_.n(), mpc_.m()), h_(mpc_.n()), gamma_(mpc_.m()) {
    ok_ = qp_.setup(mpc_.H(), mpc_.Gamma());
  }
  bool ok() const { return ok_; }
  bool first_input(const MpcParameters& p, Vec& u0) {
    mpc_.linear_term(p, h_);
    mpc_.bounds(p, gamma_);
    if (qp_.solve(h_, gamma_) != QpStatus::kOptimal) return false;
    u0 = qp_.solution().head(mpc_.nu());
    return true;
  }

 private:
  CondensedMpc mpc_;
  DualActiveSetQp qp_;
  Vec h_, gamma_;
  bool ok_ = false;
};

TEST(Threads, LearningWorkerRunsAlongsideAClosedLoopControlThreadAndAReader) {
  DatabaseBuilder empty(base_data());
  const DatabaseData base = empty.finish();
  const MpcProblem& p = base.problem;
  LearningOptions opt;
  opt.max_table_entries = 12;  // evictions, renumbering and stale records on the way
  opt.miss_capacity = 64;
  opt.transition_capacity = 512;
  opt.publish_interval = std::chrono::milliseconds(5);
  std::string err;
  auto lc = LearningController::create(base, opt, &err);
  ASSERT_TRUE(lc) << err;

  // A reader thread: what a logger writing artifacts back would do.
  std::atomic<bool> done{false};
  std::atomic<long> snapshots_read{0};
  std::thread reader([&] {
    while (!done.load()) {
      const std::shared_ptr<const Database> db = lc->snapshot();
      long entries = 0;
      for (const ControllerTableData& tb : db->data().tables) entries += tb.entries();
      EXPECT_LE(lc->statistics().largest_table_published, 12u);
      EXPECT_GE(entries, 0);
      snapshots_read.fetch_add(1);
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });

  // The control thread flies the plant in closed loop with the learning controller's
  // command: fallback commands while it misses, database commands once it has learned.
  const OuterLoopModel model;
  const double period = 0.01;
  const DiscreteAffineModel plant = discretize(model, Vec::Zero(6), Vec::Zero(3), period);
  const CircleTrajectory circle(2.0, 2.0, 1.0, 20.0);
  const BackAndForthLine line_x(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.5, 20.0);
  const BackAndForthLine line_y(Vec3(0, 0, 1), Vec3(0, -3, 1), 1.2, 20.0);
  const compiler::Trajectory* legs[] = {&line_x, &circle, &line_y, &circle};
  ExactMpc exact(p);
  ASSERT_TRUE(exact.ok());
  MpcParameters params = MpcParameters::nominal(p);
  Vec x = start(0, 0, 1), u0(3), truth(3);
  const int ticks_per_leg = 1000;
  long hits = 0, misses = 0, unchecked = 0;
  double worst = 0.0;
  for (const compiler::Trajectory* leg : legs) {
    for (int k = 0; k < ticks_per_leg; ++k) {
      const double t = k * period;
      compiler::outer_loop_parameters(p, x, *leg, t, params);
      const QueryResult r = lc->query(params, QueryOptions{}, u0);
      ASSERT_NE(r.status, QueryStatus::kRejectedInput);
      ASSERT_TRUE(u0.allFinite());
      if (r.status == QueryStatus::kDatabase) {
        ++hits;
        if (exact.first_input(params, truth))
          worst = std::max(worst, (u0 - truth).cwiseAbs().maxCoeff());
        else
          ++unchecked;
      } else {
        ++misses;
      }
      x = plant.A * x + plant.B * u0;
    }
  }
  done.store(true);
  reader.join();
  const LearningStatistics s = lc->statistics();
  lc->stop();

  EXPECT_LT(worst, 1e-8) << "every database answer is the exact MPC command";
  EXPECT_EQ(unchecked, 0);
  EXPECT_GT(hits, 0);
  EXPECT_EQ(s.queries, static_cast<std::uint64_t>(hits + misses));
  EXPECT_EQ(s.misses_queued + s.misses_dropped, static_cast<std::uint64_t>(misses));
  EXPECT_EQ(s.transitions_queued + s.transitions_dropped, static_cast<std::uint64_t>(3 * hits));
  EXPECT_GE(s.snapshots_published, 1u);
  EXPECT_GE(s.snapshots_adopted, 1u);
  EXPECT_LE(s.largest_table_published, 12u);
  EXPECT_EQ(s.publish_failures, 0u);
  EXPECT_GT(snapshots_read.load(), 0);
  RecordProperty("coverage",
                 std::to_string(static_cast<double>(hits) / static_cast<double>(hits + misses)));
}

TEST(Threads, DestroyingALearningControllerWithABusyWorkerJoinsCleanly) {
  DatabaseBuilder empty(base_data());
  const DatabaseData base = empty.finish();
  const ClosedLoopResult flight = fly(
      base.problem, BackAndForthLine(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.5, 20.0), start(0, 0, 1), 600);
  for (int round = 0; round < 5; ++round) {
    std::string err;
    auto lc = LearningController::create(base, LearningOptions{}, &err);
    ASSERT_TRUE(lc) << err;
    Vec u0(3);
    for (const MpcParameters& q : flight.parameters) lc->query(q, QueryOptions{}, u0);
    // Destroyed with misses queued and, likely, a build in progress.
  }
}

}  // namespace
}  // namespace epc
