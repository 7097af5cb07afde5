// companion_loop.cpp -- the C++ runtime on a companion computer without HDF5 (an ARM64 board):
// the database is compiled in (epc export --cpp writes it as C++ source), built into an
// epc::Database at start, and queried at a fixed rate against a simulated vehicle.
//
//   epc export DB.h5 -o gen --cpp        (an outer-loop database, default name epc_db)
//   aarch64-linux-gnu-g++ -std=c++17 -O2 -I<epc>/runtime/include -I/usr/include/eigen3 \
//       companion_loop.cpp gen/epc_db_database.cpp <the runtime core> -o companion_loop
//   qemu-aarch64 -L /usr/aarch64-linux-gnu ./companion_loop [TICKS]
//
// Everything that allocates happens before the loop; the loop queries and integrates only.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "epc/db/database.hpp"
#include "epc/db/query.hpp"

epc::DatabaseData epc_db_database_data();

int main(int argc, char** argv) {
  const int ticks = argc > 1 ? std::atoi(argv[1]) : 1400;
  std::string error;
  const std::unique_ptr<epc::Database> db = epc::Database::create(epc_db_database_data(), &error);
  if (!db) {
    std::fprintf(stderr, "companion_loop: %s\n", error.c_str());
    return 1;
  }
  if (db->data().model != "outer_loop") {
    std::fprintf(stderr, "companion_loop: this example flies outer-loop databases only\n");
    return 1;
  }
  const epc::MpcProblem& p = db->data().problem;
  epc::QueryWorkspace ws(*db);
  epc::MpcParameters th = epc::MpcParameters::nominal(p);
  const double period = 0.01;
  epc::Vec x = epc::Vec::Zero(6), u0(3);
  const double points[4][3] = {{1, 0, 1}, {1, 2, 1.5}, {-1, 1, 0.5}, {0, 0, 1}};
  auto setpoint = [&](double t) {
    const int k = static_cast<int>(t / 4.0) % 4;
    return epc::Vec3(points[k][0], points[k][1], points[k][2]);
  };
  int answered[4] = {0, 0, 0, 0};
  double worst_us = 0.0;
  for (int k = 0; k < ticks; ++k) {
    const double t = k * period;
    const auto t0 = std::chrono::steady_clock::now();
    for (int s = 0; s < p.N; ++s) {
      th.r.segment<3>(6 * s) = setpoint(t + (s + 1) * p.dt) - x.head<3>();
      th.r.segment<3>(6 * s + 3) = -x.tail<3>();
    }
    th.c.noalias() = p.A * x;
    th.c -= x;
    p.deviation_state_bounds(x, th.gx);
    const epc::QueryResult r = ws.query(th, epc::QueryOptions{}, u0);
    const auto t1 = std::chrono::steady_clock::now();
    worst_us = std::max(worst_us, std::chrono::duration<double, std::micro>(t1 - t0).count());
    ++answered[static_cast<int>(r.status)];
    x.head<3>() += period * x.tail<3>() + 0.5 * period * period * u0;
    x.tail<3>() += period * u0;
  }
  const epc::Vec3 target = setpoint(ticks * period);
  std::printf(
      "companion_loop: %d ticks: %d database, %d fallback, %d last resort, %d rejected; worst "
      "tick %.1f us; position (%.3f %.3f %.3f), setpoint (%.3f %.3f %.3f)\n",
      ticks, answered[0], answered[1], answered[2], answered[3], worst_us, x(0), x(1), x(2),
      target(0), target(1), target(2));
  return answered[2] + answered[3] == 0 ? 0 : 1;
}
