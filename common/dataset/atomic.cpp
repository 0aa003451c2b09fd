#include "common/dataset/atomic.h"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace pianola::dataset {
namespace {

Status errno_error(const std::string& what) { return internal_error(what + ": " + std::strerror(errno)); }

std::string dir_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

// Creates ".NAME.XXXXXX.tmp" next to `path` (an empty file) and returns its name.
Result<std::string> make_temporary(const std::string& path) {
  const size_t slash = path.rfind('/');
  const std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  if (base.empty() || base == "." || base == "..") return invalid_argument("the path names a directory, not a file");
  const std::string prefix = slash == std::string::npos ? "" : path.substr(0, slash + 1);
  std::string name = prefix + "." + base + ".XXXXXX.tmp";
  const int fd = ::mkostemps(name.data(), 4, O_CLOEXEC);
  if (fd < 0)
    return errno_error("cannot create a temporary file in " + dir_of(path) +
                       " (check that the directory exists and is writable)");
  const bool readable = ::fchmod(fd, 0644) == 0;  // as write_file_atomic's files (mkostemps makes 0600)
  const int err = errno;
  ::close(fd);
  if (!readable) {
    ::unlink(name.c_str());
    errno = err;
    return errno_error("cannot set the permissions of " + name);
  }
  return name;
}

// fsync of the file at `path` (of a directory when `directory`).
Status sync_path(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDWR) | O_CLOEXEC);
  if (fd < 0) return errno_error("cannot open " + path + " to fsync it");
  const bool ok = ::fsync(fd) == 0;
  const int err = errno;
  ::close(fd);
  errno = err;
  return ok ? Status::success() : errno_error("cannot fsync " + path);
}

}  // namespace

Status write_atomically(const std::string& path, const std::function<Status(const std::string&)>& write) {
  auto tmp = make_temporary(path);
  if (!tmp.ok()) return tmp.status();
  Status st = write(*tmp).with_context("temporary " + *tmp);
  if (st.ok()) st = sync_path(*tmp, false);
  if (st.ok() && ::rename(tmp->c_str(), path.c_str()) != 0) st = errno_error("cannot rename " + *tmp + " onto it");
  if (!st.ok()) {
    ::unlink(tmp->c_str());
    return st;
  }
  return sync_path(dir_of(path), true);
}

}  // namespace pianola::dataset
