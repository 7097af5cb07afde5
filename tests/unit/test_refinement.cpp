// Miss-driven refinement (explore/refinement.hpp) and the table budget: a gap planted by
// withholding a family from training is closed on held-out members of that family; the
// loop is independent of the thread count; restart windows and restart points; budgets in
// entries and bytes against the artifact's real size; a grown database keeps every entry;
// replays flown as slices and summarized (a cluster build's ranks) equal the whole replay.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>

#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/flight_wire.hpp"
#include "epc/compiler/explore/refinement.hpp"
#include "epc/compiler/explore/table_budget.hpp"
#include "epc/compiler/sim/simulator.hpp"
#include "epc/compiler/trajectory_window.hpp"
#include "epc/io/artifact.hpp"
#include "support/flights.hpp"

namespace epc::compiler {
namespace {

// Circles only: they meet the velocity bound, but not the lag a figure eight builds up.
TrajectorySource slow_training() {
  TrajectoryFamilySpec s;
  s.kind = TrajectoryKind::kCircle;
  s.count = 6;
  s.seed = 11;
  s.radius = Range{1.0, 3.0};
  s.speed = Range{0.5, 2.5};
  s.height = Range{1.0, 2.0};
  s.duration = 5;
  return interleave({TrajectoryFamily(s)});
}

// The withheld family: fast figure eights past the 1.65 m/s bound (the vehicle lags).
TrajectoryFamily fast_lemniscates(std::uint64_t seed, int count) {
  TrajectoryFamilySpec s;
  s.kind = TrajectoryKind::kLemniscate;
  s.count = count;
  s.seed = seed;
  s.size = Range{2.0, 4.0};
  s.period = Range{5.0, 7.0};
  s.height = Range{1.0, 2.0};
  s.duration = 8;
  return TrajectoryFamily(s);
}

FlightOptions start_offsets() {
  FlightOptions f;
  f.settle_time = 0.5;
  f.initial_position_offset = 0.3;
  f.initial_velocity_offset = 0.3;
  return f;
}

DatabaseData trained(const DatabaseData& base) {
  ExplorationSettings st;
  st.flight = start_offsets();
  st.seed = 3;
  Exploration ex(base, slow_training(), double_integrator_plants(0.01), st);
  while (ex.step(2, 8)) {
  }
  return ex.explored();
}

RefinementSettings planted_gap_settings() {
  RefinementSettings r;
  r.validation = {fast_lemniscates(501, 3)};
  r.validation_flight = start_offsets();
  r.validation_seed = 17;
  r.target_coverage = 0.999;
  r.max_rounds = 4;
  r.max_restarts = 60;
  r.perturbations = 2;
  r.restart_duration = 1.5;
  r.restart_spacing = 0.3;
  return r;
}

// The trained database refined on the withheld family: dozens of entries per table.
DatabaseData rich(const DatabaseData& base) {
  RefinementSettings rs = planted_gap_settings();
  rs.max_rounds = 2;
  return refine(base, trained(base), rs, TableBudget{}, *double_integrator_plants(0.01),
                start_offsets(), 3, 2)
      .explored;
}

double coverage_on(const DatabaseData& d, const TrajectoryFamily& family, const FlightOptions& f) {
  std::string error;
  const auto db = Database::create(d, &error);
  EXPECT_TRUE(db) << error;
  EvaluationOptions eo;
  eo.flight = f;
  eo.seed = 29;
  eo.threads = 2;
  return evaluate_database(*db, interleave({family}), *double_integrator_plants(0.01), eo)
      .coverage();
}

long entries(const DatabaseData& d) {
  long e = 0;
  for (const auto& t : d.tables) e += static_cast<long>(t.entries());
  return e;
}

TEST(Refinement, ClosesAPlantedGapOnHeldOutMembersOfTheWithheldFamily) {
  const DatabaseData base = test::base_data();
  const DatabaseData before = trained(base);
  // Held-out members of the withheld family: other seeds than the validation's.
  const TrajectoryFamily test_set = fast_lemniscates(907, 3);
  const double gap = coverage_on(before, test_set, start_offsets());
  ASSERT_LT(gap, 0.99) << "the training set already covers the withheld family: no gap planted";
  std::printf("planted gap: coverage %.4f before refinement\n", gap);

  const RefinementSettings rs = planted_gap_settings();
  const auto plants = double_integrator_plants(0.01);
  const RefinementResult r =
      refine(base, before, rs, TableBudget{}, *plants, start_offsets(), 3, 2);
  ASSERT_GE(r.rounds.size(), 2u);
  EXPECT_LT(r.rounds.front().coverage(), rs.target_coverage);
  EXPECT_TRUE(r.target_met) << "validation coverage after " << r.rounds.size() - 1
                            << " rounds: " << r.rounds.back().coverage();
  long added = 0;
  for (const RefinementRound& round : r.rounds) added += round.added;
  EXPECT_EQ(entries(r.explored), entries(before) + added);
  EXPECT_GT(added, 0);
  // The independent measure: members of the family the loop never flew.
  const double closed = coverage_on(r.final.data, test_set, start_offsets());
  EXPECT_GT(closed, 0.99) << "before refinement " << gap;
  EXPECT_LT(1.0 - closed, 0.2 * (1.0 - gap)) << "misses should fall by 5x at least";
  std::printf("after %zu rounds: %.4f (%ld controllers added)\n", r.rounds.size() - 1, closed,
              added);
}

TEST(Refinement, IndependentOfTheThreadCount) {
  const DatabaseData base = test::base_data();
  const DatabaseData before = trained(base);
  RefinementSettings rs = planted_gap_settings();
  rs.max_rounds = 1;
  const auto plants = double_integrator_plants(0.01);
  const RefinementResult one =
      refine(base, before, rs, TableBudget{}, *plants, start_offsets(), 5, 1);
  const RefinementResult three =
      refine(base, before, rs, TableBudget{}, *plants, start_offsets(), 5, 3);
  ASSERT_EQ(one.explored.tables.size(), three.explored.tables.size());
  for (std::size_t t = 0; t < one.explored.tables.size(); ++t) {
    const auto &a = one.explored.tables[t], &b = three.explored.tables[t];
    EXPECT_EQ(a.active_rows, b.active_rows);
    EXPECT_EQ(a.matrices, b.matrices);
    EXPECT_EQ(a.witness_theta, b.witness_theta);
    EXPECT_EQ(a.visits, b.visits);
    EXPECT_EQ(a.phi_count, b.phi_count);
  }
  EXPECT_GT(one.rounds.front().ticks, 0);
  EXPECT_EQ(one.rounds.front().hits, three.rounds.front().hits);
}

TEST(TrajectoryWindow, IsTheBaseShiftedAndScaledInTime) {
  auto base = std::make_shared<LemniscateTrajectory>(3.0, 6.0, 1.5, 20.0);
  const double start = 2.3, scale = 1.2, h = 1e-5;
  const TrajectoryWindow w(base, start, 4.0, scale);
  EXPECT_EQ(w.duration(), 4.0);
  for (double t : {0.0, 0.7, 3.1}) {
    const ReferenceSample a = w.sample(t), b = base->sample(start + scale * t);
    EXPECT_LT((a.p - b.p).norm(), 1e-15);
    // The derivatives of the window by central differences of its own positions.
    const ReferenceSample m = w.sample(t - h), p = w.sample(t + h);
    EXPECT_LT((a.v - (p.p - m.p) / (2 * h)).norm(), 1e-6);
    EXPECT_LT((a.a - (p.v - m.v) / (2 * h)).norm(), 1e-6);
    EXPECT_LT((a.j - (p.a - m.a) / (2 * h)).norm(), 1e-5);
    EXPECT_LT((a.s - (p.j - m.j) / (2 * h)).norm(), 1e-4);
  }
  EXPECT_THROW(TrajectoryWindow(base, 0, 1, 0.0), std::invalid_argument);
  EXPECT_THROW(TrajectoryWindow(base, 0, 0, 1.0), std::invalid_argument);
}

TEST(RestartPoints, FirstMissOfEachRunSpacedAndThinnedEvenly) {
  TrajectoryLog log;
  for (int k = 0; k < 100; ++k) {
    log.t.push_back(0.01 * k);
    // misses at ticks 10-39 and 70-71
    const bool miss = (k >= 10 && k < 40) || (k >= 70 && k < 72);
    log.status.push_back(static_cast<int>(miss ? QueryStatus::kFallback : QueryStatus::kDatabase));
    log.position.push_back(Vec3(k, 0, 0));
    log.velocity.push_back(Vec3(0, k, 0));
  }
  const std::vector<RestartPoint> p = restart_points({log, log}, 0.095, 0);
  // per log: ticks 10, 20, 30 (0.1 s apart within the run) and 70
  ASSERT_EQ(p.size(), 8u);
  EXPECT_EQ(p[0].trajectory, 0);
  EXPECT_DOUBLE_EQ(p[0].p.x(), 10);
  EXPECT_DOUBLE_EQ(p[1].p.x(), 20);
  EXPECT_DOUBLE_EQ(p[3].v.y(), 70);
  EXPECT_EQ(p[4].trajectory, 1);
  const std::vector<RestartPoint> thin = restart_points({log, log}, 0.095, 4);
  ASSERT_EQ(thin.size(), 4u);
  EXPECT_DOUBLE_EQ(thin[1].p.x(), 30);  // every second one of the eight
  EXPECT_EQ(thin[2].trajectory, 1);
}

TEST(TableBudget, BytesAreTheArtifactsAndTheLargestFittingBoundIsChosen) {
  const DatabaseData base = test::base_data();
  DatabaseData d = rich(base);
  d.name = "outer_loop";
  const BudgetedDatabase all = apply_budget(d, TableBudget{});
  EXPECT_EQ(all.pruned, 0);
  std::string error;
  EXPECT_EQ(all.bytes, io::artifact_size({all.data}, &error)) << error;
  // Write it: the size is the file's.
  const std::string path = ::testing::TempDir() + "budget_" + std::to_string(::getpid()) + ".h5";
  ASSERT_TRUE(io::write_artifact(path, {all.data}, &error)) << error;
  EXPECT_EQ(all.bytes, std::filesystem::file_size(path));
  std::filesystem::remove(path);

  TableBudget one;
  one.max_per_table = 1;
  const std::uint64_t least = apply_budget(d, one).bytes;
  ASSERT_LT(least, all.bytes);
  TableBudget half;
  half.max_bytes = (least + all.bytes) / 2;
  const BudgetedDatabase b = apply_budget(d, half);
  EXPECT_TRUE(b.fits);
  EXPECT_LE(b.bytes, half.max_bytes);
  EXPECT_GT(b.pruned, 0);
  // One entry more per table would not fit (the bound is the largest).
  TableBudget more;
  more.max_per_table = b.per_table + 1;
  EXPECT_GT(apply_budget(d, more).bytes, half.max_bytes);

  TableBudget tiny;
  tiny.max_bytes = 4096;
  EXPECT_FALSE(apply_budget(d, tiny).fits);
}

TEST(TableBudget, KeptEntriesSurviveAnyBound) {
  const DatabaseData base = test::base_data();
  const DatabaseData d = rich(base);
  TableBudget b;
  b.max_per_table = 1;
  for (const auto& t : d.tables) b.keep_first.push_back(t.entries() / 2);
  const BudgetedDatabase r = apply_budget(d, b);
  for (std::size_t t = 0; t < d.tables.size(); ++t) {
    const auto &in = d.tables[t], &out = r.data.tables[t];
    ASSERT_EQ(out.entries(), std::min(in.entries(), b.keep_first[t] + 1));
    // The kept ones are the first ones, in order: the same active sets.
    for (std::int64_t e = 0; e < b.keep_first[t]; ++e)
      EXPECT_EQ(out.active_offsets[e + 1] - out.active_offsets[e],
                in.active_offsets[e + 1] - in.active_offsets[e]);
  }
}

TEST(SizeCurve, EachPointIsThePrunedDatabaseFlownAndItsArtifactSize) {
  const DatabaseData base = test::base_data();
  DatabaseData d = apply_budget(rich(base), TableBudget{}).data;
  d.name = "outer_loop";
  std::string error;
  const auto db = Database::create(d, &error);
  ASSERT_TRUE(db) << error;
  EvaluationOptions eo;
  eo.flight = start_offsets();
  eo.threads = 2;
  const TrajectorySource set = interleave({fast_lemniscates(907, 3)});
  const auto plants = double_integrator_plants(0.01);
  const EvaluationResult full = evaluate_database(*db, set, *plants, eo);
  const std::vector<SizePoint> curve = size_curve(d, set, *plants, eo, 4);
  ASSERT_GE(curve.size(), 3u);
  EXPECT_EQ(curve.front().hits, full.hits);
  EXPECT_EQ(curve.front().ticks, full.queries);
  for (std::size_t i = 1; i < curve.size(); ++i) {
    EXPECT_EQ(curve[i].per_table, curve[i - 1].per_table / 2);
    EXPECT_LT(curve[i].bytes, curve[i - 1].bytes);
    EXPECT_LT(curve[i].controllers, curve[i - 1].controllers);
  }
  // Heavy pruning loses coverage on a set that needs the rare controllers.
  EXPECT_LT(curve.back().coverage(), curve.front().coverage());
  // A point's bytes are the file's.
  TableBudget cut;
  cut.max_per_table = curve[1].per_table;
  DatabaseData small = apply_budget(d, cut).data;
  const std::string path = ::testing::TempDir() + "curve_" + std::to_string(::getpid()) + ".h5";
  ASSERT_TRUE(io::write_artifact(path, {small}, &error)) << error;
  EXPECT_EQ(curve[1].bytes, std::filesystem::file_size(path));
  std::filesystem::remove(path);
}

TEST(Kicks, ScheduleIsPoissonLikeAndBoundedAndDeterministic) {
  FlightOptions f;
  f.kick_interval = 2.0;
  f.kick_position = 0.7;
  f.kick_velocity = 1.3;
  KickSchedule a(f, 99), b(f, 99), c(f, 100);
  int n = 0, differ = 0;
  Vec3 dp, dv, dp2, dv2, dp3, dv3;
  for (int k = 0; k < 200000; ++k) {  // 2000 s at 100 Hz
    const double t = 0.01 * k;
    const bool ka = a.due(t, dp, dv), kb = b.due(t, dp2, dv2);
    ASSERT_EQ(ka, kb);
    if (c.due(t, dp3, dv3) != ka) ++differ;
    if (!ka) continue;
    ++n;
    EXPECT_EQ(dp, dp2);
    EXPECT_EQ(dv, dv2);
    EXPECT_LE(dp.cwiseAbs().maxCoeff(), 0.7);
    EXPECT_LE(dv.cwiseAbs().maxCoeff(), 1.3);
  }
  // About 1000 kicks in 2000 s (Poisson, sd ~32).
  EXPECT_GT(n, 850);
  EXPECT_LT(n, 1150);
  EXPECT_GT(differ, 0) << "another stream gives other kick times";
  FlightOptions none;
  KickSchedule z(none, 1);
  for (int k = 0; k < 1000; ++k) EXPECT_FALSE(z.due(0.01 * k, dp, dv));
}

TEST(Kicks, MoveTheVehicleWhereItIs) {
  const auto plants = double_integrator_plants(0.01);
  const auto p = plants->make(1);
  p->reset(Vec3(1, 2, 3), Vec3(0.5, 0, 0), 0.0);
  Vec before(6), after(6);
  p->truth(before);
  p->kick(Vec3(0.1, -0.2, 0.3), Vec3(1, 2, -1));
  p->truth(after);
  Vec expect(6);
  expect << 1.1, 1.8, 3.3, 1.5, 2, -1;
  EXPECT_LT((after - expect).norm(), 1e-15);

  // The rigid body: position and velocity move, attitude and time carry on.
  SimulatorOptions so;
  so.noise.position_std = 0.0;
  so.noise.velocity_std = 0.0;
  Simulator sim(load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml"), so);
  Vec x12 = Vec::Zero(12);
  x12(2) = 1.0;
  x12(6) = 0.1;  // rolled
  sim.reset(x12);
  sim.step_outer(Vec3(1, 0, 0), 0.0, 0.0);
  const Vec s0 = sim.state();
  const double t0 = sim.time();
  sim.kick(Vec3(0.5, 0, 0), Vec3(0, -1, 0));
  const Vec s1 = sim.state();
  EXPECT_DOUBLE_EQ(s1(0), s0(0) + 0.5);
  EXPECT_DOUBLE_EQ(s1(4), s0(4) - 1.0);
  EXPECT_EQ(s1.segment<6>(6), s0.segment<6>(6));
  EXPECT_EQ(sim.time(), t0);
  Vec est(6);
  sim.outer_estimate(est);
  EXPECT_LT((est - s1.head<6>()).norm(), 1e-12) << "the next estimate sees the moved state";
}

TEST(EvaluationSet, SharedSeedsAndLogsAreNamedAndTheDefaultSetsAreDisjoint) {
  TrajectoryFamilySpec circle;
  circle.kind = TrajectoryKind::kCircle;
  circle.count = 2;
  circle.seed = 5;
  TrajectoryFamilySpec other = circle;
  other.seed = 6;
  TrajectoryFamilySpec log;
  log.kind = TrajectoryKind::kCsv;
  log.count = 1;
  log.files = {EPC_SOURCE_DIR "/datasets/trajectories/synthetic_flight_20hz.csv"};
  TrajectoryFamilySpec log_again = log;
  // The same file by another path.
  log_again.files = {EPC_SOURCE_DIR
                     "/datasets/evaluation/../trajectories/synthetic_flight_20hz.csv"};
  const std::vector<std::string> shared = shared_references(
      {TrajectoryFamily(circle), TrajectoryFamily(log)},
      {TrajectoryFamily(other), TrajectoryFamily(circle), TrajectoryFamily(log_again)});
  ASSERT_EQ(shared.size(), 2u);
  EXPECT_EQ(shared[0], "circle seed 5");
  EXPECT_EQ(shared[1], log_again.files[0]);
  EXPECT_TRUE(shared_references({TrajectoryFamily(circle)}, {TrajectoryFamily(other)}).empty());
  EXPECT_EQ(describe_families({TrajectoryFamily(circle), TrajectoryFamily(log)}),
            "circle x2, csv x1");

  // The committed default: its estimate rests on references neither explored nor refined on.
  const BuildConfig cfg = load_build_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  ASSERT_TRUE(cfg.has_evaluation);
  ASSERT_TRUE(cfg.has_refinement);
  std::vector<TrajectoryFamily> seen = cfg.trajectories;
  seen.insert(seen.end(), cfg.refinement.validation.begin(), cfg.refinement.validation.end());
  EXPECT_TRUE(shared_references(seen, cfg.evaluation.trajectories).empty());
  // Nor the refinement on what was explored.
  EXPECT_TRUE(shared_references(cfg.trajectories, cfg.refinement.validation).empty());
}

TEST(FlightWire, ExperienceRoundTripsBitForBitAndMergesTheSame) {
  const DatabaseData base = test::base_data();
  ExperienceFlier flier(base);
  const auto plants = double_integrator_plants(0.01);
  const auto traj = fast_lemniscates(3, 1).make(0);
  const auto plant = plants->make(9);
  const FlightExperience f = flier.fly(*traj, *plant, start_offsets(), 9);
  ASSERT_GT(f.content.tables.size(), 0u);
  const std::string bytes = encode_flight(f);
  FlightExperience g;
  ASSERT_TRUE(decode_flight(bytes, base, g));
  EXPECT_EQ(g.first_tick, f.first_tick);
  EXPECT_EQ(g.failure_ticks, f.failure_ticks);
  EXPECT_EQ(g.ticks, f.ticks);
  EXPECT_EQ(g.qp_iterations, f.qp_iterations);
  EXPECT_EQ(g.max_abs_velocity, f.max_abs_velocity);
  EXPECT_EQ(g.tracking_sq_sum, f.tracking_sq_sum);
  ASSERT_EQ(g.content.tables.size(), f.content.tables.size());
  for (std::size_t t = 0; t < f.content.tables.size(); ++t) {
    EXPECT_EQ(g.content.tables[t].matrices, f.content.tables[t].matrices);
    EXPECT_EQ(g.content.tables[t].witness_theta, f.content.tables[t].witness_theta);
    EXPECT_EQ(g.content.tables[t].phi_count, f.content.tables[t].phi_count);
  }
  // Merged, the decoded flight builds the database the original does.
  DatabaseBuilder a(base), b(base);
  ASSERT_EQ(a.absorb(f.content), "");
  ASSERT_EQ(b.absorb(g.content), "");
  EXPECT_EQ(a.finish().tables[0].active_rows, b.finish().tables[0].active_rows);
  // Damaged bytes are refused, not misread.
  FlightExperience h;
  EXPECT_FALSE(decode_flight(bytes.substr(0, bytes.size() / 2), base, h));
  EXPECT_FALSE(decode_flight("", base, h));
}

TEST(StreamOffset, ASlicesStreamsAreTheWholeSetsStreams) {
  for (const std::uint64_t seed : {0ull, 17ull, ~0ull - 3})
    for (const std::uint64_t first : {0ull, 1ull, 12345ull, ~0ull / 3})
      for (std::uint64_t k = 0; k < 5; ++k)
        EXPECT_EQ(mix_stream(stream_offset(seed, first), k), mix_stream(seed, first + k));
}

// A set's replay flown as slices (the ranks of a cluster build) and summarized gives the
// figures of the whole set flown in one replay and read from its tick logs.
TEST(ReplaySlices, FlyAsInTheWholeSetAndSummarizeToItsFigures) {
  const DatabaseData base = test::base_data();
  const DatabaseData d = apply_budget(rich(base), TableBudget{}).data;
  std::string error;
  const auto db = Database::create(d, &error);
  ASSERT_TRUE(db) << error;
  EvaluationOptions eo;
  eo.flight = start_offsets();
  eo.seed = 29;
  eo.threads = 2;
  const auto plants = double_integrator_plants(0.01);
  const TrajectorySource source = interleave({fast_lemniscates(907, 4), fast_lemniscates(5, 1)});
  std::vector<TrajectoryLog> logs;
  const EvaluationResult whole = evaluate_database(*db, source, *plants, eo, &logs);
  ASSERT_EQ(logs.size(), 5u);
  ASSERT_LT(whole.coverage(), 1.0) << "no miss: the restart points are not exercised";
  ReplaySet set = evaluation_set(source, *plants, eo);
  set.miss_spacing = 0.3;
  std::vector<FlightSummary> sliced;
  for (const auto& [first, count] : std::vector<std::pair<int, int>>{{0, 1}, {1, 3}, {4, 1}}) {
    for (FlightSummary& f : fly_summaries(*db, set, first, count, count))
      sliced.push_back(std::move(f));
  }
  ASSERT_EQ(sliced.size(), logs.size());
  long misses = 0;
  for (std::size_t i = 0; i < logs.size(); ++i) {
    const TrajectoryLog& log = logs[i];
    const FlightSummary& f = sliced[i];
    // Against the tick log itself.
    EXPECT_EQ(f.evaluation.name, log.name);
    EXPECT_EQ(f.evaluation.queries, static_cast<long>(log.ticks()));
    long hits = 0;
    double sq = 0;
    std::vector<std::int64_t> by_candidates;
    for (std::size_t k = 0; k < log.ticks(); ++k) {
      sq += (log.position[k] - log.reference[k]).squaredNorm();
      if (static_cast<QueryStatus>(log.status[k]) != QueryStatus::kDatabase) continue;
      ++hits;
      const auto c = static_cast<std::size_t>(log.candidates[k]);
      if (by_candidates.size() <= c) by_candidates.resize(c + 1, 0);
      ++by_candidates[c];
    }
    EXPECT_EQ(f.evaluation.hits, hits);
    EXPECT_EQ(f.tracking_sq, sq);
    EXPECT_EQ(f.candidates, by_candidates);
    EXPECT_EQ(f.evaluation.tracking_rms, whole.trajectories[i].tracking_rms);
    EXPECT_EQ(f.evaluation.max_abs_velocity, whole.trajectories[i].max_abs_velocity);
    misses += f.evaluation.queries - f.evaluation.hits;
  }
  EXPECT_GT(misses, 0);
  // The set's figures.
  const EvaluationResult r = evaluation_of(sliced);
  EXPECT_EQ(r.queries, whole.queries);
  EXPECT_EQ(r.hits, whole.hits);
  EXPECT_EQ(r.fallbacks, whole.fallbacks);
  EXPECT_EQ(r.tracking_rms, whole.tracking_rms);
  EXPECT_EQ(r.max_abs_velocity, whole.max_abs_velocity);
  EXPECT_EQ(r.candidates_per_hit.size(), whole.candidates_per_hit.size());
  EXPECT_EQ(r.mean_candidates(), whole.mean_candidates());
  for (const double q : {0.5, 0.9, 0.99, 1.0})
    EXPECT_EQ(r.candidates_quantile(q), whole.candidates_quantile(q));
  const CoverageInterval a = coverage_interval(r), b = coverage_interval(whole);
  EXPECT_EQ(a.low, b.low);
  EXPECT_EQ(a.high, b.high);
  // The restart points of the slices are those of the logs.
  const std::vector<RestartPoint> p = restart_points(sliced, 7), q = restart_points(logs, 0.3, 7);
  ASSERT_EQ(p.size(), q.size());
  ASSERT_GT(p.size(), 0u);
  for (std::size_t j = 0; j < p.size(); ++j) {
    EXPECT_EQ(p[j].trajectory, q[j].trajectory);
    EXPECT_EQ(p[j].t, q[j].t);
    EXPECT_EQ(p[j].p, q[j].p);
    EXPECT_EQ(p[j].v, q[j].v);
  }
}

// Replays flown elsewhere, through the bytes the ranks exchange (the database out, the
// summaries back), two trajectories at a time: the refinement and the size curve they give
// are the local ones.
TEST(ReplaySlices, RemoteReplaysGiveTheLocalRefinementAndSizeCurve) {
  const DatabaseData base = test::base_data();
  const DatabaseData before = trained(base);
  RefinementSettings rs = planted_gap_settings();
  rs.max_rounds = 2;
  const auto plants = double_integrator_plants(0.01);
  int replays = 0;
  auto remote_for = [&](const ReplaySet& set) -> RemoteReplay {
    return [&, set](const DatabaseData& d, std::vector<FlightSummary>& out) {
      ++replays;
      DatabaseData got;
      if (!decode_database(encode_database(d), base, got)) return false;
      std::string error;
      const auto db = Database::create(got, &error);
      if (!db) return false;
      out.clear();
      for (int first = 0; first < set.source.count; first += 2)
        for (const FlightSummary& f :
             fly_summaries(*db, set, first, std::min(2, set.source.count - first), 1)) {
          FlightSummary back;
          if (!decode_summary(encode_summary(f), back)) return false;
          out.push_back(std::move(back));
        }
      return true;
    };
  };
  const RefinementResult local =
      refine(base, before, rs, TableBudget{}, *plants, start_offsets(), 5, 2);
  const RefinementResult remote =
      refine(base, before, rs, TableBudget{}, *plants, start_offsets(), 5, 2, nullptr, {}, {},
             remote_for(validation_set(rs, *plants, start_offsets())));
  EXPECT_EQ(replays, static_cast<int>(local.rounds.size()));
  ASSERT_EQ(remote.rounds.size(), local.rounds.size());
  for (std::size_t i = 0; i < local.rounds.size(); ++i) {
    EXPECT_EQ(remote.rounds[i].ticks, local.rounds[i].ticks);
    EXPECT_EQ(remote.rounds[i].hits, local.rounds[i].hits);
    EXPECT_EQ(remote.rounds[i].restarts, local.rounds[i].restarts);
    EXPECT_EQ(remote.rounds[i].added, local.rounds[i].added);
  }
  EXPECT_GT(local.rounds.front().restarts, 0);
  ASSERT_EQ(remote.explored.tables.size(), local.explored.tables.size());
  for (std::size_t t = 0; t < local.explored.tables.size(); ++t) {
    EXPECT_EQ(remote.explored.tables[t].active_rows, local.explored.tables[t].active_rows);
    EXPECT_EQ(remote.explored.tables[t].witness_theta, local.explored.tables[t].witness_theta);
    EXPECT_EQ(remote.explored.tables[t].phi_count, local.explored.tables[t].phi_count);
  }

  EvaluationOptions eo;
  eo.flight = start_offsets();
  eo.seed = 29;
  const TrajectorySource set = interleave({fast_lemniscates(907, 3)});
  const DatabaseData d = local.final.data;
  const std::vector<SizePoint> a = size_curve(d, set, *plants, eo, 4);
  const std::vector<SizePoint> b =
      size_curve(d, set, *plants, eo, 4, remote_for(evaluation_set(set, *plants, eo)));
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].per_table, b[i].per_table);
    EXPECT_EQ(a[i].bytes, b[i].bytes);
    EXPECT_EQ(a[i].ticks, b[i].ticks);
    EXPECT_EQ(a[i].hits, b[i].hits);
  }
}

TEST(FlightWire, SummaryAndDatabaseRoundTripBitForBit) {
  const DatabaseData base = test::base_data();
  DatabaseData d = apply_budget(trained(base), TableBudget{}).data;
  d.name = "sent";
  d.statistics = {{"a", 1.5}, {"b", -0.0}};
  d.tables[0].candidate_budget = 7;
  d.tables[0].cold_budget = 11;
  DatabaseData got;
  const std::string bytes = encode_database(d);
  ASSERT_TRUE(decode_database(bytes, base, got));
  EXPECT_EQ(got.name, d.name);
  EXPECT_EQ(got.statistics, d.statistics);
  ASSERT_EQ(got.tables.size(), d.tables.size());
  for (std::size_t t = 0; t < d.tables.size(); ++t) {
    EXPECT_EQ(got.tables[t].matrices, d.tables[t].matrices);
    EXPECT_EQ(got.tables[t].omega, d.tables[t].omega);
    EXPECT_EQ(got.tables[t].cold_order, d.tables[t].cold_order);
    EXPECT_EQ(got.tables[t].candidate_budget, d.tables[t].candidate_budget);
    EXPECT_EQ(got.tables[t].cold_budget, d.tables[t].cold_budget);
  }
  EXPECT_FALSE(decode_database(bytes.substr(0, bytes.size() / 2), base, got));

  FlightSummary s;
  s.evaluation.name = "lemniscate 3";
  s.evaluation.queries = 800;
  s.evaluation.hits = 790;
  s.evaluation.fallbacks = 9;
  s.evaluation.rejected = 1;
  s.evaluation.tracking_rms = 0.1 + 1e-17;
  s.evaluation.max_abs_velocity = Vec3(1.0 / 3, 2.0, -0.0);
  s.tracking_sq = 8.000000000000001;
  s.candidates = {0, 5, 700, 85};
  s.miss_t = {1.23, 4.56};
  s.miss_p = {Vec3(1, 2, 3), Vec3(0.1, 0.2, 0.3)};
  s.miss_v = {Vec3(-1, 0, 1), Vec3(1e-300, 2, 3)};
  FlightSummary back;
  const std::string sb = encode_summary(s);
  ASSERT_TRUE(decode_summary(sb, back));
  EXPECT_EQ(back.evaluation.name, s.evaluation.name);
  EXPECT_EQ(back.evaluation.queries, s.evaluation.queries);
  EXPECT_EQ(back.evaluation.hits, s.evaluation.hits);
  EXPECT_EQ(back.evaluation.fallbacks, s.evaluation.fallbacks);
  EXPECT_EQ(back.evaluation.rejected, s.evaluation.rejected);
  EXPECT_EQ(back.evaluation.tracking_rms, s.evaluation.tracking_rms);
  EXPECT_EQ(back.evaluation.max_abs_velocity, s.evaluation.max_abs_velocity);
  EXPECT_EQ(back.tracking_sq, s.tracking_sq);
  EXPECT_EQ(back.candidates, s.candidates);
  EXPECT_EQ(back.miss_t, s.miss_t);
  EXPECT_EQ(back.miss_p, s.miss_p);
  EXPECT_EQ(back.miss_v, s.miss_v);
  EXPECT_FALSE(decode_summary(sb.substr(0, sb.size() - 3), back));
  EXPECT_FALSE(decode_summary("", back));
}

}  // namespace
}  // namespace epc::compiler
