#include "epc/io/output_file.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <system_error>

namespace epc::io {
namespace {

namespace fs = std::filesystem;

// How many names are tried when the exclusive create meets an existing entry (a planted
// file, or a concurrent write of the same output).
constexpr int kNameAttempts = 64;

std::string errno_text(int e) {
  return std::strerror(e);
}

// What a non-regular file is, for the messages.
const char* kind_of(mode_t mode) {
  if (S_ISREG(mode)) return "a regular file";
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

std::string folder_of(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

std::string without_trailing_slashes(std::string path) {
  while (path.size() > 1 && path.back() == '/') path.pop_back();
  return path;
}

// A suffix nobody can predict, so that a name cannot be planted in advance; the exclusive
// create is what makes a guessed one harmless.
std::string random_suffix() {
  static std::atomic<unsigned> counter{0};
  std::uint64_t r = 0;
  try {
    std::random_device rd;
    r = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  } catch (...) {
    r = static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  }
  r ^= static_cast<std::uint64_t>(counter++) * 0x9e3779b97f4a7c15ull;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(r));
  return buf;
}

std::string temp_name(const std::string& path) {
  return path + ".tmp." + std::to_string(::getpid()) + "." + random_suffix();
}

// Calls create(name) with fresh temporary names beside `path` until it succeeds (true) or
// fails with anything but EEXIST. The name created, or empty with *error set to errno.
template <class Create>
std::string create_unique(const std::string& path, Create create, int* error) {
  for (int attempt = 0; attempt < kNameAttempts; ++attempt) {
    const std::string name = temp_name(path);
    if (create(name)) return name;
    *error = errno;
    if (*error != EEXIST && *error != EINTR) break;
  }
  return {};
}

fs::path normalized(const std::string& path) {
  std::error_code ec;
  fs::path p = fs::absolute(path, ec);
  if (ec) p = path;
  const fs::path c = fs::weakly_canonical(p, ec);
  return (ec ? p : c).lexically_normal();
}

void sync_folder(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);  // best effort: makes the rename durable; the file is complete either way
    ::close(fd);
  }
}

}  // namespace

std::string check_input_file(const std::string& path) {
  struct stat st {};
  if (path.empty()) return "expected a file name, got an empty one";
  if (::stat(path.c_str(), &st) != 0) {
    const int e = errno;
    if (e == ENOENT) return "does not exist";
    return "cannot be used: " + errno_text(e);
  }
  if (S_ISREG(st.st_mode)) return {};
  return std::string("is ") + kind_of(st.st_mode) + ", expected a regular file";
}

std::string check_output_path(const std::string& output, const std::vector<std::string>& inputs,
                              OutputKind kind) {
  if (output.empty()) return "output: expected a file name, got an empty one";
  const std::string folder = folder_of(without_trailing_slashes(output));
  struct stat st {};
  if (::stat(folder.c_str(), &st) != 0) {
    const int e = errno;
    return output + ": the folder '" + folder + "' " +
           (e == ENOENT ? std::string("does not exist") : "cannot be used: " + errno_text(e)) +
           "; create it first";
  }
  if (!S_ISDIR(st.st_mode)) return output + ": '" + folder + "' is not a folder";
  if (::access(folder.c_str(), W_OK | X_OK) != 0)
    return output + ": the folder '" + folder + "' is not writable (" + errno_text(errno) + ")";

  struct stat out {};
  bool exists = false;
  if (::lstat(output.c_str(), &out) == 0) {
    exists = true;
    if (S_ISLNK(out.st_mode) && ::stat(output.c_str(), &out) != 0)
      return output + ": is a symbolic link to a missing file; remove it or choose another name";
    const bool fits = kind == OutputKind::kFolder ? S_ISDIR(out.st_mode) : S_ISREG(out.st_mode);
    if (!fits)
      return output + ": is " + kind_of(out.st_mode) + "; expected " +
             (kind == OutputKind::kFolder ? "a folder or a new name"
                                          : "a regular file or a new name");
  }
  const fs::path mine = normalized(output);
  for (const std::string& in : inputs) {
    if (in.empty()) continue;
    struct stat ist {};
    const bool same_inode = exists && ::stat(in.c_str(), &ist) == 0 && ist.st_dev == out.st_dev &&
                            ist.st_ino == out.st_ino;
    if (same_inode || normalized(in) == mine)
      return output + ": is the input '" + in +
             "'; writing it would destroy the input, choose "
             "another output";
  }
  return {};
}

OutputFile::OutputFile(std::string path) : path_(std::move(path)) {}

OutputFile::OutputFile(OutputFile&& o) noexcept
    : path_(std::move(o.path_)), temp_(std::move(o.temp_)), fd_(o.fd_), committed_(o.committed_) {
  o.fd_ = -1;
  o.temp_.clear();
}

OutputFile::~OutputFile() {
  discard();
}

void OutputFile::discard() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!committed_ && !temp_.empty()) ::unlink(temp_.c_str());
  temp_.clear();
}

std::string OutputFile::open() {
  discard();
  committed_ = false;
  int e = 0;
  temp_ = create_unique(
      path_,
      [&](const std::string& name) {
        fd_ = ::open(name.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
        return fd_ >= 0;
      },
      &e);
  if (!temp_.empty()) return {};
  return path_ + ": cannot create a temporary file in '" + folder_of(path_) + "': " + errno_text(e);
}

std::string OutputFile::write(const void* data, std::size_t size) {
  if (fd_ < 0) return path_ + ": cannot write: the temporary file is not open";
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t w = ::write(fd_, p, size);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const std::string why = w < 0 ? errno_text(errno) : std::string("nothing written");
      return path_ + ": cannot write: " + why;
    }
    p += w;
    size -= static_cast<std::size_t>(w);
  }
  return {};
}

std::string OutputFile::commit() {
  if (fd_ < 0) return path_ + ": cannot commit: the temporary file is not open";
  std::string e;
  if (::fsync(fd_) != 0) e = path_ + ": cannot sync: " + errno_text(errno);
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0 && e.empty()) e = path_ + ": cannot close: " + errno_text(errno);
  if (e.empty() && ::rename(temp_.c_str(), path_.c_str()) != 0)
    e = path_ + ": cannot rename the temporary file onto it: " + errno_text(errno);
  if (!e.empty()) {
    discard();
    return e;
  }
  committed_ = true;
  temp_.clear();
  sync_folder(folder_of(path_));
  return {};
}

std::string write_output_file(const std::string& path, const std::string& text) {
  OutputFile f(path);
  std::string e = f.open();
  if (e.empty()) e = f.write(text);
  if (e.empty()) e = f.commit();
  return e;
}

OutputFolder::OutputFolder(std::string path) : path_(without_trailing_slashes(std::move(path))) {}

OutputFolder::~OutputFolder() {
  discard();
}

void OutputFolder::discard() {
  if (!committed_ && !temp_.empty()) {
    std::error_code ec;
    fs::remove_all(temp_, ec);  // symlinks inside are removed, not followed
  }
  temp_.clear();
}

std::string OutputFolder::open() {
  discard();
  committed_ = false;
  int e = 0;
  temp_ = create_unique(
      path_, [](const std::string& name) { return ::mkdir(name.c_str(), 0755) == 0; }, &e);
  if (!temp_.empty()) return {};
  return path_ + ": cannot create a temporary folder in '" + folder_of(path_) +
         "': " + errno_text(e);
}

std::string OutputFolder::commit() {
  if (temp_.empty()) return path_ + ": cannot commit: the temporary folder is not open";
  struct stat st {};
  std::string e;
  if (::lstat(path_.c_str(), &st) != 0 && errno == ENOENT) {
    if (::rename(temp_.c_str(), path_.c_str()) != 0)
      e = path_ + ": cannot rename the temporary folder onto it: " + errno_text(errno);
  } else {
    // An existing folder: each new entry takes its namesake's place in one step; the old
    // entries end up in the temporary folder, removed with it.
    std::vector<std::string> names;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(temp_, ec))
      names.push_back(entry.path().filename().string());
    if (ec) e = path_ + ": cannot list the temporary folder: " + ec.message();
    std::sort(names.begin(), names.end());
    for (const std::string& n : names) {
      if (!e.empty()) break;
      const std::string from = temp_ + "/" + n, to = path_ + "/" + n;
      struct stat dst {};
      int r;
      if (::lstat(to.c_str(), &dst) == 0) {
        r = ::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_EXCHANGE);
      } else {
        r = ::rename(from.c_str(), to.c_str());
      }
      if (r != 0) e = path_ + ": cannot move '" + n + "' into place: " + errno_text(errno);
    }
  }
  if (!e.empty()) {
    discard();
    return e;
  }
  std::error_code ec;
  fs::remove_all(temp_, ec);  // the replaced entries (nothing, for a new folder)
  committed_ = true;
  temp_.clear();
  sync_folder(folder_of(path_));
  return {};
}

int remove_stale_temporaries(const std::string& output) {
  const std::string target = without_trailing_slashes(output);
  const std::string folder = folder_of(target);
  const std::string prefix = fs::path(target).filename().string() + ".tmp.";
  int removed = 0;
  std::error_code ec;
  std::vector<fs::path> stale;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string rest = name.substr(prefix.size());
    const std::size_t dot = rest.find('.');
    if (dot == 0 || dot == std::string::npos || dot > 9 ||
        rest.find_first_not_of("0123456789") != dot)
      continue;
    const pid_t pid = static_cast<pid_t>(std::stol(rest.substr(0, dot)));
    if (pid == ::getpid() || pid <= 0) continue;
    if (::kill(pid, 0) == 0 || errno == EPERM) continue;  // that process still runs
    stale.push_back(entry.path());
  }
  for (const fs::path& p : stale) {
    std::error_code rm;
    if (fs::remove_all(p, rm) > 0 && !rm) ++removed;
  }
  return removed;
}

}  // namespace epc::io
