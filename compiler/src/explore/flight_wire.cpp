#include "epc/compiler/explore/flight_wire.hpp"

#include <boost/archive/binary_iarchive.hpp>
#include <boost/archive/binary_oarchive.hpp>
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
