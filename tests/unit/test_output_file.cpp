// epc::io's output-file rules (epc/io/output_file.hpp): which inputs and outputs are
// refused, exclusive temporaries removed on every failure, atomic replacement of files and
// folders, and the removal of temporaries left by killed writers.
#include "epc/io/output_file.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace epc::io {
namespace {

namespace fs = std::filesystem;

class OutputFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/epc_output_file_test_XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    std::error_code ec;
    fs::permissions(dir_, fs::perms::owner_all, ec);
    fs::remove_all(dir_, ec);
  }
  std::string file(const std::string& name) const { return dir_ + "/" + name; }
  std::vector<std::string> entries(const std::string& sub = "") const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(sub.empty() ? dir_ : file(sub)))
      out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
  }
  void put(const std::string& name, const std::string& text) const {
    std::ofstream(file(name), std::ios::binary) << text;
  }
  std::string get(const std::string& name) const {
    std::ifstream in(file(name), std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  // A pid that no longer runs: a child that has exited and been reaped.
  static pid_t dead_pid() {
    const pid_t pid = ::fork();
    if (pid == 0) ::_exit(0);
    ::waitpid(pid, nullptr, 0);
    return pid;
  }

  std::string dir_;
};

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST_F(OutputFileTest, InputsMustBeRegularFiles) {
  put("a.yaml", "x: 1\n");
  ASSERT_EQ(::mkfifo(file("fifo").c_str(), 0600), 0);
  ASSERT_EQ(::mkdir(file("folder").c_str(), 0700), 0);
  ASSERT_EQ(::symlink(file("a.yaml").c_str(), file("link").c_str()), 0);
  EXPECT_EQ(check_input_file(file("a.yaml")), "");
  EXPECT_EQ(check_input_file(file("link")), "");  // symlinks are followed
  EXPECT_EQ(check_input_file(file("none")), "does not exist");
  EXPECT_EQ(check_input_file(file("folder")), "is a directory, expected a regular file");
  EXPECT_EQ(check_input_file(file("fifo")), "is a FIFO (named pipe), expected a regular file");
  EXPECT_EQ(check_input_file("/dev/null"), "is a character device, expected a regular file");
  EXPECT_TRUE(has(check_input_file(file("a.yaml/x")), "cannot be used"));
}

TEST_F(OutputFileTest, OutputsThatAreRefused) {
  put("in.yaml", "x: 1\n");
  ASSERT_EQ(::mkfifo(file("fifo").c_str(), 0600), 0);
  ASSERT_EQ(::mkdir(file("folder").c_str(), 0700), 0);
  ASSERT_EQ(::symlink(file("in.yaml").c_str(), file("in_link").c_str()), 0);
  ASSERT_EQ(::link(file("in.yaml").c_str(), file("in_hard").c_str()), 0);
  ASSERT_EQ(::symlink(file("gone").c_str(), file("dangling").c_str()), 0);
  const int sock = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::string sock_path = file("sock");
  ASSERT_LT(sock_path.size(), sizeof addr.sun_path);
  std::copy(sock_path.begin(), sock_path.end(), addr.sun_path);
  ASSERT_EQ(::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);

  const std::vector<std::string> in{file("in.yaml")};
  EXPECT_EQ(check_output_path(file("new.h5"), in), "");
  EXPECT_EQ(check_output_path(file("in_link2"), {}), "");
  auto refused = [&](const std::string& out, const std::string& why) {
    const std::string e = check_output_path(out, in);
    EXPECT_TRUE(has(e, out + ": ") && has(e, why)) << out << " -> '" << e << "'";
  };
  refused(file("fifo"), "is a FIFO (named pipe)");
  refused(file("folder"), "is a directory");
  refused(file("sock"), "is a socket");
  refused("/dev/null", "is a character device");
  refused(file("dangling"), "symbolic link to a missing file");
  refused(file("none/x.h5"), "the folder '" + file("none") + "' does not exist");
  refused(file("in.yaml/x.h5"), "is not a folder");
  // The input by another name: the same path, a symlink, a hard link, ./ and ../ forms.
  refused(file("in.yaml"), "is the input");
  refused(file("in_link"), "is the input");
  refused(file("in_hard"), "is the input");
  refused(dir_ + "/./in.yaml", "is the input");
  refused(dir_ + "/folder/../in.yaml", "is the input");
  // A folder output may be an existing folder, not a file.
  EXPECT_EQ(check_output_path(file("folder"), in, OutputKind::kFolder), "");
  EXPECT_TRUE(
      has(check_output_path(file("in.yaml"), {}, OutputKind::kFolder), "is a regular file"));
  if (::geteuid() != 0) {  // root writes anywhere
    ASSERT_EQ(::chmod(file("folder").c_str(), 0500), 0);
    EXPECT_TRUE(has(check_output_path(file("folder/x.h5"), {}), "is not writable"));
  }
  ::close(sock);
}

TEST_F(OutputFileTest, CommitReplacesAtomicallyAndFailuresLeaveNothing) {
  put("out.txt", "old\n");
  {
    OutputFile f(file("out.txt"));
    ASSERT_EQ(f.open(), "");
    // The temporary is beside the output, named after it and this process.
    EXPECT_EQ(fs::path(f.temp_path()).parent_path(), fs::path(dir_));
    EXPECT_EQ(fs::path(f.temp_path())
                  .filename()
                  .string()
                  .rfind("out.txt.tmp." + std::to_string(::getpid()) + ".", 0),
              0u);
    ASSERT_EQ(f.write("new\n"), "");
    EXPECT_EQ(get("out.txt"), "old\n");  // nothing visible before the commit
    ASSERT_EQ(f.commit(), "");
  }
  EXPECT_EQ(get("out.txt"), "new\n");
  EXPECT_EQ(entries(), std::vector<std::string>{"out.txt"});
  {
    OutputFile f(file("out.txt"));
    ASSERT_EQ(f.open(), "");
    ASSERT_EQ(f.write("abandoned\n"), "");
  }  // destroyed uncommitted
  EXPECT_EQ(get("out.txt"), "new\n");
  EXPECT_EQ(entries(), std::vector<std::string>{"out.txt"});
  // Two writers of one output get different temporaries.
  OutputFile a(file("out.txt")), b(file("out.txt"));
  ASSERT_EQ(a.open(), "");
  ASSERT_EQ(b.open(), "");
  EXPECT_NE(a.temp_path(), b.temp_path());
  // No folder: the error names the output.
  OutputFile none(file("none/x.txt"));
  EXPECT_TRUE(has(none.open(), file("none/x.txt") + ": cannot create a temporary file"));
}

// A write error (EFBIG under a file-size limit, as ENOSPC on a full disk) names the output
// and the reason, and the temporary is removed. In a child: the limit belongs to it.
TEST_F(OutputFileTest, WriteErrorsNameTheOutputAndRemoveTheTemporary) {
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    struct rlimit lim {};
    ::getrlimit(RLIMIT_FSIZE, &lim);
    lim.rlim_cur = 1000;
    ::setrlimit(RLIMIT_FSIZE, &lim);
    const std::string e = write_output_file(file("big.txt"), std::string(5000, 'x'));
    int code = 0;
    if (!has(e, file("big.txt") + ": cannot write: File too large")) code = 1;
    if (!entries().empty()) code = 2;
    ::_exit(code);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "1: wrong message; 2: files left behind";
}

// Planted entries at temporary-looking names are never followed or reused.
TEST_F(OutputFileTest, PlantedSymlinksAreNotFollowed) {
  put("victim", "precious\n");
  for (const char* n : {"out.txt.tmp", "out.txt.checkpoint.tmp"})
    ASSERT_EQ(::symlink(file("victim").c_str(), file(n).c_str()), 0);
  ASSERT_EQ(write_output_file(file("out.txt"), "data\n"), "");
  EXPECT_EQ(get("victim"), "precious\n");
  EXPECT_EQ(get("out.txt"), "data\n");
}

TEST_F(OutputFileTest, FoldersAreMovedIntoPlace) {
  {  // a new folder
    OutputFolder f(file("rep/"));
    ASSERT_EQ(f.open(), "");
    ASSERT_EQ(::mkdir((f.temp_path() + "/ticks").c_str(), 0755), 0);
    ASSERT_EQ(write_output_file(f.temp_path() + "/report.json", "{1}"), "");
    ASSERT_EQ(write_output_file(f.temp_path() + "/ticks/a.csv", "a1"), "");
    EXPECT_FALSE(fs::exists(file("rep")));
    ASSERT_EQ(f.commit(), "");
  }
  EXPECT_EQ(entries(), std::vector<std::string>{"rep"});
  EXPECT_EQ(entries("rep"), (std::vector<std::string>{"report.json", "ticks"}));
  put("rep/notes.txt", "mine\n");
  {  // into the existing one: its namesakes replaced, the rest kept
    OutputFolder f(file("rep"));
    ASSERT_EQ(f.open(), "");
    ASSERT_EQ(::mkdir((f.temp_path() + "/ticks").c_str(), 0755), 0);
    ASSERT_EQ(write_output_file(f.temp_path() + "/report.json", "{2}"), "");
    ASSERT_EQ(write_output_file(f.temp_path() + "/ticks/b.csv", "b2"), "");
    ASSERT_EQ(f.commit(), "");
  }
  EXPECT_EQ(entries(), std::vector<std::string>{"rep"});
  EXPECT_EQ(entries("rep"), (std::vector<std::string>{"notes.txt", "report.json", "ticks"}));
  EXPECT_EQ(entries("rep/ticks"), std::vector<std::string>{"b.csv"});
  EXPECT_EQ(get("rep/report.json"), "{2}");
  EXPECT_EQ(get("rep/notes.txt"), "mine\n");
  {  // abandoned: the report stays, the temporary goes
    OutputFolder f(file("rep"));
    ASSERT_EQ(f.open(), "");
    ASSERT_EQ(write_output_file(f.temp_path() + "/report.json", "{3}"), "");
  }
  EXPECT_EQ(entries(), std::vector<std::string>{"rep"});
  EXPECT_EQ(get("rep/report.json"), "{2}");
}

TEST_F(OutputFileTest, StaleTemporariesOfDeadProcessesAreRemoved) {
  const std::string dead = std::to_string(dead_pid());
  const std::string mine = std::to_string(::getpid());
  put("out.h5", "artifact");
  put("out.h5.tmp." + dead + ".0", "partial");
  put("out.h5.tmp." + mine + ".1", "being written");
  put("out.h5.tmp.notapid.2", "someone else's");
  put("other.h5.tmp." + dead + ".3", "another output's");
  put("victim", "precious\n");
  ASSERT_EQ(::symlink(file("victim").c_str(), file("out.h5.tmp." + dead + ".4").c_str()), 0);
  ASSERT_EQ(::mkdir(file("out.h5.tmp." + dead + ".5").c_str(), 0700), 0);
  put("out.h5.tmp." + dead + ".5/ticks.csv", "a folder's");
  EXPECT_EQ(remove_stale_temporaries(file("out.h5")), 3);
  EXPECT_EQ(entries(), (std::vector<std::string>{"other.h5.tmp." + dead + ".3", "out.h5",
                                                 "out.h5.tmp." + mine + ".1",
                                                 "out.h5.tmp.notapid.2", "victim"}));
  EXPECT_EQ(get("victim"), "precious\n");
}

}  // namespace
}  // namespace epc::io
