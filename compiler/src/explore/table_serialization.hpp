#pragma once
// Boost.Serialization of a controller table, shared by the checkpoint (text archive) and the
// flights sent between the ranks of a cluster build (binary archive). Every field, in schema
// order; doubles round-trip exactly in both archives.
#include <boost/serialization/vector.hpp>

#include "epc/db/database_data.hpp"

namespace boost::serialization {

template <class Archive>
void serialize(Archive& ar, epc::ControllerTableData& t, const unsigned /*version*/) {
  ar& t.table_rows& t.table_vars& t.mirror& t.active_offsets& t.active_rows& t.matrix_offsets& t
      .matrices& t.witness_theta& t.witness_bounds& t.witness_block& t.witness_mirrored& t.visits& t
      .importance& t.phi_from& t.phi_to& t.phi_count& t.omega_offsets& t.omega& t.cold_order;
}

}  // namespace boost::serialization
