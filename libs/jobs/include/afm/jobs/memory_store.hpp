// The Store in memory: the journal entries, tombstones and job folders the file store writes, as
// the same texts (store.hpp's Encode*), in maps; nothing touches the file system. The decisions
// over a store (jobs::Queue: submit, cancel, result, list, recovery) run on it without a data
// folder: the fuzz targets (tests/fuzz) and unit tests. A "restart" is Recover() of the same
// object. set_fail_writes(true) makes every later write refused as a full disk refuses it.
//
// Job folders are <root>/jobs/<id> as names only; what an attempt would write into a staging
// folder is put there with WriteFile. Thread-safe (the command thread and a worker share it).
#pragma once
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "afm/jobs/store.hpp"

namespace afm::jobs {

class MemoryStore final : public Store {
 public:
  explicit MemoryStore(std::string root = "/memory") : root_(std::move(root)) {}

  Status Open() override;
  Status Accept(const JobRecord& r) override;
  Recovered Recover() override;
  Status Retire(const JobRecord& r) override;
  std::optional<JobRecord> FindRetired(const std::string& id) override;
  std::string JobDir(const std::string& id) const override { return root_ + "/jobs/" + id; }
  Status RecordInterruption(const std::string& id, int attempt, const std::string& why, const std::string& result_json) override;
  Status PersistLine(const std::string& id, int attempt, int line, const std::string& row) override;
  std::string Lines(const std::string& id, int attempt) override;
  Result<std::string> StagingDir(const std::string& id, int attempt) override;
  Status PublishResult(const std::string& id, const std::string& staging_dir, const std::string& document) override;
  Status MarkIncomplete(const JobRecord& r, int attempt) override;
  std::vector<std::pair<std::string, std::string>> ResultFiles(const std::string& out_dir) override;
  std::string Summary(const std::string& out_dir) override;

  // A file of a folder (a staging folder's result file, as an attempt writes it).
  Status WriteFile(const std::string& dir, const std::string& name, const std::string& bytes);
  // From now on every write is refused (Status::Io "...: No space left on device"), or again allowed.
  void set_fail_writes(bool fail);
  // The journal's entries (accepted, not retired) and the tombstones.
  size_t journal_size() const;
  size_t tombstones() const;

 private:
  Status Refused(const std::string& what) const;  // under mu_
  std::string root_;
  mutable std::mutex mu_;
  bool fail_writes_ = false;
  std::map<std::string, std::string> journal_;                      // "<order, 12 digits>-<id>" -> entry text
  std::map<std::string, std::string> tombs_;                        // id -> tombstone text
  std::map<std::string, std::map<std::string, std::string>> dirs_;  // folder -> file name -> bytes
  std::map<std::string, std::string> lines_;                        // "<id>/<attempt>" -> persisted lines (jsonl)
};

}  // namespace afm::jobs
