#include "epc/compiler/explore/flight_wire.hpp"

#include <boost/archive/binary_iarchive.hpp>
#include <boost/archive/binary_oarchive.hpp>
#include <boost/serialization/string.hpp>
#include <boost/serialization/utility.hpp>
#include <boost/serialization/vector.hpp>
#include <sstream>

#include "table_serialization.hpp"

namespace epc::compiler {
namespace {

template <class Archive>
void fields(Archive& ar, FlightExperience& f, std::vector<ControllerTableData>& tables) {
  double v[3] = {f.max_abs_velocity(0), f.max_abs_velocity(1), f.max_abs_velocity(2)};
  ar& tables& f.first_tick& f.failure_ticks& f.ticks& f.qp_failures& f.qp_iterations& f
      .saturated_steps& v& f.tracking_sq_sum;
  f.max_abs_velocity = Vec3(v[0], v[1], v[2]);
}

}  // namespace

std::string encode_summary(const FlightSummary& s) {
  std::ostringstream os(std::ios::binary);
  {
    boost::archive::binary_oarchive ar(os, boost::archive::no_header);
    const TrajectoryEvaluation& e = s.evaluation;
    const double v[3] = {e.max_abs_velocity(0), e.max_abs_velocity(1), e.max_abs_velocity(2)};
    std::vector<double> states;  // per missed tick: position, then velocity
    for (std::size_t k = 0; k < s.miss_t.size(); ++k)
      states.insert(states.end(), {s.miss_p[k](0), s.miss_p[k](1), s.miss_p[k](2), s.miss_v[k](0),
                                   s.miss_v[k](1), s.miss_v[k](2)});
    ar << e.name << e.queries << e.hits << e.fallbacks << e.last_resort << e.rejected
       << e.tracking_rms << v << s.tracking_sq << s.candidates << s.miss_t << states;
  }
  return os.str();
}

bool decode_summary(const std::string& bytes, FlightSummary& s) {
  try {
    std::istringstream is(bytes, std::ios::binary);
    boost::archive::binary_iarchive ar(is, boost::archive::no_header);
    s = FlightSummary{};
    TrajectoryEvaluation& e = s.evaluation;
    double v[3];
    std::vector<double> states;
    ar >> e.name >> e.queries >> e.hits >> e.fallbacks >> e.last_resort >> e.rejected >>
        e.tracking_rms >> v >> s.tracking_sq >> s.candidates >> s.miss_t >> states;
    e.max_abs_velocity = Vec3(v[0], v[1], v[2]);
    if (states.size() != 6 * s.miss_t.size()) return false;
    for (std::size_t k = 0; k < s.miss_t.size(); ++k) {
      const double* x = states.data() + 6 * k;
      s.miss_p.emplace_back(x[0], x[1], x[2]);
      s.miss_v.emplace_back(x[3], x[4], x[5]);
    }
    return true;
  } catch (...) {
    return false;
  }
}

std::string encode_database(const DatabaseData& d) {
  std::ostringstream os(std::ios::binary);
  {
    boost::archive::binary_oarchive ar(os, boost::archive::no_header);
    std::vector<std::int32_t> budgets;  // per table: candidate budget, cold budget
    for (const ControllerTableData& t : d.tables)
      budgets.insert(budgets.end(), {t.candidate_budget, t.cold_budget});
    ar << d.name << d.tables << budgets << d.statistics;
  }
  return os.str();
}

bool decode_database(const std::string& bytes, const DatabaseData& base, DatabaseData& d) {
  try {
    std::istringstream is(bytes, std::ios::binary);
    boost::archive::binary_iarchive ar(is, boost::archive::no_header);
    d = base;
    std::vector<std::int32_t> budgets;
    ar >> d.name >> d.tables >> budgets >> d.statistics;
    if (budgets.size() != 2 * d.tables.size()) return false;
    for (std::size_t i = 0; i < d.tables.size(); ++i) {
      d.tables[i].candidate_budget = budgets[2 * i];
      d.tables[i].cold_budget = budgets[2 * i + 1];
    }
    return true;
  } catch (...) {
    return false;
  }
}

std::string encode_flight(const FlightExperience& f) {
  std::ostringstream os(std::ios::binary);
  {
    boost::archive::binary_oarchive ar(os, boost::archive::no_header);
    FlightExperience copy_counters = f;
    fields(ar, copy_counters, copy_counters.content.tables);
  }
  return os.str();
}

bool decode_flight(const std::string& bytes, const DatabaseData& base, FlightExperience& f) {
  try {
    std::istringstream is(bytes, std::ios::binary);
    boost::archive::binary_iarchive ar(is, boost::archive::no_header);
    f = FlightExperience{};
    f.content = base;
    f.content.tables.clear();
    f.content.statistics.clear();
    fields(ar, f, f.content.tables);
    return true;
  } catch (...) {
    return false;
  }
}

}  // namespace epc::compiler
