// Whole-file reads, and atomic file replacement: temporary file + write + fsync + rename + fsync
// of the folder.
#include "engine/file_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "engine/error.h"

namespace og {
namespace {

std::string reason(int err) { return std::string(" (") + std::strerror(err) + ")"; }

/// "disk full while ..." for the errors that mean no space is left, else "<action> failed".
std::string write_problem(const char* action, int err) {
  if (err == ENOSPC || err == EDQUOT) return std::string("disk full while ") + action + reason(err);
  if (err == EFBIG) return std::string("file too large while ") + action + reason(err);
  return std::string(action) + " failed" + reason(err);
}

}  // namespace

std::string read_whole_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw IoError(path, "is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open" + reason(errno));
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) throw IoError(path, "cannot determine the file size");
  in.seekg(0, std::ios::beg);
  std::string bytes(size_t(size), '\0');
  if (size > 0 && !in.read(bytes.data(), size)) throw IoError(path, "read failed");
  return bytes;
}

void write_file_atomic(const std::string& path, const void* data, size_t size) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  if (path.empty() || !target.has_filename()) throw IoError(path, "not a file name");
  fs::path folder = target.parent_path();
  if (folder.empty()) folder = ".";

  // Only a regular file (or a symbolic link, which is replaced) is ever replaced: never a device,
  // FIFO or socket that happens to have the name.
  struct stat existing {};
  if (::lstat(path.c_str(), &existing) == 0) {
    if (S_ISDIR(existing.st_mode)) throw IoError(path, "is a folder, not a file");
    if (!S_ISREG(existing.st_mode) && !S_ISLNK(existing.st_mode))
      throw IoError(path, "exists and is not a regular file (a device, FIFO or socket); not replaced");
  }

  // (Built by appending: GCC 12 warns falsely (-Wrestrict) about "." + std::string.)
  std::string leaf(1, '.');
  leaf += target.filename().string();
  leaf += ".tmp-XXXXXX";
  const std::string tmpl = (folder / leaf).string();
  std::vector<char> name(tmpl.begin(), tmpl.end());
  name.push_back('\0');
  const int fd = ::mkostemp(name.data(), O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    throw IoError(path, "cannot create a file in folder '" + folder.string() + "'" + reason(err));
  }
  const std::string tmp(name.data());
  // Closes (when still open) and removes the temporary file, then throws.
  bool open = true;
  auto fail = [&](const std::string& problem) {
    if (open) ::close(fd);
    ::unlink(tmp.c_str());
    throw IoError(path, problem);
  };

  // mkostemp makes the file 0600: give it the mode of the file it replaces, or 0644 for a new one
  // (reading the umask would mean changing it, which races with other threads).
  struct stat st {};
  mode_t mode = 0644;
  if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode)) mode = st.st_mode & 07777;
  if (::fchmod(fd, mode) != 0) fail("cannot set the file mode" + reason(errno));

  const char* p = static_cast<const char*>(data);
  size_t left = size;
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail(write_problem("writing", errno));
    }
    if (n == 0) fail(write_problem("writing", ENOSPC));  // no progress: treat as no space
    p += n;
    left -= size_t(n);
  }
  // Delayed allocation and network file systems report a full disk at fsync or close.
  if (::fsync(fd) != 0) fail(write_problem("flushing to disk", errno));
  open = false;
  if (::close(fd) != 0 && errno != EINTR)  // after EINTR Linux has closed it; the data is synced
    fail(write_problem("closing", errno));
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail("cannot replace the file" + reason(errno));

  const int dfd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);  // best effort: the rename is durable once the folder is synced
    ::close(dfd);
  }
}

}  // namespace og
