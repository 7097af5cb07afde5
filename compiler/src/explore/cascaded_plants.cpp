#include "epc/compiler/explore/cascaded_plants.hpp"

#include <cstdio>
#include <stdexcept>
#include <string>

namespace epc::compiler {
namespace {

// The stream of the plant being made on this thread: the attitude factory runs inside
// PlantFactory::make (rigid_body_plants calls it there), on the caller's thread.
thread_local std::uint64_t t_stream = 0;

class CascadedFactory final : public PlantFactory {
 public:
  CascadedFactory(std::shared_ptr<PlantFactory> plants, std::string description)
      : plants_(std::move(plants)), description_(std::move(description)) {}
  std::unique_ptr<Plant> make(std::uint64_t stream) const override {
    t_stream = stream;
    return plants_->make(stream);
  }
  double period() const override { return plants_->period(); }
  const char* model() const override { return plants_->model(); }
  std::string describe() const override { return description_; }

 private:
  std::shared_ptr<PlantFactory> plants_;
  std::string description_;
};

void accumulate(InnerLoopCounts& c, const AttitudeMpcController& a) {
  const AttitudeMpcCounters& k = a.counters();
  ++c.controllers;
  c.ticks += k.ticks;
  c.hits += k.hits;
  c.fallbacks += k.fallbacks;
  c.rejected += k.rejected;
  c.candidates += k.candidates;
}

bool is_inner(const DatabaseData& d) {
  return d.model == "inner_loop";
}

std::string names_of(const std::vector<DatabaseData>& dbs) {
  std::string s;
  for (const auto& d : dbs) s += (s.empty() ? "'" : ", '") + d.name + "' (" + d.model + ")";
  return s;
}

}  // namespace

ReportSelection select_report_databases(const std::vector<DatabaseData>& databases,
                                        const std::string& name) {
  ReportSelection out;
  int subject = -1, inner = -1;
  for (std::size_t i = 0; i < databases.size(); ++i) {
    const DatabaseData& d = databases[i];
    if (is_inner(d) && inner < 0) inner = static_cast<int>(i);
    if (name.empty() ? (!is_inner(d) && subject < 0) : d.name == name)
      subject = static_cast<int>(i);
  }
  if (subject < 0 && !name.empty()) {
    out.error = "no database named '" + name + "' (it holds " + names_of(databases) + ")";
    return out;
  }
  if (subject < 0 || is_inner(databases[static_cast<std::size_t>(subject)])) {
    bool has_outer = false;
    for (const auto& d : databases) has_outer = has_outer || !is_inner(d);
    if (!has_outer)
      out.error = "holds only inner-loop (attitude) databases (" + names_of(databases) +
                  "), which fly only under an outer-loop database; report a cascaded artifact "
                  "(epc build datasets/configs/cascaded.yaml writes both)";
    else
      out.error = "database '" + name +
                  "' is an inner-loop (attitude) database, which flies only under an outer-loop "
                  "one; without --name the report flies the outer database over it";
    return out;
  }
  const DatabaseData& d = databases[static_cast<std::size_t>(subject)];
  if (d.model != "outer_loop" && d.model != "full_state") {
    out.error = "database '" + d.name + "' is a " + d.model +
                " database; reports replay outer-loop, full-state and cascaded databases";
    return out;
  }
  out.subject = subject;
  if (d.model == "outer_loop" && inner >= 0) {
    if (name.empty())
      out.inner = inner;
    else
      out.note = "'" + d.name + "' flown alone over the simulator's attitude PD; without --name " +
                 "it flies over the inner database '" +
                 databases[static_cast<std::size_t>(inner)].name + "'";
  }
  return out;
}

void InnerLoopRecord::add(std::uint64_t stream, std::shared_ptr<AttitudeMpcController> controller) {
  std::lock_guard<std::mutex> lock(mutex_);
  made_.emplace_back(stream, std::move(controller));
}

InnerLoopCounts InnerLoopRecord::total() const {
  std::lock_guard<std::mutex> lock(mutex_);
  InnerLoopCounts c;
  for (const auto& m : made_) accumulate(c, *m.second);
  return c;
}

InnerLoopCounts InnerLoopRecord::of_stream(std::uint64_t stream) const {
  std::lock_guard<std::mutex> lock(mutex_);
  InnerLoopCounts c;
  for (const auto& m : made_)
    if (m.first == stream) accumulate(c, *m.second);
  return c;
}

AttitudeMpcOptions inner_database_options(const FeedforwardSwitch& feedforward) {
  AttitudeMpcOptions ao;
  ao.record = false;
  ao.record_capacity = 0;
  ao.parameters.input_feedforward = feedforward.input;
  ao.parameters.rate_reference = feedforward.state;
  return ao;
}

CascadedPlants cascaded_plants(const PlantConfig& plant, const VehicleConfig& vehicle,
                               std::shared_ptr<const Database> inner,
                               const AttitudeMpcOptions& options) {
  if (!inner) throw std::invalid_argument("cascaded plants: no inner-loop database");
  if (inner->data().model != "inner_loop")
    throw std::invalid_argument("cascaded plants: database '" + inner->data().name + "' is a " +
                                inner->data().model + " database, not an inner-loop one");
  if (plant.kind != "rigid_body")
    throw std::invalid_argument(
        "cascaded plants: the inner loop flies on the rigid body plant, not the " + plant.kind);
  AttitudeMpcOptions ao = options;
  ao.record = false;
  ao.record_capacity = 0;
  CascadedPlants out;
  out.inner = std::make_shared<InnerLoopRecord>();
  std::shared_ptr<InnerLoopRecord> record = out.inner;
  auto plants = make_plants(plant, vehicle, "outer_loop", [inner, ao, record] {
    auto c = std::make_shared<AttitudeMpcController>(inner, ao);
    record->add(t_stream, c);
    return c;
  });
  const SimulatorOptions& s = plant.simulator;
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "rigid body (RK4 %.0f Hz, inner-loop database '%s' %.0f Hz, outer loop %.0f Hz)",
                s.physics_rate_hz, inner->data().name.c_str(), s.inner_rate_hz, s.outer_rate_hz);
  out.plants = std::make_shared<CascadedFactory>(std::move(plants), buf);
  return out;
}

}  // namespace epc::compiler
