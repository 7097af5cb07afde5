// A minimal onboard control loop: load a controller database from an artifact, then run
// the query at a fixed rate against a simple translational plant, reporting how each
// tick was answered and the worst tick time. The reference comes from the runtime's trajectory
// manager, the parameters from its outer-loop former.
//
//   onboard_loop ARTIFACT.h5 [DATABASE] [TICKS]
//
// Everything that allocates happens before the loop starts; the loop itself only samples the
// reference, forms the parameters, queries, integrates the plant and sleeps until the next tick.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "epc/control/outer_loop_parameters.hpp"
#include "epc/db/query.hpp"
#include "epc/flight/trajectory_manager.hpp"
#include "epc/io/artifact.hpp"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: onboard_loop ARTIFACT.h5 [DATABASE] [TICKS]\n");
    return 2;
  }
  const std::string path = argv[1];
  const std::string name = argc > 2 ? argv[2] : "";
  const int ticks = argc > 3 ? std::atoi(argv[3]) : 500;

  epc::io::LoadResult loaded = epc::io::read_artifact(path);
  if (!loaded.ok) {
    std::fprintf(stderr, "onboard_loop: %s\n", loaded.error.c_str());
    return 1;
  }
  std::size_t index = 0;
  if (!name.empty()) {
    while (index < loaded.databases.size() && loaded.databases[index].name != name) ++index;
    if (index == loaded.databases.size()) {
      std::fprintf(stderr, "onboard_loop: %s: no database named '%s'\n", path.c_str(),
                   name.c_str());
      return 1;
    }
  }
  std::string error;
  const std::unique_ptr<epc::Database> db =
      epc::Database::create(std::move(loaded.databases[index]), &error);
  if (!db) {
    std::fprintf(stderr, "onboard_loop: %s: %s\n", path.c_str(), error.c_str());
    return 1;
  }
  const epc::MpcProblem& p = db->data().problem;
  if (db->data().model != "outer_loop") {
    std::fprintf(stderr, "onboard_loop: this example flies outer-loop databases only\n");
    return 1;
  }

  // Preallocated state: workspace, parameters, plant (the model's own discretization at
  // the 100 Hz control period), and a hover reference 1 m above the start.
  epc::QueryWorkspace ws(*db);
  epc::MpcParameters th = epc::MpcParameters::nominal(p);
  const double period = 0.01;
  epc::Mat Ap = epc::Mat::Identity(6, 6);
  Ap.topRightCorner(3, 3) = period * epc::Mat::Identity(3, 3);
  epc::Mat Bp(6, 3);
  Bp << 0.5 * period * period * epc::Mat::Identity(3, 3), period * epc::Mat::Identity(3, 3);
  epc::Vec x = epc::Vec::Zero(6), xn(6), u0(3);
  // The reference: from the start, a connector within 2 m/s and 4 m/s^2 per axis to a hold
  // 1 m above it (the trajectory manager joins it without a jump).
  const epc::Vec3 target(1.0, -0.5, 1.0);
  epc::flight::TrajectoryManager reference(8, epc::flight::ConnectorLimits{});
  reference.reset(0.0, x.head<3>(), 0.0);
  if (reference.push_hold(0.0, target, 0.0, 0.0) != epc::flight::QueueStatus::kAccepted) return 1;
  int answered[4] = {0, 0, 0, 0};
  double worst_us = 0.0;

  auto next = std::chrono::steady_clock::now();
  for (int k = 0; k < ticks; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    // The runtime's former (eq. 2.25-2.30) on the trajectory manager's reference.
    reference.advance(k * period);
    epc::outer_loop_parameters(
        p, x, k * period,
        [&reference](double t) {
          epc::StateReference s;
          reference.sample(t, s);
          epc::TranslationalReference ref;
          ref.p = s.p;
          ref.v = s.v;
          ref.a = s.flat.a;
          return ref;
        },
        true, th);
    const epc::QueryResult r = ws.query(th, epc::QueryOptions{}, u0);
    const auto t1 = std::chrono::steady_clock::now();
    worst_us = std::max(worst_us, std::chrono::duration<double, std::micro>(t1 - t0).count());
    ++answered[static_cast<int>(r.status)];
    xn.noalias() = Ap * x;
    xn.noalias() += Bp * u0;
    x = xn;
    next += std::chrono::microseconds(static_cast<long>(period * 1e6));
    std::this_thread::sleep_until(next);
  }
  std::printf(
      "onboard_loop: %d ticks at %.0f Hz: %d from the database, %d fallback, %d last resort, "
      "%d rejected; worst tick %.1f us; final position [%.3f %.3f %.3f]\n",
      ticks, 1.0 / period, answered[0], answered[1], answered[2], answered[3], worst_us, x(0), x(1),
      x(2));
  const bool arrived = (x.head<3>() - target).norm() < 0.05;
  return arrived && answered[3] == 0 ? 0 : 1;
}
