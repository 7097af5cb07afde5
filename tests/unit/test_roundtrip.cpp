// A database written to an artifact and loaded again answers every query of a seeded
// set bitwise identically, and a database grown online can be written back and reloaded.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/learning.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/db/query.hpp"
#include "epc/io/artifact.hpp"

namespace epc {
namespace {

using namespace epc::compiler;

DatabaseData base_data() {
  const ProjectConfig cfg = load_project_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  DatabaseData d = database_data(cfg.vehicle, cfg.problem);
  d.name = "outer";
  return d;
}

ClosedLoopResult fly(const MpcProblem& p, const Trajectory& t, double x, double y, int steps) {
  ClosedLoopOptions o;
  o.steps = steps;
  o.control_period = 0.01;
  Vec x0 = Vec::Zero(6);
  x0 << x, y, 1, 0, 0, 0;
  return run_outer_loop_mpc(p, t, x0, o);
}

// Held-out ticks plus seeded perturbations of them (some leave the database's regions).
std::vector<MpcParameters> query_set(const MpcProblem& p) {
  const ClosedLoopResult r = fly(p, CircleTrajectory(1.6, 1.8, 1.0, 20, 0.2, 0.1), 1.8, 0.1, 600);
  std::vector<MpcParameters> out = r.parameters;
  std::mt19937 rng(42);
  std::normal_distribution<double> n(0.0, 0.3);
  for (std::size_t k = 0; k < r.parameters.size(); k += 3) {
    MpcParameters q = r.parameters[k];
    for (Index i = 0; i < q.r.size(); ++i) q.r(i) += n(rng);
    out.push_back(q);
  }
  return out;
}

std::string temp_path(const char* name) {
  return ::testing::TempDir() + name;
}

TEST(RoundTrip, LoadedDatabaseAnswersBitwiseIdentically) {
  DatabaseBuilder b(base_data());
  const MpcProblem p = b.finish().problem;
  for (const auto& r :
       {fly(p, CircleTrajectory(2, 2, 1, 20), 2, 0, 1000),
        fly(p, BackAndForthLine(Vec3(0, 0, 1), Vec3(3, 1, 0), 1.4, 20), 0, 0, 1000)}) {
    b.break_chain();
    for (std::size_t k = 0; k < r.parameters.size(); ++k)
      b.observe(r.parameters[k],
                IndexSpan{r.active_sets[k].data(), static_cast<int>(r.active_sets[k].size())});
  }
  const DatabaseData built = b.finish();
  const std::string path = temp_path("roundtrip.h5");
  std::string err;
  ASSERT_TRUE(io::write_artifact(path, {built}, &err)) << err;
  io::LoadOptions lo;
  lo.expected_hash = problem_hash(built);
  io::LoadResult loaded = io::read_artifact(path, lo);
  ASSERT_TRUE(loaded.ok) << loaded.error;
  ASSERT_EQ(loaded.databases.size(), 1u);
  auto original = Database::create(built, &err);
  ASSERT_TRUE(original) << err;
  auto reloaded = Database::create(std::move(loaded.databases[0]), &err);
  ASSERT_TRUE(reloaded) << err;

  QueryWorkspace wa(*original), wb(*reloaded);
  Vec ua(3), ub(3);
  int hits = 0, misses = 0;
  for (const MpcParameters& q : query_set(p)) {
    const QueryResult ra = wa.query(q, QueryOptions{}, ua);
    const QueryResult rb = wb.query(q, QueryOptions{}, ub);
    ASSERT_EQ(ra.status, rb.status);
    ASSERT_EQ(ra.candidates_checked, rb.candidates_checked);
    ASSERT_EQ(wa.controllers(), wb.controllers());
    ASSERT_EQ(std::memcmp(ua.data(), ub.data(), 3 * sizeof(double)), 0);
    (ra.status == QueryStatus::kDatabase ? hits : misses)++;
  }
  EXPECT_GT(hits, 300);
  EXPECT_GT(misses, 0) << "the set should exercise the fallback as well";
  std::remove(path.c_str());
}

TEST(RoundTrip, AGrownDatabaseIsWrittenBackAndReloaded) {
  std::string err;
  LearningOptions lo;
  auto learner = LearningController::create(DatabaseBuilder(base_data()).finish(), lo, &err);
  ASSERT_TRUE(learner) << err;
  const MpcProblem p = learner->database().data().problem;
  const ClosedLoopResult r = fly(p, CircleTrajectory(2, 2, 1, 20), 2, 0, 600);
  Vec u0(3);
  for (int pass = 0; pass < 2; ++pass) {
    for (const MpcParameters& q : r.parameters) learner->query(q, QueryOptions{}, u0);
    ASSERT_TRUE(learner->flush(std::chrono::milliseconds(20000)));
  }
  const std::shared_ptr<const Database> grown = learner->snapshot();
  ASSERT_GT(grown->controllers(), 5);
  const std::string path = temp_path("grown.h5");
  ASSERT_TRUE(io::write_artifact(path, {grown->data()}, &err)) << err;
  io::LoadResult loaded = io::read_artifact(path);
  ASSERT_TRUE(loaded.ok) << loaded.error;
  auto reloaded = Database::create(std::move(loaded.databases[0]), &err);
  ASSERT_TRUE(reloaded) << err;
  EXPECT_EQ(reloaded->controllers(), grown->controllers());
  QueryWorkspace ws(*reloaded);
  int hits = 0;
  for (std::size_t k = 0; k < r.parameters.size(); ++k) {
    if (ws.query(r.parameters[k], QueryOptions{}, u0).status != QueryStatus::kDatabase) continue;
    ++hits;
    EXPECT_LT((u0 - r.commands[k]).cwiseAbs().maxCoeff(), 1e-8) << "tick " << k;
  }
  EXPECT_GT(hits, 550) << "the grown database covers the flight it learned";
  std::remove(path.c_str());
}

}  // namespace
}  // namespace epc
