// Config errors name the file, the line and the key, and say what was expected.
#include <gtest/gtest.h>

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
  expect_error(replace(kGood, "dt: 0.1", "dt: 0"), {":2:", "'dt'", "positive"});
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

TEST(Config, DefaultProjectConfigResolvesRelativePaths) {
  const ProjectConfig c = load_project_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  EXPECT_EQ(c.problem.model, "outer_loop");
  EXPECT_DOUBLE_EQ(c.problem.input_upper(0), 14.6);
  EXPECT_DOUBLE_EQ(c.problem.state_bounds.at(0).upper, 1.65);
}

}  // namespace
}  // namespace epc::compiler
