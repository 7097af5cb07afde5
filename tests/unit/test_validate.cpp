// `epc validate` (docs/validate.md): a small valid database passes every check, and a corpus
// of deliberately broken artifacts made from it is caught by the check that names the
// problem, with the exit code CI gates on (0 valid, 1 invalid, 2 unusable).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "epc/compiler/config.hpp"
#include "epc/compiler/validate/artifact.hpp"
#include "epc/compiler/validate/inspect.hpp"
#include "epc/control/affine_law.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/schema.hpp"
#include "support/flights.hpp"

namespace epc {
namespace {

namespace fs = std::filesystem;
using compiler::ValidateOptions;
using compiler::ValidationReport;
using compiler::Verdict;
namespace names = compiler::check_name;

// Closed-loop flights under the exact MPC at a short horizon: a circle and a line.
DatabaseData small_database() {
  test::CircleAndLine f;
  f.N = 6;
  f.radius = 1.5;
  f.line_length = 3.0;
  f.segment_time = 1.2;
  f.duration = 6.0;
  f.steps = 500;
  DatabaseData d = test::circle_and_line_database(f);
  d.name = "outer_loop";
  return d;
}

std::vector<unsigned char> read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(f), {});
}
void write_bytes(const std::string& path, const std::vector<unsigned char>& b) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// The user-block header as schema/README.md describes it, rewritten after a byte edit so
// that the edit reaches the HDF5 parser instead of being stopped by the payload digest.
void restamp(std::vector<unsigned char>& b) {
  const io::ArtifactSchema& s = io::artifact_schema();
  auto le = [&](std::size_t at, std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i)
      b[at + static_cast<std::size_t>(i)] = static_cast<unsigned char>(v >> (8 * i));
  };
  std::fill(b.begin(), b.begin() + static_cast<long>(s.user_block_size), 0);
  std::memcpy(b.data(), s.magic, 8);
  le(8, s.header_version, 4);
  le(12, s.user_block_size, 4);
  le(16, b.size(), 8);
  Fnv1a64 payload;
  payload.bytes(b.data() + s.user_block_size, b.size() - s.user_block_size);
  le(24, payload.value(), 8);
  Fnv1a64 header;
  header.bytes(b.data(), 32);
  le(32, header.value(), 8);
}

// Offset of `text` in b at or after `from`, or npos.
std::size_t find(const std::vector<unsigned char>& b, const std::string& text,
                 std::size_t from = 0) {
  const auto it =
      std::search(b.begin() + static_cast<long>(from), b.end(), text.begin(), text.end());
  return it == b.end() ? std::string::npos : static_cast<std::size_t>(it - b.begin());
}

class Validate : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("epc_validate_" + std::to_string(::getpid())));
    fs::create_directories(*dir_);
    data_ = new DatabaseData(small_database());
    std::string error;
    ASSERT_TRUE(io::write_artifact(file("good.h5"), {*data_}, &error)) << error;
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
    delete data_;
  }
  static std::string file(const std::string& name) { return (*dir_ / name).string(); }
  static std::string write(const std::string& name, const DatabaseData& d) {
    std::string error;
    EXPECT_TRUE(io::write_artifact(file(name), {d}, &error)) << error;
    return file(name);
  }
  static ValidateOptions quick() {
    ValidateOptions o;
    o.samples = 60;
    o.seed = 7;
    return o;
  }
  // The check `name` failed and every other named check of `passing` passed.
  static void expect_caught(const ValidationReport& r, const char* name,
                            std::vector<const char*> passing = {}) {
    EXPECT_EQ(r.verdict, Verdict::kInvalid) << r.error;
    EXPECT_EQ(r.exit_code(), 1);
    const compiler::CheckResult* c = r.find(name);
    ASSERT_NE(c, nullptr) << name;
    EXPECT_FALSE(c->passed) << name;
    EXPECT_FALSE(c->skipped) << name;
    EXPECT_GE(c->failed, 1) << name;
    EXPECT_TRUE(c->worst.present) << name;
    for (const char* p : passing) {
      const compiler::CheckResult* q = r.find(p);
      ASSERT_NE(q, nullptr) << p;
      EXPECT_TRUE(q->passed) << p << ": " << q->message << " / " << q->worst.detail;
    }
  }
  // Table and entry of the first entry with at least `na` active rows.
  static std::pair<int, long> entry_with_rows(const DatabaseData& d, long na) {
    for (std::size_t t = 0; t < d.tables.size(); ++t)
      for (long e = 0; e < d.tables[t].entries(); ++e) {
        const auto& o = d.tables[t].active_offsets;
        if (o[static_cast<std::size_t>(e) + 1] - o[static_cast<std::size_t>(e)] >= na)
          return {static_cast<int>(t), e};
      }
    return {-1, -1};
  }

  static fs::path* dir_;
  static DatabaseData* data_;
};
fs::path* Validate::dir_ = nullptr;
DatabaseData* Validate::data_ = nullptr;

TEST_F(Validate, AValidDatabasePassesEveryCheck) {
  const ValidationReport r = compiler::validate_artifact(file("good.h5"), quick());
  EXPECT_EQ(r.verdict, Verdict::kValid) << r.error;
  EXPECT_EQ(r.exit_code(), 0);
  ASSERT_EQ(r.checks.size(), 12u);
  for (const compiler::CheckResult& c : r.checks) {
    EXPECT_TRUE(c.passed) << c.name << ": " << c.message << " / " << c.worst.detail;
    EXPECT_FALSE(c.skipped) << c.name;
    EXPECT_EQ(c.failed, 0) << c.name;
  }
  long entries = 0;
  for (const auto& t : data_->tables) entries += static_cast<long>(t.entries());
  ASSERT_GT(entries, 5);
  EXPECT_EQ(r.find(names::kWitness)->checked, entries);
  EXPECT_EQ(r.find(names::kCachedMatrices)->checked, entries);
  EXPECT_EQ(r.find(names::kIndependence)->checked, entries);
  // Most samples near a witness stay in its region: the comparison is not vacuous.
  EXPECT_GT(r.find(names::kSamples)->checked, 30);
  ASSERT_EQ(r.databases.size(), 1u);
  EXPECT_EQ(r.databases[0].hash, hash_hex(problem_hash(*data_)));
}

TEST_F(Validate, AChangedCachedMatrixValueIsCaughtByRecomputation) {
  DatabaseData d = *data_;
  const auto [t, e] = entry_with_rows(d, 1);
  ASSERT_GE(t, 0);
  auto& tb = d.tables[static_cast<std::size_t>(t)];
  // A larger diagonal keeps M_a positive definite (a negated one the loader refuses).
  tb.matrices[static_cast<std::size_t>(tb.matrix_offsets[static_cast<std::size_t>(e)])] *= 2.0;
  // write_artifact stamps fresh digests: only the recomputation can see the change.
  const ValidationReport r = compiler::validate_artifact(write("flipped.h5", d), quick());
  expect_caught(r, names::kCachedMatrices,
                {names::kChecksums, names::kSchema, names::kIndependence, names::kOrdering});
  const compiler::Offender& w = r.find(names::kCachedMatrices)->worst;
  EXPECT_EQ(w.database, "outer_loop");
  EXPECT_EQ(w.table, t);
  EXPECT_EQ(w.entry, e);
  EXPECT_EQ(r.find(names::kCachedMatrices)->failed, 1);
}

TEST_F(Validate, AWitnessWithAWrongActiveSetIsCaughtByIpopt) {
  DatabaseData d = *data_;
  const auto [t, e] = entry_with_rows(d, 1);
  ASSERT_GE(t, 0);
  auto& tb = d.tables[static_cast<std::size_t>(t)];
  // Drop the entry's first row and store the M_a of the smaller set, so that every array is
  // self-consistent and only the re-solve at the witness can tell.
  const auto ue = static_cast<std::size_t>(e);
  std::vector<int> rows(tb.active_rows.begin() + tb.active_offsets[ue] + 1,
                        tb.active_rows.begin() + tb.active_offsets[ue + 1]);
  std::string error;
  const auto db = Database::create(d, &error);
  ASSERT_TRUE(db) << error;
  CompactLaw law;
  ASSERT_TRUE(law.build(
      db->block_qp(db->blocks().tables[static_cast<std::size_t>(t)].representative), rows));
  DatabaseData broken = d;
  ControllerTableData& bt = broken.tables[static_cast<std::size_t>(t)];
  bt.active_rows.clear();
  bt.active_offsets.assign(1, 0);
  bt.matrices.clear();
  bt.matrix_offsets.assign(1, 0);
  for (long k = 0; k < tb.entries(); ++k) {
    const auto uk = static_cast<std::size_t>(k);
    if (k == e) {
      bt.active_rows.insert(bt.active_rows.end(), rows.begin(), rows.end());
      bt.matrices.insert(bt.matrices.end(), law.M().data(), law.M().data() + law.M().size());
    } else {
      bt.active_rows.insert(bt.active_rows.end(), tb.active_rows.begin() + tb.active_offsets[uk],
                            tb.active_rows.begin() + tb.active_offsets[uk + 1]);
      bt.matrices.insert(bt.matrices.end(), tb.matrices.begin() + tb.matrix_offsets[uk],
                         tb.matrices.begin() + tb.matrix_offsets[uk + 1]);
    }
    bt.active_offsets.push_back(static_cast<int64_t>(bt.active_rows.size()));
    bt.matrix_offsets.push_back(static_cast<int64_t>(bt.matrices.size()));
  }
  const ValidationReport r = compiler::validate_artifact(write("wrong_set.h5", broken), quick());
  expect_caught(r, names::kWitness, {names::kCachedMatrices, names::kIndependence});
  const compiler::Offender& w = r.find(names::kWitness)->worst;
  EXPECT_EQ(w.table, t);
  EXPECT_EQ(w.entry, e);
  EXPECT_NE(w.detail.find("not in the set"), std::string::npos) << w.detail;
}

TEST_F(Validate, APermutedOmegaIsCaught) {
  DatabaseData d = *data_;
  int table = -1;
  long oriented = -1;
  for (std::size_t t = 0; t < d.tables.size() && table < 0; ++t)
    for (long o = 0; o < d.tables[t].oriented(); ++o) {
      const auto& off = d.tables[t].omega_offsets;
      if (off[static_cast<std::size_t>(o) + 1] - off[static_cast<std::size_t>(o)] >= 2) {
        table = static_cast<int>(t);
        oriented = o;
        break;
      }
    }
  ASSERT_GE(table, 0) << "no controller with two successors";
  auto& tb = d.tables[static_cast<std::size_t>(table)];
  const auto at = static_cast<std::size_t>(tb.omega_offsets[static_cast<std::size_t>(oriented)]);
  std::swap(tb.omega[at], tb.omega[at + 1]);
  const ValidationReport r = compiler::validate_artifact(write("omega.h5", d), quick());
  expect_caught(r, names::kOrdering, {names::kCachedMatrices, names::kWitness});
  EXPECT_EQ(r.find(names::kOrdering)->worst.table, table);
  EXPECT_EQ(r.find(names::kOrdering)->worst.entry, oriented);
}

TEST_F(Validate, AProblemHashOtherThanTheConfigsIsCaught) {
  // The default config has horizon 10; the database was built at horizon 6.
  ValidateOptions o = quick();
  o.expected_hash = compiler::config_problem_hash(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  ASSERT_NE(*o.expected_hash, problem_hash(*data_));
  expect_caught(compiler::validate_artifact(file("good.h5"), o), names::kProblemHash,
                {names::kWitness});
  // A project config (vehicle and problem only) is accepted as well.
  const std::string project = file("project.yaml");
  std::ofstream(project) << "vehicle: " EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml\n"
                         << "problem: " EPC_SOURCE_DIR "/datasets/problems/outer_loop.yaml\n";
  EXPECT_EQ(compiler::config_problem_hash(project), *o.expected_hash);
  o.expected_hash = problem_hash(*data_);
  EXPECT_TRUE(compiler::validate_artifact(file("good.h5"), o).valid());
}

TEST_F(Validate, AWrongSchemaVersionIsCaughtByTheSchemaCheck) {
  std::vector<unsigned char> b = read_bytes(file("good.h5"));
  const std::size_t name = find(b, "epc_schema_version");
  ASSERT_NE(name, std::string::npos);
  const std::size_t value = find(b, io::artifact_schema().version, name);
  ASSERT_NE(value, std::string::npos);
  ASSERT_LT(value - name, 256u);
  b[value] = '9';  // major version 9
  restamp(b);
  write_bytes(file("version.h5"), b);
  const ValidationReport r = compiler::validate_artifact(file("version.h5"), quick());
  expect_caught(r, names::kSchema);
  EXPECT_NE(r.find(names::kSchema)->message.find("major"), std::string::npos)
      << r.find(names::kSchema)->message;
  EXPECT_TRUE(r.find(names::kWitness)->skipped);
}

TEST_F(Validate, AMissingDatasetIsCaughtByTheSchemaCheck) {
  // Rename the link cold_order of table 0 (its name in the group's heap; the new name sorts
  // in the same place): the dataset is then missing under its schema name.
  std::vector<unsigned char> b = read_bytes(file("good.h5"));
  const std::size_t at = find(b, std::string("cold_order") + '\0');
  ASSERT_NE(at, std::string::npos);
  b[at + 9] = 'q';
  restamp(b);
  write_bytes(file("missing.h5"), b);
  const ValidationReport r = compiler::validate_artifact(file("missing.h5"), quick());
  expect_caught(r, names::kSchema);
  EXPECT_EQ(r.find(names::kSchema)->worst.database, "outer_loop");
}

TEST_F(Validate, DamagedAndTruncatedFilesAreCaughtByTheChecksums) {
  std::vector<unsigned char> b = read_bytes(file("good.h5"));
  std::vector<unsigned char> damaged = b;
  damaged[damaged.size() / 2] ^= 0x10;
  write_bytes(file("damaged.h5"), damaged);
  expect_caught(compiler::validate_artifact(file("damaged.h5"), quick()), names::kChecksums);
  for (std::size_t keep : {b.size() / 2, std::size_t{100}}) {
    write_bytes(file("truncated.h5"),
                std::vector<unsigned char>(b.begin(), b.begin() + static_cast<long>(keep)));
    expect_caught(compiler::validate_artifact(file("truncated.h5"), quick()), names::kChecksums);
  }
}

TEST_F(Validate, FilesThatAreNotArtifactsAreUnusable) {
  std::ofstream(file("text.h5")) << "this is not an artifact\n";
  for (const std::string& f : {file("text.h5"), file("absent.h5"), dir_->string()}) {
    const ValidationReport r = compiler::validate_artifact(f, quick());
    EXPECT_EQ(r.verdict, Verdict::kUnusable) << f;
    EXPECT_EQ(r.exit_code(), 2) << f;
    EXPECT_FALSE(r.error.empty()) << f;
  }
}

// A FIFO is refused by the loader without being opened; the verdict must not open it either
// (to look for the magic of a short file), or validate blocks until a writer appears. Run in
// a child that an alarm ends, so that a regression fails instead of hanging the suite.
TEST_F(Validate, AFifoIsUnusableWithoutBlocking) {
  const std::string fifo = file("fifo.h5");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::alarm(10);
    const ValidationReport r = compiler::validate_artifact(fifo, quick());
    ::_exit(r.verdict == Verdict::kUnusable && !r.error.empty() ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status)) << "the child was killed (signal "
                                 << (WIFSIGNALED(status) ? WTERMSIG(status) : 0) << ")";
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 0);
}

TEST_F(Validate, InspectCountsWhatTheDatabaseHolds) {
  const compiler::DatabaseInspection in = compiler::inspect_database(*data_);
  EXPECT_EQ(in.nx, 6);
  EXPECT_EQ(in.N, 6);
  EXPECT_EQ(in.blocks, 3);
  ASSERT_EQ(in.tables.size(), data_->tables.size());
  for (std::size_t t = 0; t < in.tables.size(); ++t) {
    long histogram = 0;
    for (long c : in.tables[t].active_set_sizes) histogram += c;
    EXPECT_EQ(histogram, data_->tables[t].entries());
    EXPECT_EQ(in.tables[t].matrix_bytes, data_->tables[t].matrices.size() * sizeof(double));
  }
  ASSERT_FALSE(in.top_transitions.empty());
  EXPECT_LE(in.top_transitions.size(), 10u);
  for (std::size_t k = 1; k < in.top_transitions.size(); ++k)
    EXPECT_GE(in.top_transitions[k - 1].count, in.top_transitions[k].count);
}

// The CLI next to this test's build: <build>/tests/<this> and <build>/compiler/epc.
// A forger who recomputes the digests and the hash: a stored dt that the stored A and B do
// not belong to, a vehicle no multirotor has. The loader accepts both (nothing misbehaves at
// once); the model check re-discretizes the stored model and names the dataset.
TEST_F(Validate, DynamicsThatAreNotTheStoredModelAtTheStoredDtAreCaught) {
  DatabaseData d = *data_;
  d.problem.dt *= 2;
  ValidationReport r = compiler::validate_artifact(write("dt.h5", d), quick());
  expect_caught(r, names::kModel, {names::kDimensions, names::kChecksums});
  EXPECT_NE(r.find(names::kModel)
                ->worst.detail.find("/databases/outer_loop/problem/A: A(0,3) "
                                    "stored 0.1, the outer_loop model at dt = "
                                    "0.2 s gives 0.2"),
            std::string::npos)
      << r.find(names::kModel)->worst.detail;
  d = *data_;
  d.problem.B *= 1.5;
  r = compiler::validate_artifact(write("b.h5", d), quick());
  expect_caught(r, names::kModel);
  EXPECT_NE(r.find(names::kModel)->worst.detail.find("/problem/B: B("), std::string::npos)
      << r.find(names::kModel)->worst.detail;
  d = *data_;
  d.vehicle.mass = 1e300;
  r = compiler::validate_artifact(write("mass.h5", d), quick());
  expect_caught(r, names::kModel);
  EXPECT_NE(r.find(names::kModel)->worst.detail.find("/vehicle/mass: 1e+300 kg"), std::string::npos)
      << r.find(names::kModel)->worst.detail;
  d = *data_;
  d.vehicle.inertia = Vec3(0.01, 0.01, 1.0).asDiagonal();
  r = compiler::validate_artifact(write("inertia.h5", d), quick());
  expect_caught(r, names::kModel);
  EXPECT_NE(r.find(names::kModel)->worst.detail.find("/vehicle/inertia: principal moments"),
            std::string::npos)
      << r.find(names::kModel)->worst.detail;
}

// Rules the loader enforces (and the writer with it) reach validate_databases only for data
// handed over in memory: Database::create refuses them and the dimensions check fails.
TEST_F(Validate, InfeasibleNominalBoundsFailTheDimensionsCheck) {
  DatabaseData d = *data_;
  d.problem.gu[0] = -d.problem.gu[0];
  std::string error;
  EXPECT_FALSE(io::write_artifact(file("infeasible.h5"), {d}, &error));
  EXPECT_NE(error.find("/databases/outer_loop/problem/gu: gu[0]: no input u_0 satisfies"),
            std::string::npos)
      << error;
  const ValidationReport r = compiler::validate_databases("memory", {d}, quick());
  expect_caught(r, names::kDimensions);
  EXPECT_NE(r.find(names::kDimensions)->message.find("gu[0]: no input u_0"), std::string::npos)
      << r.find(names::kDimensions)->message;
}

// A config that builds two databases (outer and inner): both must be there, and each
// database must be one of them.
TEST_F(Validate, EveryDatabaseTheConfigBuildsMustBeThere) {
  const std::vector<compiler::ExpectedDatabase> cascaded =
      compiler::config_databases(EPC_SOURCE_DIR "/datasets/configs/cascaded_ci.yaml");
  ASSERT_EQ(cascaded.size(), 2u);
  const auto cfg = compiler::load_project_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  EXPECT_EQ(cascaded[0].hash, problem_hash(compiler::database_data(cfg.vehicle, cfg.problem)));
  EXPECT_NE(cascaded[1].what.find("inner_loop"), std::string::npos);
  EXPECT_EQ(compiler::config_databases(EPC_SOURCE_DIR "/datasets/configs/ci_small.yaml").size(),
            1u);

  // The artifact holds the outer database only.
  ValidateOptions o = quick();
  o.expected_hash_source = "cascaded.yaml";
  o.expected_databases = {{"the outer_loop database", problem_hash(*data_)}, cascaded[1]};
  ValidationReport r = compiler::validate_artifact(file("good.h5"), o);
  expect_caught(r, names::kProblemHash, {names::kWitness, names::kModel});
  EXPECT_EQ(r.find(names::kProblemHash)->failed, 1);
  EXPECT_NE(
      r.find(names::kProblemHash)
          ->worst.detail.find("missing database: cascaded.yaml builds the inner_loop database"),
      std::string::npos)
      << r.find(names::kProblemHash)->worst.detail;
  // With the inner one expected no more, the same artifact passes.
  o.expected_databases.pop_back();
  EXPECT_TRUE(compiler::validate_artifact(file("good.h5"), o).valid());
  // A database the config does not build fails as before.
  o.expected_databases = {cascaded[1]};
  expect_caught(compiler::validate_artifact(file("good.h5"), o), names::kProblemHash);
}

TEST_F(Validate, TheCliExitsWithTheVerdict) {
  std::error_code ec;
  const fs::path epc =
      fs::read_symlink("/proc/self/exe", ec).parent_path().parent_path() / "compiler" / "epc";
  // The test command builds epc with the tests (test_validate depends on it): a missing
  // binary is a broken build, not a reason to pass.
  ASSERT_TRUE(!ec && fs::exists(epc))
      << "no epc binary at " << epc << ": build the epc target (cmake --build ... --target epc)";
  DatabaseData d = *data_;
  const auto [t, e] = entry_with_rows(d, 1);
  ASSERT_GE(t, 0);
  auto& tb = d.tables[static_cast<std::size_t>(t)];
  tb.matrices[static_cast<std::size_t>(tb.matrix_offsets[static_cast<std::size_t>(e)])] += 1.0;
  const std::string broken = write("cli_broken.h5", d);
  auto run = [&](const std::string& args) {
    const std::string cmd = epc.string() + " " + args + " > /dev/null 2>&1";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  EXPECT_EQ(run("validate --samples 20 " + file("good.h5")), 0);
  EXPECT_EQ(run("validate --samples 20 --json " + file("good.h5")), 0);
  EXPECT_EQ(run("validate --samples 20 " + broken), 1);
  EXPECT_EQ(run("validate " + file("absent.h5")), 2);
  EXPECT_EQ(run("validate --samples -3 " + file("good.h5")), 2);
  EXPECT_EQ(run("validate --config " + file("absent.yaml") + " " + file("good.h5")), 2);
  EXPECT_EQ(run("inspect --json " + file("good.h5")), 0);
  EXPECT_EQ(run("inspect " + file("absent.h5")), 2);
  // The JSON document names the verdict and every check.
  const std::string out = file("report.json");
  const std::string cmd =
      epc.string() + " validate --samples 20 --json " + broken + " > " + out + " 2> /dev/null";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  std::ifstream f(out);
  const std::string json((std::istreambuf_iterator<char>(f)), {});
  EXPECT_NE(json.find("\"valid\":false"), std::string::npos) << json;
  EXPECT_NE(json.find("\"name\":\"cached_matrices\",\"passed\":false"), std::string::npos) << json;
}

}  // namespace
}  // namespace epc
