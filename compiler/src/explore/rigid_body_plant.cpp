#include <cstdio>
#include <stdexcept>

#include "epc/compiler/explore/plant.hpp"

namespace epc::compiler {
namespace {

class RigidBodyPlant final : public Plant {
 public:
  RigidBodyPlant(const VehicleConfig& vehicle, const SimulatorOptions& options,
                 std::shared_ptr<AttitudeController> attitude)
      : sim_(vehicle, options), x12_(Vec::Zero(12)), attitude_(std::move(attitude)) {
    if (attitude_) sim_.set_attitude_controller(attitude_);
  }
  void reset(const Vec3& p, const Vec3& v, double yaw) override {
    level_state(p, v, yaw, x12_);
    sim_.reset(x12_);
  }
  void kick(const Vec3& dp, const Vec3& dv) override { sim_.kick(dp, dv); }
  int state_size() const override { return 6; }
  int input_size() const override { return 3; }
  void estimate(VecRef x) const override { sim_.outer_estimate(x); }
  void estimate_std(VecRef std) const override { std = sim_.outer_estimate_std(); }
  void truth(VecRef x) const override { x = sim_.state().head<6>(); }
  void apply(const PlantCommand& command) override {
    const ReferenceSample& ref = *command.reference;
    if (!attitude_ && !command.attitude_feedforward) {
      // The simulator's own attitude PD and no feedforward: the plain outer command.
      sim_.step_outer(command.plan.head<3>(), ref.yaw, ref.yaw_rate);
      return;
    }
    OuterCommand c;
    c.acceleration = command.plan.head<3>();
    c.yaw = ref.yaw;
    c.yaw_rate = ref.yaw_rate;
    if (command.plan.size() > 3 && command.plan_dt > 0) {
      // The outer plan shapes the inner MPC's reference horizon (docs/cascaded.md).
      c.plan = command.plan.data();
      c.plan_steps = static_cast<int>(command.plan.size() / 3);
      c.plan_dt = command.plan_dt;
    }
    c.attitude_feedforward = command.attitude_feedforward;
    if (c.attitude_feedforward) {
      c.yaw_acc = ref.yaw_acc;
      c.jerk = ref.j;
      c.snap = ref.s;
    }
    sim_.step_outer(c);
  }
  bool wants_plan() const override { return attitude_ && attitude_->reference_horizon() > 0; }
  double period() const override { return sim_.outer_period(); }
  bool vehicle_state(VecRef x12) const override {
    x12 = sim_.state();
    return true;
  }
  long saturated_steps() const override { return sim_.saturated_physics_steps(); }

 private:
  Simulator sim_;
  Vec x12_;
  std::shared_ptr<AttitudeController> attitude_;
};

class RigidBodyFactory final : public PlantFactory {
 public:
  RigidBodyFactory(const VehicleConfig& vehicle, const SimulatorOptions& options,
                   AttitudeFactory attitude)
      : vehicle_(vehicle), options_(options), attitude_(std::move(attitude)) {
    Simulator probe(vehicle_, options_);  // throws for unusable options, before any flight
  }
  std::unique_ptr<Plant> make(std::uint64_t stream) const override {
    SimulatorOptions o = options_;
    o.seed = stream;
    return std::make_unique<RigidBodyPlant>(vehicle_, o, attitude_ ? attitude_() : nullptr);
  }
  double period() const override { return 1.0 / options_.outer_rate_hz; }
  const char* model() const override { return "outer_loop"; }
  std::string describe() const override {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "rigid body (RK4 %.0f Hz, attitude PD %.0f Hz, outer loop %.0f Hz)",
                  options_.physics_rate_hz, options_.inner_rate_hz, options_.outer_rate_hz);
    return buf;
  }

 private:
  VehicleConfig vehicle_;
  SimulatorOptions options_;
  AttitudeFactory attitude_;
};

}  // namespace

std::unique_ptr<PlantFactory> rigid_body_plants(const VehicleConfig& vehicle,
                                                const SimulatorOptions& options,
                                                AttitudeFactory attitude) {
  return std::make_unique<RigidBodyFactory>(vehicle, options, std::move(attitude));
}

}  // namespace epc::compiler
