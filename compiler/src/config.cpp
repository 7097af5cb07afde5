#include "epc/compiler/config.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/full_state.hpp"
#include "epc/dynamics/inner_loop.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "feedforward_yaml.hpp"
#include "yaml_reader.hpp"

namespace epc::compiler {

std::unique_ptr<DynamicsModel> make_model(const std::string& name, const VehicleParams& vehicle) {
  if (name == "outer_loop") return std::make_unique<OuterLoopModel>(vehicle);
  if (name == "inner_loop") return std::make_unique<InnerLoopModel>(vehicle);
  if (name == "full_state") return std::make_unique<FullStateModel>(vehicle);
  throw ConfigError("model '" + name + "': expected one of outer_loop, inner_loop, full_state");
}

std::vector<std::string> state_names(const std::string& model) {
  if (model == "outer_loop") return {"px", "py", "pz", "vx", "vy", "vz"};
  if (model == "inner_loop") return {"roll", "pitch", "yaw", "wx", "wy", "wz"};
  if (model == "full_state")
    return {"px", "py", "pz", "vx", "vy", "vz", "roll", "pitch", "yaw", "wx", "wy", "wz"};
  return {};
}

namespace {

double parse_spin(const YamlReader& node) {
  if (node.node().IsScalar()) {
    const std::string s = node.as_string();
    if (s == "ccw") return 1.0;
    if (s == "cw") return -1.0;
    try {
      const double v = node.as_double();
      if (v == 1.0 || v == -1.0) return v;
    } catch (const ConfigError&) {
    }
  }
  node.fail("a spin of +1 / ccw (counter-clockwise seen from above) or -1 / cw");
}

// The `actuators` block (documented at load_vehicle_config).
ActuatorConfig load_actuators(const YamlReader& node, const VehicleParams& vehicle) {
  node.allow_only({"arms", "arm_length", "first_arm_angle", "first_spin", "rotors", "min_thrust",
                   "max_thrust", "yaw_moment_coefficient"});
  ActuatorConfig a;
  const bool symmetric = node.has("arms") || node.has("arm_length");
  if (symmetric && node.has("rotors"))
    node.at("rotors").fail("either 'rotors' or 'arms' with 'arm_length', not both");
  if (!symmetric && !node.has("rotors"))
    node.fail("a rotor layout: 'rotors' (a list) or 'arms' with 'arm_length'");

  // The node that a layout error is reported at.
  const YamlReader layout = symmetric ? node.at("arms") : node.at("rotors");
  if (symmetric) {
    const int arms = layout.as_int();
    if (arms < 4 || arms > 64) layout.fail("a number of arms in 4..64");
    const YamlReader length = node.at("arm_length");
    const double arm_length = length.as_double();
    if (!(arm_length > 0)) length.fail("a positive arm length in m");
    const double first_angle = node.get_double("first_arm_angle", kPi / arms);
    const double first_spin = node.has("first_spin") ? parse_spin(node.at("first_spin")) : 1.0;
    a.rotors = symmetric_rotor_layout(arms, arm_length, first_angle, first_spin);
  } else {
    for (std::size_t i = 0; i < layout.size(); ++i) {
      const YamlReader r = layout.at(i);
      r.allow_only({"position", "spin"});
      Rotor rotor;
      rotor.position = r.at("position").as_vector(3);
      rotor.spin = parse_spin(r.at("spin"));
      a.rotors.push_back(rotor);
    }
  }

  const YamlReader max_thrust = node.at("max_thrust");
  a.max_thrust = max_thrust.as_double();
  if (!(a.max_thrust > 0)) max_thrust.fail("a positive maximum thrust per rotor in N");
  if (node.has("min_thrust")) {
    const YamlReader min_thrust = node.at("min_thrust");
    a.min_thrust = min_thrust.as_double();
    if (!(a.min_thrust >= 0 && a.min_thrust < a.max_thrust))
      min_thrust.fail("a minimum thrust per rotor in [0, max_thrust) N");
  }
  const YamlReader yaw = node.at("yaw_moment_coefficient");
  a.yaw_moment_coefficient = yaw.as_double();
  if (!(a.yaw_moment_coefficient > 0))
    yaw.fail("a positive yaw moment coefficient (N m per N of thrust)");

  const std::string err = a.validate();
  if (!err.empty()) layout.fail("a usable rotor layout (" + err + ")");
  const std::string hover = a.validate_hover(vehicle);
  if (!hover.empty())
    max_thrust.fail("thrust limits that hold the vehicle in hover (" + hover + ")");
  return a;
}

}  // namespace

VehicleConfig load_vehicle_config(const std::string& path) {
  const YamlReader root = YamlReader::load(path);
  root.allow_only({"name", "mass", "inertia", "gravity", "actuators"});
  VehicleConfig v;
  v.name = root.has("name") ? root.at("name").as_string() : std::string("vehicle");
  const YamlReader mass = root.at("mass");
  v.params.mass = mass.as_double();
  if (!(v.params.mass > 0)) mass.fail("a positive mass in kg");
  const YamlReader inertia = root.at("inertia");
  v.params.inertia = inertia.as_matrix(3, 3);
  if (root.has("gravity")) {
    // Checked at its own key: VehicleParams::validate names only the field, and the inertia
    // message below would otherwise point at the wrong line.
    const YamlReader gravity = root.at("gravity");
    v.params.gravity = gravity.as_double();
    if (!(v.params.gravity >= kMinGravity && v.params.gravity <= kMaxGravity))
      gravity.fail("a gravitational acceleration in " + format_number(kMinGravity) + ".." +
                   format_number(kMaxGravity) + " m/s^2");
  }
  const std::string err = v.params.validate();
  if (!err.empty()) inertia.fail("a valid vehicle (" + err + ")");
  v.actuators = root.has("actuators") ? load_actuators(root.at("actuators"), v.params)
                                      : default_actuators(v.params);
  return v;
}

namespace {

int state_index(const YamlReader& node, const std::vector<std::string>& names) {
  if (node.node().IsScalar()) {
    const std::string s = node.as_string();
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == s) return static_cast<int>(i);
    try {
      const int i = node.as_int();
      if (i >= 0 && i < static_cast<int>(names.size())) return i;
    } catch (const ConfigError&) {
    }
  }
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  node.fail("a state name (" + list + ") or index");
}

std::vector<int> parse_steps(const YamlReader& node, int lo, int hi) {
  if (node.node().IsScalar() && node.as_string() == "all") return {};
  std::vector<int> steps;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const YamlReader s = node.at(i);
    const int k = s.as_int();
    if (k < lo || k > hi)
      s.fail("a step in " + std::to_string(lo) + ".." + std::to_string(hi) + " (or 'all')");
    steps.push_back(k);
  }
  return steps;
}

}  // namespace

ProblemConfig load_problem_config(const std::string& path) {
  const YamlReader root = YamlReader::load(path);
  root.allow_only({"model", "dt", "horizon", "weights", "constraints", "fallback", "feedforward",
                   "parameter_limits"});
  ProblemConfig c;
  c.file = path;
  const YamlReader model = root.at("model");
  c.model = model.as_string();
  const std::vector<std::string> names = state_names(c.model);
  if (names.empty()) model.fail("one of outer_loop, inner_loop, full_state");
  const int nx = static_cast<int>(names.size());
  const int nu = c.model == "full_state" ? 4 : 3;

  const YamlReader dt = root.at("dt");
  c.dt = dt.as_double();
  if (!(c.dt >= kMinDt && c.dt <= kMaxDt))
    dt.fail("a prediction step in " + format_number(kMinDt) + ".." + format_number(kMaxDt) + " s");
  c.dt_line = dt.line();
  const YamlReader horizon = root.at("horizon");
  c.horizon = horizon.as_int();
  if (c.horizon < 1 || c.horizon > 200) horizon.fail("an integer horizon in 1..200");

  const YamlReader w = root.at("weights");
  w.allow_only({"state", "input", "terminal_state"});
  const YamlReader ws = w.at("state");
  c.state_weight = ws.as_vector(nx);
  if ((c.state_weight.array() < 0).any()) ws.fail("non-negative state weights");
  const YamlReader wi = w.at("input");
  c.input_weight = wi.as_vector(nu);
  if (!(c.input_weight.array() > 0).all()) wi.fail("positive input weights (R must be definite)");
  if (w.has("terminal_state")) {
    const YamlReader wt = w.at("terminal_state");
    c.terminal_state_weight = wt.as_vector(nx);
    if ((c.terminal_state_weight.array() < 0).any()) wt.fail("non-negative terminal weights");
  }

  if (root.has("constraints")) {
    const YamlReader cons = root.at("constraints");
    cons.allow_only({"input_box", "state_box", "polytopic"});
    if (cons.has("input_box")) {
      const YamlReader box = cons.at("input_box");
      box.allow_only({"lower", "upper"});
      c.input_lower = box.at("lower").as_vector(nu);
      const YamlReader up = box.at("upper");
      c.input_upper = up.as_vector(nu);
      if (!(c.input_lower.array() < c.input_upper.array()).all())
        up.fail("upper > lower on every input");
    }
    if (cons.has("state_box")) {
      const YamlReader list = cons.at("state_box");
      for (std::size_t i = 0; i < list.size(); ++i) {
        const YamlReader e = list.at(i);
        e.allow_only({"state", "lower", "upper"});
        StateBound b;
        b.index = state_index(e.at("state"), names);
        b.lower = e.get_double("lower", -INFINITY);
        b.upper = e.get_double("upper", INFINITY);
        if (!(b.lower < b.upper)) e.fail("lower < upper");
        c.state_bounds.push_back(b);
      }
    }
    if (cons.has("polytopic")) {
      const YamlReader list = cons.at("polytopic");
      for (std::size_t i = 0; i < list.size(); ++i) {
        const YamlReader e = list.at(i);
        e.allow_only({"on", "a", "b", "steps"});
        PolytopicRow row;
        const YamlReader on = e.at("on");
        const std::string side = on.as_string();
        if (side != "state" && side != "input") on.fail("'state' or 'input'");
        row.on_state = side == "state";
        row.a = e.at("a").as_vector(row.on_state ? nx : nu);
        row.b = e.at("b").as_double();
        if (e.has("steps"))
          row.steps = parse_steps(e.at("steps"), row.on_state ? 1 : 0,
                                  row.on_state ? c.horizon : c.horizon - 1);
        c.polytopic.push_back(row);
      }
    }
  }

  if (root.has("fallback")) {
    const YamlReader fb = root.at("fallback");
    fb.allow_only({"horizon", "slack_weight"});
    const YamlReader fh = fb.at("horizon");
    c.fallback_horizon = fh.as_int();
    if (c.fallback_horizon < 1 || c.fallback_horizon > c.horizon)
      fh.fail("a fallback horizon in 1..horizon (" + std::to_string(c.horizon) + ")");
    const YamlReader sw = fb.at("slack_weight");
    c.fallback_slack_weight = sw.as_double();
    if (!(c.fallback_slack_weight > 0)) sw.fail("a positive slack penalty");
  } else {
    c.fallback_horizon = std::max(1, c.horizon / 2);
    c.fallback_slack_weight = 1e4;
  }
  if (root.has("feedforward"))
    c.feedforward = read_feedforward(root.at("feedforward"), c.feedforward);
  if (root.has("parameter_limits")) {
    const YamlReader pl = root.at("parameter_limits");
    pl.allow_only({"reference", "c", "uref", "gx", "gu"});
    const std::pair<const char*, double*> fields[] = {{"reference", &c.limits.reference},
                                                      {"c", &c.limits.c},
                                                      {"uref", &c.limits.uref},
                                                      {"gx", &c.limits.gx},
                                                      {"gu", &c.limits.gu}};
    for (const auto& [key, value] : fields) {
      if (!pl.has(key)) continue;
      const YamlReader v = pl.at(key);
      *value = v.as_double();
      if (!(*value > 0)) v.fail("a positive magnitude (the largest |entry| a tick may carry)");
    }
  }
  return c;
}

FeedforwardSwitch read_feedforward(const YamlReader& r, FeedforwardSwitch f) {
  r.allow_only({"input", "state", "thrust_limit", "along_plan"});
  if (r.has("input")) f.input = r.at("input").as_bool();
  if (r.has("state")) f.state = r.at("state").as_bool();
  if (r.has("along_plan")) f.along_plan = r.at("along_plan").as_bool();
  if (r.has("thrust_limit")) {
    f.thrust_limit = r.at("thrust_limit").as_double();
    if (!(f.thrust_limit > 0))
      r.at("thrust_limit").fail("a positive total thrust [N] (the rotors' limit)");
  }
  return f;
}

ProjectConfig load_project_config(const std::string& path) {
  const YamlReader root = YamlReader::load(path);
  root.allow_only({"vehicle", "problem", "exploration", "evaluation"});
  const std::string dir = std::filesystem::path(path).parent_path().string();
  ProjectConfig c;
  c.file = path;
  c.vehicle_file = root.at("vehicle").as_file(dir);
  c.problem_file = root.at("problem").as_file(dir);
  c.vehicle = load_vehicle_config(c.vehicle_file);
  c.problem = load_problem_config(c.problem_file);
  c.problem.feedforward = with_vehicle_thrust_limit(c.problem.feedforward, c.vehicle);
  return c;
}

FeedforwardSwitch with_vehicle_thrust_limit(FeedforwardSwitch feedforward,
                                            const VehicleConfig& vehicle) {
  if (std::isinf(feedforward.thrust_limit)) feedforward.thrust_limit = vehicle.max_total_thrust();
  return feedforward;
}

namespace {

// The exact (matrix exponential) discretization squares its scaled result about
// log2(|M dt|) times, and each squaring doubles the rounding error: past |M dt| ~ 1e3 the
// digits that remain say little (a double integrator's A(0,0) came out 0.99999976 at
// dt = 1e10). The continuous model times dt must stay below that, and the result must be
// finite with an input matrix that is not zero (dt = 1e-300 rounds B to 0).
void check_discretization(const ProblemConfig& config, const DynamicsModel& model, const Vec& x0,
                          const Vec& u0, const DiscreteAffineModel& d) {
  constexpr double kMaxScaledNorm = 1e3;
  Mat Ac(model.nx(), model.nx()), Bc(model.nx(), model.nu());
  model.jacobians(x0, u0, Ac, Bc);
  Vec xdot(model.nx());
  model.f(x0, u0, xdot);
  const double scaled =
      config.dt * std::max({Ac.cwiseAbs().colwise().sum().maxCoeff(),
                            Bc.cwiseAbs().colwise().sum().maxCoeff(), xdot.cwiseAbs().sum()});
  std::string why;
  if (d.A.size() == 0 || !d.A.allFinite() || !d.B.allFinite() || !d.c.allFinite())
    why = "a discrete model that is not finite";
  else if (!(d.B.cwiseAbs().maxCoeff() > 0))
    why = "an input matrix B of zeros";
  else if (!(scaled <= kMaxScaledNorm))
    why = "a continuous model times dt of norm " + format_number(scaled) + " (above " +
          format_number(kMaxScaledNorm) + " the exact discretization loses its accuracy)";
  if (!why.empty())
    throw ConfigError(config.file + ":" + std::to_string(config.dt_line) +
                      ": key 'dt': " + format_number(config.dt) + " s gives " + why +
                      "; expected a shorter prediction step");
}

}  // namespace

MpcProblem build_problem(const ProblemConfig& config, const VehicleParams& vehicle, int horizon) {
  const std::unique_ptr<DynamicsModel> model = make_model(config.model, vehicle);
  const int N = horizon > 0 ? horizon : config.horizon;
  const Vec x0 = Vec::Zero(model->nx());
  const Vec u0 = model->hover_input();
  const DiscreteAffineModel d = discretize(*model, x0, u0, config.dt);
  check_discretization(config, *model, x0, u0, d);
  MpcProblem p = MpcProblem::create(d.A, d.B, N, config.dt);
  p.set_weights(config.state_weight.asDiagonal().toDenseMatrix(),
                config.input_weight.asDiagonal().toDenseMatrix());
  if (config.terminal_state_weight.size() > 0)
    p.Q[N - 1] = config.terminal_state_weight.asDiagonal().toDenseMatrix();
  for (int i = 0; i < config.input_lower.size(); ++i)
    p.add_input_box(i, config.input_lower(i), config.input_upper(i));
  for (const StateBound& b : config.state_bounds) p.add_state_box(b.index, b.lower, b.upper);
  for (const PolytopicRow& row : config.polytopic) {
    std::vector<int> steps = row.steps;
    if (steps.empty())
      for (int k = 0; k < N; ++k) steps.push_back(row.on_state ? k + 1 : k);
    for (int k : steps) {
      if (row.on_state ? (k < 1 || k > N) : (k < 0 || k >= N))
        throw ConfigError(config.file + ": polytopic row step " + std::to_string(k) +
                          " lies outside the horizon " + std::to_string(N));
      if (row.on_state)
        p.add_state_row(k, row.a, row.b);
      else
        p.add_input_row(k, row.a, row.b);
    }
  }
  const std::string err = p.validate();
  if (!err.empty()) throw ConfigError(config.file + ": the problem does not validate: " + err);
  return p;
}

DatabaseData database_data(const VehicleConfig& vehicle, const ProblemConfig& problem,
                           int horizon) {
  DatabaseData d;
  d.model = problem.model;
  d.vehicle_name = vehicle.name;
  d.vehicle = vehicle.params;
  d.problem = build_problem(problem, vehicle.params, horizon);
  d.fallback.horizon = problem.fallback_horizon;
  d.fallback.slack_weight = problem.fallback_slack_weight;
  d.limits = problem.limits;
  return d;
}

}  // namespace epc::compiler
