#pragma once
// The one set of rules by which the epc tools read their input files and write their
// outputs (artifacts, checkpoints, reports, CSV and YAML results):
//
// - an input must be a regular file: a directory, FIFO, device or socket is refused
//   without being opened, so nothing blocks on it;
// - an output is checked before any work: its folder must exist, the path must not be an
//   existing directory, FIFO, device, socket or dangling symlink, and it must not be one
//   of the inputs (by path and by device and inode, so that "./x", "../d/x", hard links and
//   symlinks to an input count);
// - an output is written under an exclusive temporary name in its own folder
//   ("<output>.tmp.<pid>.<random>", created with O_CREAT|O_EXCL|O_NOFOLLOW, so a planted
//   file or symlink at that name is never followed or reused), synced, and renamed onto
//   the output; every failure removes the temporary, so the output holds either its old
//   content or the complete new file.
//
// Part of epc::io (not of the Eigen-only runtime core). Allocates; not for the query path.
#include <cstddef>
#include <string>
#include <vector>

namespace epc::io {

/// Empty if `path` names (after symlinks) a regular file; else why not, without the path:
/// "does not exist", "is a directory, expected a file", "is a FIFO (named pipe), expected a
/// regular file", ... Never opens the file, so a FIFO or device cannot block or react.
std::string check_input_file(const std::string& path);

/// What an output path names.
enum class OutputKind {
  kFile,    ///< a file replaced as a whole
  kFolder,  ///< a folder the writer fills (it may exist as a directory)
};

/// Empty if `output` may be written; else "<output>: why". Checked: the containing folder
/// exists and is a directory; the output is not an existing directory (a folder for
/// kFolder), FIFO, character or block device, socket or dangling symlink; and it is none
/// of `inputs` (empty strings ignored), compared by normalized absolute path and, where
/// both exist, by device and inode.
std::string check_output_path(const std::string& output, const std::vector<std::string>& inputs,
                              OutputKind kind = OutputKind::kFile);

/// A new file that appears at `path` only when commit() succeeds. Move-only; the
/// destructor closes and removes an uncommitted temporary.
class OutputFile {
 public:
  explicit OutputFile(std::string path);
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;
  OutputFile(OutputFile&& o) noexcept;
  OutputFile& operator=(OutputFile&&) = delete;

  /// Creates the exclusive temporary beside the output (mode 0644 less the umask). Empty
  /// or "<output>: why".
  std::string open();
  /// Appends `size` bytes; a short write, ENOSPC or EFBIG comes back as "<output>: cannot
  /// write: <reason>" and leaves the temporary for the destructor to remove.
  std::string write(const void* data, std::size_t size);
  std::string write(const std::string& text) { return write(text.data(), text.size()); }
  /// Syncs and closes the temporary and renames it onto the output (then syncs the
  /// folder, best effort). Empty or "<output>: why"; on failure the temporary is removed.
  std::string commit();
  /// Closes and removes the temporary now (the destructor does it otherwise).
  void discard();

  const std::string& path() const { return path_; }
  const std::string& temp_path() const { return temp_; }
  int fd() const { return fd_; }

 private:
  std::string path_, temp_;
  int fd_ = -1;
  bool committed_ = false;
};

/// Writes `text` to `path` through an OutputFile. Empty or "<path>: why".
std::string write_output_file(const std::string& path, const std::string& text);

/// A folder built under an exclusive temporary sibling name and moved into place by
/// commit(): a new folder is renamed onto `path`; into an existing one each entry of the
/// temporary folder replaces its namesake (an atomic exchange for each, the old entries
/// removed after), other entries of the existing folder are left as they are. The
/// destructor removes an uncommitted temporary folder with everything in it.
class OutputFolder {
 public:
  explicit OutputFolder(std::string path);
  ~OutputFolder();
  OutputFolder(const OutputFolder&) = delete;
  OutputFolder& operator=(const OutputFolder&) = delete;

  /// Creates the temporary folder. Empty or "<path>: why".
  std::string open();
  /// Moves the content into place. Empty or "<path>: why".
  std::string commit();
  void discard();

  const std::string& path() const { return path_; }
  /// Where to write the content until commit().
  const std::string& temp_path() const { return temp_; }

 private:
  std::string path_, temp_;
  bool committed_ = false;
};

/// Removes temporaries of `output` (files or folders named "<output>.tmp.<pid>.<suffix>")
/// whose process no longer runs, left by a write that was killed. Symlinks of that name
/// are removed, never followed. Returns how many entries were removed.
int remove_stale_temporaries(const std::string& output);

}  // namespace epc::io
