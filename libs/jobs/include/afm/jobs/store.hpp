// Where accepted jobs and their results live, so that nothing accepted is lost by a restart.
// The interface is that of a journal: Accept makes a job durable before it is acknowledged (and
// rewrites its entry when an attempt starts, with the attempt count), Recover gives the accepted
// and unfinished jobs back in acceptance order after a restart, Retire takes a job out of the
// journal and leaves a tombstone behind (id, final state, document hash: a later query finds the
// job, a later submission of the id is compared with it, so an id is never reused), PersistLine
// keeps each finished image line of an attempt as it completes (an interrupted attempt keeps what
// it measured), PublishResult moves complete result files into the job folder (never half files).
// Every write is checked: a refused write (disk full, unwritable folder) is an error naming the
// path and the system's reason.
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
  std::string reason;                   // why it failed / was cancelled, or what it waits for
  std::string out_dir;                  // the job folder once its result files are written
  int line = -1, lines = 0;             // progress: lines finished / of the raster
  double progress = 0;                  // [0, 1]
  double eta_s = -1;                    // estimated time to the end of the raster, s (-1: not known)
  int attempts = 0;                     // attempts started (journalled at each start, so it survives restarts)
  std::string document_hash;            // DocumentHash(document): what a resubmission of the id is compared with
  bool fail_on_interruption = false;    // the job's "interruption": "fail"
  bool resume_on_interruption = false;  // the job's "interruption": "resume" (neither: "restart")
};

// The hash of a job document that tombstones and journal entries keep: 64-bit FNV-1a of the
// compact dump (nlohmann's dump orders object keys, so equal documents hash equal), as
// "fnv1a64:<16 hex digits>".
std::string DocumentHash(const std::string& compact_json);

// 1 to 63 of A-Z a-z 0-9 - _ ., not starting with '.': an id that is safe as a file name.
bool IsSafeJobId(const std::string& id);
// A client id (JobSubmit.client_id: who submitted, kept in the journal and the job list): 1 to 128
// printable ASCII characters without spaces (0x21 to 0x7e).
inline constexpr size_t kMaxClientIdLength = 128;
bool IsValidClientId(const std::string& client);

// The texts both stores keep (the file store's files, the memory store's entries), so that a
// decision tested over the memory store sees the encoding of the file store:
// the journal entry {"job_id", "client_id", "order", "attempts", "lines", "interruption",
// "document_hash", "job"} (InvalidArgument when r.document is not JSON), indented by one;
Result<std::string> EncodeJournalEntry(const JobRecord& r);
// the record of a journal entry's JSON (throws nlohmann's exceptions on a malformed entry: the
// caller skips it with the reason);
JobRecord DecodeJournalEntry(const Json& q);
// the tombstone {"job_id", "state", "reason", "out_dir", "attempts", "document_hash"};
std::string EncodeTombstone(const JobRecord& r);
// the tombstone's fields into *e (state "failed" when missing; throws on a malformed one);
void DecodeTombstone(const Json& t, JobRecord* e);
// the final state in the job folder {"job_id", "state", "reason"};
std::string EncodeFinalStatus(const JobRecord& r);
// interrupted-<attempt>.json {"attempt", "reason", "sequence" (result_json when it is JSON)};
std::string EncodeInterruption(int attempt, const std::string& why, const std::string& result_json);
// one persisted line {"line", "trace_m", "retrace_m"} and its newline; with resume (a job whose
// interruption is "resume", resume.hpp) also "resume": *resume;
std::string EncodeLine(int line, const std::vector<double>& trace_m, const std::vector<double>& retrace_m, const Json* resume = nullptr);
// incomplete.json of a job ended unfinished after `attempt` with lines_done lines persisted.
std::string EncodeIncomplete(const JobRecord& r, int attempt, long lines_done);

class Store {
 public:
  virtual ~Store() = default;
  // Creates what the store needs (folders); an error names the path.
  virtual Status Open() = 0;
  // The job's journal entry is durable when this returns Ok (then it may be acknowledged); called
  // again for the same job (same order) it replaces the entry (attempts, progress of recovery).
  virtual Status Accept(const JobRecord& r) = 0;
  struct Recovered {
    std::vector<JobRecord> jobs;       // accepted and not retired, in acceptance order
    std::vector<std::string> skipped;  // journal entries that could not be read, with why
    uint64_t next_order = 0;           // the order of the next accepted job
  };
  virtual Recovered Recover() = 0;
  // The job leaves the journal (it is final, or cancelled before it ran): its tombstone is written
  // (durable) first, then with r.out_dir set its final state (id, state, reason) into its folder,
  // then the journal entry is removed.
  virtual Status Retire(const JobRecord& r) = 0;
  // A retired job (state, reason, out_dir, document_hash, attempts filled), if there is one.
  virtual std::optional<JobRecord> FindRetired(const std::string& id) = 0;
  // The job's result folder.
  virtual std::string JobDir(const std::string& id) const = 0;
  // Attempt `attempt` of the job was interrupted by the instrument (why; the plant's partial
  // sequence result, JSON or empty).
  virtual Status RecordInterruption(const std::string& id, int attempt, const std::string& why, const std::string& result_json) = 0;
  // One finished line of attempt `attempt` (row: EncodeLine's text, the trace and retrace height
  // rows); on disk (written and fdatasync'd) when this returns Ok. Line 0 starts the file anew.
  virtual Status PersistLine(const std::string& id, int attempt, int line, const std::string& row) = 0;
  // The lines attempt `attempt` persisted (EncodeLine's rows, in order; empty when none).
  virtual std::string Lines(const std::string& id, int attempt) = 0;
  // An empty folder for the result files of attempt `attempt` (on the job folder's file system).
  virtual Result<std::string> StagingDir(const std::string& id, int attempt) = 0;
  // The files of staging_dir and the accepted document (job.json) into the job folder: each one
  // synced, renamed over its name, the folder synced; staging_dir is removed. On an error the job
  // folder holds each file either complete or as before.
  virtual Status PublishResult(const std::string& id, const std::string& staging_dir, const std::string& document) = 0;
  // The job ends without its result after attempt `attempt` was interrupted: incomplete.json
  // ({"job_id", "complete": false, "attempt", "lines_done", "lines", "reason", "lines_file"}) and
  // the attempt's persisted lines as partial_lines.jsonl go into the job folder (plain files: a
  // JobResult carries them).
  virtual Status MarkIncomplete(const JobRecord& r, int attempt) = 0;
  // The result files of a job folder (plain files only, name and bytes) and its summary.json.
  virtual std::vector<std::pair<std::string, std::string>> ResultFiles(const std::string& out_dir) = 0;
  virtual std::string Summary(const std::string& out_dir) = 0;
  // Bytes the store's files take (the data folder's regular files; refreshed at most every 10 s,
  // so a submit does not walk the folder each time); 0 for a store without files.
  virtual uint64_t UsedBytes() { return 0; }
};

// The store on the file system under one data folder:
//   <data>/queue/<order, 12 digits>-<id>.json   the journal: one file per accepted job,
//                                               {"job_id", "client_id", "order", "attempts",
//                                               "lines", "interruption", "document_hash", "job"},
//                                               written to a temporary name, fsync'd, renamed,
//                                               folder fsync'd
//   <data>/retired/<id>.json                    the tombstone of a retired job: {"job_id", "state",
//                                               "reason", "out_dir", "attempts", "document_hash"}
//                                               (durable like the journal)
//   <data>/jobs/<id>/                           the job folder: result files, job.json,
//                                               status.json ({"job_id", "state", "reason"}),
//                                               interrupted-<attempt>.json, incomplete.json and
//                                               partial_lines.jsonl (a job ended unfinished),
//                                               lines/attempt-<attempt>.jsonl (one finished line
//                                               per row: {"line", "trace_m", "retrace_m"})
std::unique_ptr<Store> MakeFileStore(const std::string& data_dir);

// The store in memory (memory_store.hpp): the same texts, nothing on disk.
std::unique_ptr<Store> MakeMemoryStore(const std::string& root = "/memory");

}  // namespace afm::jobs
