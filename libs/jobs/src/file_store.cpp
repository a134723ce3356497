#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <stdexcept>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

#include "afm/core/json_limits.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/jobs/store.hpp"
#include "afm/jobs/wire.hpp"

namespace afm::jobs {

namespace {

// A journal file: the accepted document (AdmissionOptions::json, at most kJobJsonCeiling) wrapped
// in one object and indented (one indent per level and line: far below 128x the ceiling).
constexpr JsonLimits kJournalLimits{256u << 20, 128};
static_assert(kJournalLimits.max_bytes >= 64 * kJobJsonCeiling.max_bytes && kJournalLimits.max_depth > kJobJsonCeiling.max_depth);
std::string Why() { return std::strerror(errno); }

bool MakeDirs(const std::string& d) {
  std::string cur;
  std::stringstream ss(d);
  std::string part;
  if (!d.empty() && d[0] == '/') cur = "/";
  while (std::getline(ss, part, '/')) {
    if (part.empty()) continue;
    cur += part + "/";
    mkdir(cur.c_str(), 0755);
  }
  struct stat st;
  return stat(d.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::vector<std::string> ListDir(const std::string& d) {
  std::vector<std::string> v;
  if (DIR* dir = opendir(d.c_str())) {
    while (dirent* e = readdir(dir))
      if (e->d_name[0] != '.') v.push_back(e->d_name);
    closedir(dir);
  }
  std::sort(v.begin(), v.end());
  return v;
}

std::string ReadFile(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

bool Exists(const std::string& p) {
  struct stat st;
  return stat(p.c_str(), &st) == 0;
}

// All of data to fd (false with errno set).
bool WriteAll(int fd, const std::string& data) {
  size_t off = 0;
  while (off < data.size()) {
    const ssize_t n = ::write(fd, data.data() + off, data.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    off += static_cast<size_t>(n);
  }
  return true;
}

// fsync of a file or a folder.
Status SyncPath(const std::string& p) {
  const int fd = open(p.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status::Io("cannot open " + p + " to sync it: " + Why());
  const bool ok = fsync(fd) == 0;
  const std::string why = ok ? "" : Why();
  close(fd);
  return ok ? Status::Ok() : Status::Io("cannot sync " + p + ": " + why);
}

std::string FolderOf(const std::string& p) { return p.substr(0, p.find_last_of('/')); }

// Written to <p>.tmp, synced, renamed over p, its folder synced: p is the old file or the whole
// new one, also after a crash. A failed write leaves no temporary file.
Status WriteFileAtomic(const std::string& p, const std::string& data) {
  const std::string tmp = p + ".tmp";
  const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Status::Io("cannot write " + tmp + ": " + Why());
  const bool ok = WriteAll(fd, data) && fsync(fd) == 0;
  const std::string why = ok ? "" : Why();
  if (close(fd) != 0 && ok) {
    const std::string cwhy = Why();
    unlink(tmp.c_str());
    return Status::Io("cannot write " + tmp + ": " + cwhy);
  }
  if (!ok) {
    unlink(tmp.c_str());
    return Status::Io("cannot write " + tmp + ": " + why);
  }
  if (std::rename(tmp.c_str(), p.c_str()) != 0) {
    const std::string rwhy = Why();
    unlink(tmp.c_str());
    return Status::Io("cannot rename " + tmp + " to " + p + ": " + rwhy);
  }
  return SyncPath(FolderOf(p));
}

class FileStore final : public Store {
 public:
  explicit FileStore(std::string data) : data_(std::move(data)) {}

  Status Open() override {
    for (const char* sub : {"/queue", "/jobs", "/retired"})
      if (!MakeDirs(data_ + sub)) return Status::Io("data directory " + data_ + sub + " cannot be created");
    return Status::Ok();
  }

  Status Accept(const JobRecord& r) override {
    auto entry = EncodeJournalEntry(r);
    if (!entry.ok()) return entry.status();
    if (auto st = WriteFileAtomic(JournalPath(r), *entry); !st.ok())
      return Status::Io("the instrument cannot persist the job: " + st.message());
    return Status::Ok();
  }

  Recovered Recover() override {
    Recovered out;
    for (const auto& f : ListDir(data_ + "/queue")) {
      if (f.size() < 6 || f.substr(f.size() - 5) != ".json") continue;
      try {
        // Bounded like the submission (the journal wraps the document in one more level); a file
        // over the limits, e.g. written by an older version, is skipped, never parsed.
        auto text = ReadRegularFile(data_ + "/queue/" + f, kJournalLimits.max_bytes, "");
        if (!text.ok()) throw std::runtime_error(text.message());
        auto parsed = ParseJsonText(*text, kJournalLimits, f);
        if (!parsed.ok()) throw std::runtime_error(parsed.message());
        const Json& q = *parsed;
        JobRecord e = DecodeJournalEntry(q);
        out.next_order = std::max(out.next_order, e.order + 1);
        if (IsSafeJobId(e.id) && Exists(TombPath(e.id))) {
          // Retired, but the process stopped before the entry was removed.
          std::remove((data_ + "/queue/" + f).c_str());
          continue;
        }
        out.jobs.push_back(std::move(e));
      } catch (const std::exception& ex) {
        out.skipped.push_back(f + ": " + ex.what());
      }
    }
    std::stable_sort(out.jobs.begin(), out.jobs.end(), [](const JobRecord& a, const JobRecord& b) { return a.order < b.order; });
    return out;
  }

  Status Retire(const JobRecord& r) override {
    if (auto st = WriteFileAtomic(TombPath(r.id), EncodeTombstone(r)); !st.ok()) return st;
    if (!r.out_dir.empty()) AFM_RETURN_IF_ERROR(WriteFileAtomic(r.out_dir + "/status.json", EncodeFinalStatus(r)));
    const std::string j = JournalPath(r);
    if (unlink(j.c_str()) != 0 && errno != ENOENT) return Status::Io("cannot remove " + j + ": " + Why());
    return SyncPath(data_ + "/queue");
  }

  std::optional<JobRecord> FindRetired(const std::string& id) override {
    if (!IsSafeJobId(id)) return std::nullopt;
    JobRecord e;
    e.id = id;
    e.state = JobState::kDone;
    // Both files are small and ours; read as regular files with a size and depth bound all the same.
    constexpr JsonLimits kSmall{1u << 20, 8};
    auto tomb = ReadRegularFile(TombPath(id), kSmall.max_bytes, "");
    if (tomb.ok() && !tomb->empty()) {
      auto t = ParseJsonText(*tomb, kSmall, TombPath(id));
      if (!t.ok() || !t->is_object()) {
        e.state = JobState::kFailed;
        e.reason = "unreadable tombstone " + TombPath(id);
        return e;
      }
      try {
        DecodeTombstone(*t, &e);
      } catch (const std::exception&) {
        e.state = JobState::kFailed;
        e.reason = "unreadable tombstone " + TombPath(id);
      }
      return e;
    }
    // A data folder of a version without tombstones: the job folder's status.
    const std::string dir = JobDir(id);
    auto text = ReadRegularFile(dir + "/status.json", kSmall.max_bytes, "");
    if (!text.ok() || text->empty()) return std::nullopt;
    e.out_dir = dir;
    auto st = ParseJsonText(*text, kSmall, "status.json");
    try {
      if (st.ok() && st->is_object()) {
        FromWire(st->value("state", std::string("done")), &e.state);
        e.reason = st->value("reason", std::string());
      }
    } catch (const std::exception&) {
      e.state = JobState::kDone;
    }
    return e;
  }

  std::string JobDir(const std::string& id) const override { return data_ + "/jobs/" + id; }

  Status RecordInterruption(const std::string& id, int attempt, const std::string& why, const std::string& result_json) override {
    const std::string d = JobDir(id);
    if (!MakeDirs(d)) return Status::Io("cannot create " + d);
    return WriteFileAtomic(d + "/interrupted-" + std::to_string(attempt) + ".json", EncodeInterruption(attempt, why, result_json));
  }

  Status PersistLine(const std::string& id, int attempt, int line, const std::string& row) override {
    const std::string d = JobDir(id) + "/lines";
    if (!MakeDirs(d)) return Status::Io("cannot create " + d + ": " + Why());
    const std::string p = LinesPath(id, attempt);
    const int fd = open(p.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | (line == 0 ? O_TRUNC : 0), 0644);
    if (fd < 0) return Status::Io("cannot write " + p + ": " + Why());
    const bool ok = WriteAll(fd, row) && fdatasync(fd) == 0;
    const std::string why = ok ? "" : Why();
    const bool closed = close(fd) == 0;
    if (!ok || !closed) return Status::Io("cannot write line " + std::to_string(line) + " to " + p + ": " + (ok ? Why() : why));
    return line == 0 ? SyncPath(d) : Status::Ok();
  }

  std::string Lines(const std::string& id, int attempt) override { return ReadFile(LinesPath(id, attempt)); }

  Result<std::string> StagingDir(const std::string& id, int attempt) override {
    const std::string d = JobDir(id) + "/.staging-" + std::to_string(attempt);
    std::error_code ec;
    std::filesystem::remove_all(d, ec);
    if (!MakeDirs(d)) return Status::Io("cannot create " + d + ": " + Why());
    return d;
  }

  Status PublishResult(const std::string& id, const std::string& staging, const std::string& document) override {
    auto doc = ParseJsonText(document, kJobJsonCeiling, "job");
    if (!doc.ok()) return doc.status();
    AFM_RETURN_IF_ERROR(WriteFileAtomic(staging + "/job.json", doc->dump(1)));
    const std::string d = JobDir(id);
    for (const auto& f : ListDir(staging)) {
      AFM_RETURN_IF_ERROR(SyncPath(staging + "/" + f));
      if (std::rename((staging + "/" + f).c_str(), (d + "/" + f).c_str()) != 0)
        return Status::Io("cannot rename " + staging + "/" + f + " into " + d + ": " + Why());
    }
    AFM_RETURN_IF_ERROR(SyncPath(d));
    if (rmdir(staging.c_str()) != 0) return Status::Io("cannot remove " + staging + ": " + Why());
    return Status::Ok();
  }

  Status MarkIncomplete(const JobRecord& r, int attempt) override {
    const std::string d = JobDir(r.id);
    if (!MakeDirs(d)) return Status::Io("cannot create " + d + ": " + Why());
    const std::string lines = ReadFile(LinesPath(r.id, attempt));
    const long done = std::count(lines.begin(), lines.end(), '\n');
    AFM_RETURN_IF_ERROR(WriteFileAtomic(d + "/partial_lines.jsonl", lines));
    return WriteFileAtomic(d + "/incomplete.json", EncodeIncomplete(r, attempt, done));
  }

  std::vector<std::pair<std::string, std::string>> ResultFiles(const std::string& out_dir) override {
    std::vector<std::pair<std::string, std::string>> v;
    for (const auto& f : ListDir(out_dir)) {
      // Plain files only: the recording (recording/, possibly hundreds of MB) and the persisted
      // lines stay on the instrument machine under out_dir.
      struct stat st;
      if (stat((out_dir + "/" + f).c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
      v.emplace_back(f, ReadFile(out_dir + "/" + f));
    }
    return v;
  }

  std::string Summary(const std::string& out_dir) override { return ReadFile(out_dir + "/summary.json"); }

 private:
  std::string JournalPath(const JobRecord& r) const {
    char name[32];
    std::snprintf(name, sizeof(name), "%012llu-", static_cast<unsigned long long>(r.order));
    return data_ + "/queue/" + name + r.id + ".json";
  }
  std::string TombPath(const std::string& id) const { return data_ + "/retired/" + id + ".json"; }
  std::string LinesPath(const std::string& id, int attempt) const {
    return JobDir(id) + "/lines/attempt-" + std::to_string(attempt) + ".jsonl";
  }
  uint64_t UsedBytes() override {
    std::lock_guard<std::mutex> l(used_mu_);
    const auto now = std::chrono::steady_clock::now();
    if (used_at_ && now - *used_at_ < std::chrono::seconds(10)) return used_;
    namespace fs = std::filesystem;
    std::error_code ec;
    uint64_t sum = 0;
    for (fs::recursive_directory_iterator it(data_, fs::directory_options::skip_permission_denied, ec), end; !ec && it != end;
         it.increment(ec)) {
      std::error_code e2;
      if (it->is_regular_file(e2)) sum += it->file_size(e2);
    }
    used_ = sum;
    used_at_ = now;
    return used_;
  }

  std::string data_;
  std::mutex used_mu_;
  uint64_t used_ = 0;
  std::optional<std::chrono::steady_clock::time_point> used_at_;
};

}  // namespace

std::unique_ptr<Store> MakeFileStore(const std::string& data_dir) { return std::make_unique<FileStore>(data_dir); }

}  // namespace afm::jobs
