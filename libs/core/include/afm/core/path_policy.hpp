// Files only where the operator allows. What a job or request names from the network (a profile,
// a height map, a recording to replay or diagnose, a folder to record into) reaches the file
// system only through a PathPolicy:
//  * reading: the name resolves (std::filesystem::weakly_canonical, symbolic links followed; the
//    error_code overloads only: no name, however long or odd, throws) inside one of the read
//    folders, and is a regular file (stat: no FIFO, device, socket or folder) of at most
//    max_file_bytes;
//  * writing: the folder resolves inside write_root (the instrument's data folder).
// Every refusal names the field and what is allowed. ReadRegularFile is how such a file is then
// read: opened O_NONBLOCK (a FIFO swapped in after the check never blocks), fstat'ed (regular
// file, size cap) before a byte is read.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "afm/core/status.hpp"

namespace afm {

// 1 to 63 of A-Z a-z 0-9 - _ ., not starting with '.': an id that is safe as one file name
// (job ids, request ids, run ids).
bool IsSafeId(const std::string& id);

// The file's bytes: a regular file of at most max_bytes. Refusals: NotFound "<field>: <path>: cannot
// open", InvalidArgument "...: not a regular file" / "...: size N bytes exceeds the limit M bytes"
// (no "<field>: " with an empty field).
Result<std::string> ReadRegularFile(const std::string& path, uint64_t max_bytes, const std::string& field);

struct PathPolicy {
  std::vector<std::string> read_roots;   // canonical folders whose files requests may name
  std::string write_root;                // canonical data folder: every write from a request is inside
  uint64_t max_file_bytes = 256u << 20;  // a named file's size cap, bytes (default 256 MiB)
  size_t max_name_chars = 1024;          // longest accepted name

  // The roots made canonical (error_code overloads); folders that do not exist are kept as given.
  static PathPolicy Make(const std::vector<std::string>& read_roots, const std::string& write_root, uint64_t max_file_bytes = 256u << 20);
  // The canonical path of a readable file inside a read root, or the refusal naming field.
  Result<std::string> ResolveFile(const std::string& given, const std::string& field) const;
  // The canonical path of a folder (existing or not) inside write_root, or the refusal.
  Result<std::string> ResolveWriteDir(const std::string& given, const std::string& field) const;
  // "a, b" of the read roots (for refusals).
  std::string DescribeReadRoots() const;
};

}  // namespace afm
