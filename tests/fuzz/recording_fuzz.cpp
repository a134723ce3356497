// Fuzz target: the recording reader (afm-recording/1: JSON sidecar + CSV). Input: line 1 the extra
// columns asked for (comma-separated, may be empty), line 2 the sidecar document (bounded as
// ReadJsonFile bounds it), the rest the CSV bytes, written to <scratch>/rec-<pid>/data.csv; the
// sidecar's "data" may name that file ("data.csv") or any other (the scratch folder's FIFO
// "../fifo.json", "/dev/zero", folders, missing files). recording::ParseRecording reads it as
// afm-tuner and the doctor do; an accepted recording must hold as many inputs as outputs, at
// least kMinRows of them, and the time column when one is named.
#include <unistd.h>

#include <cstdint>
#include <sstream>
#include <string>
#include <string_view>

#include "afm/core/json_limits.hpp"
#include "afm/recording/recording.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)afm::fuzz::Files();
  static const std::string dir = [] {
    const std::string d = std::string(afm::fuzz::kFilesDir) + "/rec-" + std::to_string(getpid());
    mkdir(d.c_str(), 0755);
    return d;
  }();
  std::string_view all(reinterpret_cast<const char*>(data), size);
  auto take_line = [&all] {
    const size_t nl = all.find('\n');
    const std::string_view l = all.substr(0, nl);
    all = nl == std::string_view::npos ? std::string_view() : all.substr(nl + 1);
    return std::string(l);
  };
  std::vector<std::string> extra;
  {
    std::istringstream cols(take_line());
    for (std::string c; std::getline(cols, c, ',');) extra.push_back(c);
  }
  const std::string sidecar = take_line();
  afm::fuzz::WriteText(dir + "/data.csv", std::string(all));
  auto doc = afm::ParseJsonText(sidecar, afm::kFileJsonLimits, "sidecar", /*comments=*/true);
  if (!doc.ok()) return 0;
  auto rec = afm::recording::ParseRecording(*doc, dir, dir + "/recording.json", extra);
  if (!rec.ok()) return 0;
  AFM_FUZZ_CHECK(rec->u.size() == rec->y.size(), "input and output columns differ in length");
  AFM_FUZZ_CHECK(rec->size() >= afm::recording::kMinRows, "fewer rows than kMinRows accepted");
  AFM_FUZZ_CHECK(rec->time_name.empty() || rec->t.size() == rec->u.size(), "time column of another length");
  AFM_FUZZ_CHECK(rec->extra.size() == extra.size(), "extra columns missing");
  for (const auto& col : rec->extra) AFM_FUZZ_CHECK(col.size() == rec->u.size(), "extra column of another length");
  AFM_FUZZ_CHECK(rec->sample_rate_hz >= afm::recording::kMinSampleRateHz && rec->sample_rate_hz <= afm::recording::kMaxSampleRateHz,
                 "sample rate out of its range");
  return 0;
}
