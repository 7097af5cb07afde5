#pragma once
// The Cortex-M4F run of an export (tests/export/test_export_targets.cpp and export_bars.cpp):
// cross-compile a float export named epcx and harness.c with Debian's gcc-arm-none-eabi
// (-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os, no C library: cortex_m4/startup.c
// provides reset, semihosting and the memory functions), link it for QEMU's MPS2 AN386 board
// model, run it under qemu-system-arm over the tick file, and read back its answers, the link
// map's sizes and the instruction counts.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "export/export_fixture.hpp"

namespace epc::test::exp {

/// The flags of the target build. -ffp-contract=off keeps the arithmetic the host's (no fused
/// multiply-add), so that the target's answers can be compared bit for bit; -fno-math-errno
/// lets sqrtf be the FPU's instruction.
inline const char* cortex_m4_flags() {
  return "-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb -Os -ffp-contract=off "
         "-fno-math-errno -ffunction-sections -fdata-sections";
}

/// Bytes per (input file, kind) from a GNU ld map, kinds "text" (.text, .rodata), "data" and
/// "bss"; only what was linked (after "Linker script and memory map"). "all:<kind>" sums them.
inline std::map<std::string, std::uint64_t> map_sizes(const std::string& map_text) {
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
      if (tok.size() == 1) {  // the name alone; address, size and file on the next line
        pending = section;
        continue;
      }
      at = 1;
    } else if (!pending.empty() && !tok.empty() && tok[0].rfind("0x", 0) == 0) {
      section = pending;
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

struct CortexM4Run {
  std::string error;  ///< empty when the build and the run succeeded
  std::vector<Answer> answers;
  std::uint32_t calibration[2] = {0, 0};    ///< counter ticks: 20000-instruction loop, empty
  std::uint32_t stack_bytes = 0;            ///< deepest stack use of the whole program
  std::uint64_t code_bytes = 0;             ///< flash of the query (epcx.o: .text, .rodata)
  std::uint64_t table_bytes = 0;            ///< flash of the tables (epcx_data.o)
  std::uint64_t export_writable_bytes = 0;  ///< .data and .bss of the export (must be 0)
  std::uint64_t workspace_bytes = 0;        ///< the harness's static epcx_workspace (.bss)
  std::uint64_t program_flash_bytes = 0;    ///< the whole test program's flash
};

/// `dir` holds a float export named epcx and ticks.bin (reals of 4 bytes). Writes the objects,
/// harness.map, harness.elf and m4_results.bin there. Allocates.
inline CortexM4Run run_cortex_m4(const std::string& where, int nu, int blocks, int timeout_s) {
  CortexM4Run out;
  const std::string dir = std::filesystem::absolute(where).string();  // QEMU runs in it
  const std::string src = EPC_SOURCE_DIR "/tests/export";
  const std::string cc = std::string("arm-none-eabi-gcc ") + cortex_m4_flags();
  const std::string strict = std::string(strict_c_flags()) + " -Wdouble-promotion";
  const std::string log = " >> " + dir + "/m4.log 2>&1";
  std::remove((dir + "/m4.log").c_str());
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
      // -icount shift=6: 64 ns of virtual time per instruction; SysTick counts the board's
      // 25 MHz clock, 1.6 ticks per instruction (the harness calibrates the ratio).
      "cd " + dir + " && timeout " + std::to_string(timeout_s) +
          " qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none "
          "-semihosting-config enable=on,target=native -icount shift=6,align=off,sleep=off "
          "-kernel harness.elf" +
          log,
  };
  for (const std::string& s : steps)
    if (run(s) != 0) {
      out.error = "failed: " + s + "\n" + file_text(dir + "/m4.log");
      return out;
    }
  if (!read_results(dir + "/m4_results.bin", 4, nu, blocks, &out.answers, out.calibration,
                    &out.stack_bytes)) {
    out.error = "cannot read " + dir + "/m4_results.bin";
    return out;
  }
  const auto sizes = map_sizes(file_text(dir + "/harness.map"));
  auto size_of = [&](const std::string& key) {
    const auto it = sizes.find(key);
    return it == sizes.end() ? std::uint64_t{0} : it->second;
  };
  out.code_bytes = size_of("epcx.o:text");
  out.table_bytes = size_of("epcx_data.o:text");
  out.export_writable_bytes = size_of("epcx.o:data") + size_of("epcx.o:bss") +
                              size_of("epcx_data.o:data") + size_of("epcx_data.o:bss");
  out.workspace_bytes = size_of("harness.o:bss");
  out.program_flash_bytes = size_of("all:text") + size_of("all:data");
  return out;
}

inline double quantile_of(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

struct InstructionStats {
  double median = 0, p99 = 0, max = 0;
  double hit_median = 0, hit_p99 = 0, hit_max = 0;
  double miss_median = 0, miss_p99 = 0, miss_max = 0;
};

/// Instructions per query: counter ticks less an empty measurement, scaled by the calibration.
inline InstructionStats instruction_stats(const CortexM4Run& r) {
  InstructionStats s;
  if (r.calibration[0] <= r.calibration[1]) return s;
  const double per_tick = 20000.0 / static_cast<double>(r.calibration[0] - r.calibration[1]);
  std::vector<double> all, hits, misses;
  for (const Answer& a : r.answers) {
    const double n = per_tick * (static_cast<double>(a.count) - r.calibration[1]);
    all.push_back(n);
    (a.status == 0 ? hits : misses).push_back(n);
  }
  s.median = quantile_of(all, 0.5);
  s.p99 = quantile_of(all, 0.99);
  s.max = quantile_of(all, 1.0);
  s.hit_median = quantile_of(hits, 0.5);
  s.hit_p99 = quantile_of(hits, 0.99);
  s.hit_max = quantile_of(hits, 1.0);
  s.miss_median = quantile_of(misses, 0.5);
  s.miss_p99 = quantile_of(misses, 0.99);
  s.miss_max = quantile_of(misses, 1.0);
  return s;
}

inline std::string describe(const CortexM4Run& r, const InstructionStats& in) {
  char buf[640];
  std::snprintf(
      buf, sizeof buf,
      "cortex-m4f: flash %llu bytes (query code %llu, tables %llu; whole test program "
      "%llu), RAM: workspace %llu bytes, stack high-water %u bytes (whole program); "
      "instructions per query median %.0f, p99 %.0f, max %.0f (hits %.0f / %.0f / "
      "%.0f, misses %.0f / %.0f / %.0f)",
      static_cast<unsigned long long>(r.code_bytes + r.table_bytes),
      static_cast<unsigned long long>(r.code_bytes), static_cast<unsigned long long>(r.table_bytes),
      static_cast<unsigned long long>(r.program_flash_bytes),
      static_cast<unsigned long long>(r.workspace_bytes), r.stack_bytes, in.median, in.p99, in.max,
      in.hit_median, in.hit_p99, in.hit_max, in.miss_median, in.miss_p99, in.miss_max);
  return buf;
}

}  // namespace epc::test::exp
