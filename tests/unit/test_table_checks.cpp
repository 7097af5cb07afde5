// The one table validator (epc/db/table_checks.hpp): a database built from exact QP solves
// passes; each rule broken alone, on seeded random entries, is refused by validate_tables and
// by Database::create with the same message, naming the table and the schema's field; an
// unknown model name is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "epc/db/builder.hpp"
#include "epc/db/database.hpp"
#include "epc/db/table_checks.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc {
namespace {

// The outer loop at N = 6 with an input box and a horizontal velocity box (two sign-symmetric
// tables: x/y and z), filled with the optimal active sets of random references.
DatabaseData solved_database(unsigned seed) {
  const OuterLoopModel model;
  const Vec x0 = Vec::Zero(6);
  const DiscreteAffineModel d = discretize(model, x0, model.hover_input(), 0.1);
  DatabaseData data;
  data.name = "outer";
  data.model = "outer_loop";
  data.problem = MpcProblem::create(d.A, d.B, 6, 0.1);
  data.fallback.horizon = 3;
  Vec q(6);
  q << 10, 10, 10, 1, 1, 1;
  data.problem.set_weights(q.asDiagonal().toDenseMatrix(), 0.1 * Mat::Identity(3, 3));
  for (int i = 0; i < 3; ++i) data.problem.add_input_box(i, -4.0, 4.0);
  for (int i = 3; i < 5; ++i) data.problem.add_state_box(i, -1.5, 1.5);
  DatabaseBuilder builder(data);
  const CondensedMpc& mpc = builder.mpc();
  DualActiveSetQp solver(mpc.n(), mpc.m());
  EXPECT_TRUE(solver.setup(mpc.H(), mpc.Gamma()));
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 2.0);
  MpcParameters p = MpcParameters::nominal(data.problem);
  Vec h(mpc.n()), gamma(mpc.m());
  for (int k = 0; k < 300; ++k) {
    for (Index i = 0; i < p.r.size(); ++i) p.r(i) = normal(rng);
    mpc.linear_term(p, h);
    mpc.bounds(p, gamma);
    if (solver.solve(h, gamma) != QpStatus::kOptimal) continue;
    builder.observe(p, solver.active_set());
  }
  return builder.finish();
}

// The first table entry with at least `rows` active rows, or -1.
long entry_with_rows(const ControllerTableData& t, long rows, std::mt19937& rng) {
  std::vector<long> found;
  for (long e = 0; e < t.entries(); ++e)
    if (t.active_offsets[static_cast<std::size_t>(e) + 1] -
            t.active_offsets[static_cast<std::size_t>(e)] >=
        rows)
      found.push_back(e);
  if (found.empty()) return -1;
  return found[std::uniform_int_distribution<std::size_t>(0, found.size() - 1)(rng)];
}

struct Corruption {
  const char* field;  // the schema's dataset name the message must name
  std::function<bool(ControllerTableData&, std::mt19937&)> apply;  // false: not applicable
};

std::vector<Corruption> corruptions() {
  using T = ControllerTableData;
  using R = std::mt19937;
  auto pick = [](R& rng, std::size_t n) {
    return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng);
  };
  return {
      {"mirror",
       [=](T& t, R& rng) {
         if (t.mirror.empty()) return false;
         const std::size_t i = pick(rng, t.mirror.size());
         t.mirror[i] = static_cast<int32_t>(i);  // a fixed point
         return true;
       }},
      {"active_rows",
       [=](T& t, R& rng) {
         const long e = entry_with_rows(t, 2, rng);
         if (e < 0) return false;
         const auto b = static_cast<std::size_t>(t.active_offsets[static_cast<std::size_t>(e)]);
         t.active_rows[b + 1] = t.active_rows[b];  // a row twice
         return true;
       }},
      {"active_rows",
       [=](T& t, R& rng) {
         if (t.active_rows.empty()) return false;
         t.active_rows[pick(rng, t.active_rows.size())] = t.table_rows;  // out of range
         return true;
       }},
      {"matrix_offsets",
       [=](T& t, R& rng) {
         if (t.entries() < 1) return false;
         t.matrix_offsets[1 + pick(rng, static_cast<std::size_t>(t.entries()))] += 1;
         return true;
       }},
      {"matrices",
       [=](T& t, R& rng) {
         const long e = entry_with_rows(t, 1, rng);
         if (e < 0) return false;
         const auto o = static_cast<std::size_t>(t.matrix_offsets[static_cast<std::size_t>(e)]);
         const auto na =
             static_cast<std::size_t>(t.active_offsets[static_cast<std::size_t>(e) + 1] -
                                      t.active_offsets[static_cast<std::size_t>(e)]);
         for (std::size_t i = 0; i < na * na; ++i) t.matrices[o + i] = -t.matrices[o + i];
         return true;  // negative definite
       }},
      {"witness_theta",
       [=](T& t, R& rng) {
         if (t.witness_theta.empty()) return false;
         t.witness_theta.erase(t.witness_theta.begin() +
                               static_cast<std::ptrdiff_t>(pick(rng, t.witness_theta.size())));
         return true;
       }},
      {"witness_block",
       [=](T& t, R& rng) {
         if (t.witness_block.empty()) return false;
         t.witness_block[pick(rng, t.witness_block.size())] = 1000;
         return true;
       }},
      {"visits",
       [=](T& t, R& rng) {
         if (t.visits.empty()) return false;
         t.visits[pick(rng, t.visits.size())] = -1;
         return true;
       }},
      {"phi_from",
       [=](T& t, R&) {
         if (t.phi_from.size() < 2) return false;
         std::swap(t.phi_from.front(), t.phi_from.back());  // (from, to) no longer sorted
         std::swap(t.phi_to.front(), t.phi_to.back());
         return true;
       }},
      {"phi_count",
       [=](T& t, R& rng) {
         if (t.phi_count.empty()) return false;
         t.phi_count[pick(rng, t.phi_count.size())] = 0;
         return true;
       }},
      {"omega",
       [=](T& t, R& rng) {
         if (t.omega.empty()) return false;
         t.omega[pick(rng, t.omega.size())] = static_cast<int32_t>(t.oriented());
         return true;
       }},
      {"cold_order",
       [=](T& t, R&) {
         if (t.cold_order.size() < 2) return false;
         t.cold_order[1] = t.cold_order[0];  // listed twice
         return true;
       }},
      {"importance",
       [=](T& t, R& rng) {
         if (t.importance.empty()) return false;
         t.importance[pick(rng, t.importance.size())] = std::nan("");
         return true;
       }},
  };
}

TEST(TableChecks, ExactDatabasePasses) {
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const DatabaseData data = solved_database(seed);
    std::string err;
    const auto db = Database::create(data, &err);
    ASSERT_TRUE(db) << err;
    ASSERT_EQ(data.tables.size(), 2u);
    EXPECT_GT(data.tables[0].entries(), 5);
    EXPECT_EQ(validate_tables(data, db->blocks(), db->layout()), "");
    for (std::size_t t = 0; t < data.tables.size(); ++t)
      EXPECT_EQ(check_table_structure(data.tables[t], t, db->layout()), "");
  }
}

TEST(TableChecks, EachBrokenRuleIsRefusedNamingTableAndField) {
  const DatabaseData good = solved_database(11);
  std::string err;
  const auto db = Database::create(good, &err);
  ASSERT_TRUE(db) << err;
  std::mt19937 rng(5);
  int applied = 0;
  for (int trial = 0; trial < 4; ++trial) {
    for (const Corruption& c : corruptions()) {
      for (std::size_t t = 0; t < good.tables.size(); ++t) {
        DatabaseData bad = good;
        if (!c.apply(bad.tables[t], rng)) continue;
        ++applied;
        const std::string prefix = "tables[" + std::to_string(t) + "]." + c.field + ": ";
        const std::string e = validate_tables(bad, db->blocks(), db->layout());
        EXPECT_EQ(e.rfind(prefix, 0), 0u) << "expected '" << prefix << "...', got '" << e << "'";
        std::string create_err;
        EXPECT_FALSE(Database::create(bad, &create_err));
        EXPECT_EQ(create_err, e);
      }
    }
  }
  EXPECT_GT(applied, 80);
}

TEST(TableChecks, TablesMustMatchTheBlockClasses) {
  DatabaseData bad = solved_database(2);
  bad.tables.pop_back();
  std::string err;
  EXPECT_FALSE(Database::create(bad, &err));
  EXPECT_EQ(err, "tables: 1 tables, expected one per block class of the problem (2)");
}

TEST(TableChecks, UnknownModelIsRefused) {
  DatabaseData data = solved_database(3);
  for (const char* known : {"outer_loop", "inner_loop"}) {
    data.model = known;
    std::string err;
    EXPECT_TRUE(Database::create(data, &err)) << known << ": " << err;
  }
  for (const char* unknown : {"", "outerloop", "full-state"}) {
    data.model = unknown;
    std::string err;
    EXPECT_FALSE(Database::create(data, &err)) << unknown;
    EXPECT_EQ(err, std::string("model: '") + unknown +
                       "', expected outer_loop, inner_loop or full_state");
  }
}

}  // namespace
}  // namespace epc
