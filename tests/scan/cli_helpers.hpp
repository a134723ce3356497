// For the tests of tests/scan that run the `afm` binary: a shell command's exit code and output,
// and a file's bytes.
#pragma once
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

namespace afm_test {

struct Cmd {
  int rc;
  std::string out;  // stdout and stderr
};
inline Cmd Sh(const std::string& c) {
  Cmd r{0, ""};
  FILE* p = popen((c + " 2>&1").c_str(), "r");
  if (p == nullptr) return {-1, "popen failed"};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

inline std::string Slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

}  // namespace afm_test
