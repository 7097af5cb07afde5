#include "epc/compiler/report/report_files.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "epc/compiler/report/markov_json.hpp"
#include "epc/compiler/report/miss_summary.hpp"
#include "epc/io/output_file.hpp"

namespace epc::compiler {
namespace {

namespace fs = std::filesystem;

bool write_file(const fs::path& path, const std::string& text, std::string* error) {
  const std::string e = io::write_output_file(path.string(), text);
  if (!e.empty() && error) *error = e;
  return e.empty();
}

std::string ticks_csv(const TrajectoryLog& log) {
  std::ostringstream o;
  o << "t,status,candidates,latency_us";
  for (std::size_t b = 0; b < log.controller.size(); ++b) o << ",controller_" << b;
  o << ",px,py,pz,rx,ry,rz,vx,vy,vz,ux,uy,uz,a_ref,violation,velocity_ratio,acceleration_ratio\n";
  char buf[64];
  auto num = [&](double v) {
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return std::string(buf);
  };
  for (std::size_t k = 0; k < log.ticks(); ++k) {
    o << num(log.t[k]) << ',' << log.status[k] << ',' << log.candidates[k] << ','
      << num(log.latency_us[k]);
    for (const auto& c : log.controller) o << ',' << c[k];
    for (const auto* v : {&log.position[k], &log.reference[k], &log.velocity[k], &log.command[k]})
      for (int i = 0; i < 3; ++i) o << ',' << num((*v)(i));
    o << ',' << num(log.reference_acceleration[k]) << ',' << num(log.violation[k]);
    for (const auto* v : {&log.velocity_ratio, &log.acceleration_ratio})
      o << ',' << (k < v->size() ? num((*v)[k]) : std::string("nan"));
    o << '\n';
  }
  return o.str();
}

std::string inner_json(const InnerLoopCounts& c) {
  std::ostringstream o;
  o << "{\"flights\": " << c.controllers << ", \"queries\": " << c.ticks << ", \"hits\": " << c.hits
    << ", \"coverage\": " << json_number(c.coverage()) << ", \"fallback_calls\": " << c.fallbacks
    << ", \"rejected_inputs\": " << c.rejected << ", \"candidates_checked_mean\": "
    << json_number(c.ticks ? static_cast<double>(c.candidates) / static_cast<double>(c.ticks) : 0.0)
    << "}";
  return o.str();
}

// The inner-loop part of a cascaded run, null for any other.
std::string inner_loop_json(const RunSummary& r) {
  if (!r.inner_db) return "null";
  long controllers = 0;
  for (const auto& t : r.inner_db->data().tables) controllers += static_cast<long>(t.entries());
  std::string s = inner_json(r.inner_total);
  s.insert(1, "\"database\": " + json_quote(r.inner_db->data().name) +
                  ", \"controllers\": " + std::to_string(controllers) + ", ");
  return s;
}

std::string run_misses_json(const RunSummary& r, int indent) {
  const MissAnalysis analysis(*r.db);
  return misses_json(analysis, *r.logs, indent);
}

// The build's size figures stored in the artifact (budget.*, size_curve.*): the budget the
// database was pruned to and the coverage its build measured at smaller sizes; null for an
// artifact without them.
std::string size_json(const DatabaseData& d) {
  std::map<std::string, double> budget;
  std::map<int, std::map<std::string, double>> curve;
  for (const auto& [name, value] : d.statistics) {
    if (name.compare(0, 7, "budget.") == 0) budget[name.substr(7)] = value;
    if (name.compare(0, 11, "size_curve.") == 0) {
      const std::string rest = name.substr(11);
      const auto dot = rest.find('.');
      if (dot == std::string::npos) continue;
      char* end = nullptr;
      const long i = std::strtol(rest.c_str(), &end, 10);
      if (end != rest.c_str() + dot || i < 0 || i > 1000) continue;
      curve[static_cast<int>(i)][rest.substr(dot + 1)] = value;
    }
  }
  if (budget.empty() && curve.empty()) return "null";
  std::ostringstream o;
  o << "{\"budget\": {";
  bool first = true;
  for (const auto& [k, v] : budget) {
    o << (first ? "" : ", ") << json_quote(k) << ": " << json_number(v);
    first = false;
  }
  o << "}, \"curve\": [";
  first = true;
  for (const auto& [i, fields] : curve) {
    o << (first ? "" : ", ") << "{";
    bool f2 = true;
    for (const auto& [k, v] : fields) {
      o << (f2 ? "" : ", ") << json_quote(k) << ": " << json_number(v);
      f2 = false;
    }
    o << "}";
    first = false;
  }
  o << "]}";
  return o.str();
}

std::string budget_json(const Database& db) {
  const BudgetSummary b = budget_summary(db);
  auto list = [](const std::vector<int>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
    return s + "]";
  };
  return "{\"per_query\": " + std::to_string(b.per_query) +
         ", \"per_table\": " + list(b.per_table) +
         ", \"cold_per_query\": " + std::to_string(b.cold_per_query) +
         ", \"cold_per_table\": " + list(b.cold_per_table) +
         ", \"recorded\": " + (b.recorded ? "true" : "false") + "}";
}

std::string run_json(const RunSummary& r, std::size_t index, int indent,
                     const std::string& misses) {
  const std::string p(static_cast<std::size_t>(indent + 2), ' ');
  std::ostringstream o;
  // summary = the totals plus the database's size.
  std::string summary = to_json(r.total, indent + 2);
  summary.insert(1, "\n" + p + "  \"controllers\": " + std::to_string(r.controllers) + ",\n" + p +
                        "  \"candidate_budget\": " + budget_json(*r.db) + ",");
  o << "{\n";
  o << p << "\"label\": " << json_quote(r.label) << ",\n";
  o << p << "\"artifact\": " << json_quote(r.artifact) << ",\n";
  o << p << "\"strategy\": " << json_quote(r.strategy) << ",\n";
  o << p << "\"database\": " << json_quote(r.db->data().name) << ",\n";
  o << p << "\"model\": " << json_quote(r.db->data().model) << ",\n";
  o << p << "\"summary\": " << summary << ",\n";
  o << p << "\"markov\": " << markov_json(*r.db, *r.logs, indent + 2) << ",\n";
  o << p << "\"inner_loop\": " << inner_loop_json(r) << ",\n";
  o << p << "\"misses\": " << misses << ",\n";
  o << p << "\"build_size\": " << size_json(r.db->data()) << ",\n";
  o << p << "\"growth\": " << (r.growth_json.empty() ? "null" : r.growth_json) << ",\n";
  o << p << "\"trajectories\": [";
  for (std::size_t i = 0; i < r.logs->size(); ++i) {
    std::string t = to_json(figures_of((*r.logs)[i]), indent + 4);
    char file[64];
    std::snprintf(file, sizeof file, "ticks/run%zu_%03zu.csv", index, i);
    const std::string inner =
        i < r.inner_trajectories.size() ? inner_json(r.inner_trajectories[i]) : "null";
    t.insert(1, "\n" + p + "    \"ticks_file\": " + json_quote(file) + ",\n" + p +
                    "    \"controllers\": " + std::to_string(r.controllers) + ",\n" + p +
                    "    \"inner_loop\": " + inner + ",");
    o << (i ? ", " : "") << t;
  }
  o << "]\n" << std::string(static_cast<std::size_t>(indent), ' ') << "}";
  return o.str();
}

}  // namespace

BudgetSummary budget_summary(const Database& db) {
  BudgetSummary b;
  b.recorded = !db.data().tables.empty();
  for (std::size_t t = 0; t < db.data().tables.size(); ++t) {
    b.per_table.push_back(db.candidate_budget(static_cast<int>(t)));
    b.cold_per_table.push_back(db.cold_budget(static_cast<int>(t)));
    b.recorded = b.recorded && db.data().tables[t].candidate_budget > 0;
  }
  for (const auto& block : db.blocks().blocks) {
    b.per_query += db.candidate_budget(block.table);
    b.cold_per_query += db.cold_budget(block.table);
  }
  return b;
}

std::string budget_line(const Database& db, const ReportFigures& total) {
  const BudgetSummary b = budget_summary(db);
  std::ostringstream o;
  o << "budget " << b.per_query << " checks per query (per table";
  for (std::size_t t = 0; t < b.per_table.size(); ++t) o << (t ? ", " : " ") << b.per_table[t];
  o << (b.recorded ? "; recorded" : "; derived at load")
    << ")   miss cost: " << total.budget_miss_ticks << " ticks beyond it";
  if (total.budget_miss_ticks > 0) {
    char buf[160];
    std::snprintf(buf, sizeof buf, ", latency median %.2f us p99 %.2f us max %.2f us",
                  total.miss_latency_us.median, total.miss_latency_us.p99,
                  total.miss_latency_us.max);
    o << buf << "; blocks solved " << total.blocks_found_by_solve + total.blocks_beyond_database
      << " (" << total.blocks_found_by_solve << " found a stored controller)";
  }
  return o.str();
}

bool write_report(const std::string& dir, const ReportContext& ctx, std::string* error) {
  const fs::path root(dir);
  std::error_code ec;
  fs::create_directories(root / "ticks", ec);
  if (ec) {
    if (error) *error = (root / "ticks").string() + ": " + ec.message();
    return false;
  }
  for (std::size_t r = 0; r < ctx.runs.size(); ++r)
    for (std::size_t i = 0; i < ctx.runs[r].logs->size(); ++i) {
      char file[64];
      std::snprintf(file, sizeof file, "run%zu_%03zu.csv", r, i);
      if (!write_file(root / "ticks" / file, ticks_csv((*ctx.runs[r].logs)[i]), error))
        return false;
    }
  std::ostringstream o;
  const RunSummary& main = ctx.runs.front();
  o << "{\n";
  o << "  \"schema\": \"epc-report\",\n  \"schema_version\": \"1.3\",\n";
  o << "  \"artifact\": " << json_quote(main.artifact) << ",\n";
  o << "  \"evaluation\": " << json_quote(ctx.eval) << ",\n";
  o << "  \"plant\": " << json_quote(ctx.plant) << ",\n";
  o << "  \"strategy\": " << json_quote(main.strategy) << ",\n";
  o << "  \"model\": " << json_quote(main.db->data().model) << ",\n";
  // The first step's state boxes (the figure script draws them).
  {
    const MpcProblem& p = main.db->data().problem;
    std::map<int, std::pair<double, double>> box;
    if (!p.state_rows.empty())
      for (std::size_t r = 0; r < p.state_rows[0].size(); ++r) {
        const ConstraintRow& row = p.state_rows[0][r];
        if (row.box_index < 0) continue;
        auto& b = box.try_emplace(row.box_index, -HUGE_VAL, HUGE_VAL).first->second;
        if (row.box_sign > 0) b.second = p.gx[0](static_cast<Eigen::Index>(r));
        if (row.box_sign < 0) b.first = -p.gx[0](static_cast<Eigen::Index>(r));
      }
    o << "  \"state_bounds\": [";
    bool first_box = true;
    for (const auto& [index, b] : box) {
      o << (first_box ? "" : ", ") << "{\"state\": " << index
        << ", \"lower\": " << json_number(b.first) << ", \"upper\": " << json_number(b.second)
        << "}";
      first_box = false;
    }
    o << "],\n";
  }
  // The subject's summary and trajectories at the top level; every run (the subject first,
  // then the comparison) in full under runs[].
  // The subject's misses at the top level are the same text as in runs[0], indented one
  // level less.
  const std::string first = run_json(main, 0, 2, run_misses_json(main, 4));
  const auto s0 = first.find("\"summary\": ");
  const auto m0 = first.find(",\n    \"markov\": ");
  const auto t0 = first.find("\"trajectories\": [");
  o << "  " << first.substr(s0, m0 - s0) << ",\n";
  o << "  \"inner_loop\": " << inner_loop_json(main) << ",\n";
  o << "  \"misses\": " << run_misses_json(main, 2) << ",\n";
  o << "  " << first.substr(t0, first.rfind(']') - t0 + 1) << ",\n";
  o << "  \"runs\": [";
  for (std::size_t r = 0; r < ctx.runs.size(); ++r)
    o << (r ? ", " : "")
      << (r == 0 ? first : run_json(ctx.runs[r], r, 2, run_misses_json(ctx.runs[r], 4)));
  o << "]\n}\n";
  return write_file(root / "report.json", o.str(), error);
}

bool render_html(const std::string& dir, std::string* error) {
  std::string script;
  for (const char* env : {"EPC_SCRIPTS_DIR"})
    if (const char* v = std::getenv(env)) script = std::string(v) + "/report_html.py";
  for (const char* d : {EPC_INSTALLED_SCRIPTS_DIR, EPC_SOURCE_SCRIPTS_DIR})
    if (script.empty() || !fs::exists(script))
      if (fs::exists(std::string(d) + "/report_html.py"))
        script = std::string(d) + "/report_html.py";
  if (script.empty() || !fs::exists(script)) {
    if (error) *error = "scripts/report_html.py not found (set EPC_SCRIPTS_DIR)";
    return false;
  }
  // Debian's interpreter sees Debian's matplotlib; another python3 on PATH may not.
  const std::string python = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  const std::string cmd = python + " '" + script + "' '" + dir + "'";
  const int rc = std::system(cmd.c_str());
  if (rc != 0) {
    if (error) *error = cmd + " exited with status " + std::to_string(rc);
    return false;
  }
  return true;
}

}  // namespace epc::compiler
