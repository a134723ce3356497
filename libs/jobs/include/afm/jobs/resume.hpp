// Interruption "resume" (docs/services.md, Operations: nothing accepted is lost): a job the
// instrument interrupts runs again from the first line that no attempt finished, re-engaged at the
// start of that line, instead of from its beginning.
//
// What makes that possible is persisted with every finished line of such a job (the line's
// "resume" object, Store::PersistLine):
//   {"attempt": n,                    the attempt that scanned the line
//    "ref": {"vz_ref_V", "z_ref_m"},  the image references of the raster (those of the job's first
//                                     raster: every later attempt keeps them, so the heights of the
//                                     resumed lines are in the same frame; height = -k_zp (Vz - Vz_ref))
//    "tally": {...},                  scan::AssemblerTally after the line (error statistics per
//                                     direction, contact losses, samples, maximum force)
//    "rows": {"trace": {...}, "retrace": {...}}}  the line's pixels of every channel but the height
//                                     (ChannelName -> pixels; the height rows are trace_m, retrace_m)
// A resumed attempt writes the lines it takes over into its own lines file first, so each
// attempt's file holds the whole raster up to where that attempt ended.
//
// The seam: the lines before from_line come from an earlier attempt, the rest from the resumed
// one (its own engage, settle, creep and noise state); the summary says where (Seam()).
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/jobs/store.hpp"
#include "afm/scan/image.hpp"
#include "afm/scan/job.hpp"

namespace afm::jobs {

// The "resume" object of a finished line `line` of the assembler's image.
Json ResumeState(const scan::ImageAssembler& img, int line, int attempt, double vz_ref_V, double z_ref_m);

struct ResumePoint {
  int from_line = 0;     // the first line the resumed attempt scans, [1, lines)
  int from_attempt = 0;  // the attempt whose lines file holds lines [0, from_line)
  int lines = 0;         // of the raster
  double vz_ref_V = 0, z_ref_m = 0;
  scan::AssemblerTally tally;     // after line from_line - 1
  std::vector<std::string> rows;  // the persisted rows of lines [0, from_line), as written
  std::vector<int> scanned_by;    // per line: the attempt that scanned it
  // Puts lines [0, from_line) into img (every channel, both directions) and its tally.
  Status RestoreInto(scan::ImageAssembler* img) const;
  // {"from_line", "lines", "lines_from_attempt", "scanned_by": [[attempt, first line, last line]...],
  //  "note"}: the seam, for the summary.
  Json Seam(int attempt) const;
};

// Where attempt `attempt` of job `id` (lines lines) takes the raster on: the longest run of
// complete lines 0, 1, ... that an earlier attempt persisted with its resume state. nullopt when
// no earlier attempt finished a line (the attempt starts from line 0). When every line was
// finished (the result was not written), the last line is scanned again. A persisted row that
// cannot be read ends the run there (the lines after it are scanned again).
std::optional<ResumePoint> FindResumePoint(Store* store, const std::string& id, int attempt, int lines);
// The same for a job: nullopt unless its interruption is "resume".
std::optional<ResumePoint> ResumePointOf(const scan::Job& job, Store* store, const std::string& id, int attempt);

}  // namespace afm::jobs
