// Where accepted jobs and their results live, so that an accepted job survives a restart.
// The interface is that of a journal: Accept makes a job durable before it is acknowledged,
// Recover gives the accepted and unfinished jobs back in acceptance order after a restart,
// Retire takes a job out of the journal and leaves its final state behind (the tombstone a later
// query or submission of the same id finds), PersistLine keeps each finished image line of an
// attempt as it completes (so an interrupted attempt keeps what it measured).
#pragma once
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/jobs/state.hpp"

namespace afm::jobs {

// One job as the instrument knows it.
struct JobRecord {
  std::string id, client;
  std::string document;  // the job (afm-job/1) as accepted, compact JSON
  uint64_t order = 0;    // acceptance order (journal order), unique per data folder
  JobState state = JobState::kQueued;
  std::string reason;        // why it failed / was cancelled, or what it waits for
  std::string out_dir;       // the job folder once its result files are written
  int line = -1, lines = 0;  // progress: lines finished / of the raster
  double progress = 0;       // [0, 1]
  double eta_s = -1;         // estimated time to the end of the raster, s (-1: not known)
};

// A record on the events of its attempt (what JobStatus then says): the raster started (scanning,
// line 0), retracting, line `line` of `lines` finished (scanning, line + 1 done, progress, ETA s),
// waiting to run again (queued, why).
void MarkRasterStarted(JobRecord& j);
void MarkRetracting(JobRecord& j);
void MarkLineFinished(JobRecord& j, int line, int lines, double eta_s);
void MarkWaiting(JobRecord& j, const std::string& why);

// 1 to 63 of A-Z a-z 0-9 - _ ., not starting with '.': an id that is safe as a file name.
bool IsSafeJobId(const std::string& id);

class Store {
 public:
  virtual ~Store() = default;
  // Creates what the store needs (folders); an error names the path.
  virtual Status Open() = 0;
  // The job is durable when this returns Ok (then it may be acknowledged).
  virtual Status Accept(const JobRecord& r) = 0;
  struct Recovered {
    std::vector<JobRecord> jobs;       // accepted and not retired, in acceptance order
    std::vector<std::string> skipped;  // journal entries that could not be read, with why
    uint64_t next_order = 0;           // the order of the next accepted job
  };
  virtual Recovered Recover() = 0;
  // The job leaves the journal (it is final, or cancelled before it ran); with r.out_dir set, its
  // final state (id, state, reason) is written into its folder.
  virtual Status Retire(const JobRecord& r) = 0;
  // A retired job of an earlier session (state, reason and out_dir filled), if there is one.
  virtual std::optional<JobRecord> FindRetired(const std::string& id) = 0;
  // The job's result folder.
  virtual std::string JobDir(const std::string& id) const = 0;
  // Attempt `attempt` of the job was interrupted by the instrument (why; the plant's partial
  // sequence result, JSON or empty).
  virtual Status RecordInterruption(const std::string& id, int attempt, const std::string& why, const std::string& result_json) = 0;
  // One finished line of attempt `attempt`: the trace and retrace height rows, m.
  virtual Status PersistLine(const std::string& id, int attempt, int line, const std::vector<double>& trace_m,
                             const std::vector<double>& retrace_m) = 0;
  // The accepted document beside the result files (job.json).
  virtual Status SaveDocument(const std::string& id, const std::string& document) = 0;
  // The result files of a job folder (plain files only, name and bytes) and its summary.json.
  virtual std::vector<std::pair<std::string, std::string>> ResultFiles(const std::string& out_dir) = 0;
  virtual std::string Summary(const std::string& out_dir) = 0;
};

// The store on the file system under one data folder:
//   <data>/queue/<order, 12 digits>-<id>.json   the journal: one file per accepted job,
//                                               {"job_id", "client_id", "order", "job"}, written
//                                               to a temporary name, fsync'd, renamed, folder fsync'd
//   <data>/jobs/<id>/                           the job folder: result files, job.json,
//                                               status.json ({"job_id", "state", "reason"}),
//                                               interrupted-<attempt>.json,
//                                               lines/attempt-<attempt>.jsonl (one finished line
//                                               per row: {"line", "trace_m", "retrace_m"})
std::unique_ptr<Store> MakeFileStore(const std::string& data_dir);

}  // namespace afm::jobs
