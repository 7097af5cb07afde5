// `epc export DB.h5 -o DIR [--name NAME] [--precision double|float] [--guard] [--database NAME]
// [--cpp]`:
// one database of an artifact as dependency-free C99 (DIR/NAME.h, NAME.c, NAME_data.c) for a
// flight controller, and with --cpp as C++ source for the runtime (docs/export.md). Exit 0, 2 when
// the artifact or an option is unusable, 1 when a file cannot be written.
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>

#include "commands.hpp"
#include "epc/compiler/export/c_export.hpp"
#include "epc/io/artifact.hpp"

namespace epc::cli {
namespace {

struct ExportCliOptions {
  std::string file;
  std::string out_dir;
  std::string name = "epc_db";
  std::string precision = "double";
  std::string database;
  bool cpp = false;
  bool guard = false;
};
ExportCliOptions g_export;

int run_export(const ExportCliOptions& o) {
  const char* const cmd = "epc export";
  const std::string bad_name = compiler::check_export_name(o.name);
  if (!bad_name.empty()) {
    std::fprintf(stderr, "%s: --name '%s': %s\n", cmd, o.name.c_str(), bad_name.c_str());
    return 2;
  }
  if (o.guard && o.precision != "float") {
    std::fprintf(stderr, "%s: --guard needs --precision float\n", cmd);
    return 2;
  }
  io::LoadResult loaded = io::read_artifact(o.file);
  if (!loaded.ok) {
    std::fprintf(stderr, "%s: %s\n", cmd, loaded.error.c_str());
    return 2;
  }
  std::size_t index = 0;
  if (!o.database.empty()) {
    while (index < loaded.databases.size() && loaded.databases[index].name != o.database) ++index;
    if (index == loaded.databases.size()) {
      std::fprintf(stderr, "%s: %s: no database named '%s'\n", cmd, o.file.c_str(),
                   o.database.c_str());
      return 2;
    }
  } else if (loaded.databases.size() != 1) {
    std::string names;
    for (const DatabaseData& d : loaded.databases) names += (names.empty() ? "" : ", ") + d.name;
    std::fprintf(stderr, "%s: %s holds %zu databases (%s): choose one with --database\n", cmd,
                 o.file.c_str(), loaded.databases.size(), names.c_str());
    return 2;
  }
  const std::string db_name = loaded.databases[index].name;
  std::string error;
  const std::unique_ptr<Database> db = Database::create(std::move(loaded.databases[index]), &error);
  if (!db) {
    std::fprintf(stderr, "%s: %s: database '%s': %s\n", cmd, o.file.c_str(), db_name.c_str(),
                 error.c_str());
    return 2;
  }
  std::error_code ec;
  if (std::filesystem::exists(o.out_dir, ec) && !std::filesystem::is_directory(o.out_dir, ec)) {
    std::fprintf(stderr, "%s: -o %s: exists and is not a folder\n", cmd, o.out_dir.c_str());
    return 2;
  }
  std::filesystem::create_directories(o.out_dir, ec);
  if (ec) {
    std::fprintf(stderr, "%s: -o %s: %s\n", cmd, o.out_dir.c_str(), ec.message().c_str());
    return 1;
  }
  compiler::ExportOptions eo;
  eo.name = o.name;
  eo.precision = o.precision == "float" ? compiler::ExportPrecision::kFloat
                                        : compiler::ExportPrecision::kDouble;
  eo.guard = o.guard;
  eo.provenance = std::filesystem::path(o.file).filename().string() + ", database '" + db_name +
                  "', schema " + loaded.schema_version + ", written by " + loaded.generator;
  compiler::CExport e;
  if (!compiler::generate_c_export(*db, eo, &e, &error)) {
    std::fprintf(stderr, "%s: %s\n", cmd, error.c_str());
    return 2;
  }
  if (o.cpp) e.files.push_back(compiler::generate_cpp_database(db->data(), o.name));
  if (!compiler::write_c_export(e, o.out_dir, &error)) {
    std::fprintf(stderr, "%s: %s\n", cmd, error.c_str());
    return 1;
  }
  const compiler::ExportSummary& s = e.summary;
  std::printf("epc export: database '%s' of %s -> %s/{%s.h,%s.c,%s_data.c} (%s%s)\n",
              db_name.c_str(), o.file.c_str(), o.out_dir.c_str(), o.name.c_str(), o.name.c_str(),
              o.name.c_str(), o.precision.c_str(), o.guard ? ", guarded checks" : "");
  std::printf("  %d blocks, %d tables, %ld stored controllers (%ld oriented), %d fallback blocks\n",
              s.blocks, s.tables, s.entries, s.oriented_controllers, s.fallback_blocks);
  std::printf(
      "  static data %llu bytes: tables %llu, Markov order %llu, block laws %llu, fallback %llu\n",
      static_cast<unsigned long long>(s.data_bytes), static_cast<unsigned long long>(s.table_bytes),
      static_cast<unsigned long long>(s.markov_bytes),
      static_cast<unsigned long long>(s.block_bytes),
      static_cast<unsigned long long>(s.fallback_bytes));
  if (o.guard)
    std::printf("  and %llu bytes of residuals for the guarded checks' double evaluation\n",
                static_cast<unsigned long long>(s.guard_bytes));
  if (o.cpp)
    std::printf("  and %s/%s_database.cpp for the C++ runtime\n", o.out_dir.c_str(),
                o.name.c_str());
  std::printf(
      "  workspace about %llu bytes; fallback at most %d add/drop steps per block and tick\n",
      static_cast<unsigned long long>(s.workspace_bytes), s.fallback_max_iterations);
  return 0;
}

}  // namespace

void register_export(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "export",
      "Write one database as dependency-free C99 (NAME.h, NAME.c, NAME_data.c) for a "
      "flight controller: static tables and the query with its fallback QP");
  sub->add_option("artifact", g_export.file, "Artifact to export")->required();
  sub->add_option("-o,--output", g_export.out_dir, "Folder for the files (created if missing)")
      ->required();
  sub->add_option("--name", g_export.name,
                  "Prefix of the files and C symbols: [a-z][a-z0-9_]*, at most 32 characters")
      ->capture_default_str();
  sub->add_option("--precision", g_export.precision, "Arithmetic and storage of the export")
      ->check(CLI::IsMember({"double", "float"}))
      ->capture_default_str();
  sub->add_option("--database", g_export.database,
                  "Database of the artifact to export (needed when it holds several)");
  sub->add_flag("--guard", g_export.guard,
                "Float only: guarded checks, a check within its rounding band of a decision is "
                "taken in double (the double runtime's hit/miss decisions; twice the flash of "
                "the laws and tables)");
  sub->add_flag("--cpp", g_export.cpp,
                "Also write NAME_database.cpp: the database as C++ source for the epc runtime on "
                "targets without HDF5");
  sub->callback([] { set_command([] { return run_export(g_export); }); });
}

}  // namespace epc::cli
