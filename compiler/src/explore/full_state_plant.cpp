// The rigid body flown by the full-state MPC: wrench in, 12-state estimate out.
#include <cstdio>
#include <stdexcept>

#include "epc/compiler/explore/plant.hpp"
#include "epc/compiler/sim/noise.hpp"

namespace epc::compiler {
namespace {

class FullStatePlant final : public Plant {
 public:
  FullStatePlant(const VehicleConfig& vehicle, const SimulatorOptions& options)
      : sim_(vehicle, options),
        noise_(options.seed),
        std_(options.noise),
        physics_steps_(static_cast<int>(options.physics_rate_hz / options.outer_rate_hz + 0.5)),
        x12_(Vec::Zero(12)),
        estimate_(Vec::Zero(12)),
        estimate_std_(Vec::Zero(12)),
        thrusts_(Vec::Zero(sim_.mixer().rotor_count())) {}

  void reset(const Vec3& p, const Vec3& v, double yaw) override {
    level_state(p, v, yaw, x12_);
    sim_.reset(x12_);
    noise_.reseed(sim_.options().seed);
    saturated_ = 0;
    draw();
  }
  void kick(const Vec3& dp, const Vec3& dv) override {
    sim_.kick(dp, dv);
    draw();
  }
  int state_size() const override { return 12; }
  int input_size() const override { return 4; }
  void estimate(VecRef x) const override { x = estimate_; }
  void estimate_std(VecRef std) const override { std = estimate_std_; }
  void truth(VecRef x) const override { x = sim_.state(); }
  void apply(const PlantCommand& command) override {
    const Wrench w = command.plan.head<4>();
    // The rotors realise what they can of the commanded wrench; the realised one is held.
    const bool saturated = sim_.mixer().mix(w, thrusts_);
    const Wrench applied = sim_.mixer().wrench(thrusts_);
    const double dt = sim_.physics_period();
    for (int i = 0; i < physics_steps_; ++i) sim_.step_physics(applied, dt);
    if (saturated) saturated_ += physics_steps_;
    draw();
  }
  double period() const override { return sim_.outer_period(); }
  bool vehicle_state(VecRef x12) const override {
    x12 = sim_.state();
    return true;
  }
  long saturated_steps() const override { return saturated_; }

 private:
  void draw() {
    const double stds[4] = {std_.position_std, std_.velocity_std, std_.attitude_std, std_.rate_std};
    const Vec& x = sim_.state();
    const double scale = sim_.options().uncertainty.scale(sim_.time(), x.head<3>());
    for (int i = 0; i < 12; ++i) {
      estimate_std_(i) = scale * stds[i / 3];
      estimate_(i) = x(i) + noise_.sample(estimate_std_(i));
    }
  }

  Simulator sim_;
  GaussianNoise noise_;
  EstimateNoise std_;
  int physics_steps_;
  Vec x12_, estimate_, estimate_std_, thrusts_;
  long saturated_ = 0;
};

class FullStateFactory final : public PlantFactory {
 public:
  FullStateFactory(const VehicleConfig& vehicle, const SimulatorOptions& options)
      : vehicle_(vehicle), options_(options) {
    Simulator probe(vehicle_, options_);  // throws for unusable options, before any flight
  }
  std::unique_ptr<Plant> make(std::uint64_t stream) const override {
    SimulatorOptions o = options_;
    o.seed = stream;
    return std::make_unique<FullStatePlant>(vehicle_, o);
  }
  double period() const override { return 1.0 / options_.outer_rate_hz; }
  const char* model() const override { return "full_state"; }
  std::string describe() const override {
    char buf[160];
    std::snprintf(buf, sizeof buf, "rigid body (RK4 %.0f Hz, wrench held at %.0f Hz, mixer)",
                  options_.physics_rate_hz, options_.outer_rate_hz);
    return buf;
  }

 private:
  VehicleConfig vehicle_;
  SimulatorOptions options_;
};

}  // namespace

std::unique_ptr<PlantFactory> full_state_plants(const VehicleConfig& vehicle,
                                                const SimulatorOptions& options) {
  return std::make_unique<FullStateFactory>(vehicle, options);
}

}  // namespace epc::compiler
