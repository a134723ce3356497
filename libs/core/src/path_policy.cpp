#include "afm/core/path_policy.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

namespace afm {
namespace fs = std::filesystem;

bool IsSafeId(const std::string& id) {
  if (id.empty() || id.size() > 63) return false;
  for (char c : id)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' || c == '.')) return false;
  return id[0] != '.';
}

Result<std::string> ReadRegularFile(const std::string& path, uint64_t max_bytes, const std::string& field_in) {
  const std::string field = field_in.empty() ? path : field_in + ": " + path;
  const int fd = open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return Status::NotFound(field + ": cannot open");
  struct stat st;
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    close(fd);
    return Status::InvalidArgument(field + ": not a regular file");
  }
  if (static_cast<uint64_t>(st.st_size) > max_bytes) {
    close(fd);
    return Status::InvalidArgument(field + ": size " + std::to_string(st.st_size) + " bytes exceeds the limit " +
                                   std::to_string(max_bytes) + " bytes");
  }
  std::string data;
  data.resize(static_cast<size_t>(st.st_size));
  size_t got = 0;
  // A file that grows while read is cut at max_bytes + 1 and refused.
  for (;;) {
    if (got == data.size()) {
      if (data.size() > max_bytes) break;
      data.resize(data.size() + 4096);
    }
    const ssize_t r = read(fd, data.data() + got, data.size() - got);
    if (r < 0) {
      close(fd);
      return Status::Io(field + ": read failed");
    }
    if (r == 0) break;
    got += static_cast<size_t>(r);
  }
  close(fd);
  data.resize(got);
  if (got > max_bytes) return Status::InvalidArgument(field + ": size exceeds the limit " + std::to_string(max_bytes) + " bytes");
  return data;
}

namespace {
// Canonical (symbolic links resolved as far as the path exists), never throwing; empty on error.
std::string Canonical(const std::string& p) {
  std::error_code ec;
  fs::path c = fs::weakly_canonical(fs::path(p), ec);
  if (ec) return "";
  return c.lexically_normal().string();
}
bool Inside(const std::string& path, const std::string& root) {
  if (root.empty() || path.size() < root.size() || path.compare(0, root.size(), root) != 0) return false;
  return path.size() == root.size() || root.back() == '/' || path[root.size()] == '/';
}
}  // namespace

PathPolicy PathPolicy::Make(const std::vector<std::string>& read_roots, const std::string& write_root, uint64_t max_file_bytes) {
  PathPolicy p;
  p.max_file_bytes = max_file_bytes;
  for (const auto& r : read_roots) {
    if (r.empty()) continue;
    const std::string c = Canonical(r);
    p.read_roots.push_back(c.empty() ? r : c);
  }
  const std::string w = Canonical(write_root);
  p.write_root = w.empty() ? write_root : w;
  return p;
}

std::string PathPolicy::DescribeReadRoots() const {
  std::string s;
  for (const auto& r : read_roots) s += (s.empty() ? "" : ", ") + r;
  return s.empty() ? "none" : s;
}

Result<std::string> PathPolicy::ResolveFile(const std::string& given, const std::string& field) const {
  const std::string allowed = " (allowed: a regular file inside " + DescribeReadRoots() + ")";
  if (given.empty() || given.size() > max_name_chars || given.find('\0') != std::string::npos)
    return Status::InvalidArgument(field + ": a name of " + std::to_string(given.size()) + " characters" + allowed);
  const std::string c = Canonical(given);
  if (c.empty()) return Status::InvalidArgument(field + ": \"" + given + "\" is not a usable path" + allowed);
  bool inside = false;
  for (const auto& r : read_roots) inside = inside || Inside(c, r);
  if (!inside) return Status::InvalidArgument(field + ": \"" + given + "\" is outside the allowed folders" + allowed);
  struct stat st;
  if (stat(c.c_str(), &st) != 0) return Status::NotFound(field + ": \"" + given + "\" does not exist" + allowed);
  if (!S_ISREG(st.st_mode)) return Status::InvalidArgument(field + ": \"" + given + "\" is not a regular file" + allowed);
  if (static_cast<uint64_t>(st.st_size) > max_file_bytes)
    return Status::InvalidArgument(field + ": \"" + given + "\": size " + std::to_string(st.st_size) + " bytes exceeds the limit " +
                                   std::to_string(max_file_bytes) + " bytes");
  return c;
}

Result<std::string> PathPolicy::ResolveWriteDir(const std::string& given, const std::string& field) const {
  const std::string allowed = " (allowed: a folder inside the data folder " + write_root + ")";
  if (given.empty() || given.size() > max_name_chars || given.find('\0') != std::string::npos)
    return Status::InvalidArgument(field + ": a name of " + std::to_string(given.size()) + " characters" + allowed);
  const std::string c = Canonical(given);
  if (c.empty() || !Inside(c, write_root)) return Status::InvalidArgument(field + ": \"" + given + "\" is outside" + allowed);
  return c;
}

}  // namespace afm
