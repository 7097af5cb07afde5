#include "epc/compiler/explore/build_config.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include "../sim/wind_yaml.hpp"
#include "../trajectory_yaml.hpp"
#include "../yaml_reader.hpp"
#include "build_yaml.hpp"
#include "epc/compiler/trajectory_csv.hpp"
#include "epc/io/output_file.hpp"

namespace epc::compiler {
namespace {

std::string folder(const std::string& path) {
  return std::filesystem::path(path).parent_path().string();
}

void digest_file(std::uint64_t& h, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  h ^= 0xff;  // separator: moving bytes between files changes the digest
  h *= 0x100000001b3ull;
}

constexpr double kMaxFlightSetting = 3600.0;  // s, settle_time and max_duration

double positive(const YamlReader& r, bool allow_zero = false) {
  const double v = r.as_double();
  if (!(allow_zero ? v >= 0 : v > 0)) r.fail(allow_zero ? "a number >= 0" : "a positive number");
  return v;
}

}  // namespace

FlightOptions load_flight(const YamlReader& r, FlightOptions f) {
  r.allow_only({"settle_time", "max_duration", "initial_position_offset", "initial_velocity_offset",
                "kicks"});
  // A flight is its reference plus the settle time: both are bounded like a reference's
  // duration (ReferenceLimits::max_duration), so no setting makes a flight run for days.
  auto seconds = [](const YamlReader& v) {
    const double t = positive(v, true);
    if (t > kMaxFlightSetting) v.fail("at most " + format_number(kMaxFlightSetting) + " s");
    return t;
  };
  if (r.has("settle_time")) f.settle_time = seconds(r.at("settle_time"));
  if (r.has("max_duration")) f.max_duration = seconds(r.at("max_duration"));
  if (r.has("initial_position_offset"))
    f.initial_position_offset = positive(r.at("initial_position_offset"), true);
  if (r.has("initial_velocity_offset"))
    f.initial_velocity_offset = positive(r.at("initial_velocity_offset"), true);
  if (r.has("kicks")) {
    const YamlReader k = r.at("kicks");
    k.allow_only({"interval", "position", "velocity"});
    f.kick_interval = seconds(k.at("interval"));
    if (!(f.kick_interval >= 0.1))
      k.at("interval").fail("a mean interval of at least 0.1 s (omit kicks for none)");
    if (k.has("position")) f.kick_position = positive(k.at("position"), true);
    if (k.has("velocity")) f.kick_velocity = positive(k.at("velocity"), true);
  }
  return f;
}

PlantConfig load_plant(const YamlReader& r) {
  PlantConfig p;
  r.allow_only({"plant", "physics_rate", "inner_rate", "outer_rate", "max_tilt", "attitude_kp",
                "attitude_kd", "noise", "uncertainty", "wind"});
  if (r.has("plant")) {
    p.kind = r.at("plant").as_string();
    if (p.kind != "rigid_body" && p.kind != "double_integrator")
      r.at("plant").fail("'rigid_body' or 'double_integrator'");
  }
  SimulatorOptions& s = p.simulator;
  if (r.has("physics_rate")) s.physics_rate_hz = positive(r.at("physics_rate"));
  if (r.has("inner_rate")) s.inner_rate_hz = positive(r.at("inner_rate"));
  if (r.has("outer_rate")) s.outer_rate_hz = positive(r.at("outer_rate"));
  if (r.has("max_tilt")) s.max_tilt = positive(r.at("max_tilt"));
  if (r.has("attitude_kp")) s.gains.kp = r.at("attitude_kp").as_vector(3);
  if (r.has("attitude_kd")) s.gains.kd = r.at("attitude_kd").as_vector(3);
  if (r.has("noise")) {
    const YamlReader n = r.at("noise");
    n.allow_only({"position", "velocity", "attitude", "rate"});
    if (n.has("position")) s.noise.position_std = positive(n.at("position"), true);
    if (n.has("velocity")) s.noise.velocity_std = positive(n.at("velocity"), true);
    if (n.has("attitude")) s.noise.attitude_std = positive(n.at("attitude"), true);
    if (n.has("rate")) s.noise.rate_std = positive(n.at("rate"), true);
  }
  if (r.has("uncertainty")) {
    const YamlReader u = r.at("uncertainty");
    u.allow_only({"time", "region"});
    EstimateUncertainty& e = s.uncertainty;
    if (u.has("time")) {
      const YamlReader t = u.at("time");
      t.allow_only({"peak", "period"});
      e.time_peak = t.at("peak").as_double();
      if (!(e.time_peak >= 1.0)) t.at("peak").fail("a noise factor >= 1");
      e.time_period = positive(t.at("period"));
    }
    if (u.has("region")) {
      const YamlReader g = u.at("region");
      g.allow_only({"peak", "center", "radius"});
      e.region_peak = g.at("peak").as_double();
      if (!(e.region_peak >= 1.0)) g.at("peak").fail("a noise factor >= 1");
      e.region_center = g.at("center").as_vector(3);
      e.region_radius = positive(g.at("radius"));
    }
  }
  if (r.has("wind")) {
    s.has_wind = true;
    s.wind = read_wind_config(r.at("wind"));
  }
  const std::string bad = s.validate();
  if (!bad.empty()) r.fail("usable simulator options (" + bad + ")");
  return p;
}

namespace {

// CSV references are read when a flight needs them; reading each once here turns a bad
// file into an error at load time (naming its line and column), before anything is flown.
void check_csv_members(const std::vector<TrajectoryFamily>& fams) {
  for (const TrajectoryFamily& f : fams)
    if (f.spec().kind == TrajectoryKind::kCsv)
      for (int i = 0; i < f.count(); ++i) {
        try {
          f.make(i);
        } catch (const CsvError& e) {
          throw ConfigError(e.what());
        }
      }
}

void digest_families(std::uint64_t& h, const std::vector<TrajectoryFamily>& fams) {
  for (const TrajectoryFamily& f : fams)
    for (const std::string& file : f.spec().files) digest_file(h, file);
}

}  // namespace

namespace {

// The exploration's `refinement:` block; its validation set is an evaluation-set file.
RefinementSettings load_refinement(const YamlReader& r, const std::string& dir,
                                   const FlightOptions& flight) {
  r.allow_only({"validation", "target_coverage", "max_rounds", "max_restarts", "perturbations",
                "restart_duration", "restart_spacing", "position_perturbation",
                "velocity_perturbation", "speed_perturbation"});
  RefinementSettings s;
  const EvaluationConfig v = load_evaluation_config(r.at("validation").as_file(dir), flight);
  s.validation_file = v.file;
  s.validation = v.trajectories;
  s.validation_flight = v.flight;
  s.validation_seed = v.seed;
  auto count = [&](const char* key, int lo, int hi, int& out) {
    if (!r.has(key)) return;
    out = r.at(key).as_int();
    if (out < lo || out > hi)
      r.at(key).fail("an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  };
  auto number = [&](const char* key, double lo, double hi, double& out, bool open_lo) {
    if (!r.has(key)) return;
    out = r.at(key).as_double();
    if (!(open_lo ? out > lo : out >= lo) || !(out <= hi))
      r.at(key).fail("a number in " + std::string(open_lo ? "(" : "[") + format_number(lo) + ", " +
                     format_number(hi) + "]");
  };
  number("target_coverage", 0.0, 1.0, s.target_coverage, true);
  count("max_rounds", 0, 100, s.max_rounds);
  count("max_restarts", 1, 100000, s.max_restarts);
  count("perturbations", 1, 100, s.perturbations);
  number("restart_duration", 0.0, kMaxFlightSetting, s.restart_duration, true);
  number("restart_spacing", 0.0, kMaxFlightSetting, s.restart_spacing, false);
  number("position_perturbation", 0.0, 100.0, s.position_perturbation, false);
  number("velocity_perturbation", 0.0, 100.0, s.velocity_perturbation, false);
  number("speed_perturbation", 0.0, 0.9, s.speed_perturbation, false);
  return s;
}

}  // namespace

BuildConfig load_build_config(const std::string& path) {
  const YamlReader root = YamlReader::load(path);
  root.allow_only({"vehicle", "problem", "exploration", "evaluation", "inner_problem"});
  const std::string dir = folder(path);
  BuildConfig c;
  c.file = path;
  c.project.file = path;
  c.project.vehicle_file = root.at("vehicle").as_file(dir);
  c.project.problem_file = root.at("problem").as_file(dir);
  c.project.vehicle = load_vehicle_config(c.project.vehicle_file);
  c.project.problem = load_problem_config(c.project.problem_file);
  c.project.problem.feedforward =
      with_vehicle_thrust_limit(c.project.problem.feedforward, c.project.vehicle);
  const std::string& model = c.project.problem.model;
  if (model != "outer_loop" && model != "full_state")
    root.at("problem").fail(
        "an outer_loop or full_state problem (exploration flies one of "
        "them; " +
        c.project.problem_file + " has model '" + model + "')");
  c.exploration_file = root.at("exploration").as_file(dir);
  if (root.has("inner_problem")) {
    if (model != "outer_loop")
      root.at("inner_problem").fail("no inner problem: only an outer_loop problem is cascaded");
    c.has_inner = true;
    c.inner_problem_file = root.at("inner_problem").as_file(dir);
    c.inner_problem = load_problem_config(c.inner_problem_file);
    if (c.inner_problem.model != "inner_loop")
      root.at("inner_problem")
          .fail("an inner_loop problem (" + c.inner_problem_file + " has model '" +
                c.inner_problem.model + "')");
  }

  const YamlReader ex = YamlReader::load(c.exploration_file);
  ex.allow_only({"simulator", "flight", "stop", "max_controllers_per_table", "max_bytes",
                 "checkpoint_interval", "trajectories", "inner", "refinement"});
  if (ex.has("inner")) {
    const YamlReader in = ex.at("inner");
    if (!c.has_inner) in.fail("no 'inner' block: the build config names no inner_problem");
    in.allow_only({"flights", "max_controllers_per_table"});
    if (in.has("flights")) {
      c.inner_flights = in.at("flights").as_int();
      if (c.inner_flights < 0) in.at("flights").fail("an integer >= 0 (0 = every trajectory)");
    }
    if (in.has("max_controllers_per_table")) {
      c.inner_max_per_table = in.at("max_controllers_per_table").as_int();
      if (c.inner_max_per_table < 0) in.at("max_controllers_per_table").fail("an integer >= 0");
    }
  }
  if (ex.has("simulator")) {
    c.plant = load_plant(ex.at("simulator"));
    // A database is built in still air with the plain estimate noise: the learned model (c~)
    // and the robust bounds are run-time parameters, and the artifact records no wind.
    const SimulatorOptions& so = c.plant.simulator;
    if (so.has_wind)
      ex.at("simulator")
          .at("wind")
          .fail("no wind in an exploration (wind is an experiment setting: epc experiment)");
    if (so.uncertainty.active())
      ex.at("simulator")
          .at("uncertainty")
          .fail(
              "no uncertainty schedule in an exploration (an experiment setting: epc experiment)");
  }
  if (ex.has("flight")) c.settings.flight = load_flight(ex.at("flight"), c.settings.flight);
  c.settings.flight.feedforward = c.project.problem.feedforward;
  if (c.has_inner && c.plant.kind != "rigid_body")
    ex.at("simulator")
        .at("plant")
        .fail("'rigid_body' (the inner attitude loop is flown on the rigid body only)");
  if (model == "full_state" && c.plant.kind != "rigid_body")
    ex.at("simulator")
        .at("plant")
        .fail("'rigid_body' (the full-state model is flown on the rigid body only)");
  if (ex.has("stop")) {
    const YamlReader s = ex.at("stop");
    s.allow_only({"target_coverage", "coverage_window", "min_trajectories", "max_controllers"});
    if (s.has("target_coverage")) {
      c.settings.target_coverage = s.at("target_coverage").as_double();
      if (!(c.settings.target_coverage > 0 && c.settings.target_coverage <= 1))
        s.at("target_coverage").fail("a fraction in (0, 1]");
    }
    if (s.has("coverage_window")) {
      c.settings.coverage_window = s.at("coverage_window").as_int();
      if (c.settings.coverage_window < 1) s.at("coverage_window").fail("a positive tick count");
    }
    if (c.settings.target_coverage > 0 && c.settings.coverage_window <= 0)
      s.fail("coverage_window (ticks) together with target_coverage");
    if (s.has("min_trajectories")) {
      c.settings.min_trajectories = s.at("min_trajectories").as_int();
      if (c.settings.min_trajectories < 0) s.at("min_trajectories").fail("an integer >= 0");
    }
    if (s.has("max_controllers")) {
      c.settings.max_controllers = s.at("max_controllers").as_int();
      if (c.settings.max_controllers < 0) s.at("max_controllers").fail("an integer >= 0");
    }
  }
  if (ex.has("max_controllers_per_table")) {
    c.settings.max_per_table = ex.at("max_controllers_per_table").as_int();
    if (c.settings.max_per_table < 0) ex.at("max_controllers_per_table").fail("an integer >= 0");
  }
  if (ex.has("max_bytes")) {
    const double b = ex.at("max_bytes").as_double();
    // Whole bytes, from a 4 KB artifact (a handful of controllers) to the loader's 1 GiB.
    if (!(b >= 4096 && b <= 1073741824.0) || b != std::floor(b))
      ex.at("max_bytes")
          .fail("a whole number of bytes in [4096, 1073741824] (0 = no budget: omit it)");
    c.max_bytes = static_cast<std::uint64_t>(b);
  }
  if (ex.has("checkpoint_interval"))
    c.checkpoint_interval_s = positive(ex.at("checkpoint_interval"));
  c.trajectories = load_trajectory_families(ex.at("trajectories"), folder(c.exploration_file));
  check_csv_members(c.trajectories);

  std::uint64_t h = 0xcbf29ce484222325ull;
  digest_file(h, path);
  digest_file(h, c.project.vehicle_file);
  digest_file(h, c.project.problem_file);
  digest_file(h, c.exploration_file);
  digest_families(h, c.trajectories);
  if (c.has_inner) digest_file(h, c.inner_problem_file);

  if (ex.has("refinement")) {
    c.has_refinement = true;
    c.refinement =
        load_refinement(ex.at("refinement"), folder(c.exploration_file), c.settings.flight);
    digest_file(h, c.refinement.validation_file);
    digest_families(h, c.refinement.validation);
  }
  if (root.has("evaluation")) {
    c.has_evaluation = true;
    c.evaluation = load_evaluation_config(root.at("evaluation").as_file(dir), c.settings.flight);
    digest_file(h, c.evaluation.file);
    digest_families(h, c.evaluation.trajectories);
  }
  c.digest = h;
  return c;
}

std::string describe_families(const std::vector<TrajectoryFamily>& families) {
  std::string out;
  for (const TrajectoryFamily& f : families) {
    const TrajectoryFamilySpec& s = f.spec();
    out += (out.empty() ? "" : ", ") + std::string(to_string(s.kind)) +
           (s.recorded.enabled ? " (logs)" : "") + " x" + std::to_string(f.count());
  }
  return out;
}

std::vector<std::string> shared_references(const std::vector<TrajectoryFamily>& explored,
                                           const std::vector<TrajectoryFamily>& evaluated) {
  namespace fs = std::filesystem;
  std::vector<std::string> out;
  auto same_file = [](const std::string& a, const std::string& b) {
    std::error_code ec;
    return fs::equivalent(a, b, ec) && !ec;
  };
  for (const TrajectoryFamily& e : evaluated) {
    const TrajectoryFamilySpec& es = e.spec();
    for (const TrajectoryFamily& x : explored) {
      const TrajectoryFamilySpec& xs = x.spec();
      if (es.kind != TrajectoryKind::kCsv && es.kind == xs.kind && es.seed == xs.seed)
        out.push_back(std::string(to_string(es.kind)) + " seed " + std::to_string(es.seed));
      if (es.kind == TrajectoryKind::kCsv && xs.kind == TrajectoryKind::kCsv)
        for (const std::string& a : es.files)
          for (const std::string& b : xs.files)
            if (same_file(a, b)) out.push_back(a);
    }
  }
  return out;
}

std::uint64_t file_digest(const std::string& path) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  digest_file(h, path);
  return h;
}

int add_reference_logs(BuildConfig& config, const std::vector<std::string>& paths) {
  namespace fs = std::filesystem;
  TrajectoryFamilySpec spec;
  spec.kind = TrajectoryKind::kCsv;
  for (const std::string& path : paths) {
    std::error_code ec;
    if (fs::is_directory(path, ec)) {
      const std::vector<std::string> files = csv_files_in(path, "--add-references");
      spec.files.insert(spec.files.end(), files.begin(), files.end());
    } else {
      spec.files.push_back(path);
    }
  }
  if (spec.files.empty()) return 0;
  for (const std::string& file : spec.files)
    if (const std::string bad = io::check_input_file(file); !bad.empty())
      throw ConfigError(file + ": --add-references: " + bad + " (expected a CSV reference log)");
  spec.count = static_cast<int>(spec.files.size());
  std::vector<TrajectoryFamily> added{TrajectoryFamily(spec)};
  check_csv_members(added);
  digest_families(config.digest, added);
  config.trajectories.push_back(std::move(added.front()));
  return spec.count;
}

EvaluationConfig load_evaluation_config(const std::string& path, const FlightOptions& flight) {
  EvaluationConfig e;
  e.file = path;
  const YamlReader ev = YamlReader::load(e.file);
  ev.allow_only({"seed", "flight", "trajectories"});
  e.flight = flight;
  if (ev.has("flight")) e.flight = load_flight(ev.at("flight"), e.flight);
  if (ev.has("seed")) {
    const int s = ev.at("seed").as_int();
    if (s < 0) ev.at("seed").fail("an integer >= 0");
    e.seed = static_cast<std::uint64_t>(s);
  }
  e.trajectories = load_trajectory_families(ev.at("trajectories"), folder(e.file));
  check_csv_members(e.trajectories);
  return e;
}

TrajectorySource interleave(const std::vector<TrajectoryFamily>& families) {
  // Round robin over the families that still have members: family 0 member 0, family 1
  // member 0, ..., family 0 member 1, ... A prefix of the list is then a mix of every
  // family, which is what a stop criterion that ends the exploration early needs.
  auto fams = std::make_shared<std::vector<TrajectoryFamily>>(families);
  auto order = std::make_shared<std::vector<std::pair<int, int>>>();
  for (int k = 0;; ++k) {
    bool any = false;
    for (std::size_t f = 0; f < fams->size(); ++f)
      if (k < (*fams)[f].count()) {
        order->emplace_back(static_cast<int>(f), k);
        any = true;
      }
    if (!any) break;
  }
  TrajectorySource s;
  s.count = static_cast<int>(order->size());
  s.make = [fams, order](int i) {
    const auto [f, k] = (*order)[static_cast<std::size_t>(i)];
    return (*fams)[static_cast<std::size_t>(f)].make(k);
  };
  s.describe = [fams, order](int i) {
    const auto [f, k] = (*order)[static_cast<std::size_t>(i)];
    return (*fams)[static_cast<std::size_t>(f)].describe(k);
  };
  return s;
}

std::shared_ptr<PlantFactory> make_plants(const PlantConfig& plant, const VehicleConfig& vehicle,
                                          const std::string& model, AttitudeFactory attitude) {
  if (model == "full_state") {
    if (plant.kind != "rigid_body")
      throw std::invalid_argument("the full-state model is flown on the rigid body only");
    return full_state_plants(vehicle, plant.simulator);
  }
  if (plant.kind == "double_integrator")
    return double_integrator_plants(1.0 / plant.simulator.outer_rate_hz);
  if (attitude && plant.kind != "rigid_body")
    throw std::invalid_argument("an attitude controller needs the rigid body plant");
  return rigid_body_plants(vehicle, plant.simulator, std::move(attitude));
}

std::shared_ptr<PlantFactory> make_plants(const BuildConfig& config) {
  return make_plants(config.plant, config.project.vehicle, config.project.problem.model);
}

namespace {

// The plant's numbers by statistic name, in one place for writing and reading.
template <class F>
void plant_fields(F&& f, PlantConfig& p) {
  SimulatorOptions& s = p.simulator;
  f("simulator.physics_rate_hz", s.physics_rate_hz);
  f("simulator.inner_rate_hz", s.inner_rate_hz);
  f("simulator.outer_rate_hz", s.outer_rate_hz);
  f("simulator.max_tilt_rad", s.max_tilt);
  for (int i = 0; i < 3; ++i) {
    f(std::string("simulator.attitude_kp_") + "xyz"[i], s.gains.kp(i));
    f(std::string("simulator.attitude_kd_") + "xyz"[i], s.gains.kd(i));
  }
  f("simulator.noise_position_m", s.noise.position_std);
  f("simulator.noise_velocity_m_s", s.noise.velocity_std);
  f("simulator.noise_attitude_rad", s.noise.attitude_std);
  f("simulator.noise_rate_rad_s", s.noise.rate_std);
}

}  // namespace

void record_plant(const PlantConfig& plant, DatabaseData& data) {
  PlantConfig p = plant;
  data.statistics.emplace_back("simulator.rigid_body", p.kind == "rigid_body" ? 1.0 : 0.0);
  plant_fields([&](const std::string& k, double& v) { data.statistics.emplace_back(k, v); }, p);
}

void record_feedforward(const FeedforwardSwitch& feedforward, DatabaseData& data) {
  data.statistics.emplace_back("controller.feedforward_input", feedforward.input ? 1.0 : 0.0);
  data.statistics.emplace_back("controller.feedforward_state", feedforward.state ? 1.0 : 0.0);
  if (std::isfinite(feedforward.thrust_limit))
    data.statistics.emplace_back("controller.feedforward_thrust_limit", feedforward.thrust_limit);
  data.statistics.emplace_back("controller.feedforward_along_plan",
                               feedforward.along_plan ? 1.0 : 0.0);
}

FeedforwardSwitch recorded_feedforward(const DatabaseData& data) {
  FeedforwardSwitch f;
  f.along_plan = false;  // artifacts that do not record it were explored along the reference
  for (const auto& s : data.statistics) {
    if (s.first == "controller.feedforward_along_plan") f.along_plan = s.second != 0.0;
    if (s.first == "controller.feedforward_input") f.input = s.second != 0.0;
    if (s.first == "controller.feedforward_state") f.state = s.second != 0.0;
    if (s.first == "controller.feedforward_thrust_limit" && s.second > 0) f.thrust_limit = s.second;
  }
  return f;
}

PlantConfig recorded_plant(const DatabaseData& data) {
  PlantConfig p;
  auto find = [&](const std::string& k, double& v) {
    for (const auto& s : data.statistics)
      if (s.first == k && std::isfinite(s.second)) v = s.second;
  };
  double rigid = 1.0;
  find("simulator.rigid_body", rigid);
  p.kind = rigid != 0.0 ? "rigid_body" : "double_integrator";
  plant_fields(find, p);
  if (!p.simulator.validate().empty()) p.simulator = SimulatorOptions{};
  return p;
}

}  // namespace epc::compiler
