// The export's target proofs (docs/export.md, "Proof"), in the Release pass only:
//  - Cortex-M4F: the float export of the replay database cross-compiled with Debian's
//    gcc-arm-none-eabi (-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os), linked without
//    a C library into the semihosting harness, run on qemu-system-arm's MPS2 AN386 board model
//    over the recorded ticks: its answers equal the host's float export bit for bit, its
//    decisions those of the C++ runtime; flash and RAM from the link map, instructions per query
//    from QEMU's instruction counting (-icount) through SysTick.
//  - ARM64: the C++ runtime core and the database compiled in (epc export's C++ form, no HDF5)
//    cross-compiled with g++-aarch64-linux-gnu and run under qemu-aarch64 over the same ticks:
//    decisions equal to x86, commands within 1e-12.
// The cross tools come from scripts/setup.sh; a test fails when they are missing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>

#include "export/cortex_m4_run.hpp"
#include "export/export_fixture.hpp"

namespace {

using namespace epc;
using namespace epc::test::exp;

std::string work(const std::string& name) {
  return std::string(EPC_EXPORT_WORK) + "/target_" + name;
}

// Fails the test (not skips) when a tool is missing: the test command installs them.
bool have_tool(const std::string& tool) {
  if (run("command -v " + tool + " > /dev/null 2>&1") == 0) return true;
  ADD_FAILURE() << tool << " not found: run scripts/setup.sh (it installs the cross tools)";
  return false;
}

// The float export, plain and with guarded checks (whose double checks run in libgcc's software
// double on the target).
void cortex_m4_equals_the_host(bool guard) {
  if (!have_tool("arm-none-eabi-gcc") || !have_tool("qemu-system-arm")) return;
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  const std::string dir = work(guard ? "m4_guard" : "m4");
  ASSERT_EQ(export_to(*r.db, compiler::ExportPrecision::kFloat, dir, guard), "");
  // The host's float answers first.
  ASSERT_EQ(compile_host_harness(dir), "");
  std::vector<Answer> host;
  long rechecks = 0;
  ASSERT_EQ(
      replay_host(dir, r.ticks, 4, r.nu(), r.blocks(), &host, export_query_options(), &rechecks),
      "");
  if (guard) {
    EXPECT_GT(rechecks, 0);
  } else {
    EXPECT_EQ(rechecks, 0);
  }
  // Cross-compiled, linked without a C library, run on the board model over the ticks that
  // replay_host wrote into dir/ticks.bin.
  const CortexM4Run m4run = run_cortex_m4(dir, r.nu(), r.blocks(), 240);
  ASSERT_EQ(m4run.error, "");
  const std::vector<Answer>& m4 = m4run.answers;
  ASSERT_EQ(m4.size(), host.size());

  // Bit for bit the host's float export: every command, status, controller and counter.
  long differ = 0;
  for (std::size_t t = 0; t < m4.size(); ++t) {
    const Answer& a = host[t];
    const Answer& b = m4[t];
    const bool same = a.u0 == b.u0 && a.status == b.status && a.used == b.used &&
                      a.candidates == b.candidates && a.blocks_hit == b.blocks_hit &&
                      a.fallback_iterations == b.fallback_iterations && a.clamped == b.clamped &&
                      a.rejected == b.rejected;
    if (!same && differ++ < 3)
      ADD_FAILURE() << "tick " << t << "\n  host " << describe(a) << "\n  m4   " << describe(b);
  }
  EXPECT_EQ(differ, 0);
  // Against the C++ runtime in double: the float bars of the host test.
  const Comparison cmp = compare(r.runtime, m4);
  print(guard ? "guarded cortex-m4f vs double runtime" : "cortex-m4f vs double runtime", cmp);
  if (guard) {
    EXPECT_EQ(cmp.decision_differs, 0);
  }
  const double range = (r.db->input_upper() - r.db->input_lower()).maxCoeff();
  EXPECT_LE(static_cast<double>(cmp.decision_differs), 1e-3 * static_cast<double>(cmp.ticks));
  EXPECT_LE(cmp.max_abs_error_same, 1e-5 * range);
  double max_rel = 0.0;
  for (std::size_t t = 0; t < m4.size(); ++t)
    if ((r.runtime[t].status == 0) == (m4[t].status == 0))
      for (Index i = 0; i < m4[t].u0.size(); ++i)
        max_rel = std::max(max_rel, std::abs(m4[t].u0(i) - r.runtime[t].u0(i)) /
                                        std::max(1.0, std::abs(r.runtime[t].u0(i))));

  // Flash and RAM from the link map: the export has code and read-only data only.
  EXPECT_GT(m4run.code_bytes, 0u);
  EXPECT_GT(m4run.table_bytes, 0u);
  EXPECT_EQ(m4run.export_writable_bytes, 0u);
  EXPECT_GE(m4run.workspace_bytes, 1000u);
  const InstructionStats in = instruction_stats(m4run);
  EXPECT_GT(in.median, 100.0);
  EXPECT_LT(in.max, 5e6);
  std::printf(
      "%s; max relative error against the double runtime %.3g (of the command range "
      "%.3g); %ld checks decided in double\n",
      describe(m4run, in).c_str(), max_rel, cmp.max_abs_error_same / range, rechecks);
}

TEST(ExportTarget, CortexM4FUnderQemuEqualsTheHost) {
  cortex_m4_equals_the_host(false);
}

TEST(ExportTarget, CortexM4FGuardedUnderQemuEqualsTheHost) {
  cortex_m4_equals_the_host(true);
}

// The runtime core's sources the query path needs (the rest is built only when linking shows
// that it needs more, e.g. after the runtime gains a source file).
const char* const kQueryPathSources[] = {"control/affine_law", "control/parametric_qp",
                                         "db/blocks",          "db/database",
                                         "db/problem_hash",    "db/query",
                                         "dynamics/vehicle",   "mpc/condensed",
                                         "mpc/problem",        "qp/dual_active_set",
                                         "qp/soft_qp"};

// A Makefile for the ARM64 build in `dir`: the runtime core (the query path, or with ALL=1 every
// source), the database compiled in, the replay and the companion example.
std::string aarch64_makefile(const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string root = EPC_SOURCE_DIR;
  std::ostringstream mk;
  mk << "CXX = aarch64-linux-gnu-g++\n"
     << "FLAGS = -std=c++17 -O2 -DNDEBUG -MMD -MP -I" << root << "/runtime/include -I" << root
     << "/runtime/src -I" << root << "/tests -I" EPC_EIGEN_INCLUDE "\n";
  std::vector<std::string> minimal, all;
  for (const char* s : kQueryPathSources) minimal.push_back(s);
  for (const auto& e : fs::recursive_directory_iterator(root + "/runtime/src"))
    if (e.path().extension() == ".cpp") {
      std::string rel = fs::relative(e.path(), root + "/runtime/src").replace_extension().string();
      all.push_back(rel);
    }
  std::sort(all.begin(), all.end());
  auto obj = [](std::string s) {
    std::replace(s.begin(), s.end(), '/', '_');
    return "obj/" + s + ".o";
  };
  mk << "MIN =";
  for (const std::string& s : minimal) mk << " " << obj(s);
  mk << "\nALLOBJ =";
  for (const std::string& s : all) mk << " " << obj(s);
  mk << "\nifeq ($(ALL),1)\nOBJ = $(ALLOBJ)\nelse\nOBJ = $(MIN)\nendif\n"
     << "all: replay companion_loop\n"
     << "replay: $(OBJ) obj/replay.o obj/epc_db_database.o\n\t$(CXX) $^ -o $@\n"
     << "companion_loop: $(OBJ) obj/companion_loop.o obj/epc_db_database.o\n\t$(CXX) $^ -o $@\n"
     << "obj/replay.o: " << root << "/tests/export/aarch64/replay.cpp\n"
     << "\t@mkdir -p obj\n\t$(CXX) $(FLAGS) -c $< -o $@\n"
     << "obj/companion_loop.o: " << root << "/runtime/examples/embedded/companion_loop.cpp\n"
     << "\t@mkdir -p obj\n\t$(CXX) $(FLAGS) -c $< -o $@\n"
     << "obj/epc_db_database.o: epc_db_database.cpp\n"
     << "\t@mkdir -p obj\n\t$(CXX) $(FLAGS) -c $< -o $@\n";
  for (const std::string& s : all)
    mk << obj(s) << ": " << root << "/runtime/src/" << s << ".cpp\n"
       << "\t@mkdir -p obj\n\t$(CXX) $(FLAGS) -c $< -o $@\n";
  mk << "-include $(wildcard obj/*.d)\n";
  std::ofstream(dir + "/Makefile") << mk.str();
  return dir + "/Makefile";
}

TEST(ExportTarget, Aarch64RuntimeUnderQemuEqualsX86) {
  if (!have_tool("aarch64-linux-gnu-g++") || !have_tool("qemu-aarch64")) return;
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  const std::string dir = work("aarch64");
  std::filesystem::create_directories(dir);
  // The database as C++ source (epc export --cpp), only rewritten when it changed.
  const compiler::ExportFile db_source = compiler::generate_cpp_database(r.db->data(), "epc_db");
  if (file_text(dir + "/" + db_source.name) != db_source.text)
    std::ofstream(dir + "/" + db_source.name) << db_source.text;
  aarch64_makefile(dir);
  const std::string log = " > " + dir + "/make.log 2>&1";
  if (run("make -C " + dir + " -j2 all" + log) != 0) {
    // The runtime may have grown a source the query path needs: build all of it.
    ASSERT_EQ(run("make -C " + dir + " -j2 ALL=1 all" + log), 0) << file_text(dir + "/make.log");
  }
  ASSERT_TRUE(write_ticks(dir + "/ticks.bin", r.ticks, 8));
  const std::string qemu = "qemu-aarch64 -L /usr/aarch64-linux-gnu ";
  ASSERT_EQ(run("cd " + dir + " && timeout 240 " + qemu + "./replay ticks.bin results.bin" + log),
            0)
      << file_text(dir + "/make.log");
  std::vector<Answer> arm;
  ASSERT_TRUE(read_results(dir + "/results.bin", 8, r.nu(), r.blocks(), &arm));
  const Comparison cmp = compare(r.runtime, arm);
  print("aarch64 runtime vs x86 runtime", cmp);
  print_differences(r.runtime, arm, cmp);
  EXPECT_EQ(cmp.ticks, static_cast<long>(r.ticks.size()));
  EXPECT_EQ(cmp.decision_differs, 0);
  EXPECT_EQ(cmp.status_differs, 0);
  EXPECT_EQ(cmp.controllers_differ, 0);
  EXPECT_EQ(cmp.counters_differ, 0);
  EXPECT_LE(cmp.max_abs_error, 1e-12);
  // The companion example flies its setpoints on ARM64 with the database compiled in.
  ASSERT_EQ(run("cd " + dir + " && timeout 120 " + qemu + "./companion_loop 1400 > " + dir +
                "/companion.txt 2>&1"),
            0)
      << file_text(dir + "/companion.txt");
  std::printf("%s", file_text(dir + "/companion.txt").c_str());
}

}  // namespace
