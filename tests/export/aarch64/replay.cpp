// The ARM64 side of the export's companion-computer test (tests/export/test_export_targets.cpp):
// the C++ runtime with the database compiled in (epc export --cpp, no HDF5) replays a tick file
// of harness.c's format in double and writes harness.c's result format, so that its answers
// can be compared with the x86 runtime's.
//
//   replay TICKS RESULTS
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "epc/db/database.hpp"
#include "epc/db/query.hpp"
#include "export/runtime_semantics.hpp"

epc::DatabaseData epc_db_database_data();

namespace {

int field_index(const char* rejected) {
  if (!rejected) return -1;
  const std::string s = rejected;
  const char* names[5] = {"reference", "c:", "uref", "gx", "gu"};
  for (int f = 0; f < 5; ++f)
    if (s.rfind(names[f], 0) == 0) return f;
  return 99;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: replay TICKS RESULTS\n");
    return 2;
  }
  std::string error;
  const std::unique_ptr<epc::Database> db = epc::Database::create(epc_db_database_data(), &error);
  if (!db) {
    std::fprintf(stderr, "replay: %s\n", error.c_str());
    return 1;
  }
  std::FILE* in = std::fopen(argv[1], "rb");
  std::FILE* out = std::fopen(argv[2], "wb");
  if (!in || !out) {
    std::fprintf(stderr, "replay: cannot open the files\n");
    return 1;
  }
  std::uint32_t h[8];
  const epc::ParameterLayout& L = db->layout();
  const std::uint32_t params = static_cast<std::uint32_t>(L.theta_size() + L.bound_size());
  if (std::fread(h, sizeof h, 1, in) != 1 || h[0] != 0x54435045u || h[2] != 8u || h[4] != params) {
    std::fprintf(stderr, "replay: the tick file does not match the database\n");
    return 1;
  }
  const int nblocks = static_cast<int>(db->blocks().blocks.size());
  const std::uint32_t oh[8] = {0x52435045u,
                               1u,
                               8u,
                               h[3],
                               static_cast<std::uint32_t>(L.nu),
                               static_cast<std::uint32_t>(nblocks),
                               0u,
                               0u};
  std::fwrite(oh, sizeof oh, 1, out);
  epc::QueryOptions options = epc::test::exp::export_query_options();
  options.max_candidates = static_cast<int>(h[6] & 0xFFFFu);
  epc::test::exp::set_miss(options, h[6], 0);
  epc::test::exp::set_budgets(options, static_cast<std::int16_t>(h[7] & 0xFFFFu),
                              static_cast<std::int16_t>(h[7] >> 16), 0);
  epc::QueryWorkspace ws(*db);
  epc::MpcParameters p = epc::MpcParameters::nominal(db->data().problem);
  std::vector<double> v(params);
  epc::Vec u0(L.nu);
  for (std::uint32_t t = 0; t < h[3]; ++t) {
    std::uint32_t flags = 0;
    if (std::fread(&flags, sizeof flags, 1, in) != 1 ||
        std::fread(v.data(), sizeof(double), v.size(), in) != v.size()) {
      std::fprintf(stderr, "replay: short tick file\n");
      return 1;
    }
    std::size_t k = 0;
    for (epc::Vec* x : {&p.r, &p.c, &p.uref, &p.gx, &p.gu})
      for (epc::Index i = 0; i < x->size(); ++i) (*x)(i) = v[k++];
    if (flags & 1u) ws.reset();
    const epc::QueryResult r = ws.query(p, options, u0);
    std::vector<std::int32_t> ints = {static_cast<std::int32_t>(r.status),
                                      r.candidates_checked,
                                      r.blocks_hit,
                                      r.fallback_iterations,
                                      r.clamped_bounds,
                                      field_index(r.rejected_field)};
    for (int c : ws.controllers()) ints.push_back(c);
    const std::uint32_t count = 0;
    std::fwrite(u0.data(), sizeof(double), static_cast<std::size_t>(L.nu), out);
    std::fwrite(ints.data(), sizeof(std::int32_t), ints.size(), out);
    std::fwrite(&count, sizeof count, 1, out);
  }
  const std::uint32_t trailer[3] = {0x53435045u, 0u, 0u};  // magic, stack use, rechecks
  std::fwrite(trailer, sizeof trailer, 1, out);
  std::fclose(in);
  return std::fclose(out) == 0 ? 0 : 1;
}
