// Config errors name the file, the line and the key, and say what was expected.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "epc/compiler/config.hpp"

namespace epc::compiler {
namespace {

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

const char* kGood = R"(model: outer_loop
dt: 0.1
horizon: 10
weights:
  state: [10, 10, 10, 1, 1, 1]
  input: [0.1, 0.1, 0.1]
constraints:
  input_box: {lower: [-1, -1, -1], upper: [1, 1, 1]}
  state_box:
    - {state: vx, lower: -1.65, upper: 1.65}
)";

// Expects load_problem_config to fail with a message containing every fragment.
void expect_error(const std::string& text, std::initializer_list<const char*> fragments) {
  const std::string path = write_temp("problem_under_test.yaml", text);
  try {
    load_problem_config(path);
    ADD_FAILURE() << "no error for:\n" << text;
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    for (const char* f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << msg << " / " << f;
  }
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  return s.replace(pos, from.size(), to);
}

TEST(Config, GoodProblemLoads) {
  const ProblemConfig c = load_problem_config(write_temp("good.yaml", kGood));
  EXPECT_EQ(c.horizon, 10);
  ASSERT_EQ(c.state_bounds.size(), 1u);
  EXPECT_EQ(c.state_bounds[0].index, 3);
  const MpcProblem p = build_problem(c, VehicleParams{});
  EXPECT_EQ(p.input_constraint_count(), 60);
  EXPECT_EQ(p.state_constraint_count(), 20);
}

TEST(Config, ErrorsNameFileLineAndKey) {
  expect_error(replace(kGood, "horizon: 10", "horizn: 10"), {":3:", "unknown key 'horizn'"});
  expect_error(replace(kGood, "horizon: 10", "horizon: ten"), {":3:", "'horizon'", "integer"});
  expect_error(replace(kGood, "horizon: 10", "horizon: -3"), {":3:", "'horizon'", "1..200"});
  expect_error(replace(kGood, "dt: 0.1", "dt: 0"), {":2:", "'dt'", "0.0001..10 s"});
  expect_error(replace(kGood, "state: [10, 10, 10, 1, 1, 1]", "state: [10, 10]"),
               {":5:", "'weights.state'", "6 numbers"});
  expect_error(replace(kGood, "input: [0.1, 0.1, 0.1]", "input: [0.1, 0, 0.1]"),
               {":6:", "'weights.input'", "positive"});
  expect_error(replace(kGood, "{state: vx,", "{state: vq,"),
               {":10:", "'constraints.state_box[0].state'", "state name"});
  expect_error(replace(kGood, "lower: -1.65, upper: 1.65", "lower: 2, upper: 1.65"),
               {":10:", "lower < upper"});
  expect_error(replace(kGood, "model: outer_loop", "model: blimp"), {":1:", "'model'"});
  expect_error(replace(kGood, "dt: 0.1\n", ""), {"missing key 'dt'"});
  expect_error("model: [unclosed\n", {"YAML syntax error"});
  expect_error(kGood + std::string("feedforward: {thrust_limit: -5}\n"),
               {":11:", "'feedforward.thrust_limit'", "positive total thrust"});
}

// The feedforward's thrust limit: as written, or the vehicle's rotors when absent.
TEST(Config, FeedforwardThrustLimit) {
  const ProblemConfig given = load_problem_config(
      write_temp("ff.yaml", kGood + std::string("feedforward: {state: true, thrust_limit: 70}\n")));
  EXPECT_EQ(given.feedforward.thrust_limit, 70.0);
  const ProblemConfig absent = load_problem_config(write_temp("ff2.yaml", kGood));
  EXPECT_TRUE(std::isinf(absent.feedforward.thrust_limit));
  VehicleConfig v;
  v.actuators.max_thrust = 11.0;
  const double rotors = static_cast<double>(v.actuators.rotors.size());
  EXPECT_EQ(with_vehicle_thrust_limit(absent.feedforward, v).thrust_limit, rotors * 11.0);
  EXPECT_EQ(with_vehicle_thrust_limit(given.feedforward, v).thrust_limit, 70.0);
}

TEST(Config, FeedforwardAlongPlan) {
  EXPECT_TRUE(load_problem_config(write_temp("ap.yaml", kGood)).feedforward.along_plan);
  const ProblemConfig off = load_problem_config(
      write_temp("ap2.yaml", kGood + std::string("feedforward: {along_plan: false}\n")));
  EXPECT_FALSE(off.feedforward.along_plan);
  expect_error(kGood + std::string("feedforward: {along_plan: 3}\n"),
               {":11:", "'feedforward.along_plan'"});
}

TEST(Config, MissingFileIsAnError) {
  EXPECT_THROW(load_problem_config("/nonexistent/epc/problem.yaml"), ConfigError);
  EXPECT_THROW(load_project_config("/nonexistent/epc/default.yaml"), ConfigError);
}

TEST(Config, VehicleErrors) {
  const std::string bad =
      write_temp("vehicle.yaml", "mass: 3.86\ninertia: [[1, 0, 0], [0, -1, 0], [0, 0, 1]]\n");
  try {
    load_vehicle_config(bad);
    ADD_FAILURE() << "indefinite inertia accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("inertia"), std::string::npos) << e.what();
  }
  const VehicleConfig v = load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  EXPECT_DOUBLE_EQ(v.params.mass, 3.86);
}

const char* kVehicle = R"(name: test_hex
mass: 3.86
inertia: [[0.082, 0, 0], [0, 0.082, 0], [0, 0, 0.149]]
actuators:
  arms: 6
  arm_length: 0.4
  min_thrust: 0.4
  max_thrust: 13.0
  yaw_moment_coefficient: 0.016
)";

const char* kQuad = R"(mass: 1.5
inertia: [[0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.04]]
actuators:
  rotors:
    - {position: [0.2, 0.2, 0.0], spin: ccw}
    - {position: [-0.2, 0.2, 0.0], spin: -1}
    - {position: [-0.2, -0.2, 0.0], spin: 1}
    - {position: [0.2, -0.2, 0.0], spin: cw}
  max_thrust: 8.0
  yaw_moment_coefficient: 0.012
)";

// Expects load_vehicle_config to fail with a message naming the file and every fragment.
void expect_vehicle_error(const std::string& text, std::initializer_list<const char*> fragments) {
  const std::string path = write_temp("vehicle_under_test.yaml", text);
  try {
    load_vehicle_config(path);
    ADD_FAILURE() << "no error for:\n" << text;
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    for (const char* f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << msg << " / " << f;
  }
}

TEST(Config, VehicleActuatorLayouts) {
  const VehicleConfig hex = load_vehicle_config(write_temp("hex.yaml", kVehicle));
  ASSERT_EQ(hex.actuators.rotors.size(), 6u);
  EXPECT_DOUBLE_EQ(hex.actuators.max_thrust, 13.0);
  EXPECT_DOUBLE_EQ(hex.actuators.min_thrust, 0.4);
  // Default first arm at pi / arms, spins alternating from counter-clockwise.
  EXPECT_NEAR(
      std::atan2(hex.actuators.rotors[0].position.y(), hex.actuators.rotors[0].position.x()),
      3.14159265358979323846 / 6, 1e-12);
  EXPECT_EQ(hex.actuators.rotors[0].spin, 1.0);
  EXPECT_EQ(hex.actuators.rotors[1].spin, -1.0);

  const VehicleConfig quad = load_vehicle_config(write_temp("quad.yaml", kQuad));
  ASSERT_EQ(quad.actuators.rotors.size(), 4u);
  EXPECT_EQ(quad.actuators.rotors[0].spin, 1.0);
  EXPECT_EQ(quad.actuators.rotors[3].spin, -1.0);
  EXPECT_DOUBLE_EQ(quad.actuators.rotors[1].position.x(), -0.2);
  EXPECT_DOUBLE_EQ(quad.actuators.min_thrust, 0.0);

  // Without the block: the hexarotor layout, thrust limits scaled to the weight.
  const VehicleConfig bare = load_vehicle_config(
      write_temp("bare.yaml", "mass: 1.93\ninertia: [[0.04, 0, 0], [0, 0.04, 0], [0, 0, 0.07]]\n"));
  ASSERT_EQ(bare.actuators.rotors.size(), 6u);
  EXPECT_NEAR(bare.actuators.max_thrust, 6.5, 1e-12);
  EXPECT_EQ(bare.actuators.validate_hover(bare.params), "");
}

TEST(Config, VehicleActuatorErrorsNameFileLineAndKey) {
  expect_vehicle_error(replace(kVehicle, "max_thrust: 13.0", "max_thrst: 13.0"),
                       {":8:", "unknown key 'actuators.max_thrst'"});
  expect_vehicle_error(replace(kVehicle, "max_thrust: 13.0", "max_thrust: -13.0"),
                       {":8:", "'actuators.max_thrust'", "positive", "'-13.0'"});
  expect_vehicle_error(replace(kVehicle, "max_thrust: 13.0", "max_thrust: 5.0"),
                       {":8:", "'actuators.max_thrust'", "hover"});
  expect_vehicle_error(replace(kVehicle, "min_thrust: 0.4", "min_thrust: 14"),
                       {":7:", "'actuators.min_thrust'", "max_thrust"});
  expect_vehicle_error(replace(kVehicle, "arms: 6", "arms: 3"),
                       {":5:", "'actuators.arms'", "4..64"});
  expect_vehicle_error(replace(kVehicle, "arm_length: 0.4", "arm_length: 0"),
                       {":6:", "'actuators.arm_length'", "positive"});
  expect_vehicle_error(replace(kVehicle, "  yaw_moment_coefficient: 0.016\n", ""),
                       {"missing key 'actuators.yaw_moment_coefficient'"});
  expect_vehicle_error(replace(kVehicle, "actuators:\n", "actuators:\n  rotors: []\n"),
                       {"'actuators.rotors'", "not both"});
  expect_vehicle_error(replace(kVehicle, "mass: 3.86\n", "mass: 3.86\nactuator: {}\n"),
                       {":3:", "unknown key 'actuator'"});
  // Explicit layouts: all rotors on one line cannot roll.
  std::string line = replace(kQuad, "[0.2, 0.2, 0.0]", "[0.2, 0.0, 0.0]");
  line = replace(line, "[-0.2, 0.2, 0.0]", "[-0.2, 0.0, 0.0]");
  line = replace(line, "[-0.2, -0.2, 0.0]", "[-0.1, 0.0, 0.0]");
  line = replace(line, "[0.2, -0.2, 0.0]", "[0.1, 0.0, 0.0]");
  expect_vehicle_error(line, {":5:", "'actuators.rotors'", "rank"});
  expect_vehicle_error(replace(kQuad, "spin: -1", "spin: 2"),
                       {":6:", "'actuators.rotors[1].spin'", "ccw"});
  expect_vehicle_error(replace(kQuad, "[-0.2, 0.2, 0.0]", "[-0.2, 0.2]"),
                       {":6:", "'actuators.rotors[1].position'", "3 numbers"});
  expect_vehicle_error(replace(kQuad, "spin: cw}", "spin: cw, tilt: 0}"),
                       {":8:", "unknown key 'actuators.rotors[3].tilt'"});
  // The centre of mass outside the rotors: some rotor would have to push down.
  std::string offset = replace(kQuad, "[-0.2, 0.2, 0.0]", "[0.3, 0.2, 0.0]");
  offset = replace(offset, "[-0.2, -0.2, 0.0]", "[0.3, -0.2, 0.0]");
  expect_vehicle_error(offset, {"'actuators.rotors'", "centre of mass"});
  expect_vehicle_error(replace(kVehicle, "  arms: 6\n  arm_length: 0.4\n", ""),
                       {":5:", "'actuators'", "rotor layout"});
}

TEST(Config, DefaultProjectConfigResolvesRelativePaths) {
  const ProjectConfig c = load_project_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  EXPECT_EQ(c.problem.model, "outer_loop");
  EXPECT_DOUBLE_EQ(c.problem.input_upper(0), 14.6);
  EXPECT_DOUBLE_EQ(c.problem.state_bounds.at(0).upper, 1.65);
}

// A prediction step outside 1e-4..10 s is refused at its key: 1e20 stored A = B = 0,
// 1e10 an A(0,0) of 0.99999976 (the squarings of the matrix exponential), 1e-300 a B of
// zeros that the QP could not fly.
TEST(Config, PredictionStepOutsideItsRangeIsRefusedAtTheKey) {
  for (const char* dt : {"1e20", "1e10", "20", "1e-300", "5e-5", "-0.1"})
    expect_error(replace(kGood, "dt: 0.1", std::string("dt: ") + dt), {":2:", "key 'dt'", dt});
  for (const char* dt : {"0.0001", "10"}) {
    const ProblemConfig c = load_problem_config(
        write_temp("dt.yaml", replace(kGood, "dt: 0.1", std::string("dt: ") + dt)));
    const MpcProblem p = build_problem(c, VehicleParams{});
    // The outer loop is a double integrator: A = [I, dt I; 0, I] to rounding (the
    // 0.99999976 of dt = 1e10 is far outside), and B is not zero at either end of the range.
    EXPECT_NEAR(p.A(0, 0), 1.0, 1e-12) << dt;
    EXPECT_NEAR(p.A(0, 3), c.dt, 1e-12 * c.dt) << dt;
    EXPECT_GT(p.B.cwiseAbs().maxCoeff(), 0.0) << dt;
  }
}

// The discretization is not trusted where the model times dt is large: a vehicle whose
// inertia is tiny makes an inner-loop model with huge gains, and the error names dt.
TEST(Config, DiscretizationOfAStiffModelIsRefused) {
  ProblemConfig c = load_problem_config(write_temp("stiff.yaml", kGood));
  c.model = "inner_loop";
  c.state_weight = Vec::Ones(6);
  c.input_lower.resize(0);
  c.input_upper.resize(0);
  c.state_bounds.clear();
  VehicleParams v;
  v.inertia = Mat3::Identity() * 1e-6;
  try {
    build_problem(c, v);
    ADD_FAILURE() << "a stiff model was discretized";
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(":2: key 'dt'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("loses its accuracy"), std::string::npos) << msg;
  }
}

// gravity: 0 was reported at the inertia (line 7 of the vehicle file): the check is now at
// the key that is wrong.
TEST(Config, GravityIsCheckedAtItsOwnLine) {
  const std::string text = std::string(kVehicle) + "gravity: 0\n";
  expect_vehicle_error(text, {":10:", "key 'gravity'", "0.1..100"});
  expect_vehicle_error(std::string(kVehicle) + "gravity: 1e308\n", {":10:", "key 'gravity'"});
}

// Every number a config gives is finite and at most 1e9 in magnitude, printed back as the
// file wrote it, never as 300 digits.
TEST(Config, HugeNumbersAreRefusedInShortForm) {
  for (const char* v : {"1e308", "-1e300", ".nan", ".inf", "1e10"}) {
    const std::string text =
        replace(kGood, "input: [0.1, 0.1, 0.1]", std::string("input: [0.1, ") + v + ", 0.1]");
    const std::string path = write_temp("huge.yaml", text);
    try {
      load_problem_config(path);
      ADD_FAILURE() << v;
    } catch (const ConfigError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("key 'weights.input[1]'"), std::string::npos) << msg;
      EXPECT_LT(msg.size(), 300u) << msg;
    }
  }
}

// yaml-cpp keeps the first of two equal keys silently and ignores a second document: both
// are refused, the duplicate with both lines.
TEST(Config, DuplicateKeysAndSecondDocumentsAreRefused) {
  expect_error(kGood + std::string("horizon: 20\n"),
               {":11:", "duplicate key 'horizon'", "first given at line 3"});
  expect_error(replace(kGood, "  input: [0.1, 0.1, 0.1]\n",
                       "  input: [0.1, 0.1, 0.1]\n  state: [1, 1, 1, 1, 1, 1]\n"),
               {":7:", "duplicate key 'state'", "line 5"});
  expect_error(kGood + std::string("---\nhorizon: 20\n"), {"second YAML document"});
  // A UTF-8 byte order mark is not part of the first key.
  const ProblemConfig c =
      load_problem_config(write_temp("bom.yaml", std::string("\xef\xbb\xbf") + kGood));
  EXPECT_EQ(c.horizon, 10);
}

// A "billion laughs" document: ten levels of ten aliases expand to 1e10 nodes; the loader
// stops after its node budget, in well under a second, instead of walking them.
TEST(Config, AliasBombsStopAtTheNodeBudget) {
  std::string text = "a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n";
  for (int i = 1; i < 10; ++i) {
    text += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [";
    for (int k = 0; k < 10; ++k) text += std::string(k ? ", " : "") + "*a" + std::to_string(i - 1);
    text += "]\n";
  }
  expect_error(kGood + text, {"more than 100000 YAML nodes"});
  // Aliases themselves are fine.
  const ProblemConfig c = load_problem_config(write_temp(
      "alias.yaml", replace(kGood, "  state: [10, 10, 10, 1, 1, 1]\n  input: [0.1, 0.1, 0.1]",
                            "  state: &w [10, 10, 10, 1, 1, 1]\n  terminal_state: *w\n  input: "
                            "[0.1, 0.1, 0.1]")));
  EXPECT_EQ(c.terminal_state_weight.size(), 6);
}

}  // namespace
}  // namespace epc::compiler
