#include "common/file_util.h"

#include <fcntl.h>
#include <unistd.h>

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

namespace mixture {
namespace {

std::string ErrnoText() { return std::strerror(errno); }

thread_local bool batched_sync = false;  // a BatchedSync is alive on this thread

Status WriteAll(int fd, std::string_view data, const std::string& path) {
  size_t done = 0;
  while (done < data.size()) {
    ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return InternalError(path + ": write failed: " + ErrnoText());
    }
    done += static_cast<size_t>(n);
  }
  return Status::Ok();
}

}  // namespace

StatusOr<std::string> ReadFile(const std::string& path) {
  std::error_code ec;
  // An ifstream opens a directory and reads nothing: that would pass as an empty file.
  if (std::filesystem::is_directory(path, ec)) return InvalidArgumentError(path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError(path + ": cannot open: " + ErrnoText());
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return DataLossError(path + ": read failed");
  return buffer.str();
}

Status WriteFileAtomically(const std::string& path, std::string_view data) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return InternalError(tmp + ": cannot create: " + ErrnoText());
  Status st = WriteAll(fd, data, tmp);
  if (st.ok() && !batched_sync && ::fsync(fd) != 0) st = InternalError(tmp + ": fsync failed: " + ErrnoText());
  ::close(fd);
  if (st.ok() && std::rename(tmp.c_str(), path.c_str()) != 0) {
    st = InternalError(path + ": rename failed: " + ErrnoText());
  }
  if (!st.ok()) {
    ::unlink(tmp.c_str());
    return st;
  }
  if (batched_sync) return Status::Ok();
  std::string dir = std::filesystem::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return Status::Ok();
}

BatchedSync::BatchedSync(std::string dir) : dir_(std::move(dir)) { batched_sync = true; }

BatchedSync::~BatchedSync() {
  if (open_) batched_sync = false;
}

Status BatchedSync::Commit() {
  open_ = false;
  batched_sync = false;
  int fd = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return InternalError(dir_ + ": cannot open to sync: " + ErrnoText());
  const int rc = ::syncfs(fd);
  const std::string why = rc != 0 ? ErrnoText() : "";
  ::close(fd);
  if (rc != 0) return InternalError(dir_ + ": syncfs failed: " + why);
  return Status::Ok();
}

Status MakeDirs(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) return InternalError(path + ": cannot create directory: " + ec.message());
  return Status::Ok();
}

uint32_t Crc32(const void* data, size_t size, uint32_t crc) {
  // zlib's crc32 (the same IEEE 802.3 values the files have always carried), in chunks that fit
  // its uInt length.
  const auto* p = static_cast<const Bytef*>(data);
  uLong c = crc;
  while (size > 0) {
    const uInt n = static_cast<uInt>(std::min<size_t>(size, 1u << 30));
    c = crc32(c, p, n);
    p += n;
    size -= n;
  }
  return static_cast<uint32_t>(c);
}

}  // namespace mixture

namespace mixture {

Status ReplaceDirectory(const std::string& staged, const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const std::string old = path + ".old";
  fs::remove_all(old, ec);
  if (fs::exists(path)) {
    fs::rename(path, old, ec);
    if (ec) return InternalError(path + ": cannot move aside: " + ec.message());
  }
  fs::rename(staged, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::rename(old, path, ignored);
    return InternalError(path + ": cannot install " + staged + ": " + ec.message());
  }
  fs::remove_all(old, ec);
  return Status::Ok();
}

void RecoverDirectory(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path) && fs::exists(path + ".old")) fs::rename(path + ".old", path, ec);
}

}  // namespace mixture
