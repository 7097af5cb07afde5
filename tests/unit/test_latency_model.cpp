// The compute-latency model of the simulated flight (ReplayOptions::latency): each tick's
// command reaches the plant after its compute time, rounded to the control period, and the
// plant holds the newest command that has arrived. Checked on the exact double integrator:
// which command the plant held (against a reference computed from the logged delays), and
// that the plant moved under that command and not under the tick's own (the integrator's
// exact step, written out here).
#include <gtest/gtest.h>

#include <memory>

#include "epc/compiler/explore/plant.hpp"
#include "epc/compiler/explore/replay.hpp"
#include "epc/db/builder.hpp"
#include "support/flights.hpp"

namespace epc {
namespace {

using compiler::CircleTrajectory;
using compiler::ReplayOptions;
using compiler::TrajectoryLog;

constexpr double kPeriod = 0.01;

// A database without controllers: every tick is the soft fallback's, whose commands change
// from tick to tick along the circle, which is all the model needs.
const Database& database() {
  static const std::unique_ptr<Database> db = [] {
    std::string err;
    auto d = Database::create(DatabaseBuilder(test::base_data()).finish(), &err);
    EXPECT_TRUE(d) << err;
    return d;
  }();
  return *db;
}

TrajectoryLog fly(const compiler::LatencyModel& latency, double seconds = 3.0) {
  compiler::TrajectorySource src;
  src.count = 1;
  src.make = [seconds](int) -> std::unique_ptr<compiler::Trajectory> {
    return std::make_unique<CircleTrajectory>(1.5, 2.0, 1.0, seconds);
  };
  ReplayOptions o;
  o.flight.settle_time = 0.0;
  o.latency = latency;
  const auto plants = compiler::double_integrator_plants(kPeriod);
  std::vector<TrajectoryLog> logs = compiler::replay(database(), src, *plants, o);
  return std::move(logs.front());
}

// The plant's motion over tick k is the exact double-integrator step under applied[k].
void expect_moved_under_applied(const TrajectoryLog& log) {
  const double dt = kPeriod;
  for (std::size_t k = 0; k + 1 < log.ticks(); ++k) {
    const Vec3 a = log.applied[k];
    const Vec3 p = log.position[k] + dt * log.velocity[k] + 0.5 * dt * dt * a;
    const Vec3 v = log.velocity[k] + dt * a;
    ASSERT_LT((p - log.position[k + 1]).cwiseAbs().maxCoeff(), 1e-9) << "tick " << k;
    ASSERT_LT((v - log.velocity[k + 1]).cwiseAbs().maxCoeff(), 1e-9) << "tick " << k;
  }
}

// Reference: the command held at tick k is that of the newest tick i <= k whose command has
// arrived (i + delay_i <= k), or tick 0's before any has.
std::vector<std::size_t> held_ticks(const TrajectoryLog& log) {
  std::vector<std::size_t> out;
  for (std::size_t k = 0; k < log.ticks(); ++k) {
    std::size_t held = 0;
    for (std::size_t i = 0; i <= k; ++i)
      if (i + static_cast<std::size_t>(log.delay_ticks[i]) <= k) held = i;
    out.push_back(held);
  }
  return out;
}

TEST(LatencyModel, OffAppliesEveryCommandAtItsTick) {
  const TrajectoryLog log = fly({});
  ASSERT_GT(log.ticks(), 200u);
  for (std::size_t k = 0; k < log.ticks(); ++k) {
    EXPECT_EQ(log.delay_ticks[k], 0);
    EXPECT_EQ(log.applied[k], log.command[k]);
  }
  expect_moved_under_applied(log);
}

TEST(LatencyModel, AFixedLatencyDelaysByItsPeriodsRoundedToTheNearest) {
  for (const auto& [seconds, ticks] :
       std::vector<std::pair<double, int>>{{0.03, 3}, {0.014, 1}, {0.016, 2}, {0.004, 0}}) {
    SCOPED_TRACE(seconds);
    const TrajectoryLog log = fly({seconds, 0.0});
    std::size_t changed = 0;
    for (std::size_t k = 0; k < log.ticks(); ++k) {
      ASSERT_EQ(log.delay_ticks[k], ticks);
      const std::size_t from = k >= static_cast<std::size_t>(ticks) ? k - ticks : 0;
      ASSERT_EQ(log.applied[k], log.command[from]) << "tick " << k;
      changed += log.applied[k] != log.command[k];
    }
    if (ticks > 0) {
      EXPECT_GT(changed, log.ticks() / 2) << "the delayed commands must differ from the tick's";
    }
    expect_moved_under_applied(log);
  }
}

TEST(LatencyModel, MeasuredLatenciesArriveOutOfOrderAndTheNewestWins) {
  // Scaled measured times: delays that vary from tick to tick, so that a fast tick's command
  // overtakes a slow one's; the held command must follow the reference above.
  const TrajectoryLog log = fly({0.0, 2e4});
  std::size_t varied = 0;
  for (std::size_t k = 1; k < log.ticks(); ++k) varied += log.delay_ticks[k] != log.delay_ticks[0];
  EXPECT_GT(varied, 0u) << "measured times must vary";
  const std::vector<std::size_t> held = held_ticks(log);
  for (std::size_t k = 0; k < log.ticks(); ++k)
    ASSERT_EQ(log.applied[k], log.command[held[k]]) << "tick " << k;
  expect_moved_under_applied(log);
}

TEST(LatencyModel, RejectsNegativeOrNonFiniteSettings) {
  EXPECT_THROW(fly({-0.01, 0.0}), std::invalid_argument);
  EXPECT_THROW(fly({0.0, std::numeric_limits<double>::infinity()}), std::invalid_argument);
}

}  // namespace
}  // namespace epc
