#include "epc/compiler/explore/tick_parameters.hpp"

namespace epc::compiler {

FlatOutput flat_output(const ReferenceSample& s) {
  FlatOutput f;
  f.a = s.a;
  f.j = s.j;
  f.s = s.s;
  f.yaw = s.yaw;
  f.yaw_rate = s.yaw_rate;
  f.yaw_acc = s.yaw_acc;
  return f;
}

}  // namespace epc::compiler
