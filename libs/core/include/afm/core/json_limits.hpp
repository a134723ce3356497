// The JSON intake of everything that comes from the network or from a file: a stated maximum
// size (bytes) and nesting depth, checked by a non-recursive pre-scan of the text BEFORE
// nlohmann parses it. nlohmann's dump, flatten, copies and comparisons recurse once per nesting
// level, so a document nested 100 000 deep would overflow the stack in any of them; the pre-scan
// walks the text once with a counter (no recursion, no allocation) and the parser never sees such
// a document. Refusals name the field, the limit and the value:
//   "job: nesting depth 10001 exceeds the limit 64"
//   "job: size 2000000 bytes exceeds the limit 1048576 bytes"
#pragma once
#include <cstdint>
#include <string>
#include <string_view>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm {

struct JsonLimits {
  uint64_t max_bytes = 1u << 20;  // document size, bytes, [2, 2^31] (default 1 MiB)
  int max_depth = 64;             // nesting depth of arrays and objects, [1, 10000] (a scalar: 0, [] or {}: 1)
  bool IsValid(std::string* why) const;
};

// The default limits of a job document (jobs::AdmissionOptions::json; `afm submit` reads its file
// with them, so what it sends afm-scan accepts): 1 MiB, depth 64.
inline constexpr JsonLimits kJobJsonLimits{1u << 20, 64};
// The largest job document an operator may configure (afm-scan --max-job-bytes, --max-job-depth):
// afm-plant accepts a PlantRun's job of that size with one level more (kPlantRunJsonLimits) and
// afm-scan's journal, which wraps it, reads files far larger (file_store.cpp), so a job afm-scan
// accepts is never refused downstream.
inline constexpr JsonLimits kJobJsonCeiling{2u << 20, 64};
inline constexpr JsonLimits kPlantRunJsonLimits{kJobJsonCeiling.max_bytes, kJobJsonCeiling.max_depth + 1};
// A sequence's result document (afm-plant's PlantRunStatus.result_json, read by afm-scan and
// afm-tuner): 16 MiB, depth 64.
inline constexpr JsonLimits kSequenceResultJsonLimits{16u << 20, 64};
// What a client reads from a service's reply (JobList.jobs_json, TuneResult.report_json): 64 MiB,
// depth 64; a larger or deeper reply is refused, not parsed.
inline constexpr JsonLimits kReplyJsonLimits{64u << 20, 64};
// The limits of JSON files read by ReadJsonFile (jobs, profiles, recordings' sidecars, reports).
inline constexpr JsonLimits kFileJsonLimits{64u << 20, 64};

// What the pre-scan measured: size and the deepest nesting of [ and { outside strings (and
// outside comments when comments are allowed: // to the end of the line, /* to */, as nlohmann's
// ignore_comments). Malformed text is measured too (the parser refuses it afterwards); the
// depth is never less than the one the parser would build.
struct JsonShape {
  uint64_t bytes = 0;
  int max_depth = 0;  // saturates at INT32_MAX
};
JsonShape MeasureJson(std::string_view text, bool comments = false);

// Ok when text fits the limits; else InvalidArgument naming field, the limit and the value.
Status CheckJsonText(std::string_view text, const JsonLimits& limits, const std::string& field, bool comments = false);

// CheckJsonText, then nlohmann's parse (exceptions become "<field>: not JSON: ...").
Result<Json> ParseJsonText(std::string_view text, const JsonLimits& limits, const std::string& field, bool comments = false);

}  // namespace afm
