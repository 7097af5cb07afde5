// The C++ side of the Python module's query tests (tests/python/test_query.py): the runtime's
// query on a sequence of parameter vectors, with no Python in the way.
//
//   query_truth ARTIFACT PARAMS.bin OUT.bin [--passes P]
//
// PARAMS.bin: K x P float64 (native byte order), each row a stacked parameter vector
// [r, c, uref, gx, gu] of the artifact's first database. The rows are queried in order on one
// QueryWorkspace with the default QueryOptions (as Workspace.query does). OUT.bin receives
// u (K x nu float64), then status, candidates_checked, blocks_hit (K int32 each), then the
// controllers (K x blocks int32). With --passes P the sequence is queried P more times (the
// workspace reset before each) and the fastest pass is printed as "ns_per_query <value>".
// Exit 0, or 2 with a message on stderr.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "epc/db/database.hpp"
#include "epc/db/query.hpp"
#include "epc/io/artifact.hpp"

namespace {

int fail(const std::string& message) {
  std::fprintf(stderr, "query_truth: %s\n", message.c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4 && !(argc == 6 && std::string(argv[4]) == "--passes"))
    return fail("usage: query_truth ARTIFACT PARAMS.bin OUT.bin [--passes P]");
  const int passes = argc == 6 ? std::atoi(argv[5]) : 0;
  epc::io::LoadResult loaded = epc::io::read_artifact(argv[1]);
  if (!loaded.ok) return fail(loaded.error);
  std::string error;
  auto db = epc::Database::create(std::move(loaded.databases.front()), &error);
  if (!db) return fail(error);
  const epc::MpcProblem& problem = db->data().problem;
  epc::MpcParameters p = epc::MpcParameters::nominal(problem);
  epc::Vec* fields[] = {&p.r, &p.c, &p.uref, &p.gx, &p.gu};
  long P = 0;
  for (const epc::Vec* f : fields) P += f->size();

  std::ifstream in(argv[2], std::ios::binary | std::ios::ate);
  if (!in) return fail(std::string(argv[2]) + ": cannot be read");
  const std::streamoff bytes = in.tellg();
  if (bytes % static_cast<std::streamoff>(sizeof(double) * static_cast<std::size_t>(P)) != 0)
    return fail(std::string(argv[2]) + ": " + std::to_string(bytes) +
                " bytes is not a whole number of rows of " + std::to_string(P) + " float64");
  const long K = static_cast<long>(bytes) / static_cast<long>(sizeof(double)) / P;
  std::vector<double> x(static_cast<std::size_t>(K * P));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(x.data()), bytes);

  const int nu = problem.nu;
  epc::QueryWorkspace ws(*db);
  const int B = static_cast<int>(ws.controllers().size());
  std::vector<double> u(static_cast<std::size_t>(K * nu));
  std::vector<int32_t> status(static_cast<std::size_t>(K)), candidates(status.size()),
      hit(status.size()), controllers(static_cast<std::size_t>(K * B));
  const epc::QueryOptions options;
  auto run = [&](bool record) {
    for (long k = 0; k < K; ++k) {
      const double* row = x.data() + k * P;
      for (epc::Vec* f : fields) {
        std::memcpy(f->data(), row, sizeof(double) * static_cast<std::size_t>(f->size()));
        row += f->size();
      }
      Eigen::Map<epc::Vec> uk(u.data() + k * nu, nu);
      const epc::QueryResult r = ws.query(p, options, uk);
      if (!record) continue;
      const auto i = static_cast<std::size_t>(k);
      status[i] = static_cast<int32_t>(r.status);
      candidates[i] = r.candidates_checked;
      hit[i] = r.blocks_hit;
      for (int b = 0; b < B; ++b)
        controllers[i * static_cast<std::size_t>(B) + static_cast<std::size_t>(b)] =
            ws.controllers()[static_cast<std::size_t>(b)];
    }
  };
  run(true);
  std::ofstream out(argv[3], std::ios::binary);
  out.write(reinterpret_cast<const char*>(u.data()),
            static_cast<std::streamsize>(u.size() * sizeof(double)));
  for (const std::vector<int32_t>* v : {&status, &candidates, &hit, &controllers})
    out.write(reinterpret_cast<const char*>(v->data()),
              static_cast<std::streamsize>(v->size() * sizeof(int32_t)));
  if (!out) return fail(std::string(argv[3]) + ": cannot be written");
  if (passes > 0 && K > 0) {
    double best = 1e300;
    for (int pass = 0; pass < passes; ++pass) {
      ws.reset();
      const auto t0 = std::chrono::steady_clock::now();
      run(false);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      best = std::min(best, s);
    }
    std::printf("ns_per_query %.1f\n", 1e9 * best / static_cast<double>(K));
  }
  return 0;
}
