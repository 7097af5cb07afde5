// `epc inspect DB.h5 [--json]`: what an artifact holds, per database: dimensions, controllers
// and bytes per table, active-set sizes, the most frequent transitions, build statistics.
// Exit 0, or 2 when the file does not load.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "commands.hpp"
#include "epc/compiler/json.hpp"
#include "epc/compiler/validate/inspect.hpp"
#include "epc/io/artifact.hpp"

namespace epc::cli {
namespace {

struct InspectOptions {
  std::string file;
  bool json = false;
};
InspectOptions g_inspect;

void print_human(const std::string& file, std::uint64_t bytes, const io::LoadResult& loaded,
                 const std::vector<compiler::DatabaseInspection>& dbs) {
  std::printf("%s: %llu bytes, schema %s, written by %s at %s, %zu databases\n", file.c_str(),
              static_cast<unsigned long long>(bytes), loaded.schema_version.c_str(),
              loaded.generator.c_str(), loaded.created_utc.c_str(), dbs.size());
  for (const compiler::DatabaseInspection& d : dbs) {
    std::printf("\ndatabase '%s': model %s, vehicle %s, problem hash %s\n", d.name.c_str(),
                d.model.c_str(), d.vehicle.c_str(), d.hash.c_str());
    std::printf("  nx %d  nu %d  N %d  rows %d  blocks %d  tables %zu\n", d.nx, d.nu, d.N, d.rows,
                d.blocks, d.tables.size());
    for (std::size_t t = 0; t < d.tables.size(); ++t) {
      const compiler::TableInspection& ti = d.tables[t];
      const std::uint64_t per = ti.matrix_bytes + ti.row_bytes + ti.witness_bytes;
      std::printf("  table %zu: %d rows, %d vars, %d blocks, %s; %ld entries, %ld oriented\n", t,
                  ti.table_rows, ti.table_vars, ti.blocks,
                  ti.symmetric ? "sign-symmetric" : "not symmetric", ti.entries, ti.oriented);
      std::printf("    bytes: M_a %llu, rows %llu, witness %llu (%.1f per entry)\n",
                  static_cast<unsigned long long>(ti.matrix_bytes),
                  static_cast<unsigned long long>(ti.row_bytes),
                  static_cast<unsigned long long>(ti.witness_bytes),
                  ti.entries ? static_cast<double>(per) / static_cast<double>(ti.entries) : 0.0);
      std::printf("    active-set sizes:");
      for (std::size_t k = 0; k < ti.active_set_sizes.size(); ++k)
        if (ti.active_set_sizes[k]) std::printf(" %zu:%ld", k, ti.active_set_sizes[k]);
      std::printf("\n");
    }
    std::printf("  top transitions (table: from -> to, count):\n");
    for (const compiler::Transition& x : d.top_transitions)
      std::printf("    %d: %d -> %d, %lld\n", x.table, x.from, x.to,
                  static_cast<long long>(x.count));
    std::printf("  statistics:\n");
    for (const auto& [name, value] : d.statistics)
      std::printf("    %s = %.10g\n", name.c_str(), value);
    if (!d.error.empty()) std::printf("  error: %s\n", d.error.c_str());
  }
}

std::string to_json(const std::string& file, std::uint64_t bytes, const io::LoadResult& loaded,
                    const std::vector<compiler::DatabaseInspection>& dbs) {
  compiler::JsonWriter w;
  w.begin_object();
  w.key("file").value(file);
  w.key("bytes").value(bytes);
  w.key("schema_version").value(loaded.schema_version);
  w.key("generator").value(loaded.generator);
  w.key("created_utc").value(loaded.created_utc);
  w.key("databases").begin_array();
  for (const compiler::DatabaseInspection& d : dbs) {
    w.begin_object();
    w.key("name").value(d.name);
    w.key("model").value(d.model);
    w.key("vehicle").value(d.vehicle);
    w.key("problem_hash").value(d.hash);
    w.key("dimensions").begin_object();
    w.key("nx").value(d.nx).key("nu").value(d.nu).key("N").value(d.N);
    w.key("rows").value(d.rows).key("blocks").value(d.blocks);
    w.key("tables").value(static_cast<int>(d.tables.size()));
    w.end_object();
    w.key("tables").begin_array();
    for (const compiler::TableInspection& ti : d.tables) {
      w.begin_object();
      w.key("table_rows").value(ti.table_rows).key("table_vars").value(ti.table_vars);
      w.key("symmetric").value(ti.symmetric).key("blocks").value(ti.blocks);
      w.key("entries").value(ti.entries).key("oriented").value(ti.oriented);
      w.key("bytes").begin_object();
      w.key("matrices").value(ti.matrix_bytes).key("rows").value(ti.row_bytes);
      w.key("witnesses").value(ti.witness_bytes);
      w.end_object();
      w.key("active_set_sizes").begin_array();
      for (long c : ti.active_set_sizes) w.value(c);
      w.end_array();
      w.end_object();
    }
    w.end_array();
    w.key("top_transitions").begin_array();
    for (const compiler::Transition& x : d.top_transitions) {
      w.begin_object();
      w.key("table").value(x.table).key("from").value(x.from).key("to").value(x.to);
      w.key("count").value(static_cast<long long>(x.count));
      w.end_object();
    }
    w.end_array();
    w.key("statistics").begin_object();
    for (const auto& [name, value] : d.statistics) w.key(name).value(value);
    w.end_object();
    w.end_object();
  }
  w.end_array();
  w.end_object();
  return w.str();
}

int run_inspect(const InspectOptions& o) {
  const io::LoadResult loaded = io::read_artifact(o.file);
  if (!loaded.ok) {
    std::fprintf(stderr, "epc inspect: %s\n", loaded.error.c_str());
    return 2;
  }
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(o.file, ec);
  const std::uint64_t bytes = ec ? 0 : static_cast<std::uint64_t>(size);
  std::vector<compiler::DatabaseInspection> dbs;
  for (const DatabaseData& d : loaded.databases) dbs.push_back(compiler::inspect_database(d));
  if (o.json)
    std::printf("%s\n", to_json(o.file, bytes, loaded, dbs).c_str());
  else
    print_human(o.file, bytes, loaded, dbs);
  return 0;
}

}  // namespace

void register_inspect(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "inspect", "Show an artifact's databases: dimensions, controllers, bytes, transitions");
  sub->add_option("artifact", g_inspect.file, "Artifact to show")->required();
  sub->add_flag("--json", g_inspect.json, "Write a JSON document to stdout");
  sub->callback([] { set_command([] { return run_inspect(g_inspect); }); });
}

}  // namespace epc::cli
