// epc mission: the whole of a mission file flown by the runtime's motion manager over the
// rigid-body simulator (docs/mission.md). Every input is loaded and checked before the first
// tick; mission.json is written only after the flight.
#include "epc/compiler/mission/mission.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include "epc/compiler/config.hpp"
#include "epc/compiler/config_error.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/random_stream.hpp"
#include "epc/flight/epc_controller.hpp"
#include "epc/flight/mpc_controller.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"
#include "mission_controllers.hpp"
#include "mission_record.hpp"

namespace epc::compiler {
namespace {

MissionResult refused(int code, std::string why) {
  MissionResult r;
  r.exit_code = code;
  r.error = std::move(why);
  return r;
}

// What the ground does in a simulator that has none: it holds a vehicle whose motors are off
// at rest on it, and stops a descent that reaches it.
void ground_contact(Plant& plant, bool motors, double ground_z, Vec& truth) {
  plant.truth(truth);
  const double z = truth(2), vz = truth(5);
  if (!motors)
    plant.kick(Vec3(0.0, 0.0, ground_z - z), -truth.segment<3>(3));
  else if (z < ground_z)
    plant.kick(Vec3(0.0, 0.0, ground_z - z), Vec3(0.0, 0.0, vz < 0.0 ? -vz : 0.0));
}

// scripts/mission_figures.py DIR, found as the report's figure script is (EPC_SCRIPTS_DIR, the
// installed scripts, the source's).
bool draw_figures(const std::string& dir, std::string& note) {
  namespace fs = std::filesystem;
  std::string script;
  if (const char* v = std::getenv("EPC_SCRIPTS_DIR"))
    script = std::string(v) + "/mission_figures.py";
  for (const char* d : {EPC_INSTALLED_SCRIPTS_DIR, EPC_SOURCE_SCRIPTS_DIR})
    if (script.empty() || !fs::exists(script))
      if (fs::exists(std::string(d) + "/mission_figures.py"))
        script = std::string(d) + "/mission_figures.py";
  if (script.empty() || !fs::exists(script)) {
    note = "scripts/mission_figures.py not found (set EPC_SCRIPTS_DIR): no figures";
    return false;
  }
  const std::string python = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  const std::string cmd = python + " '" + script + "' '" + dir + "'";
  if (const int rc = std::system(cmd.c_str()); rc != 0) {
    note = cmd + " exited with status " + std::to_string(rc) + ": no figures";
    return false;
  }
  return true;
}

}  // namespace

MissionResult run_mission(const MissionOptions& o) {
  MissionSpec spec;
  BuildConfig cfg;
  try {
    spec = load_mission(o.mission);
    cfg = load_build_config(spec.config_file);
  } catch (const ConfigError& e) {
    return refused(2, e.what());
  }
  namespace fs = std::filesystem;
  const std::vector<std::string> inputs = {o.mission, o.database, spec.config_file};
  if (o.out_dir.empty()) return refused(2, "-o: an output folder is required");
  if (std::string bad = io::check_output_path(o.out_dir, inputs, io::OutputKind::kFolder);
      !bad.empty())
    return refused(2, "-o: " + bad);
  const std::string json_path = (fs::path(o.out_dir) / "mission.json").string();
  if (fs::is_directory(o.out_dir))
    for (const char* name : {"mission.json", "mission_ticks.csv"})
      if (std::string bad = io::check_output_path((fs::path(o.out_dir) / name).string(), inputs);
          !bad.empty())
        return refused(2, "-o: " + bad);

  // The controller: EPC on the artifact's outer-loop database, or the problem's plain MPC.
  std::unique_ptr<Database> db;
  std::unique_ptr<flight::Controller> controller;
  const FeedforwardSwitch feedforward{};
  try {
    if (!o.database.empty()) {
      io::LoadResult loaded = io::read_artifact(o.database);
      if (!loaded.ok) return refused(2, "--database: " + loaded.error);
      std::size_t i = 0;
      while (i < loaded.databases.size() && loaded.databases[i].model != "outer_loop") ++i;
      if (i == loaded.databases.size())
        return refused(2, "--database: " + o.database +
                              ": no outer_loop database (a mission flies the cascaded rigid body)");
      std::string error;
      db = Database::create(std::move(loaded.databases[i]), &error);
      if (!db) return refused(2, "--database: " + o.database + ": " + error);
      if (o.driver == EpcDriver::kCompiler)
        controller = std::make_unique<ReplayPathController>(*db, feedforward);
      else
        controller = std::make_unique<flight::EpcController>(*db, feedforward);
    } else {
      if (cfg.project.problem.model != "outer_loop")
        return refused(2, spec.config_file + ": problem " + cfg.project.problem_file +
                              ": a mission flies an outer_loop problem, not " +
                              cfg.project.problem.model);
      controller = std::make_unique<flight::MpcController>(
          database_data(cfg.project.vehicle, cfg.project.problem), feedforward);
    }
  } catch (const std::invalid_argument& e) {
    return refused(2, e.what());
  }
  std::shared_ptr<PlantFactory> plants;
  try {
    plants = make_plants(cfg.plant, cfg.project.vehicle, "outer_loop");
  } catch (const std::invalid_argument& e) {
    return refused(2, spec.config_file + ": " + e.what());
  }
  std::unique_ptr<Plant> plant = plants->make(mix_stream(spec.seed, 0));

  // The flight: the planner posts each event at its time, the estimator publishes (or not,
  // during a dropout), the manager ticks, the simulator flies its command.
  const double period = plant->period();
  const long ticks = std::lround(spec.duration / period);
  plant->reset(spec.start, Vec3::Zero(), spec.start_yaw);
  const Vec blind = spec.blind_acceleration;
  flight::MotionManager mm(spec.motion, *controller, blind);
  MissionRecorder rec(spec, mm, db != nullptr);
  Vec x(6), truth(6), u = Vec::Zero(3);
  plant->estimate(x);
  double stamp = 0.0, dropout_until = -1.0;
  std::size_t next = 0;
  for (long k = 0; k < ticks; ++k) {
    const double t = static_cast<double>(k) * period;
    for (; next < spec.events.size() && spec.events[next].at <= t + 1e-9; ++next) {
      const MissionEvent& e = spec.events[next];
      if (e.dropout > 0.0) dropout_until = t + e.dropout;
      for (const flight::MotionEvent& m : e.posts)
        if (!mm.post(m)) rec.queue_full(m.id, t);
      rec.sent(next, t);
    }
    if (t >= dropout_until) {
      plant->estimate(x);
      stamp = t;
    }
    plant->truth(truth);
    const flight::MotionOutput out = mm.tick(t, x, stamp, u);
    StateReference ref;
    mm.reference().sample(t, ref);
    rec.tick(t, out, truth, ref, u);
    ReferenceSample rs;
    rs.p = ref.p;
    rs.v = ref.v;
    rs.a = ref.flat.a;
    rs.yaw = ref.flat.yaw;
    rs.yaw_rate = ref.flat.yaw_rate;
    plant->apply(PlantCommand{ConstVecRef(u), controller->plan_dt(), &rs, false});
    ground_contact(*plant, out.motors, spec.motion.ground_z, truth);
  }
  rec.finish(static_cast<double>(ticks) * period);

  MissionResult r;
  r.json = rec.json(o, *controller, plants->describe());
  r.summary = rec.summary();
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) return refused(1, o.out_dir + ": " + ec.message());
  std::string bad = io::write_output_file(json_path, r.json);
  if (bad.empty())
    bad = io::write_output_file((fs::path(o.out_dir) / "mission_ticks.csv").string(),
                                rec.ticks_csv());
  if (!bad.empty()) return refused(1, bad);
  if (o.figures) r.figures = draw_figures(o.out_dir, r.note);
  return r;
}

}  // namespace epc::compiler
