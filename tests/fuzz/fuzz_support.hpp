// What the fuzz targets share: a scratch folder of hostile files behind a PathPolicy, the
// line protocol of the command-handler targets, and a check that fails the run loudly.
//
// Scratch folder kFilesDir (fixed, so that corpus seeds can name its files): a valid profile
// (profile.json), a valid height map (height.txt) and a recording (rec.json + rec.csv), a FIFO
// (fifo.json), a link to /dev/zero (zero.json), a folder (dir.json) and a link leading out of the
// folder (out.json -> /etc/hostname). The policy reads only inside it and writes only into its
// data/ folder; files are capped at 1 MiB.
//
// Handler input: one message per line, fields separated by tabs, the last field takes the rest of
// the line (a JSON document may hold tabs). Numbers are read with strtod (nan, inf, 1e999, -0
// included); a missing field is empty.
#pragma once
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/path_policy.hpp"

namespace afm::fuzz {

inline constexpr const char* kFilesDir = "/tmp/afm-fuzz-files";

// A property the target checks; its failure is a crash libFuzzer records (with the input).
#define AFM_FUZZ_CHECK(cond, what)                                                                                       \
  do {                                                                                                                   \
    if (!(cond)) {                                                                                                       \
      std::fprintf(stderr, "fuzz check failed: %s (%s:%d): %s\n", #cond, __FILE__, __LINE__, std::string(what).c_str()); \
      std::abort();                                                                                                      \
    }                                                                                                                    \
  } while (0)

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << text;
}

inline const PathPolicy& Files() {
  static const PathPolicy p = [] {
    const std::string d = kFilesDir;
    mkdir(d.c_str(), 0755);
    mkdir((d + "/data").c_str(), 0755);
    mkdir((d + "/dir.json").c_str(), 0755);
    std::ifstream prof(std::string(AFM_SOURCE_DIR) + "/profiles/thesis-rig.json", std::ios::binary);
    WriteText(d + "/profile.json", std::string(std::istreambuf_iterator<char>(prof), {}));
    std::string map = "# 4 x 4 height map, nm\n";
    for (int i = 0; i < 4; ++i) map += "0 1 2 3\n";
    WriteText(d + "/height.txt", map);
    std::string csv = "t_s,vz_V,psd_V\n";
    for (int i = 0; i < 128; ++i) csv += std::to_string(i / 1000.0) + "," + std::to_string(i % 7) + "," + std::to_string(i % 5) + "\n";
    WriteText(d + "/rec.csv", csv);
    WriteText(d + "/rec.json",
              R"({"format": "afm-recording/1", "sample_rate_hz": 1000, "data": "rec.csv", "input": "vz_V", "output": "psd_V",)"
              R"( "nominal": {"profile": "thesis-rig"}})");
    mkfifo((d + "/fifo.json").c_str(), 0644);
    symlink("/dev/zero", (d + "/zero.json").c_str());
    symlink("/etc/hostname", (d + "/out.json").c_str());
    return PathPolicy::Make({d}, d + "/data", 1u << 20);
  }();
  return p;
}

// The input's lines.
inline std::vector<std::string_view> Lines(const uint8_t* data, size_t size) {
  std::vector<std::string_view> out;
  std::string_view all(reinterpret_cast<const char*>(data), size);
  while (!all.empty()) {
    const size_t nl = all.find('\n');
    out.push_back(all.substr(0, nl));
    all = nl == std::string_view::npos ? std::string_view() : all.substr(nl + 1);
  }
  return out;
}

// A line's n tab-separated fields (the last takes the rest of the line; missing ones are empty).
inline std::vector<std::string> Split(std::string_view line, size_t n) {
  std::vector<std::string> f;
  while (f.size() + 1 < n) {
    const size_t tab = line.find('\t');
    if (tab == std::string_view::npos) break;
    f.emplace_back(line.substr(0, tab));
    line = line.substr(tab + 1);
  }
  f.emplace_back(line);
  f.resize(n);
  return f;
}
inline std::string Verb(std::string_view line) { return std::string(line.substr(0, line.find('\t'))); }

inline double Number(const std::string& s) { return std::strtod(s.c_str(), nullptr); }
// A count from the text: strtoull (wraps like a message's uint32 field would be filled).
inline uint64_t Count(const std::string& s) { return std::strtoull(s.c_str(), nullptr, 10); }

// What the services do with reasons and documents that go out as JSON: they must encode.
inline void ExpectEncodes(const std::string& text, const char* what) {
  try {
    (void)Json(text).dump();
  } catch (const std::exception& e) {
    AFM_FUZZ_CHECK(false, std::string(what) + " is not encodable as JSON: " + e.what());
  }
}

}  // namespace afm::fuzz
