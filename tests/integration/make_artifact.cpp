// Writes a small controller-database artifact for the installed-package tests: the
// default outer-loop problem, controllers from a short circle and line flight.
#include <cstdio>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/db/builder.hpp"
#include "epc/io/artifact.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_artifact OUT.h5\n");
    return 2;
  }
  using namespace epc;
  using namespace epc::compiler;
  const ProjectConfig cfg = load_project_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  DatabaseData d = database_data(cfg.vehicle, cfg.problem);
  d.name = "outer";
  DatabaseBuilder b(d);
  ClosedLoopOptions o;
  o.steps = 800;
  o.control_period = 0.01;
  Vec x0 = Vec::Zero(6);
  x0 << 2, 0, 1, 0, 0, 0;
  const ClosedLoopResult circle =
      run_outer_loop_mpc(d.problem, CircleTrajectory(2, 2, 1, 10), x0, o);
  x0 << 0, 0, 0, 0, 0, 0;
  const ClosedLoopResult line = run_outer_loop_mpc(
      d.problem, BackAndForthLine(Vec3(0, 0, 0), Vec3(1, -0.5, 1), 1.5, 10), x0, o);
  for (const ClosedLoopResult* r : {&circle, &line}) {
    b.break_chain();
    for (std::size_t k = 0; k < r->parameters.size(); ++k)
      b.observe(r->parameters[k],
                IndexSpan{r->active_sets[k].data(), static_cast<int>(r->active_sets[k].size())});
  }
  std::string err;
  if (!io::write_artifact(argv[1], {b.finish()}, &err)) {
    std::fprintf(stderr, "make_artifact: %s\n", err.c_str());
    return 1;
  }
  std::printf("make_artifact: %ld controllers -> %s\n", b.entries(), argv[1]);
  return 0;
}
