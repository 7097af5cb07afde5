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

const char* const kM4Flags =
    "-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb -Os -ffp-contract=off "
    "-fno-math-errno -ffunction-sections -fdata-sections";

// Bytes per (input file, output section kind) from a GNU ld map: kinds "text" (.text, .rodata),
// "data" and "bss"; only the linked part (after "Linker script and memory map").
std::map<std::string, std::uint64_t> map_sizes(const std::string& map_text) {
  std::map<std::string, std::uint64_t> sizes;
  std::istringstream in(map_text);
  std::string line, pending;
  bool linked = false;
  while (std::getline(in, line)) {
    if (line.rfind("Linker script and memory map", 0) == 0) linked = true;
    if (!linked) continue;
    std::istringstream ls(line);
    std::vector<std::string> tok;
    for (std::string t; ls >> t;) tok.push_back(t);
    std::string section;
    std::size_t at = 0;
    if (line.size() > 1 && line[0] == ' ' && line[1] == '.') {
      section = tok[0];
      if (tok.size() == 1) {
        pending = section;
        continue;
      }
      at = 1;
    } else if (!pending.empty() && !tok.empty() && tok[0].rfind("0x", 0) == 0) {
      section = pending;
      at = 0;
    } else {
      pending.clear();
      continue;
    }
    pending.clear();
    if (tok.size() < at + 3 || tok[at + 1].rfind("0x", 0) != 0) continue;
    const std::uint64_t size = std::stoull(tok[at + 1], nullptr, 16);
    std::string file = tok[at + 2];
    file = file.substr(file.find_last_of('/') + 1);
    std::string kind;
    if (section.rfind(".text", 0) == 0 || section.rfind(".rodata", 0) == 0)
      kind = "text";
    else if (section.rfind(".data", 0) == 0)
      kind = "data";
    else if (section.rfind(".bss", 0) == 0 || section == "COMMON")
      kind = "bss";
    else
      continue;
    sizes[file + ":" + kind] += size;
    sizes["all:" + kind] += size;
  }
  return sizes;
}

double quantile_of(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

TEST(ExportTarget, CortexM4FUnderQemuEqualsTheHost) {
  if (!have_tool("arm-none-eabi-gcc") || !have_tool("qemu-system-arm")) return;
  const Replay& r = replay();
  ASSERT_TRUE(r.db);
  const std::string dir = work("m4");
  ASSERT_EQ(export_to(*r.db, compiler::ExportPrecision::kFloat, dir), "");
  // The host's float answers first.
  ASSERT_EQ(compile_host_harness(dir), "");
  std::vector<Answer> host;
  ASSERT_EQ(replay_host(dir, r.ticks, 4, r.nu(), r.blocks(), &host), "");
  // Cross-compile: the export and the harness under the strict flags, no C library.
  const std::string src = EPC_SOURCE_DIR "/tests/export";
  const std::string cc = std::string("arm-none-eabi-gcc ") + kM4Flags;
  const std::string strict = std::string(strict_c_flags()) + " -Wdouble-promotion";
  const std::string log = " >> " + dir + "/m4.log 2>&1";
  const std::string steps[] = {
      cc + " " + strict + " -c " + dir + "/epcx.c -o " + dir + "/epcx.o" + log,
      cc + " " + strict + " -c " + dir + "/epcx_data.c -o " + dir + "/epcx_data.o" + log,
      cc + " " + strict + " -I" + dir +
          " -DEPC_HARNESS_SEMIHOSTING -DEPC_HARNESS_TICKS='\"ticks.bin\"' "
          "-DEPC_HARNESS_RESULTS='\"m4_results.bin\"' -c " +
          src + "/harness.c -o " + dir + "/harness.o" + log,
      cc + " -std=c99 -Wall -Wextra -Werror -c " + src + "/cortex_m4/startup.c -o " + dir +
          "/startup.o" + log,
      cc + " -nostdlib -nostartfiles -T " + src + "/cortex_m4/mps2_an386.ld -Wl,-Map=" + dir +
          "/harness.map -Wl,--gc-sections " + dir + "/startup.o " + dir + "/harness.o " + dir +
          "/epcx.o " + dir + "/epcx_data.o -lgcc -o " + dir + "/harness.elf" + log,
  };
  for (const std::string& s : steps)
    ASSERT_EQ(run(s), 0) << s << "\n" << file_text(dir + "/m4.log");
  // -icount shift=6: 64 ns of virtual time per instruction; SysTick counts the board's 25 MHz
  // clock, 1.6 ticks per instruction (calibrated by the harness).
  const std::string qemu =
      "cd " + dir +
      " && timeout 240 qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none "
      "-serial none -semihosting-config enable=on,target=native -icount shift=6,align=off,"
      "sleep=off -kernel harness.elf" +
      log;
  ASSERT_EQ(run(qemu), 0) << qemu << "\n" << file_text(dir + "/m4.log");
  std::vector<Answer> m4;
  std::uint32_t calibration[2] = {0, 0}, stack = 0;
  ASSERT_TRUE(
      read_results(dir + "/m4_results.bin", 4, r.nu(), r.blocks(), &m4, calibration, &stack));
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
  print("cortex-m4f vs double runtime", cmp);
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
  const auto sizes = map_sizes(file_text(dir + "/harness.map"));
  auto size_of = [&](const std::string& key) {
    const auto it = sizes.find(key);
    return it == sizes.end() ? std::uint64_t{0} : it->second;
  };
  const std::uint64_t code = size_of("epcx.o:text"), tables = size_of("epcx_data.o:text");
  EXPECT_GT(code, 0u);
  EXPECT_GT(tables, 0u);
  EXPECT_EQ(size_of("epcx.o:data") + size_of("epcx.o:bss") + size_of("epcx_data.o:data") +
                size_of("epcx_data.o:bss"),
            0u);
  const std::uint64_t workspace = size_of("harness.o:bss");  // the static epcx_workspace
  EXPECT_GE(workspace, 1000u);
  // Instructions per query: counter ticks less an empty measurement, over the calibration.
  ASSERT_GT(calibration[0], calibration[1]);
  const double per_tick = 20000.0 / static_cast<double>(calibration[0] - calibration[1]);
  std::vector<double> all, hits, misses;
  for (const Answer& a : m4) {
    const double n = per_tick * (static_cast<double>(a.count) - calibration[1]);
    all.push_back(n);
    (a.status == 0 ? hits : misses).push_back(n);
  }
  const double worst = quantile_of(all, 1.0);
  EXPECT_GT(quantile_of(all, 0.5), 100.0);
  EXPECT_LT(worst, 5e6);
  std::printf(
      "cortex-m4f: flash %llu bytes (query code %llu, tables %llu; whole test program %llu), RAM "
      "workspace %llu bytes, stack high-water %u bytes (whole program); instructions per query "
      "median %.0f, p99 %.0f, max %.0f (hits median %.0f p99 %.0f, misses median %.0f p99 %.0f);"
      " max relative error against the double runtime %.3g (of the command range %.3g)\n",
      static_cast<unsigned long long>(code + tables), static_cast<unsigned long long>(code),
      static_cast<unsigned long long>(tables),
      static_cast<unsigned long long>(size_of("all:text") + size_of("all:data")),
      static_cast<unsigned long long>(workspace), stack, quantile_of(all, 0.5),
      quantile_of(all, 0.99), worst, quantile_of(hits, 0.5), quantile_of(hits, 0.99),
      quantile_of(misses, 0.5), quantile_of(misses, 0.99), max_rel, cmp.max_abs_error_same / range);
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
