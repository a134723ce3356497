#include "afm/jobs/memory_store.hpp"

#include <algorithm>
#include <cstdio>

#include "afm/core/json_limits.hpp"

namespace afm::jobs {

namespace {
// As the file store reads its journal and tombstones (file_store.cpp).
constexpr JsonLimits kJournalLimits{256u << 20, 128};
constexpr JsonLimits kSmall{1u << 20, 8};

std::string EntryKey(const JobRecord& r) {
  char name[32];
  std::snprintf(name, sizeof(name), "%012llu-", static_cast<unsigned long long>(r.order));
  return name + r.id;
}
}  // namespace

Status MemoryStore::Refused(const std::string& what) const { return Status::Io("cannot write " + what + ": No space left on device"); }

Status MemoryStore::Open() { return Status::Ok(); }

Status MemoryStore::Accept(const JobRecord& r) {
  auto entry = EncodeJournalEntry(r);
  if (!entry.ok()) return entry.status();
  std::lock_guard<std::mutex> l(mu_);
  if (fail_writes_) return Status::Io("the instrument cannot persist the job: " + Refused(root_ + "/queue/" + EntryKey(r)).message());
  journal_[EntryKey(r)] = std::move(*entry);
  return Status::Ok();
}

Store::Recovered MemoryStore::Recover() {
  Recovered out;
  std::lock_guard<std::mutex> l(mu_);
  for (auto it = journal_.begin(); it != journal_.end();) {
    try {
      auto parsed = ParseJsonText(it->second, kJournalLimits, it->first);
      if (!parsed.ok()) throw std::runtime_error(parsed.message());
      JobRecord e = DecodeJournalEntry(*parsed);
      out.next_order = std::max(out.next_order, e.order + 1);
      if (tombs_.count(e.id)) {  // retired, its entry not removed yet
        it = journal_.erase(it);
        continue;
      }
      out.jobs.push_back(std::move(e));
    } catch (const std::exception& ex) {
      out.skipped.push_back(it->first + ": " + ex.what());
    }
    ++it;
  }
  std::stable_sort(out.jobs.begin(), out.jobs.end(), [](const JobRecord& a, const JobRecord& b) { return a.order < b.order; });
  return out;
}

Status MemoryStore::Retire(const JobRecord& r) {
  const std::string tomb = EncodeTombstone(r);
  std::lock_guard<std::mutex> l(mu_);
  if (fail_writes_) return Refused(root_ + "/retired/" + r.id + ".json");
  tombs_[r.id] = tomb;
  if (!r.out_dir.empty()) dirs_[r.out_dir]["status.json"] = EncodeFinalStatus(r);
  journal_.erase(EntryKey(r));
  return Status::Ok();
}

std::optional<JobRecord> MemoryStore::FindRetired(const std::string& id) {
  if (!IsSafeJobId(id)) return std::nullopt;
  std::lock_guard<std::mutex> l(mu_);
  auto it = tombs_.find(id);
  if (it == tombs_.end()) return std::nullopt;
  JobRecord e;
  e.id = id;
  auto t = ParseJsonText(it->second, kSmall, id);
  try {
    if (!t.ok() || !t->is_object()) throw std::runtime_error("not an object");
    DecodeTombstone(*t, &e);
  } catch (const std::exception&) {
    e.state = JobState::kFailed;
    e.reason = "unreadable tombstone " + id;
  }
  return e;
}

Status MemoryStore::RecordInterruption(const std::string& id, int attempt, const std::string& why, const std::string& result_json) {
  return WriteFile(JobDir(id), "interrupted-" + std::to_string(attempt) + ".json", EncodeInterruption(attempt, why, result_json));
}

Status MemoryStore::PersistLine(const std::string& id, int attempt, int line, const std::string& row) {
  std::lock_guard<std::mutex> l(mu_);
  const std::string key = id + "/" + std::to_string(attempt);
  if (fail_writes_) return Refused(JobDir(id) + "/lines/attempt-" + std::to_string(attempt) + ".jsonl");
  if (line == 0) lines_[key].clear();
  lines_[key] += row;
  return Status::Ok();
}

std::string MemoryStore::Lines(const std::string& id, int attempt) {
  std::lock_guard<std::mutex> l(mu_);
  const auto it = lines_.find(id + "/" + std::to_string(attempt));
  return it == lines_.end() ? std::string() : it->second;
}

Result<std::string> MemoryStore::StagingDir(const std::string& id, int attempt) {
  const std::string d = JobDir(id) + "/.staging-" + std::to_string(attempt);
  std::lock_guard<std::mutex> l(mu_);
  if (fail_writes_) return Refused(d);
  dirs_[d].clear();
  return d;
}

Status MemoryStore::PublishResult(const std::string& id, const std::string& staging, const std::string& document) {
  std::string text;
  try {
    text = Json::parse(document).dump(1);
  } catch (const std::exception& e) {
    return Status::InvalidArgument(std::string("job: not JSON: ") + e.what());
  }
  std::lock_guard<std::mutex> l(mu_);
  if (fail_writes_) return Refused(staging + "/job.json");
  auto files = std::move(dirs_[staging]);
  dirs_.erase(staging);
  files["job.json"] = std::move(text);
  auto& d = dirs_[JobDir(id)];
  for (auto& [name, bytes] : files) d[name] = std::move(bytes);
  return Status::Ok();
}

Status MemoryStore::MarkIncomplete(const JobRecord& r, int attempt) {
  std::lock_guard<std::mutex> l(mu_);
  if (fail_writes_) return Refused(JobDir(r.id) + "/incomplete.json");
  const std::string lines = lines_[r.id + "/" + std::to_string(attempt)];
  const long done = std::count(lines.begin(), lines.end(), '\n');
  auto& d = dirs_[JobDir(r.id)];
  d["partial_lines.jsonl"] = lines;
  d["incomplete.json"] = EncodeIncomplete(r, attempt, done);
  return Status::Ok();
}

std::vector<std::pair<std::string, std::string>> MemoryStore::ResultFiles(const std::string& out_dir) {
  std::lock_guard<std::mutex> l(mu_);
  std::vector<std::pair<std::string, std::string>> v;
  if (auto it = dirs_.find(out_dir); it != dirs_.end())
    for (const auto& [name, bytes] : it->second) v.emplace_back(name, bytes);
  return v;
}

std::string MemoryStore::Summary(const std::string& out_dir) {
  std::lock_guard<std::mutex> l(mu_);
  auto it = dirs_.find(out_dir);
  if (it == dirs_.end()) return "";
  auto f = it->second.find("summary.json");
  return f == it->second.end() ? "" : f->second;
}

Status MemoryStore::WriteFile(const std::string& dir, const std::string& name, const std::string& bytes) {
  std::lock_guard<std::mutex> l(mu_);
  if (fail_writes_) return Refused(dir + "/" + name);
  dirs_[dir][name] = bytes;
  return Status::Ok();
}

void MemoryStore::set_fail_writes(bool fail) {
  std::lock_guard<std::mutex> l(mu_);
  fail_writes_ = fail;
}

size_t MemoryStore::journal_size() const {
  std::lock_guard<std::mutex> l(mu_);
  return journal_.size();
}

size_t MemoryStore::tombstones() const {
  std::lock_guard<std::mutex> l(mu_);
  return tombs_.size();
}

std::unique_ptr<Store> MakeMemoryStore(const std::string& root) { return std::make_unique<MemoryStore>(root); }

}  // namespace afm::jobs
