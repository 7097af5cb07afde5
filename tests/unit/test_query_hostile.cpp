// The onboard guarantee under hostile but finite input (docs/runtime.md, "What a query
// guarantees"): whatever the parameters, the command is finite and inside the artifact's
// nominal input box; a database or fallback status is never given to a command outside it;
// parameters beyond the artifact's magnitude limits are rejected like non-finite ones;
// run-time input bounds only tighten the nominal ones; the fallback never reports an answer
// that violates its hard rows. Checked on recorded closed-loop ticks with one field replaced,
// heavy-tailed random parameters, good and bad ticks alternating and random resets, over more
// than 10^6 queries, with and without the magnitude limits (so that each layer is tested on its
// own), and without allocating.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <random>

#include <unistd.h>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"
#include "epc/io/artifact.hpp"
#include "epc/qp/soft_qp.hpp"
#include "support/alloc_counter.hpp"
#include "support/flights.hpp"

namespace epc {
namespace {

using compiler::BackAndForthLine;
using compiler::CircleTrajectory;
using compiler::ClosedLoopResult;

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Fixture {
  std::unique_ptr<Database> db;
  std::vector<MpcParameters> ticks;
};

void observe_all(DatabaseBuilder& b, const ClosedLoopResult& r) {
  b.break_chain();
  for (std::size_t k = 0; k < r.parameters.size(); ++k)
    b.observe(r.parameters[k],
              IndexSpan{r.active_sets[k].data(), static_cast<int>(r.active_sets[k].size())});
}

compiler::ClosedLoopResult fly(const MpcProblem& p, const compiler::Trajectory& t, const Vec& x0,
                               int steps, double period) {
  compiler::ClosedLoopOptions o;
  o.steps = steps;
  o.control_period = period;
  return compiler::run_outer_loop_mpc(p, t, x0, o);
}

// The database of two recorded flights (every tick observed) with `limits` in place of the
// artifact's magnitude limits (infinite: the rejection layer is off), and their ticks.
Fixture fixture(DatabaseBuilder& b, const ClosedLoopResult& a, const ClosedLoopResult& c,
                const ParameterLimits& limits) {
  observe_all(b, a);
  observe_all(b, c);
  DatabaseData data = b.finish();
  data.limits = limits;
  std::string err;
  Fixture f;
  f.db = Database::create(std::move(data), &err);
  EXPECT_TRUE(f.db) << err;
  for (const auto* r : {&a, &c})
    f.ticks.insert(f.ticks.end(), r->parameters.begin(), r->parameters.end());
  return f;
}

// The fixed benchmark problem (input box +-5) explored on a circle and a line, as in
// tests/bench/bench_query.cpp, with its 2 x 700 recorded ticks.
Fixture benchmark_fixture(const ParameterLimits& limits) {
  const compiler::VehicleConfig v =
      compiler::load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  DatabaseBuilder b(compiler::database_data(
      v,
      compiler::load_problem_config(EPC_SOURCE_DIR
                                    "/datasets/problems/benchmark_double_integrator.yaml"),
      10));
  const MpcProblem p = b.finish().problem;
  return fixture(b, fly(p, CircleTrajectory(2.0, 2.0, 1.0, 14), test::start(2, 0, 1), 700, 0.02),
                 fly(p, BackAndForthLine(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.2, 14),
                     test::start(0, 0, 1), 700, 0.02),
                 limits);
}

// The default outer-loop problem (three blocks, two sign-symmetric shared tables) explored on
// a fast circle and a line at 100 Hz.
Fixture default_fixture(const ParameterLimits& limits) {
  DatabaseBuilder b(test::base_data(10));
  const MpcProblem p = b.finish().problem;
  return fixture(b, test::fly(p, CircleTrajectory(2.0, 3.0, 1.0, 8), test::start(2, 0, 1), 800),
                 test::fly(p, BackAndForthLine(Vec3(0, 0, 1), Vec3(3, 1, 0.5), 1.6, 8),
                           test::start(0, 0, 1), 800),
                 limits);
}

ParameterLimits no_limits() {
  ParameterLimits l;
  l.reference = l.c = l.uref = l.gx = l.gu = kInf;
  return l;
}

// Every entry of the parameters as one span: [r; c; uref; gx; gu].
struct Fields {
  double* field[5];
  Index size[5];
  explicit Fields(MpcParameters& p)
      : field{p.r.data(), p.c.data(), p.uref.data(), p.gx.data(), p.gu.data()},
        size{p.r.size(), p.c.size(), p.uref.size(), p.gx.size(), p.gu.size()} {}
};

double limit_of(const ParameterLimits& l, int f) {
  const double v[5] = {l.reference, l.c, l.uref, l.gx, l.gu};
  return v[f];
}

// The independent checks of one answer: finite, in the nominal box (exactly: the final check
// clips), the rejection and clamp reports consistent with the input, and a fallback command that
// satisfies the hard first-step input rows at the bounds the query used.
struct Auditor {
  const Database& db;
  Vec gu_nominal;  // stacked nominal input bounds
  Vec lo, hi;
  long violations = 0;
  long fallback_hard_violations = 0;
  long status_count[4] = {0, 0, 0, 0};
  long solved = 0, found_by_solve = 0, soft = 0;  // blocks past the budget, by what answered

  explicit Auditor(const Database& d) : db(d), lo(d.input_lower()), hi(d.input_upper()) {
    gu_nominal = MpcParameters::nominal(d.data().problem).gu;
  }

  void audit(const MpcParameters& p, const QueryResult& r, const Vec& u0, bool over_limit,
             bool looser) {
    ++status_count[static_cast<int>(r.status)];
    bool ok = u0.allFinite();
    for (Index i = 0; ok && i < u0.size(); ++i) ok = u0(i) >= lo(i) && u0(i) <= hi(i);
    if (!ok) {
      ++violations;
      ADD_FAILURE() << "command outside the nominal box under status " << to_string(r.status)
                    << ": u0 = " << u0.transpose();
    }
    if (over_limit && r.status != QueryStatus::kRejectedInput)
      ADD_FAILURE() << "a parameter beyond the magnitude limit was not rejected (status "
                    << to_string(r.status) << ")";
    if (r.status == QueryStatus::kRejectedInput) {
      EXPECT_NE(r.rejected_field, nullptr);
      return;
    }
    if (looser) {
      EXPECT_GT(r.clamped_bounds, 0) << "looser input bounds were not reported";
    }
    if (r.status == QueryStatus::kFallback) {
      // Step-0 input rows at min(run-time, nominal) bounds.
      const MpcProblem& prob = db.data().problem;
      const Index m0 = prob.Gu[0].rows();
      for (Index i = 0; i < m0; ++i) {
        const double g = std::min(p.gu(i), gu_nominal(i));
        const double s = prob.Gu[0].row(i).dot(u0) - g;
        if (!(s <= 1e-6 * (1.0 + std::abs(g)))) {
          ++fallback_hard_violations;
          ADD_FAILURE() << "fallback answer violates input row " << i << " by " << s;
          break;
        }
      }
    }
  }
};

// One hostile variant of tick `base` into p; returns whether an entry exceeds the limits and
// whether an input bound was loosened.
void hostile(const MpcParameters& base, std::mt19937_64& rng, const ParameterLimits& limits,
             const Vec& gu_nominal, MpcParameters& p, bool* over_limit, bool* looser) {
  p.r = base.r;  // same sizes: no allocation
  p.c = base.c;
  p.uref = base.uref;
  p.gx = base.gx;
  p.gu = base.gu;
  *over_limit = false;
  *looser = false;
  std::uniform_real_distribution<double> U(0.0, 1.0);
  Fields f(p);
  const double kind = U(rng);
  if (kind < 0.25) return;  // a good tick between bad ones
  if (kind < 0.75) {
    // One entry replaced or offset.
    const int field = static_cast<int>(U(rng) * 5) % 5;
    if (f.size[field] == 0) return;
    const Index i = static_cast<Index>(U(rng) * static_cast<double>(f.size[field])) % f.size[field];
    double& x = f.field[field][i];
    const double pick = U(rng);
    const double sign = U(rng) < 0.5 ? -1.0 : 1.0;
    if (pick < 0.1)
      x = sign * DBL_MAX;
    else if (pick < 0.2)
      x = sign * 1e300;
    else if (pick < 0.3)
      x = sign * 4.9e-324;  // denormal
    else if (pick < 0.4)
      x = std::numeric_limits<double>::quiet_NaN();
    else if (pick < 0.5)
      x = sign * kInf;
    else
      x += sign * std::pow(10.0, 3.0 + 14.0 * U(rng));  // 1e3 .. 1e17
    if (!std::isfinite(x) || std::abs(x) > limit_of(limits, field)) *over_limit = true;
    return;
  }
  if (kind < 0.85) {
    // Heavy-tailed random parameters (Cauchy, scale 1..1e6).
    std::cauchy_distribution<double> C(0.0, std::pow(10.0, 6.0 * U(rng)));
    for (int field = 0; field < 5; ++field)
      for (Index i = 0; i < f.size[field]; ++i) {
        double& x = f.field[field][i];
        x = C(rng);
        if (std::abs(x) > limit_of(limits, field)) *over_limit = true;
      }
    return;
  }
  // A caller that passes a wider input box than the vehicle's.
  const double widen = 1.0 + std::pow(10.0, 2.0 * U(rng));
  for (Index i = 0; i < p.gu.size(); ++i) {
    p.gu(i) = gu_nominal(i) * widen + 1.0;
    if (std::abs(p.gu(i)) > limits.gu) *over_limit = true;
  }
  *looser = true;
}

// n hostile queries through one workspace; returns the allocations seen while they ran.
std::size_t run_hostile(const Fixture& fx, long n, std::uint64_t seed, Auditor& audit,
                        const QueryOptions& options = QueryOptions{}) {
  QueryWorkspace ws(*fx.db);
  const ParameterLimits& limits = fx.db->data().limits;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  MpcParameters p = fx.ticks[0];
  Vec u0 = Vec::Zero(fx.db->layout().nu);
  std::size_t allocations = 0;
  const bool count = test::allocation_counter_available();
  std::size_t tick = 0;
  for (long q = 0; q < n; ++q) {
    bool over = false, looser = false;
    hostile(fx.ticks[tick], rng, limits, audit.gu_nominal, p, &over, &looser);
    if (count) test::arm_allocation_counter();
    if (U(rng) < 0.01) ws.reset();
    const QueryResult r = ws.query(p, options, u0);
    if (count) allocations += test::disarm_allocation_counter();
    audit.audit(p, r, u0, over, looser);
    audit.solved += r.blocks_solved;
    audit.found_by_solve += r.blocks_found_by_solve;
    audit.soft += r.blocks_soft;
    if (audit.violations + audit.fallback_hard_violations > 5) break;  // enough said
    tick = (tick + 1) % fx.ticks.size();
  }
  return allocations;
}

// Issue reproductions first: each one failed before the guarantee was built.

TEST(QueryHostile, HugeFiniteStateIsRejectedByTheMagnitudeLimit) {
  const Fixture fx = benchmark_fixture(ParameterLimits{});
  QueryWorkspace ws(*fx.db);
  MpcParameters p = fx.ticks[1066];
  p.r(0) += 1e16;  // a position 1e16 m away
  Vec u0(3);
  const QueryResult r = ws.query(p, QueryOptions{}, u0);
  EXPECT_EQ(r.status, QueryStatus::kRejectedInput);
  ASSERT_NE(r.rejected_field, nullptr);
  EXPECT_NE(std::string(r.rejected_field).find("reference"), std::string::npos);
  EXPECT_TRUE(
      ((u0.array() >= fx.db->input_lower().array()) && (u0.array() <= fx.db->input_upper().array()))
          .all());
}

TEST(QueryHostile, WithoutLimitsAHugeStateStillGivesACommandInTheBox) {
  const Fixture fx = benchmark_fixture(no_limits());
  QueryWorkspace ws(*fx.db);
  Auditor audit(*fx.db);
  Vec u0(3);
  for (double offset : {1e9, 1e12, 1e14, 1e16, 1e18}) {
    for (std::size_t t : {std::size_t{66}, std::size_t{1066}, std::size_t{1159}}) {
      for (int field = 0; field < 2; ++field) {
        MpcParameters p = fx.ticks[t];
        if (field == 0)
          p.r(0) += offset;
        else
          p.c(p.c.size() - 1) += offset;
        ws.reset();
        const QueryResult r = ws.query(p, QueryOptions{}, u0);
        audit.audit(p, r, u0, false, false);
      }
    }
  }
  EXPECT_EQ(audit.violations, 0);
}

TEST(QueryHostile, FallbackNeverReportsAnAnswerThatOverflowed) {
  const Fixture fx = benchmark_fixture(no_limits());
  QueryWorkspace ws(*fx.db);
  Auditor audit(*fx.db);
  Vec u0(3);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> G(0.0, 1.0);
  for (int trial = 0; trial < 40; ++trial) {
    MpcParameters p = fx.ticks[static_cast<std::size_t>(trial * 31) % fx.ticks.size()];
    if (trial % 2) {  // a random parameter vector first, as in the reported sequence
      MpcParameters q = p;
      for (Index i = 0; i < q.r.size(); ++i) q.r(i) = 10 * G(rng);
      ws.query(q, QueryOptions{}, u0);
    }
    p.c(trial % p.c.size()) = (trial % 4 < 2 ? 1.0 : -1.0) * (trial % 3 ? DBL_MAX : 1e300);
    const QueryResult r = ws.query(p, QueryOptions{}, u0);
    audit.audit(p, r, u0, false, false);
    EXPECT_NE(r.status, QueryStatus::kDatabase);
  }
  EXPECT_EQ(audit.violations, 0);
  EXPECT_EQ(audit.fallback_hard_violations, 0);
}

TEST(QueryHostile, LooserRunTimeInputBoundsAreClampedToTheNominalOnes) {
  const Fixture fx = benchmark_fixture(ParameterLimits{});
  QueryWorkspace ws(*fx.db);
  Vec u0(3), u_ref(3);
  const Vec gu_nominal = MpcParameters::nominal(fx.db->data().problem).gu;
  int saturated = 0;
  for (std::size_t t = 0; t < fx.ticks.size(); t += 7) {
    MpcParameters p = fx.ticks[t];
    // The reference far ahead: the unconstrained command is well outside the box.
    for (Index k = 0; k < p.r.size(); k += 6) p.r(k) += 50.0;
    QueryWorkspace ref(*fx.db);
    const QueryResult nominal = ref.query(p, QueryOptions{}, u_ref);
    p.gu = 10.0 * gu_nominal;
    const QueryResult r = ws.query(p, QueryOptions{}, u0);
    EXPECT_EQ(r.clamped_bounds, p.gu.size());
    EXPECT_EQ(nominal.clamped_bounds, 0);
    EXPECT_TRUE(((u0.array() >= fx.db->input_lower().array()) &&
                 (u0.array() <= fx.db->input_upper().array()))
                    .all())
        << u0.transpose();
    // The same answer as with the nominal bounds: the clamp is exact, not a clip.
    EXPECT_LT((u0 - u_ref).cwiseAbs().maxCoeff(), 1e-9);
    saturated += (u0.cwiseAbs().maxCoeff() > 5.0 - 1e-9);
  }
  EXPECT_GT(saturated, 10);  // the case exercises the box
}

TEST(QueryHostile, MagnitudeLimitsNameTheField) {
  const Fixture fx = benchmark_fixture(ParameterLimits{});
  const ParameterLimits& l = fx.db->data().limits;
  QueryWorkspace ws(*fx.db);
  Vec u0(3);
  const char* names[5] = {"reference", "c", "uref", "gx", "gu"};
  for (int field = 0; field < 5; ++field) {
    MpcParameters p = fx.ticks[300];
    Fields f(p);
    if (f.size[field] == 0) continue;
    f.field[field][f.size[field] - 1] = -1.5 * limit_of(l, field);
    const QueryResult r = ws.query(p, QueryOptions{}, u0);
    ASSERT_EQ(r.status, QueryStatus::kRejectedInput) << names[field];
    EXPECT_EQ(std::string(r.rejected_field).rfind(names[field], 0), 0u) << r.rejected_field;
    // At the limit itself the tick is answered.
    f.field[field][f.size[field] - 1] = limit_of(l, field);
    EXPECT_NE(ws.query(p, QueryOptions{}, u0).status, QueryStatus::kRejectedInput);
  }
}

// The limits come from the problem config's `parameter_limits` block, travel through the
// artifact and come back; a bad value is a config error naming the key.
TEST(ParameterLimits, FromTheProblemConfigThroughTheArtifact) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("epc_limits_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  struct Cleanup {
    fs::path dir;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  } cleanup{dir};  // also when an assertion returns early
  std::ifstream in(EPC_SOURCE_DIR "/datasets/problems/outer_loop.yaml");
  const std::string base((std::istreambuf_iterator<char>(in)), {});
  auto write = [&](const std::string& name, const std::string& extra) {
    std::ofstream(dir / name) << base << extra;
    return (dir / name).string();
  };
  const compiler::VehicleConfig v =
      compiler::load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  const compiler::ProblemConfig pc = compiler::load_problem_config(
      write("good.yaml", "parameter_limits: {reference: 500, gu: 20}\n"));
  DatabaseData d = DatabaseBuilder(compiler::database_data(v, pc, 10)).finish();
  EXPECT_EQ(d.limits.reference, 500.0);
  EXPECT_EQ(d.limits.gu, 20.0);
  EXPECT_EQ(d.limits.c, ParameterLimits{}.c);  // absent: the default
  std::string err;
  ASSERT_TRUE(io::write_artifact((dir / "a.h5").string(), {d}, &err)) << err;
  const io::LoadResult r = io::read_artifact((dir / "a.h5").string());
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.databases[0].limits.reference, 500.0);
  EXPECT_EQ(r.databases[0].limits.gu, 20.0);
  EXPECT_EQ(r.databases[0].limits.gx, ParameterLimits{}.gx);
  // The loaded database rejects what the limit says.
  auto db = Database::create(r.databases[0], &err);
  ASSERT_TRUE(db) << err;
  QueryWorkspace ws(*db);
  MpcParameters p = MpcParameters::nominal(db->data().problem);
  Vec u0(3);
  p.r(0) = 499.0;
  EXPECT_NE(ws.query(p, QueryOptions{}, u0).status, QueryStatus::kRejectedInput);
  p.r(0) = 501.0;
  EXPECT_EQ(ws.query(p, QueryOptions{}, u0).status, QueryStatus::kRejectedInput);
  for (const char* bad : {"parameter_limits: {reference: -1}\n", "parameter_limits: {c: 0}\n",
                          "parameter_limits: {speed: 3}\n"}) {
    try {
      compiler::load_problem_config(write("bad.yaml", bad));
      ADD_FAILURE() << "accepted " << bad;
    } catch (const compiler::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("parameter_limits"), std::string::npos) << e.what();
    }
  }
  // Database::create refuses a limit that is not positive.
  d.limits.uref = 0.0;
  EXPECT_FALSE(Database::create(d, &err));
  EXPECT_NE(err.find("limits.uref"), std::string::npos) << err;
}

// The bar of the guarantee: over 10^6 hostile queries, with the limits as built and with them
// off, no command outside the box, no fallback answer violating its hard rows, no allocation.
TEST(QueryHostile, AMillionHostileQueries) {
  long total = 0;
  for (int pass = 0; pass < 4; ++pass) {
    const ParameterLimits limits = pass % 2 == 0 ? ParameterLimits{} : no_limits();
    const Fixture fx = pass < 2 ? benchmark_fixture(limits) : default_fixture(limits);
    Auditor audit(*fx.db);
    const long n = 260000;
    const std::size_t allocations = run_hostile(fx, n, 1234 + pass, audit);
    total += audit.status_count[0] + audit.status_count[1] + audit.status_count[2] +
             audit.status_count[3];
    EXPECT_EQ(audit.violations, 0) << "pass " << pass;
    EXPECT_EQ(audit.fallback_hard_violations, 0) << "pass " << pass;
    EXPECT_EQ(allocations, 0u) << "pass " << pass;
    // Every status occurs, so each path was exercised.
    for (int s = 0; s < 4; ++s)
      EXPECT_GT(audit.status_count[s], 0) << "pass " << pass << ", status " << s;
  }
  EXPECT_GE(total, 1000000);
}

// The paths past the budget under the same hostile input: a budget of one check per block, so
// that most blocks go to the exact solve (found or not among the stored controllers) and, where
// that fails, to the soft fallback; and the soft fallback alone. Same guarantee, no allocation.
TEST(QueryHostile, HostileQueriesPastTheBudget) {
  QueryOptions one;
  one.candidate_budget = 1;
  one.cold_budget = 1;
  QueryOptions soft_only = one;
  soft_only.miss = MissPolicy::kSoftFallback;
  for (int pass = 0; pass < 4; ++pass) {
    const ParameterLimits limits = pass % 2 == 0 ? ParameterLimits{} : no_limits();
    const Fixture fx = pass < 2 ? benchmark_fixture(limits) : default_fixture(limits);
    for (const QueryOptions* q : {&one, &soft_only}) {
      Auditor audit(*fx.db);
      const std::size_t allocations = run_hostile(fx, 60000, 4321 + pass, audit, *q);
      EXPECT_EQ(audit.violations, 0) << "pass " << pass;
      EXPECT_EQ(audit.fallback_hard_violations, 0) << "pass " << pass;
      EXPECT_EQ(allocations, 0u) << "pass " << pass;
      EXPECT_GT(audit.soft, 0) << "pass " << pass;
      if (q == &one) {
        EXPECT_GT(audit.solved, 0) << "pass " << pass;
        EXPECT_GT(audit.found_by_solve, 0) << "pass " << pass;
      }
    }
  }
}

}  // namespace
}  // namespace epc
