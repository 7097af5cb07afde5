// A minimal onboard control loop with the runtime's flight stack (report chapter 5, fig. 5.1):
// load a controller database from an artifact, put it behind the EPC controller, and let the
// motion manager fly a translational plant from the ground: a takeoff event to a point 1 m up,
// answered by the manager, whose trajectory manager joins the hover point with a connector
// within its limits. Reports how each tick was answered, the modes flown and the worst tick.
//
//   onboard_loop ARTIFACT.h5 [DATABASE] [TICKS]
//
// Everything that allocates happens before the loop starts; each tick the manager checks the
// estimate, handles events, samples the reference, forms the parameters and queries the
// database; the loop integrates the plant and sleeps until the next tick.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "epc/flight/epc_controller.hpp"
#include "epc/flight/motion_manager.hpp"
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
  if (db->data().model != "outer_loop") {
    std::fprintf(stderr, "onboard_loop: this example flies outer-loop databases only\n");
    return 1;
  }

  // Preallocated state: the controller (its workspace and parameter former), the motion
  // manager (its trajectory manager, queues and log) and the plant, the model's own
  // discretization at the 100 Hz control period, on the ground at the origin.
  epc::flight::EpcController controller(*db, epc::FeedforwardSwitch{});
  epc::flight::MotionConfig config;  // ground at z = 0, connectors within 2 m/s and 4 m/s^2
  epc::flight::MotionManager manager(config, controller, epc::Vec::Zero(3));
  const double period = 0.01;
  epc::Mat Ap = epc::Mat::Identity(6, 6);
  Ap.topRightCorner(3, 3) = period * epc::Mat::Identity(3, 3);
  epc::Mat Bp(6, 3);
  Bp << 0.5 * period * period * epc::Mat::Identity(3, 3), period * epc::Mat::Identity(3, 3);
  epc::Vec x = epc::Vec::Zero(6), xn(6), u0(3);
  // A planner's event: take off to a point 1 m up and hover there.
  epc::flight::MotionEvent takeoff;
  takeoff.kind = epc::flight::EventKind::kTakeoff;
  takeoff.target = epc::Vec3(1.0, -0.5, 1.0);
  manager.post(takeoff);
  int answered[4] = {0, 0, 0, 0};  // optimal, fallback, last resort, failed
  double worst_us = 0.0;

  auto next = std::chrono::steady_clock::now();
  for (int k = 0; k < ticks; ++k) {
    const double t = k * period;
    const auto t0 = std::chrono::steady_clock::now();
    const epc::flight::MotionOutput out = manager.tick(t, x, t, u0);  // the estimate: x at t
    const auto t1 = std::chrono::steady_clock::now();
    worst_us = std::max(worst_us, std::chrono::duration<double, std::micro>(t1 - t0).count());
    if (out.motors) ++answered[static_cast<int>(out.tick.outcome)];
    xn.noalias() = Ap * x;
    xn.noalias() += Bp * u0;
    x = xn;
    next += std::chrono::microseconds(static_cast<long>(period * 1e6));
    std::this_thread::sleep_until(next);
  }
  epc::flight::EventAnswer answer;
  while (manager.poll_answer(answer))
    std::printf("onboard_loop: %s event %s%s\n", epc::flight::to_string(answer.kind),
                answer.accepted ? "accepted" : "refused: ", answer.accepted ? "" : answer.reason);
  for (int i = 0; i < manager.transitions(); ++i) {
    const epc::flight::Transition& tr = manager.transition(i);
    std::printf("onboard_loop: %.2f s %s -> %s (%s)\n", tr.time, epc::flight::to_string(tr.from),
                epc::flight::to_string(tr.to), epc::flight::to_string(tr.cause));
  }
  std::printf(
      "onboard_loop: %d ticks at %.0f Hz: %d optimal, %d fallback, %d last resort, %d failed; "
      "worst tick %.1f us; mode %s; final position [%.3f %.3f %.3f]\n",
      ticks, 1.0 / period, answered[0], answered[1], answered[2], answered[3], worst_us,
      epc::flight::to_string(manager.mode()), x(0), x(1), x(2));
  const bool arrived = (x.head<3>() - takeoff.target).norm() < 0.05;
  return arrived && manager.mode() == epc::flight::Mode::kHover && answered[2] == 0 &&
                 answered[3] == 0
             ? 0
             : 1;
}
