#include <cstdio>

#include "epc/compiler/explore/plant.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/outer_loop.hpp"

namespace epc::compiler {
namespace {

class DoubleIntegratorPlant final : public Plant {
 public:
  explicit DoubleIntegratorPlant(double period) : period_(period), x_(Vec::Zero(6)), next_(6) {
    const OuterLoopModel model;
    const DiscreteAffineModel d = discretize(model, Vec::Zero(6), Vec::Zero(3), period);
    A_ = d.A;
    B_ = d.B;
  }
  void reset(const Vec3& p, const Vec3& v, double /*yaw*/) override {
    x_.head<3>() = p;
    x_.tail<3>() = v;
  }
  void kick(const Vec3& dp, const Vec3& dv) override {
    x_.head<3>() += dp;
    x_.tail<3>() += dv;
  }
  int state_size() const override { return 6; }
  int input_size() const override { return 3; }
  void estimate(VecRef x) const override { x = x_; }
  void truth(VecRef x) const override { x = x_; }
  void apply(const PlantCommand& command) override {
    next_.noalias() = A_ * x_;
    next_.noalias() += B_ * command.plan.head<3>();
    x_.swap(next_);
  }
  double period() const override { return period_; }

 private:
  double period_;
  Mat A_, B_;
  Vec x_, next_;
};

class DoubleIntegratorFactory final : public PlantFactory {
 public:
  explicit DoubleIntegratorFactory(double period) : period_(period) {}
  std::unique_ptr<Plant> make(std::uint64_t /*stream*/) const override {
    return std::make_unique<DoubleIntegratorPlant>(period_);
  }
  double period() const override { return period_; }
  const char* model() const override { return "outer_loop"; }
  std::string describe() const override {
    char buf[96];
    std::snprintf(buf, sizeof buf, "double integrator at %.0f Hz", 1.0 / period_);
    return buf;
  }

 private:
  double period_;
};

}  // namespace

std::unique_ptr<PlantFactory> double_integrator_plants(double period) {
  return std::make_unique<DoubleIntegratorFactory>(period);
}

}  // namespace epc::compiler
