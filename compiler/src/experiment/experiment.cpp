#include "epc/compiler/experiment/experiment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "../explore/build_yaml.hpp"
#include "../feedforward_yaml.hpp"
#include "../trajectory_yaml.hpp"
#include "../yaml_reader.hpp"
#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/control/attitude_mpc.hpp"

namespace epc::compiler {
namespace {

ReferenceSpec load_reference(const YamlReader& r, const std::string& dir) {
  r.allow_only({"name", "step", "trajectory", "duration"});
  ReferenceSpec ref;
  ref.name = r.at("name").as_string();
  if (r.has("step") == r.has("trajectory")) r.fail("exactly one of 'step' or 'trajectory'");
  if (r.has("step")) {
    const YamlReader s = r.at("step");
    s.allow_only({"from", "to", "at", "yaw"});
    StepSetpoint a, b;
    a.p = s.at("from").as_vector(3);
    b.p = s.at("to").as_vector(3);
    b.t = s.at("at").as_double();
    if (!(b.t > 0)) s.at("at").fail("a positive step time [s]");
    a.yaw = b.yaw = s.has("yaw") ? s.at("yaw").as_double() : 0.0;
    const double d = r.has("duration") ? r.at("duration").as_double() : b.t + 5.0;
    ref.step = true;
    ref.from = a.p;
    ref.to = b.p;
    ref.step_at = b.t;
    if ((b.p - a.p).norm() == 0) s.at("to").fail("a setpoint other than 'from'");
    ref.trajectory = std::make_shared<StepTrajectory>(std::vector<StepSetpoint>{a, b}, d);
  } else {
    const std::vector<TrajectoryFamily> fams = load_trajectory_families(r.at("trajectory"), dir);
    if (fams.size() != 1 || fams[0].count() != 1)
      r.at("trajectory").fail("a list of exactly one family with count 1");
    ref.trajectory = std::shared_ptr<const Trajectory>(fams[0].make(0));
  }
  ref.duration = ref.trajectory->duration() + 1.0;
  if (r.has("duration")) {
    ref.duration = r.at("duration").as_double();
    if (!(ref.duration > 0)) r.at("duration").fail("a positive flight time [s]");
  }
  return ref;
}

// A block of standard deviations per three states: {position, velocity} of the outer loop or
// {attitude, rate} of the inner one, starting from `out`. A measurement needs both, positive;
// process noise may leave one out (zero).
Vec load_noise_block(const YamlReader& r, bool inner, bool measurement, Vec out) {
  const char* keys[2] = {inner ? "attitude" : "position", inner ? "rate" : "velocity"};
  r.allow_only({keys[0], keys[1]});
  for (int i = 0; i < 2; ++i) {
    if (!measurement && !r.has(keys[i])) continue;
    const double sd = r.at(keys[i]).as_double();
    if (!(measurement ? sd > 0 : sd >= 0))
      r.at(keys[i]).fail(std::string(measurement
                                         ? "a positive standard deviation"
                                         : "a standard deviation >= 0 per prediction step") +
                         (inner ? " ([rad], [rad/s])" : " ([m], [m/s])"));
    out.segment<3>(3 * i).setConstant(sd);
  }
  return out;
}

// `robust:` of an outer-loop controller (process noise {position, velocity}) or of its inner
// loop ({attitude, rate}).
RobustSpec load_robust(const YamlReader& r, bool inner) {
  r.allow_only({"probability", "process_noise", "measurement_noise", "quantile", "ancillary"});
  RobustSpec s;
  s.enabled = true;
  if (r.has("ancillary")) {
    const std::string a = r.at("ancillary").as_string();
    if (a != "lqr" && a != "none")
      r.at("ancillary").fail("'lqr' (the LQR gain of the problem's weights) or 'none' (S = 0)");
    s.ancillary = a == "lqr";
  }
  if (r.has("probability")) {
    s.probability = r.at("probability").as_double();
    if (!(s.probability > 0 && s.probability < 1))
      r.at("probability").fail("a probability in (0, 1), e.g. 0.99997");
  }
  if (r.has("process_noise"))
    s.process_std = load_noise_block(r.at("process_noise"), inner, false, s.process_std);
  if (r.has("measurement_noise"))
    s.measurement_std = load_noise_block(r.at("measurement_noise"), inner, true, Vec::Zero(6));
  if (r.has("quantile")) {
    const std::string q = r.at("quantile").as_string();
    if (q == "ellipsoid")
      s.quantile = RobustQuantile::kEllipsoid;
    else if (q == "per_row")
      s.quantile = RobustQuantile::kPerRow;
    else
      r.at("quantile")
          .fail("'ellipsoid' (chi-square of the state dimension, eq. 3.7) or 'per_row'");
  }
  return s;
}

LearnerSpec load_learner_spec(const YamlReader& r, const std::string& dir) {
  r.allow_only({"kind", "bandwidth", "window", "gain", "warmup_flights", "snapshot", "load",
                "init_d", "w_gen", "features", "sigma_n", "forgetting"});
  LearnerSpec s;
  s.kind = r.at("kind").as_string();
  if (s.kind != "lwpr" && s.kind != "issgpr" && s.kind != "luenberger")
    r.at("kind").fail("'lwpr', 'issgpr' or 'luenberger'");
  if (r.has("bandwidth")) {
    s.bandwidth_hz = r.at("bandwidth").as_double();
    if (!(s.bandwidth_hz >= 0)) r.at("bandwidth").fail("a bandwidth >= 0 [Hz] (0: no filter)");
  }
  if (r.has("window")) {
    s.window = r.at("window").as_int();
    if (s.window < 1) r.at("window").fail("an integer >= 1 [ticks]");
  }
  if (r.has("gain")) {
    s.gain = r.at("gain").as_double();
    if (!(s.gain > 0 && s.gain <= 1)) r.at("gain").fail("an observer gain in (0, 1]");
  }
  if (r.has("warmup_flights")) {
    s.warmup_flights = r.at("warmup_flights").as_int();
    if (s.warmup_flights < 0) r.at("warmup_flights").fail("an integer >= 0");
  }
  // Learner settings; the learner's own validate() judges their values (make_learner).
  const auto only_for = [&](const char* key, const char* kind) {
    if (r.has(key) && s.kind != kind)
      r.at(key).fail(std::string("a key of the ") + kind + " learner");
  };
  only_for("init_d", "lwpr");
  only_for("w_gen", "lwpr");
  only_for("features", "issgpr");
  only_for("sigma_n", "issgpr");
  only_for("forgetting", "issgpr");
  only_for("gain", "luenberger");
  if (r.has("init_d")) s.lwpr_init_d = r.at("init_d").as_double();
  if (r.has("w_gen")) s.lwpr_w_gen = r.at("w_gen").as_double();
  if (r.has("features")) s.issgpr_features = r.at("features").as_int();
  if (r.has("sigma_n")) s.issgpr_sigma_n = r.at("sigma_n").as_double();
  if (r.has("forgetting")) s.issgpr_forgetting = r.at("forgetting").as_double();
  const std::string bad = learner_settings_error(s);
  if (!bad.empty()) r.fail("usable learner settings (" + bad + ")");
  if (r.has("snapshot")) s.snapshot = path_from(dir, r.at("snapshot").as_string());
  if (r.has("load")) s.load = path_from(dir, r.at("load").as_string());
  return s;
}

ControllerSpec load_controller(const YamlReader& c, const std::string& dir,
                               const PlantConfig& plant) {
  c.allow_only({"id", "name", "kind", "problem", "feedforward", "database", "check_exact", "kp",
                "kd", "simulator", "inner", "robust", "learner", "order"});
  ControllerSpec s;
  s.id = c.at("id").as_string();
  s.name = c.has("name") ? c.at("name").as_string() : s.id;
  s.kind = c.at("kind").as_string();
  s.plant = c.has("simulator") ? load_plant(c.at("simulator")) : plant;
  if (s.kind == "mpc" || s.kind == "epc") {
    s.problem = load_problem_config(c.at("problem").as_file(dir));
    if (s.problem.model != "outer_loop" && s.problem.model != "full_state")
      c.at("problem").fail("an outer_loop or full_state problem");
    s.feedforward = s.problem.feedforward;
    if (s.kind == "epc") {
      if (c.has("database")) s.database = path_from(dir, c.at("database").as_string());
      if (c.has("check_exact")) s.check_exact = c.at("check_exact").as_bool();
    }
  } else if (s.kind == "pd") {
    s.kp = c.at("kp").as_vector(3);
    s.kd = c.at("kd").as_vector(3);
    if (!(s.kp.array() > 0).all()) c.at("kp").fail("three positive gains [1/s^2]");
    if (!(s.kd.array() >= 0).all()) c.at("kd").fail("three non-negative gains [1/s]");
  } else {
    c.at("kind").fail("'mpc' (exact QP every tick), 'epc' (database) or 'pd'");
  }
  if (c.has("feedforward")) s.feedforward = read_feedforward(c.at("feedforward"), s.feedforward);
  if (c.has("inner")) {
    const YamlReader in = c.at("inner");
    in.allow_only({"problem", "database", "robust", "max_candidates"});
    if (in.has("max_candidates")) {
      s.inner_max_candidates = in.at("max_candidates").as_int();
      if (s.inner_max_candidates < 0) in.at("max_candidates").fail("an integer >= 0 (0: no cap)");
    }
    if (in.has("robust")) s.inner_robust = load_robust(in.at("robust"), true);
    if (s.kind != "pd" && s.problem.model != "outer_loop")
      in.fail("no inner loop: the full-state controller has none");
    s.has_inner = true;
    s.inner_problem = load_problem_config(in.at("problem").as_file(dir));
    if (s.inner_problem.model != "inner_loop") in.at("problem").fail("an inner_loop problem");
    if (in.has("database")) {
      const std::string d = in.at("database").as_string();
      if (d == "same" && s.kind != "epc")
        in.at("database").fail("a path ('same' is for epc controllers: their own artifact)");
      s.inner_database = d == "same" ? d : path_from(dir, d);
    }
  }
  const bool outer_qp = s.kind != "pd" && s.problem.model == "outer_loop";
  if (c.has("robust")) {
    if (!outer_qp) c.at("robust").fail("robust tightening on an outer_loop mpc or epc controller");
    s.robust = load_robust(c.at("robust"), false);
  }
  if (c.has("learner")) {
    if (!outer_qp) c.at("learner").fail("a learned model on an outer_loop mpc or epc controller");
    s.learner = load_learner_spec(c.at("learner"), dir);
  }
  if (c.has("order")) {
    const std::string o = c.at("order").as_string();
    if (s.kind != "epc") c.at("order").fail("a query order on an epc controller");
    if (o == "markov")
      s.order = QueryOrder::kMarkov;
    else if (o == "importance")
      s.order = QueryOrder::kImportanceScan;
    else if (o == "last_use")
      s.order = QueryOrder::kLastUse;
    else
      c.at("order").fail(
          "'markov' (Alg. 4), 'importance' (the stored visit order) or 'last_use' (Alg. 1)");
  }
  return s;
}

std::unique_ptr<TrackingController> make_controller(const ControllerSpec& c,
                                                    const VehicleConfig& vehicle, bool want_plan,
                                                    const DatabaseLoader& load) {
  if (c.kind == "pd") return std::make_unique<PdController>(c.kp, c.kd, c.feedforward);
  DatabaseData base = database_data(vehicle, c.problem);
  if (c.kind == "mpc") return std::make_unique<MpcController>(std::move(base), c.feedforward);
  if (c.database.empty())
    throw std::runtime_error("controller '" + c.id +
                             "': kind epc needs a database (key 'database' or --database " + c.id +
                             "=PATH; build one with epc build)");
  DatabaseData d;
  std::string error;
  if (!load || !load(c.database, c.problem.model, d, error))
    throw std::runtime_error("controller '" + c.id + "': " + c.database + ": " + error);
  if (d.model != c.problem.model)
    throw std::runtime_error("controller '" + c.id + "': " + c.database + " holds a " + d.model +
                             " database, the problem is " + c.problem.model);
  std::shared_ptr<const Database> db = Database::create(std::move(d), &error);
  if (!db) throw std::runtime_error("controller '" + c.id + "': " + c.database + ": " + error);
  return std::make_unique<EpcController>(std::move(db), c.feedforward, c.check_exact, want_plan);
}

FlightRecord fly_once(const ExperimentSpec& spec, const ControllerSpec& cs,
                      const ReferenceSpec& ref, const DatabaseLoader& load, ModelLearner* learner) {
  const std::string model = cs.kind == "pd" ? "outer_loop" : cs.problem.model;
  AttitudeFactory attitude;
  std::shared_ptr<AttitudeMpcController> inner;
  if (cs.has_inner) {
    AttitudeMpcOptions ao;
    ao.record = false;
    ao.record_capacity = 0;
    ao.timing_capacity = 1 << 16;
    ao.parameters.input_feedforward = cs.feedforward.input;
    ao.parameters.rate_reference = cs.feedforward.state;
    ao.query.max_candidates = cs.inner_max_candidates;
    if (cs.inner_robust.enabled) {
      ao.robust = true;
      ao.robust_config = robust_config(cs.inner_robust);
    }
    // 'same': the inner_loop database of the controller's own artifact (a cascaded build).
    const std::string inner_path = cs.inner_database == "same" ? cs.database : cs.inner_database;
    if (cs.inner_database.empty()) {
      const DatabaseData base = database_data(spec.vehicle, cs.inner_problem);
      attitude = [&inner, base, ao] {
        inner = std::make_shared<AttitudeMpcController>(base, ao);
        return inner;
      };
    } else {
      DatabaseData d;
      std::string error;
      if (!load || !load(inner_path, "inner_loop", d, error))
        throw std::runtime_error("controller '" + cs.id + "': inner database " + inner_path + ": " +
                                 error);
      std::shared_ptr<const Database> db = Database::create(std::move(d), &error);
      if (!db) throw std::runtime_error("controller '" + cs.id + "': " + inner_path + ": " + error);
      attitude = [&inner, db, ao] {
        inner = std::make_shared<AttitudeMpcController>(db, ao);
        return inner;
      };
    }
  }
  const auto plants = make_plants(cs.plant, spec.vehicle, model, attitude);
  const std::unique_ptr<Plant> plant = plants->make(spec.seed);
  const std::unique_ptr<TrackingController> ctl =
      make_controller(cs, spec.vehicle, plant->wants_plan(), load);
  // The problem's state rows of the first predicted step, in absolute coordinates: the
  // constraints the true state is judged against.
  Mat Gx1;
  Vec gx1;
  if (cs.kind != "pd") {
    const MpcProblem problem = database_data(spec.vehicle, cs.problem).problem;
    Gx1 = problem.Gx[0];
    gx1 = problem.gx[0];
    if (cs.robust.enabled || learner)
      ctl->set_adjustments(std::make_unique<TickAdjustments>(problem, cs.robust, learner,
                                                             cs.learner, plant->period()));
  }
  if (auto* e = dynamic_cast<EpcController*>(ctl.get())) e->set_order(cs.order);
  Mat Gi1;  // the inner problem's rows of the first predicted step, on x12.tail(6)
  Vec gi1;
  if (cs.has_inner) {
    const MpcProblem inner_problem = database_data(spec.vehicle, cs.inner_problem).problem;
    Gi1 = inner_problem.Gx[0];
    gi1 = inner_problem.gx[0];
  }
  TickAdjustments* adjust = ctl->adjustments();
  Vec estimate_std(plant->state_size());
  double margin_sum = 0, perturbation_sum = 0;
  FlightRecord rec;
  rec.controller = cs.name;
  rec.reference = ref.name;
  const Trajectory& traj = *ref.trajectory;
  const ReferenceSample r0 = traj.sample(0.0);
  plant->reset(r0.p, r0.v, r0.yaw);
  const double period = plant->period();
  const long ticks = std::max(1L, static_cast<long>(std::floor(ref.duration / period + 1e-9)));
  Vec x(plant->state_size()), truth(plant->state_size()), x12(12), plan;
  const bool rigid = plant->vehicle_state(x12);
  rec.max_tilt = rigid ? 0.0 : std::numeric_limits<double>::quiet_NaN();
  Vec3 abs_sum = Vec3::Zero();
  for (long k = 0; k < ticks; ++k) {
    const double t = static_cast<double>(k) * period;
    const ReferenceSample ref_t = traj.sample(t);
    plant->truth(truth);
    const Vec3 e = truth.head<3>() - ref_t.p;
    double roll = 0, pitch = 0, yaw = 0;
    if (rigid) {
      plant->vehicle_state(x12);
      roll = x12(6);
      pitch = x12(7);
      yaw = x12(8);
      if (Gi1.rows() > 0) {
        const double excess = (Gi1 * x12.tail<6>() - gi1).maxCoeff();
        if (excess > 1e-3) ++rec.inner_violation_ticks;
        rec.inner_max_violation = std::max(rec.inner_max_violation, excess);
      }
      const double tilt = std::acos(std::clamp(std::cos(roll) * std::cos(pitch), -1.0, 1.0));
      rec.max_tilt = std::max(rec.max_tilt, tilt);
    }
    rec.t.push_back(t);
    rec.p.push_back(truth.head<3>());
    rec.p_ref.push_back(ref_t.p);
    rec.roll.push_back(roll);
    rec.pitch.push_back(pitch);
    rec.yaw.push_back(yaw);
    if (!truth.allFinite() || e.norm() > spec.divergence_distance ||
        (rigid && rec.max_tilt > 1.5)) {
      rec.diverged = true;
      rec.diverged_at = t;
      break;
    }
    abs_sum += e.cwiseAbs();
    rec.max_error = std::max(rec.max_error, e.norm());
    rec.max_abs_velocity = rec.max_abs_velocity.cwiseMax(truth.segment<3>(3).cwiseAbs());
    if (Gx1.rows() > 0 && Gx1.cols() == truth.size()) {
      const double excess = (Gx1 * truth - gx1).maxCoeff();
      if (excess > 1e-3) ++rec.violation_ticks;
      rec.max_violation = std::max(rec.max_violation, excess);
    }
    ++rec.ticks;

    plant->estimate(x);
    if (adjust) {
      plant->estimate_std(estimate_std);
      adjust->set_estimate_std(estimate_std);
    }
    const int used = ctl->command(x, traj, t, plan);
    if (adjust) {
      const double m = adjust->first_velocity_margin();
      margin_sum += m;
      rec.max_margin = std::max(rec.max_margin, m);
      perturbation_sum += adjust->perturbation().norm();
    }
    PlantCommand cmd{plan.head(used), ctl->plan_dt(), &ref_t};
    cmd.attitude_feedforward = ctl->attitude_feedforward();
    plant->apply(cmd);
  }
  rec.flown_s = static_cast<double>(rec.ticks) * period;
  if (rec.ticks > 0) {
    rec.mae = abs_sum / static_cast<double>(rec.ticks);
    rec.mean_margin = margin_sum / static_cast<double>(rec.ticks);
    rec.mean_perturbation = perturbation_sum / static_cast<double>(rec.ticks);
  }
  const double physics =
      static_cast<double>(rec.ticks) * period * cs.plant.simulator.physics_rate_hz;
  rec.saturated_fraction =
      physics > 0 ? static_cast<double>(plant->saturated_steps()) / physics : 0.0;
  rec.stats = ctl->stats;
  if (inner) {
    const AttitudeMpcCounters& ic = inner->counters();
    rec.inner_ticks = ic.ticks;
    rec.inner_qp_failures = ic.qp_failures;
    rec.inner_hits = ic.hits;
    rec.inner_fallbacks = ic.fallbacks;
    if (ic.ticks > 0) {
      rec.inner_checks = static_cast<double>(ic.candidates) / static_cast<double>(ic.ticks);
      rec.inner_mean_margin = ic.rate_margin_sum / static_cast<double>(ic.ticks);
    }
    rec.inner_max_margin = ic.max_rate_margin;
    rec.inner_tick_us = inner->tick_us();
  }
  if (ref.step) {
    // Progress along the step direction: 0 at `from`, 1 at `to`.
    const Vec3 d = ref.to - ref.from;
    double t10 = -1, t90 = -1, peak = 0;
    for (std::size_t k = 0; k < rec.t.size(); ++k) {
      const double s = (rec.p[k] - ref.from).dot(d) / d.squaredNorm();
      if (rec.t[k] < ref.step_at) continue;
      if (t10 < 0 && s >= 0.1) t10 = rec.t[k];
      if (t90 < 0 && s >= 0.9) t90 = rec.t[k];
      peak = std::max(peak, s);
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    rec.rise_time = t10 >= 0 && t90 >= 0 ? t90 - t10 : nan;
    rec.overshoot = 100.0 * std::max(0.0, peak - 1.0);
  }
  return rec;
}

// A controller with a learned model flies its warm-up flights first, the model carrying
// over (as a snapshot loaded for the next flight would), and is scored on the last one.
FlightRecord fly(const ExperimentSpec& spec, const ControllerSpec& cs, const ReferenceSpec& ref,
                 const DatabaseLoader& load) {
  std::unique_ptr<ModelLearner> learner;
  try {
    learner = make_learner(cs.learner);
    if (learner && !cs.learner.load.empty()) load_learner(cs.learner.load, *learner);
  } catch (const std::exception& e) {
    throw std::runtime_error("controller '" + cs.id + "': " + e.what());
  }
  const int warmup = learner ? cs.learner.warmup_flights : 0;
  FlightRecord rec;
  for (int i = 0; i <= warmup; ++i) rec = fly_once(spec, cs, ref, load, learner.get());
  rec.warmup_flights = warmup;
  if (learner && !cs.learner.snapshot.empty()) {
    try {
      const std::filesystem::path parent = std::filesystem::path(cs.learner.snapshot).parent_path();
      if (!parent.empty()) std::filesystem::create_directories(parent);
      save_learner(*learner, cs.learner.snapshot);
    } catch (const std::exception& e) {
      throw std::runtime_error("controller '" + cs.id + "': " + e.what());
    }
  }
  return rec;
}

}  // namespace

ExperimentSpec load_experiment(const std::string& path) {
  const YamlReader root = YamlReader::load(path);
  root.allow_only({"title", "vehicle", "simulator", "seed", "divergence_distance", "references",
                   "controllers"});
  const std::string dir = std::filesystem::path(path).parent_path().string();
  ExperimentSpec s;
  s.file = path;
  s.title = root.has("title") ? root.at("title").as_string() : path;
  s.vehicle = load_vehicle_config(root.at("vehicle").as_file(dir));
  const PlantConfig plant =
      root.has("simulator") ? load_plant(root.at("simulator")) : PlantConfig{};
  if (root.has("seed")) {
    const int seed = root.at("seed").as_int();
    if (seed < 0) root.at("seed").fail("an integer >= 0");
    s.seed = static_cast<std::uint64_t>(seed);
  }
  if (root.has("divergence_distance")) {
    s.divergence_distance = root.at("divergence_distance").as_double();
    if (!(s.divergence_distance > 0))
      root.at("divergence_distance").fail("a positive distance [m]");
  }
  const YamlReader refs = root.at("references");
  if (!refs.is_sequence() || refs.size() == 0) refs.fail("a non-empty list of references");
  for (std::size_t i = 0; i < refs.size(); ++i)
    s.references.push_back(load_reference(refs.at(i), dir));
  const YamlReader ctls = root.at("controllers");
  if (!ctls.is_sequence() || ctls.size() == 0) ctls.fail("a non-empty list of controllers");
  for (std::size_t i = 0; i < ctls.size(); ++i) {
    ControllerSpec c = load_controller(ctls.at(i), dir, plant);
    c.feedforward = with_vehicle_thrust_limit(c.feedforward, s.vehicle);
    for (const ControllerSpec& o : s.controllers)
      if (o.id == c.id) ctls.at(i).at("id").fail("an id not used by another controller");
    s.controllers.push_back(std::move(c));
  }
  return s;
}

std::vector<FlightRecord> run_experiment(const ExperimentSpec& spec, const DatabaseLoader& load) {
  std::vector<FlightRecord> out;
  for (const ReferenceSpec& ref : spec.references)
    for (const ControllerSpec& c : spec.controllers) out.push_back(fly(spec, c, ref, load));
  return out;
}

std::string format_experiment(const ExperimentSpec& spec, const std::vector<FlightRecord>& recs) {
  std::ostringstream os;
  char line[512];
  os << spec.title << "\n\n";
  std::snprintf(line, sizeof line, "%-24s %-22s %8s %8s %8s %8s %7s %6s %6s  %s\n", "controller",
                "reference", "MAE x", "MAE y", "MAE z", "max err", "max|v|", "tilt", "sat",
                "result");
  os << line;
  std::snprintf(line, sizeof line, "%-24s %-22s %8s %8s %8s %8s %7s %6s %6s\n", "", "", "[cm]",
                "[cm]", "[cm]", "[cm]", "[m/s]", "[rad]", "[%]");
  os << line;
  for (const FlightRecord& r : recs) {
    const double vmax = r.max_abs_velocity.head<2>().norm();
    std::string result = "tracked";
    if (r.diverged) {
      char b[64];
      std::snprintf(b, sizeof b, "diverged at %.2f s", r.diverged_at);
      result = b;
    } else if (r.saturated_fraction > 0.05) {
      result = "tracked, rotors saturating";
    }
    std::snprintf(line, sizeof line, "%-24s %-22s %8.3f %8.3f %8.3f %8.2f %7.2f %6.3f %6.1f  %s\n",
                  r.controller.c_str(), r.reference.c_str(), 100 * r.mae(0), 100 * r.mae(1),
                  100 * r.mae(2), 100 * r.max_error, vmax, r.max_tilt, 100 * r.saturated_fraction,
                  result.c_str());
    os << line;
  }
  bool any_step = false;
  for (const ReferenceSpec& ref : spec.references) any_step = any_step || ref.step;
  if (any_step) {
    os << "\n";
    std::snprintf(line, sizeof line, "%-24s %-22s %10s %10s\n", "controller", "reference",
                  "rise [s]", "overshoot");
    os << line;
    std::snprintf(line, sizeof line, "%-24s %-22s %10s %10s\n", "", "", "10-90 %", "[%]");
    os << line;
    std::size_t i = 0;
    for (const ReferenceSpec& ref : spec.references)
      for (std::size_t c = 0; c < spec.controllers.size(); ++c, ++i) {
        if (!ref.step) continue;
        const FlightRecord& r = recs[i];
        std::snprintf(line, sizeof line, "%-24s %-22s %10.3f %10.1f\n", r.controller.c_str(),
                      r.reference.c_str(), r.rise_time, r.overshoot);
        os << line;
      }
  }
  bool any_constraint_figures = false;
  for (const ControllerSpec& c : spec.controllers)
    any_constraint_figures = any_constraint_figures || c.robust.enabled || !c.learner.kind.empty();
  if (any_constraint_figures) {
    os << "\n";
    std::snprintf(line, sizeof line, "%-24s %-22s %10s %10s %10s %10s %10s %7s\n", "controller",
                  "reference", "violating", "max excess", "margin", "margin", "|a_d|", "warm-up");
    os << line;
    std::snprintf(line, sizeof line, "%-24s %-22s %10s %10s %10s %10s %10s %7s\n", "", "", "ticks",
                  "", "mean", "max", "[m/s^2]", "flights");
    os << line;
    for (const FlightRecord& r : recs) {
      std::snprintf(line, sizeof line, "%-24s %-22s %10ld %10.4f %10.4f %10.4f %10.4f %7d\n",
                    r.controller.c_str(), r.reference.c_str(), r.violation_ticks,
                    std::max(0.0, r.max_violation), r.mean_margin, r.max_margin,
                    r.mean_perturbation, r.warmup_flights);
      os << line;
    }
  }
  bool any_inner = false;
  for (const ControllerSpec& c : spec.controllers) any_inner = any_inner || c.has_inner;
  if (any_inner) {
    os << "\n";
    std::snprintf(line, sizeof line, "%-24s %-22s %10s %10s %10s %10s %8s %10s %10s\n",
                  "controller", "inner loop:", "violating", "max excess", "margin", "margin",
                  "checks", "tick med", "tick p99");
    os << line;
    std::snprintf(line, sizeof line, "%-24s %-22s %10s %10s %10s %10s %8s %10s %10s\n", "", "",
                  "ticks", "", "mean", "max", "/tick", "[us]", "[us]");
    os << line;
    for (const FlightRecord& r : recs) {
      if (r.inner_ticks == 0) continue;
      char checks[32] = "-";  // exact inner MPC: no database checks
      if (r.inner_hits + r.inner_fallbacks > 0)
        std::snprintf(checks, sizeof checks, "%.2f", r.inner_checks);
      std::snprintf(line, sizeof line, "%-24s %-22s %10ld %10.4f %10.4f %10.4f %8s %10.2f %10.2f\n",
                    r.controller.c_str(), r.reference.c_str(), r.inner_violation_ticks,
                    std::max(0.0, r.inner_max_violation), r.inner_mean_margin, r.inner_max_margin,
                    checks, quantile(r.inner_tick_us, 0.5), quantile(r.inner_tick_us, 0.99));
      os << line;
    }
  }
  os << "\n";
  std::snprintf(line, sizeof line, "%-24s %-22s %7s %8s %8s %9s %7s %9s %9s %12s  %s\n",
                "controller", "reference", "ticks", "QP", "DB hits", "fallback", "checks",
                "tick med", "tick p99", "max|u-u_QP|", "inner attitude MPC");
  os << line;
  std::snprintf(line, sizeof line, "%-24s %-22s %7s %8s %8s %9s %7s %9s %9s\n", "", "", "",
                "solves", "", "", "/tick", "[us]", "[us]");
  os << line;
  for (const FlightRecord& r : recs) {
    const ControllerStats& s = r.stats;
    char dev[32] = "-";
    if (s.compared > 0) std::snprintf(dev, sizeof dev, "%.1e", s.max_deviation);
    char inner[96] = "";
    if (r.inner_ticks > 0 && r.inner_hits + r.inner_fallbacks > 0)
      std::snprintf(inner, sizeof inner, "%ld ticks, %ld hits, %ld fallback", r.inner_ticks,
                    r.inner_hits, r.inner_fallbacks);
    else if (r.inner_ticks > 0)
      std::snprintf(inner, sizeof inner, "%ld ticks, %ld QP failures", r.inner_ticks,
                    r.inner_qp_failures);
    char checks[32] = "-";
    if (s.hits + s.fallbacks > 0)
      std::snprintf(checks, sizeof checks, "%.2f",
                    static_cast<double>(s.candidates) / static_cast<double>(s.ticks));
    std::snprintf(line, sizeof line, "%-24s %-22s %7ld %8ld %8ld %9ld %7s %9.2f %9.2f %12s  %s\n",
                  r.controller.c_str(), r.reference.c_str(), s.ticks, s.qp_solves, s.hits,
                  s.fallbacks, checks, quantile(s.tick_us, 0.5), quantile(s.tick_us, 0.99), dev,
                  inner);
    os << line;
  }
  return os.str();
}

}  // namespace epc::compiler
