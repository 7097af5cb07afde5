// Exploration (report Alg. 3): the parallel, merged exploration against a plain
// sequential run of Alg. 3; independence of the thread count and batch size; checkpoint
// and resume; stop criteria; absorb() as the merge of databases.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <map>

#include "epc/compiler/explore/checkpoint.hpp"
#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/exploration.hpp"
#include "epc/db/builder.hpp"
#include "epc/qp/dual_active_set.hpp"
#include "support/flights.hpp"

namespace epc::compiler {
namespace {

ExplorationSettings small_settings() {
  ExplorationSettings st;
  st.flight.settle_time = 0.5;
  st.flight.initial_position_offset = 0.3;
  st.flight.initial_velocity_offset = 0.5;
  st.seed = 7;
  return st;
}

void expect_same_tables(const DatabaseData& a, const DatabaseData& b) {
  ASSERT_EQ(a.tables.size(), b.tables.size());
  for (std::size_t t = 0; t < a.tables.size(); ++t) {
    const ControllerTableData &x = a.tables[t], &y = b.tables[t];
    EXPECT_EQ(x.active_offsets, y.active_offsets) << "table " << t;
    EXPECT_EQ(x.active_rows, y.active_rows) << "table " << t;
    EXPECT_EQ(x.matrices, y.matrices) << "table " << t;
    EXPECT_EQ(x.witness_theta, y.witness_theta) << "table " << t;
    EXPECT_EQ(x.witness_bounds, y.witness_bounds) << "table " << t;
    EXPECT_EQ(x.witness_block, y.witness_block) << "table " << t;
    EXPECT_EQ(x.visits, y.visits) << "table " << t;
    EXPECT_EQ(x.phi_from, y.phi_from) << "table " << t;
    EXPECT_EQ(x.phi_to, y.phi_to) << "table " << t;
    EXPECT_EQ(x.phi_count, y.phi_count) << "table " << t;
    EXPECT_EQ(x.omega, y.omega) << "table " << t;
    EXPECT_EQ(x.cold_order, y.cold_order) << "table " << t;
  }
}

DatabaseData explore(const ExplorationSettings& st, int threads, int batch, int count = 8) {
  Exploration ex(test::base_data(), test::small_source(count), double_integrator_plants(0.01), st);
  while (ex.step(threads, batch)) {
  }
  return ex.finish();
}

// Alg. 3 written out sequentially: one builder, every tick observed in trajectory order,
// a miss whenever observe() adds an entry. The independent truth for the merged run.
struct Sequential {
  DatabaseData data;
  long misses = 0, ticks = 0;
};
Sequential sequential_alg3(const ExplorationSettings& st, int count) {
  const DatabaseData base = test::base_data();
  DatabaseBuilder builder(base);
  const CondensedMpc mpc(base.problem);
  DualActiveSetQp qp(mpc.n(), mpc.m());
  EXPECT_TRUE(qp.setup(mpc.H(), mpc.Gamma()));
  const TrajectorySource src = test::small_source(count);
  const auto plants = double_integrator_plants(0.01);
  Sequential out;
  for (int i = 0; i < count; ++i) {
    const auto traj = src.make(i);
    const std::uint64_t stream = mix_stream(st.seed, static_cast<std::uint64_t>(i));
    const auto plant = plants->make(stream);
    Vec3 p0, v0;
    initial_state(*traj, st.flight, stream, p0, v0);
    plant->reset(p0, v0, 0.0);
    builder.break_chain();
    MpcParameters th = MpcParameters::nominal(base.problem);
    Vec h(mpc.n()), g(mpc.m()), x(6);
    std::vector<int> warm;
    const long ticks = flight_ticks(*traj, st.flight, 0.01);
    for (long k = 0; k < ticks; ++k) {
      plant->estimate(x);
      outer_loop_parameters(base.problem, x, *traj, 0.01 * static_cast<double>(k), th);
      mpc.linear_term(th, h);
      mpc.bounds(th, g);
      EXPECT_EQ(qp.solve(h, g, IndexSpan{warm.data(), static_cast<int>(warm.size())}),
                QpStatus::kOptimal);
      warm.assign(qp.active_set().begin(), qp.active_set().end());
      out.misses += builder.observe(th, qp.active_set()) > 0 ? 1 : 0;
      const ReferenceSample level;  // yaw 0, as the plant was reset
      plant->apply(PlantCommand{qp.solution().head<3>(), base.problem.dt, &level});
    }
    out.ticks += ticks;
  }
  out.data = builder.finish();
  return out;
}

double stat(const DatabaseData& d, const std::string& key) {
  for (const auto& s : d.statistics)
    if (s.first == key) return s.second;
  ADD_FAILURE() << "no statistic " << key;
  return -1;
}

TEST(Exploration, MergedFlightsEqualSequentialAlg3) {
  const ExplorationSettings st = small_settings();
  const Sequential seq = sequential_alg3(st, 8);
  const DatabaseData merged = explore(st, 2, 3);
  expect_same_tables(seq.data, merged);
  EXPECT_EQ(stat(merged, "exploration.misses"), static_cast<double>(seq.misses));
  EXPECT_EQ(stat(merged, "exploration.ticks"), static_cast<double>(seq.ticks));
  long entries = 0;
  for (const auto& t : merged.tables) entries += t.entries();
  EXPECT_GT(entries, 5);
  EXPECT_LE(seq.misses, entries);  // a miss adds at least one entry
}

TEST(Exploration, IndependentOfThreadsAndBatch) {
  const ExplorationSettings st = small_settings();
  const DatabaseData one = explore(st, 1, 1);
  const DatabaseData two = explore(st, 2, 5);
  const DatabaseData four = explore(st, 4, 8);
  expect_same_tables(one, two);
  expect_same_tables(one, four);
  EXPECT_EQ(one.statistics, two.statistics);
  EXPECT_EQ(one.statistics, four.statistics);
}

TEST(Exploration, SeedChangesTheFlights) {
  ExplorationSettings a = small_settings(), b = small_settings();
  b.seed = 8;
  const DatabaseData da = explore(a, 2, 4), db = explore(b, 2, 4);
  EXPECT_NE(da.tables[0].witness_theta, db.tables[0].witness_theta);
}

TEST(Exploration, CheckpointResumeEqualsUninterrupted) {
  const ExplorationSettings st = small_settings();
  const DatabaseData full = explore(st, 2, 2);
  const std::string path =
      (std::filesystem::temp_directory_path() / "epc_test_exploration.ckpt").string();
  {
    Exploration ex(test::base_data(), test::small_source(8), double_integrator_plants(0.01), st);
    ASSERT_TRUE(ex.step(2, 3));
    ExplorationState s = ex.state();
    s.config_digest = 1234;
    std::string error;
    ASSERT_TRUE(save_checkpoint(path, s, &error)) << error;
  }
  ExplorationState loaded;
  std::string error;
  ASSERT_TRUE(load_checkpoint(path, &loaded, &error)) << error;
  EXPECT_EQ(loaded.config_digest, 1234u);
  EXPECT_EQ(loaded.next, 3);
  Exploration ex(test::base_data(), test::small_source(8), double_integrator_plants(0.01), st);
  ASSERT_EQ(ex.resume(loaded), "");
  while (ex.step(1, 4)) {
  }
  const DatabaseData resumed = ex.finish();
  expect_same_tables(full, resumed);
  EXPECT_EQ(full.statistics, resumed.statistics);
  std::remove(path.c_str());
}

TEST(Exploration, DamagedCheckpointIsRejectedByName) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "epc_test_damaged.ckpt").string();
  Exploration ex(test::base_data(), test::small_source(2), double_integrator_plants(0.01),
                 small_settings());
  ex.step(1, 1);
  std::string error;
  ASSERT_TRUE(save_checkpoint(path, ex.state(), &error)) << error;
  {  // flip one byte of the payload
    std::FILE* f = std::fopen(path.c_str(), "r+b");
    ASSERT_NE(f, nullptr);
    std::fseek(f, -20, SEEK_END);
    const int c = std::fgetc(f);
    std::fseek(f, -20, SEEK_END);
    std::fputc(c == '1' ? '2' : '1', f);
    std::fclose(f);
  }
  ExplorationState s;
  EXPECT_FALSE(load_checkpoint(path, &s, &error));
  EXPECT_NE(error.find(path), std::string::npos);
  EXPECT_NE(error.find("digest"), std::string::npos);
  std::filesystem::resize_file(path, 40);
  EXPECT_FALSE(load_checkpoint(path, &s, &error));
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  EXPECT_FALSE(load_checkpoint(path + ".missing", &s, &error));
  std::remove(path.c_str());
}

long entries_after(const DatabaseData& d, int n) {
  long e = 0;
  for (std::size_t t = 0; t < d.tables.size(); ++t)
    e += static_cast<long>(
        stat(d, "saturation.table" + std::to_string(t) + ".after_" + std::to_string(n)));
  return e;
}

TEST(Exploration, StopsOnDatabaseSizeAndCoverage) {
  const DatabaseData unbounded = explore(small_settings(), 2, 4);
  ExplorationSettings st = small_settings();
  int n = 2;  // the first trajectory after the first that adds entries
  while (n < 8 && entries_after(unbounded, n) == entries_after(unbounded, n - 1)) ++n;
  ASSERT_LT(n, 8);
  st.max_controllers = entries_after(unbounded, n);
  Exploration ex(test::base_data(), test::small_source(8), double_integrator_plants(0.01), st);
  while (ex.step(2, 4)) {
  }
  EXPECT_EQ(ex.progress().done, n);
  EXPECT_EQ(stat(ex.finish(), "exploration.stopped_on_size"), 1.0);

  // Flying the same trajectory again finds nothing new: once the window (one flight long)
  // holds only the second flight, its coverage is 100 % and exploration stops.
  ExplorationSettings rep = small_settings();
  rep.flight.initial_position_offset = rep.flight.initial_velocity_offset = 0;
  rep.target_coverage = 0.999;
  TrajectorySource same = test::small_source(6);
  same.make = [](int) { return std::make_unique<CircleTrajectory>(1.5, 1.5, 1.0, 4.0); };
  rep.coverage_window = flight_ticks(*same.make(0), rep.flight, 0.01);
  Exploration again(test::base_data(), same, double_integrator_plants(0.01), rep);
  while (again.step(1, 1)) {
  }
  EXPECT_EQ(again.progress().done, 2);
  EXPECT_DOUBLE_EQ(again.progress().window_coverage, 1.0);
  EXPECT_EQ(stat(again.finish(), "exploration.stopped_on_coverage"), 1.0);
}

TEST(Exploration, FinalPruneKeepsTheMostVisited) {
  ExplorationSettings st = small_settings();
  const DatabaseData full = explore(st, 2, 4);
  st.max_per_table = 4;
  const DatabaseData pruned = explore(st, 2, 4);
  for (std::size_t t = 0; t < pruned.tables.size(); ++t) {
    const auto& P = pruned.tables[t];
    const auto& F = full.tables[t];
    EXPECT_LE(P.entries(), 4);
    if (F.entries() <= 4) continue;
    // Every kept entry is visited at least as often as every dropped one.
    const int per = F.symmetric() ? 2 : 1;
    auto visits = [&](const ControllerTableData& tb, int64_t e) {
      int64_t v = 0;
      for (int k = 0; k < per; ++k) v += tb.visits[static_cast<std::size_t>(per * e + k)];
      return v;
    };
    int64_t min_kept = INT64_MAX;
    for (int64_t e = 0; e < P.entries(); ++e) min_kept = std::min(min_kept, visits(P, e));
    std::vector<int64_t> all;
    for (int64_t e = 0; e < F.entries(); ++e) all.push_back(visits(F, e));
    std::sort(all.rbegin(), all.rend());
    EXPECT_GE(min_kept, all[3]) << "table " << t;
  }
}

TEST(Exploration, AbsorbIsAUnionWithSummedCounts) {
  const ExplorationSettings st = small_settings();
  const DatabaseData a = explore(st, 2, 4, 4);
  ExplorationSettings other = st;
  other.seed = 99;
  const DatabaseData b = explore(other, 2, 4, 4);
  DatabaseBuilder m(a, true);
  std::vector<std::vector<int>> map;
  ASSERT_EQ(m.absorb(b, &map), "");
  const DatabaseData u = m.finish();
  for (std::size_t t = 0; t < u.tables.size(); ++t) {
    int64_t va = 0, vb = 0, vu = 0;
    for (auto v : a.tables[t].visits) va += v;
    for (auto v : b.tables[t].visits) vb += v;
    for (auto v : u.tables[t].visits) vu += v;
    EXPECT_EQ(vu, va + vb);
    EXPECT_GE(u.tables[t].entries(), std::max(a.tables[t].entries(), b.tables[t].entries()));
    EXPECT_LE(u.tables[t].entries(), a.tables[t].entries() + b.tables[t].entries());
    // Absorbing a database into itself adds no entry and doubles every count.
    DatabaseBuilder self(a, true);
    ASSERT_EQ(self.absorb(a), "");
    const DatabaseData d = self.finish();
    EXPECT_EQ(d.tables[t].entries(), a.tables[t].entries());
    for (std::size_t i = 0; i < d.tables[t].phi_count.size(); ++i)
      EXPECT_EQ(d.tables[t].phi_count[i], 2 * a.tables[t].phi_count[i]);
  }
  // Another block structure is refused by name, and nothing changes.
  DatabaseData wrong = a;
  wrong.tables.pop_back();
  DatabaseBuilder w(a, true);
  EXPECT_NE(w.absorb(wrong).find("tables"), std::string::npos);
  EXPECT_EQ(w.entries(), DatabaseBuilder(a, true).entries());
}

TEST(Exploration, MergedShardsHoldTheFullBuildsSetsAndCounts) {
  const ExplorationSettings st = small_settings();
  const DatabaseData full = explore(st, 2, 4);
  DatabaseBuilder merged(test::base_data());
  for (int shard = 0; shard < 3; ++shard) {
    ExplorationSettings s = st;
    s.shard_index = shard;
    s.shard_count = 3;
    ASSERT_EQ(merged.absorb(explore(s, 2, 4)), "");
  }
  const DatabaseData m = merged.finish();
  // Same active sets with the same visits per oriented controller, and the same Phi, up to
  // the order in which entries were first met (the witnesses differ: first seen elsewhere).
  for (std::size_t t = 0; t < full.tables.size(); ++t) {
    const ControllerTableData &F = full.tables[t], &M = m.tables[t];
    ASSERT_EQ(F.entries(), M.entries()) << "table " << t;
    auto rows_of = [](const ControllerTableData& tb, int64_t e) {
      return std::vector<int32_t>(
          tb.active_rows.begin() + tb.active_offsets[static_cast<std::size_t>(e)],
          tb.active_rows.begin() + tb.active_offsets[static_cast<std::size_t>(e) + 1]);
    };
    const int per = F.symmetric() ? 2 : 1;
    std::map<std::vector<int32_t>, int64_t> in_m;
    for (int64_t e = 0; e < M.entries(); ++e) in_m[rows_of(M, e)] = e;
    std::vector<int> o_map(static_cast<std::size_t>(F.oriented()));
    for (int64_t e = 0; e < F.entries(); ++e) {
      const auto it = in_m.find(rows_of(F, e));
      ASSERT_NE(it, in_m.end()) << "table " << t << " entry " << e;
      for (int k = 0; k < per; ++k) {
        o_map[static_cast<std::size_t>(per * e + k)] = static_cast<int>(per * it->second + k);
        EXPECT_EQ(F.visits[static_cast<std::size_t>(per * e + k)],
                  M.visits[static_cast<std::size_t>(per * it->second + k)]);
      }
    }
    std::map<std::pair<int, int>, int64_t> phi_f, phi_m;
    for (std::size_t i = 0; i < F.phi_from.size(); ++i)
      phi_f[{o_map[static_cast<std::size_t>(F.phi_from[i])],
             o_map[static_cast<std::size_t>(F.phi_to[i])]}] = F.phi_count[i];
    for (std::size_t i = 0; i < M.phi_from.size(); ++i)
      phi_m[{M.phi_from[i], M.phi_to[i]}] = M.phi_count[i];
    EXPECT_EQ(phi_f, phi_m) << "table " << t;
  }
}

TEST(Exploration, EvaluationOfTheExploredSetHitsAndMatchesTheQp) {
  ExplorationSettings st = small_settings();
  st.flight.initial_position_offset = st.flight.initial_velocity_offset = 0;
  const DatabaseData d = explore(st, 2, 4, 6);
  std::string error;
  const auto db = Database::create(d, &error);
  ASSERT_TRUE(db) << error;
  EvaluationOptions eo;
  eo.flight = st.flight;
  eo.threads = 2;
  const EvaluationResult r =
      evaluate_database(*db, test::small_source(6), *double_integrator_plants(0.01), eo);
  EXPECT_EQ(r.queries, stat(d, "exploration.ticks"));
  // The same flights again: every tick's active set is stored; only ties at region
  // boundaries may differ, and those are rare.
  EXPECT_GE(r.coverage(), 0.995);
  EXPECT_EQ(r.rejected, 0);
  EXPECT_GE(r.mean_candidates(), 1.0);
  eo.threads = 1;
  const EvaluationResult r1 =
      evaluate_database(*db, test::small_source(6), *double_integrator_plants(0.01), eo);
  EXPECT_EQ(r1.hits, r.hits);
  EXPECT_EQ(r1.candidates_per_hit, r.candidates_per_hit);
}

}  // namespace
}  // namespace epc::compiler

namespace {

// An evaluation of `n` flights of `queries` ticks each with the given hits.
epc::compiler::EvaluationResult evaluation_of(const std::vector<long>& hits, long queries) {
  epc::compiler::EvaluationResult r;
  for (std::size_t k = 0; k < hits.size(); ++k) {
    epc::compiler::TrajectoryEvaluation t;
    t.name = "t" + std::to_string(k);
    t.queries = queries;
    t.hits = hits[k];
    r.queries += t.queries;
    r.hits += t.hits;
    r.trajectories.push_back(t);
  }
  return r;
}

}  // namespace

TEST(CoverageInterval, IdenticalTrajectoriesGiveAPoint) {
  const auto r = evaluation_of(std::vector<long>(20, 990), 1000);
  const auto ci = epc::compiler::coverage_interval(r);
  EXPECT_EQ(ci.trajectories, 20);
  EXPECT_EQ(ci.resamples, 2000);
  EXPECT_DOUBLE_EQ(ci.low, 0.99);
  EXPECT_DOUBLE_EQ(ci.high, 0.99);
}

TEST(CoverageInterval, ContainsTheEstimateAndIsDeterministic) {
  std::vector<long> hits;
  for (int k = 0; k < 30; ++k) hits.push_back(900 + (k * 37) % 100);
  const auto r = evaluation_of(hits, 1000);
  const auto a = epc::compiler::coverage_interval(r);
  const auto b = epc::compiler::coverage_interval(r);
  EXPECT_LT(a.low, r.coverage());
  EXPECT_GT(a.high, r.coverage());
  EXPECT_EQ(a.low, b.low);
  EXPECT_EQ(a.high, b.high);
  // Another seed draws other resamples: the ends move, but only a little.
  const auto c = epc::compiler::coverage_interval(r, 2000, 0.95, 7);
  EXPECT_NE(a.low, c.low);
  EXPECT_NEAR(a.low, c.low, 0.005);
}

TEST(CoverageInterval, WidensWhenOneTrajectoryIsMuchWorse) {
  std::vector<long> hits(20, 990);
  hits[3] = 995;
  hits[11] = 985;
  const auto even = epc::compiler::coverage_interval(evaluation_of(hits, 1000));
  hits[7] = 400;
  const auto r = evaluation_of(hits, 1000);
  const auto worse = epc::compiler::coverage_interval(r);
  EXPECT_GT(worse.high - worse.low, 10 * (even.high - even.low));
  EXPECT_LE(worse.low, r.coverage());
  EXPECT_GE(worse.high, r.coverage());
  // Ticks as independent samples would give about +-0.2 %; the flights give far more.
  EXPECT_GT(worse.high - worse.low, 0.02);
}

TEST(CoverageInterval, EmptyEvaluationIsZero) {
  const auto ci = epc::compiler::coverage_interval(epc::compiler::EvaluationResult{});
  EXPECT_EQ(ci.trajectories, 0);
  EXPECT_EQ(ci.low, 0.0);
  EXPECT_EQ(ci.high, 0.0);
}
