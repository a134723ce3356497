#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <stdexcept>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "afm/core/json_limits.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/jobs/store.hpp"
#include "afm/jobs/wire.hpp"

namespace afm::jobs {

bool IsSafeJobId(const std::string& id) { return IsSafeId(id); }

void MarkRasterStarted(JobRecord& j) {
  j.state = JobState::kScanning;
  j.line = 0;
}
void MarkRetracting(JobRecord& j) { j.state = JobState::kRetracting; }
void MarkLineFinished(JobRecord& j, int line, int lines, double eta_s) {
  j.state = JobState::kScanning;
  j.line = line + 1;
  j.progress = static_cast<double>(line + 1) / lines;
  j.eta_s = eta_s;
}
void MarkWaiting(JobRecord& j, const std::string& why) {
  j.state = JobState::kQueued;
  j.reason = why;
}

namespace {

// A journal file: the accepted document (AdmissionOptions::json, at most 1 MiB and depth 64 by
// default) wrapped in one object and indented.
constexpr JsonLimits kJournalLimits{256u << 20, 128};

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

bool SyncPath(const std::string& p) {
  const int fd = open(p.c_str(), O_RDONLY);
  if (fd < 0) return false;
  const bool ok = fsync(fd) == 0;
  close(fd);
  return ok;
}

// Written to <p>.tmp, then renamed; durable: the file and its folder synced.
bool WriteFileAtomic(const std::string& p, const std::string& data, bool durable) {
  const std::string tmp = p + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) return false;
    f << data;
    f.flush();
    if (!f) return false;
  }
  if (durable && !SyncPath(tmp)) return false;
  if (std::rename(tmp.c_str(), p.c_str()) != 0) return false;
  return !durable || SyncPath(p.substr(0, p.find_last_of('/')));
}

class FileStore final : public Store {
 public:
  explicit FileStore(std::string data) : data_(std::move(data)) {}

  Status Open() override {
    if (!MakeDirs(data_ + "/queue") || !MakeDirs(data_ + "/jobs")) return Status::Io("data directory " + data_ + " cannot be created");
    return Status::Ok();
  }

  Status Accept(const JobRecord& r) override {
    Json doc;
    try {
      doc = Json::parse(r.document);
    } catch (const std::exception& e) {
      return Status::InvalidArgument(std::string("job: not JSON: ") + e.what());
    }
    const Json q = {{"job_id", r.id}, {"client_id", r.client}, {"order", r.order}, {"job", doc}};
    if (!WriteFileAtomic(JournalPath(r), q.dump(1), true)) return Status::Io("the instrument cannot persist the job (" + data_ + "/queue)");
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
        JobRecord e;
        e.id = q.at("job_id").get<std::string>();
        e.client = q.value("client_id", std::string());
        e.document = q.at("job").dump();
        e.order = q.value("order", uint64_t{0});
        out.next_order = std::max(out.next_order, e.order + 1);
        out.jobs.push_back(std::move(e));
      } catch (const std::exception& ex) {
        out.skipped.push_back(f + ": " + ex.what());
      }
    }
    std::stable_sort(out.jobs.begin(), out.jobs.end(), [](const JobRecord& a, const JobRecord& b) { return a.order < b.order; });
    return out;
  }

  Status Retire(const JobRecord& r) override {
    std::remove(JournalPath(r).c_str());
    // The tombstone: every retired job leaves its final state in its folder (also one that failed
    // or was cancelled before it wrote results: "results" false), so a query or a submission of
    // the same id finds it after the queue forgot the job or the service restarted.
    const std::string dir = r.out_dir.empty() ? JobDir(r.id) : r.out_dir;
    if (!MakeDirs(dir)) return Status::Io("cannot create " + dir);
    const Json st = {{"job_id", r.id}, {"state", ToWire(r.state)}, {"reason", r.reason}, {"results", !r.out_dir.empty()}};
    if (!WriteFileAtomic(dir + "/status.json", st.dump(1), false)) return Status::Io("cannot write " + dir + "/status.json");
    return Status::Ok();
  }

  std::optional<JobRecord> FindRetired(const std::string& id) override {
    if (!IsSafeJobId(id)) return std::nullopt;
    const std::string dir = JobDir(id);
    auto text = ReadRegularFile(dir + "/status.json", 1u << 20, "");
    if (!text.ok() || text->empty()) return std::nullopt;
    JobRecord e;
    e.id = id;
    e.state = JobState::kDone;
    e.out_dir = dir;
    auto st = ParseJsonText(*text, JsonLimits{1u << 20, 4}, "status.json");
    try {
      if (st.ok() && st->is_object()) {
        FromWire(st->value("state", std::string("done")), &e.state);
        e.reason = st->value("reason", std::string());
        if (!st->value("results", true)) e.out_dir.clear();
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
    Json j = {{"attempt", attempt}, {"reason", why}};
    if (!result_json.empty()) {
      if (auto seq = ParseJsonText(result_json, JsonLimits{16u << 20, 64}, "sequence"); seq.ok()) j["sequence"] = std::move(*seq);
    }
    if (!WriteFileAtomic(d + "/interrupted-" + std::to_string(attempt) + ".json", j.dump(1), false))
      return Status::Io("cannot write " + d + "/interrupted-" + std::to_string(attempt) + ".json");
    return Status::Ok();
  }

  Status PersistLine(const std::string& id, int attempt, int line, const std::vector<double>& trace_m,
                     const std::vector<double>& retrace_m) override {
    const std::string d = JobDir(id) + "/lines";
    if (!MakeDirs(d)) return Status::Io("cannot create " + d);
    const std::string p = d + "/attempt-" + std::to_string(attempt) + ".jsonl";
    std::ofstream f(p, line == 0 ? std::ios::trunc : std::ios::app);
    f << Json({{"line", line}, {"trace_m", trace_m}, {"retrace_m", retrace_m}}).dump() << "\n";
    f.flush();
    if (!f) return Status::Io("cannot write " + p);
    return Status::Ok();
  }

  Status SaveDocument(const std::string& id, const std::string& document) override {
    std::string text;
    try {
      text = Json::parse(document).dump(1);
    } catch (const std::exception& e) {
      return Status::InvalidArgument(std::string("job: not JSON: ") + e.what());
    }
    if (!WriteFileAtomic(JobDir(id) + "/job.json", text, false)) return Status::Io("cannot write " + JobDir(id) + "/job.json");
    return Status::Ok();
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
  std::string data_;
};

}  // namespace

std::unique_ptr<Store> MakeFileStore(const std::string& data_dir) { return std::make_unique<FileStore>(data_dir); }

}  // namespace afm::jobs
