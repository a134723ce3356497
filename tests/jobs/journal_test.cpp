// "Nothing accepted is lost", without processes: idempotent submission and ids never reused
// across restarts (tombstones with the document's hash), attempt counts and every journalled
// field across a restart, finished lines on disk before they are handed out, an interrupted job's
// lines marked incomplete, refused writes (a real ENOSPC from /dev/full, a folder that cannot be
// created) ending the attempt as a retryable storage interruption, and a result query of a job
// not finished yet.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "afm/jobs/attempt.hpp"
#include "afm/jobs/queue.hpp"
#include "afm/jobs/retry.hpp"
#include "job_fixtures.hpp"

using namespace afm;
using namespace afm::jobs;
using namespace afm::jobs::test_support;
namespace fs = std::filesystem;

namespace {

std::vector<Json> Rows(const std::string& jsonl) {
  std::istringstream in(jsonl);
  std::vector<Json> rows;
  for (std::string row; std::getline(in, row);) rows.push_back(Json::parse(row));
  return rows;
}

// The job of TinyJob(lines) run by the plant's side into record blocks (and its sequence result).
struct PlantRun {
  explicit PlantRun(int lines) : text(TinyJob(lines)), packer("run-1") {
    auto j = scan::Job::FromJson(Json::parse(text), "job");
    EXPECT_TRUE(j.ok()) << j.message();
    job = *j;
    auto s = scan::Configure(job);
    EXPECT_TRUE(s.ok()) << s.message();
    scan::SequenceOptions so;
    so.observer = &packer;
    auto q = scan::RunSequence(*s, so);
    EXPECT_TRUE(q.ok()) << q.message();
    result_json = q->ToJson().dump();
  }
  std::string text;
  scan::Job job;
  BlockPacker packer;
  std::string result_json;
};

// A file store whose staging folder for result files holds summary.json as a link to /dev/full:
// the kernel refuses its write with ENOSPC, as a full disk does.
class FullDiskStore final : public Store {
 public:
  explicit FullDiskStore(const std::string& data) : s_(MakeFileStore(data)) {}
  Status Open() override { return s_->Open(); }
  Status Accept(const JobRecord& r) override { return s_->Accept(r); }
  Recovered Recover() override { return s_->Recover(); }
  Status Retire(const JobRecord& r) override { return s_->Retire(r); }
  std::optional<JobRecord> FindRetired(const std::string& id) override { return s_->FindRetired(id); }
  std::string JobDir(const std::string& id) const override { return s_->JobDir(id); }
  Status RecordInterruption(const std::string& id, int attempt, const std::string& why, const std::string& result_json) override {
    return s_->RecordInterruption(id, attempt, why, result_json);
  }
  Status PersistLine(const std::string& id, int attempt, int line, const std::string& row) override {
    return s_->PersistLine(id, attempt, line, row);
  }
  std::string Lines(const std::string& id, int attempt) override { return s_->Lines(id, attempt); }
  Result<std::string> StagingDir(const std::string& id, int attempt) override {
    auto d = s_->StagingDir(id, attempt);
    if (d.ok()) fs::create_symlink("/dev/full", *d + "/summary.json");
    return d;
  }
  Status PublishResult(const std::string& id, const std::string& staging, const std::string& document) override {
    return s_->PublishResult(id, staging, document);
  }
  Status MarkIncomplete(const JobRecord& r, int attempt) override { return s_->MarkIncomplete(r, attempt); }
  std::vector<std::pair<std::string, std::string>> ResultFiles(const std::string& out_dir) override { return s_->ResultFiles(out_dir); }
  std::string Summary(const std::string& out_dir) override { return s_->Summary(out_dir); }

 private:
  std::unique_ptr<Store> s_;
};

}  // namespace

TEST(JobsJournal, TheSameIdWithTheSameDocumentGetsTheSameAnswerAnotherDocumentIsRefused) {
  auto store = MakeFileStore(TempDir("idem"));
  ASSERT_TRUE(store->Open().ok());
  Queue q(store.get());
  ASSERT_TRUE(q.Submit("a", "c1", TinyJob()).accepted);
  const auto first = q.Submit("b", "c1", TinyJob(3));
  ASSERT_TRUE(first.accepted);
  EXPECT_FALSE(first.duplicate);
  // The same document with its keys in another order and other white space is the same document.
  const Json doc = Json::parse(TinyJob(3));
  std::string reordered = "{";
  for (auto it = doc.rbegin(); it != doc.rend(); ++it)
    reordered += (reordered.size() > 1 ? ",\n  \"" : "\"") + it.key() + "\": " + it->dump();
  reordered += "}";
  ASSERT_NE(reordered.substr(0, 12), doc.dump().substr(0, 12));  // not the canonical text
  const auto again = q.Submit("b", "c2", reordered);
  ASSERT_TRUE(again.accepted) << again.reason;
  EXPECT_TRUE(again.duplicate);
  EXPECT_EQ(again.position, first.position);
  EXPECT_EQ(again.record.order, first.record.order);
  EXPECT_EQ(again.record.client, "c1");  // the job of the first submission
  EXPECT_NE(again.reason.find("already accepted"), std::string::npos) << again.reason;
  EXPECT_EQ(q.List("").size(), 2u);  // nothing new queued
  const auto other = q.Submit("b", "c1", TinyJob(4));
  EXPECT_FALSE(other.accepted);
  EXPECT_NE(other.reason.find("job_id: 'b'"), std::string::npos) << other.reason;
  EXPECT_NE(other.reason.find("different document"), std::string::npos) << other.reason;
  // While it runs, and once it is final: still the same job, position 0.
  ASSERT_EQ(*q.StartNext(), "a");
  EXPECT_EQ(q.Submit("b", "c1", TinyJob(3)).position, 1u);
  EXPECT_EQ(q.Submit("a", "c1", TinyJob()).position, 0u);
  q.Finish("a", JobState::kDone, "");
  const auto done = q.Submit("a", "c9", TinyJob());
  EXPECT_TRUE(done.accepted && done.duplicate);
  EXPECT_EQ(done.record.state, JobState::kDone);
}

TEST(JobsJournal, AnIdIsNeverReusedAcrossRestarts) {
  const std::string data = TempDir("reuse");
  {
    auto store = MakeFileStore(data);
    ASSERT_TRUE(store->Open().ok());
    Queue q(store.get());
    ASSERT_TRUE(q.Submit("done", "c", TinyJob(2)).accepted);
    ASSERT_TRUE(q.Submit("cancelled", "c", TinyJob(3)).accepted);
    ASSERT_EQ(*q.StartNext(), "done");
    q.Finish("done", JobState::kDone, "");
    EXPECT_EQ(q.Cancel("cancelled").action, Queue::CancelAction::kCancelledQueued);
  }
  auto store = MakeFileStore(data);
  ASSERT_TRUE(store->Open().ok());
  Queue q(store.get());
  EXPECT_TRUE(q.Recover().jobs.empty());
  for (const auto& [id, lines] : {std::pair<std::string, int>{"done", 2}, {"cancelled", 3}}) {
    const auto same = q.Submit(id, "c2", TinyJob(lines));
    EXPECT_TRUE(same.accepted && same.duplicate) << id << ": " << same.reason;
    EXPECT_TRUE(IsFinal(same.record.state)) << id;
    const auto other = q.Submit(id, "c2", TinyJob(lines + 5));
    EXPECT_FALSE(other.accepted) << id;
    EXPECT_NE(other.reason.find("different document"), std::string::npos) << other.reason;
  }
  EXPECT_EQ(q.Find("cancelled")->state, JobState::kCancelled);
  EXPECT_FALSE(q.StartNext().has_value());  // nothing ran again
  // The tombstone keeps the id and the document's hash.
  const Json tomb = Json::parse(Slurp(data + "/retired/done.json"));
  EXPECT_EQ(tomb["document_hash"], DocumentHash(Json::parse(TinyJob(2)).dump()));
  EXPECT_EQ(tomb["state"], "done");
}

TEST(JobsJournal, DocumentHashIsFnv1aOfTheCompactDump) {
  // FNV-1a 64 of "" is the offset basis; of "a" the published test vector af63dc4c8601ec8c.
  EXPECT_EQ(DocumentHash(""), "fnv1a64:cbf29ce484222325");
  EXPECT_EQ(DocumentHash("a"), "fnv1a64:af63dc4c8601ec8c");
  EXPECT_NE(DocumentHash(TinyJob(2)), DocumentHash(TinyJob(3)));
}

TEST(JobsJournal, AttemptCountsAndEveryJournalledFieldSurviveARestart) {
  const std::string data = TempDir("fields");
  Json failing = Json::parse(TinyJob(5));
  failing["interruption"] = "fail";
  {
    auto store = MakeFileStore(data);
    ASSERT_TRUE(store->Open().ok());
    Queue q(store.get());
    ASSERT_TRUE(q.Submit("x", "client-7", failing.dump()).accepted);
    ASSERT_TRUE(q.Submit("y", "client-8", TinyJob(2)).accepted);
    ASSERT_EQ(*q.StartNext(), "x");
    int attempt = 0;
    ASSERT_TRUE(q.BeginAttempt("x", &attempt).ok());
    EXPECT_EQ(attempt, 1);
    ASSERT_TRUE(q.BeginAttempt("x", &attempt).ok());
    EXPECT_EQ(attempt, 2);
  }  // afm-scan stops during attempt 2 of x
  auto store = MakeFileStore(data);
  ASSERT_TRUE(store->Open().ok());
  Queue q(store.get());
  const auto rec = q.Recover();
  ASSERT_EQ(rec.jobs.size(), 2u);
  const JobRecord& x = rec.jobs[0];
  EXPECT_EQ(x.id, "x");  // journal order
  EXPECT_EQ(x.client, "client-7");
  EXPECT_EQ(x.order, 0u);
  EXPECT_EQ(x.attempts, 2);
  EXPECT_EQ(x.lines, 5);
  EXPECT_TRUE(x.fail_on_interruption);
  EXPECT_EQ(x.document, failing.dump());
  EXPECT_EQ(x.document_hash, DocumentHash(failing.dump()));
  EXPECT_EQ(rec.jobs[1].id, "y");
  EXPECT_EQ(rec.jobs[1].attempts, 0);
  EXPECT_FALSE(rec.jobs[1].fail_on_interruption);
  EXPECT_NE(q.Find("x")->reason.find("after 2 attempt"), std::string::npos) << q.Find("x")->reason;
  // The next attempt is the third; the policy counts the stopped ones.
  ASSERT_EQ(*q.StartNext(), "x");
  int attempt = 0;
  ASSERT_TRUE(q.BeginAttempt("x", &attempt).ok());
  EXPECT_EQ(attempt, 3);
  RetryPolicy p{RetryOptions()};
  EXPECT_FALSE(p.FailureAfter(2, Fault::kScanRestarted, "afm-scan stopped", false).has_value());
  EXPECT_TRUE(p.FailureAfter(4, Fault::kScanRestarted, "afm-scan stopped", false).has_value());  // max_attempts
  const auto fail = p.FailureAfter(1, Fault::kControllerLost, "controller silent", true);
  ASSERT_TRUE(fail.has_value());
  EXPECT_NE(fail->find("interruption: fail"), std::string::npos) << *fail;
}

TEST(JobsJournal, ATombstoneWrittenBeforeAStopRetiresTheJournalEntryAtRecovery) {
  const std::string data = TempDir("tomb");
  auto store = MakeFileStore(data);
  ASSERT_TRUE(store->Open().ok());
  Queue q(store.get());
  ASSERT_TRUE(q.Submit("z", "c", TinyJob()).accepted);
  const std::string entry = data + "/queue/000000000000-z.json";
  const std::string saved = Slurp(entry);
  ASSERT_FALSE(saved.empty());
  ASSERT_EQ(*q.StartNext(), "z");
  q.Finish("z", JobState::kFailed, "x");
  EXPECT_FALSE(fs::exists(entry));
  std::ofstream(entry) << saved;  // as if afm-scan stopped between the tombstone and the removal
  EXPECT_TRUE(MakeFileStore(data)->Recover().jobs.empty());
  EXPECT_FALSE(fs::exists(entry));
}

TEST(JobsJournal, AnInterruptedAttemptKeepsItsFinishedLinesOnDiskMarkedIncomplete) {
  PlantRun run(6);
  auto store = MakeFileStore(TempDir("partial"));
  ASSERT_TRUE(store->Open().ok());
  Queue q(store.get());
  ASSERT_TRUE(q.Submit("p", "c", run.text).accepted);
  ASSERT_EQ(*q.StartNext(), "p");
  int attempt = 0;
  ASSERT_TRUE(q.BeginAttempt("p", &attempt).ok());
  Collect out;
  Attempt a(run.job, "run-1", store->JobDir("p"), RetryOptions(), 64, &out, 0.0, {store.get(), "p", attempt});
  // The plant streams until 3 lines are finished, then loses the controller (Z retracted).
  for (const auto& b : run.packer.blocks) {
    if (out.lines.size() >= 3) break;
    ASSERT_TRUE(a.OnBlock(b, 1.0));
  }
  ASSERT_EQ(out.lines.size(), 3u);
  a.OnPlantStatus(PlantRunState::kFailed, Fault::kControllerLost, "controller silent", "", 2.0);
  ASSERT_TRUE(a.over());
  const auto c = a.Conclude(false, store.get(), "p", run.text);
  ASSERT_TRUE(c.interrupted);
  EXPECT_EQ(c.fault, Fault::kControllerLost);
  EXPECT_FALSE(c.outputs_written);
  // Every line handed out (the ImageLines of DDS) is on disk, the same numbers.
  const auto rows = Rows(Slurp(store->JobDir("p") + "/lines/attempt-1.jsonl"));
  ASSERT_EQ(rows.size(), out.lines.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i]["line"].get<int>(), out.lines[i]);
    EXPECT_EQ(rows[i]["trace_m"].get<std::vector<double>>(), out.rows[i]);
  }
  // The job ends failed ("interruption": "fail" or retries exhausted): marked incomplete, the
  // lines beside it as plain files of its folder (a JobResult carries them).
  const JobRecord done = q.Finish("p", JobState::kFailed, "interrupted", attempt);
  EXPECT_EQ(done.out_dir, store->JobDir("p"));
  const Json inc = Json::parse(Slurp(done.out_dir + "/incomplete.json"));
  EXPECT_FALSE(inc["complete"].get<bool>());
  EXPECT_EQ(inc["lines_done"].get<int>(), 3);
  EXPECT_EQ(inc["lines"].get<int>(), 6);
  EXPECT_EQ(inc["attempt"].get<int>(), 1);
  EXPECT_EQ(Rows(Slurp(done.out_dir + "/partial_lines.jsonl")).size(), 3u);
  std::vector<std::string> names;
  for (const auto& [name, bytes] : store->ResultFiles(done.out_dir)) names.push_back(name);
  EXPECT_NE(std::find(names.begin(), names.end(), "incomplete.json"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "partial_lines.jsonl"), names.end());
}

TEST(JobsJournal, ALineTheDiskRefusesEndsTheAttemptAsARetryableStorageInterruption) {
  PlantRun run(4);
  auto store = MakeFileStore(TempDir("full-line"));
  ASSERT_TRUE(store->Open().ok());
  // Attempt 2's lines file is /dev/full: its writes fail with ENOSPC.
  fs::create_directories(store->JobDir("f") + "/lines");
  fs::create_symlink("/dev/full", store->JobDir("f") + "/lines/attempt-2.jsonl");
  Collect out;
  Attempt a(run.job, "run-1", store->JobDir("f"), RetryOptions(), 64, &out, 0.0, {store.get(), "f", 2});
  for (const auto& b : run.packer.blocks)
    if (!a.over()) a.OnBlock(b, 1.0);
  ASSERT_TRUE(a.over());
  EXPECT_TRUE(out.lines.empty());  // nothing handed out that is not on disk
  ASSERT_FALSE(out.plans.empty());
  EXPECT_EQ(out.plans.back().segment, frames::kPlanEnd);  // the plant is told to retract
  const auto c = a.Conclude(false, store.get(), "f", run.text);
  ASSERT_TRUE(c.interrupted);
  EXPECT_EQ(c.fault, Fault::kStorage);
  EXPECT_NE(c.reason.find("No space left on device"), std::string::npos) << c.reason;
  EXPECT_NE(c.reason.find("line 0"), std::string::npos) << c.reason;
  EXPECT_FALSE(RetryPolicy(RetryOptions()).FailureAfter(2, c.fault, c.reason, false).has_value());  // runs again
  // A job folder that cannot be created (a file stands at its path): refused the same way.
  auto other = MakeFileStore(TempDir("unwritable"));
  ASSERT_TRUE(other->Open().ok());
  std::ofstream(other->JobDir("u")) << "not a folder";
  const Status st = other->PersistLine("u", 1, 0, EncodeLine(0, {1e-9}, {2e-9}));
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find(other->JobDir("u")), std::string::npos) << st.message();
}

TEST(JobsJournal, ResultFilesTheDiskRefusesLeaveNoHalfFileAndTheJobRetryable) {
  PlantRun run(3);
  FullDiskStore store(TempDir("full-result"));
  ASSERT_TRUE(store.Open().ok());
  Collect out;
  Attempt a(run.job, "run-1", store.JobDir("r"), RetryOptions(), 64, &out, 0.0, {&store, "r", 1});
  for (const auto& b : run.packer.blocks) ASSERT_TRUE(a.OnBlock(b, 1.0));
  a.OnPlantStatus(PlantRunState::kDone, Fault::kNone, "", run.result_json, 1.0);
  ASSERT_TRUE(a.over());
  const auto c = a.Conclude(false, &store, "r", run.text);
  ASSERT_TRUE(c.interrupted);
  EXPECT_EQ(c.fault, Fault::kStorage);
  EXPECT_NE(c.reason.find("summary.json"), std::string::npos) << c.reason;
  EXPECT_NE(c.reason.find("No space left on device"), std::string::npos) << c.reason;
  EXPECT_FALSE(c.outputs_written);
  // The job folder: the persisted lines, no result file, no staging folder left.
  EXPECT_EQ(Rows(Slurp(store.JobDir("r") + "/lines/attempt-1.jsonl")).size(), 3u);
  for (const auto& e : fs::directory_iterator(store.JobDir("r"))) EXPECT_EQ(e.path().filename(), "lines") << e.path();
  // With the disk writable again the next attempt publishes the whole result.
  auto plain = MakeFileStore(fs::path(store.JobDir("r")).parent_path().parent_path().string());
  Collect out2;
  Attempt b(run.job, "run-2", plain->JobDir("r"), RetryOptions(), 64, &out2, 0.0, {plain.get(), "r", 2});
  for (auto blk : run.packer.blocks) {
    std::strcpy(blk.run_id, "run-2");
    ASSERT_TRUE(b.OnBlock(blk, 1.0));
  }
  b.OnPlantStatus(PlantRunState::kDone, Fault::kNone, "", run.result_json, 1.0);
  const auto c2 = b.Conclude(false, plain.get(), "r", run.text);
  EXPECT_EQ(c2.state, JobState::kDone) << c2.reason;
  EXPECT_TRUE(fs::exists(plain->JobDir("r") + "/summary.json"));
  EXPECT_TRUE(fs::exists(plain->JobDir("r") + "/job.json"));
  EXPECT_FALSE(fs::exists(plain->JobDir("r") + "/.staging-2"));
}

TEST(JobsJournal, AResultQueryOfAJobNotFinishedAnswersNotFinished) {
  auto store = MakeFileStore(TempDir("query"));
  ASSERT_TRUE(store->Open().ok());
  Queue q(store.get());
  ASSERT_TRUE(q.Submit("run", "c", TinyJob(4)).accepted);
  ASSERT_EQ(*q.StartNext(), "run");
  q.Update("run", [](JobRecord& j) {
    MarkRasterStarted(j);
    MarkLineFinished(j, 1, 4, 3.0);
    j.out_dir = "/somewhere";
  });
  const JobRecord r = q.ResultAnswer("run");
  EXPECT_EQ(r.state, JobState::kScanning);
  EXPECT_FALSE(IsFinal(r.state));
  EXPECT_EQ(r.reason.rfind("not finished: scanning, line 2 of 4", 0), 0u) << r.reason;
  EXPECT_TRUE(r.out_dir.empty());  // no files with it
  EXPECT_EQ(q.ResultAnswer("nope").state, JobState::kUnknown);
  q.Finish("run", JobState::kDone, "");
  EXPECT_EQ(q.ResultAnswer("run").state, JobState::kDone);
}

TEST(JobsJournal, TheJobSaysWhatAnInterruptionDoes) {
  Json j = Json::parse(TinyJob());
  EXPECT_EQ(scan::Job::FromJson(j)->interruption, "restart");
  j["interruption"] = "fail";
  EXPECT_EQ(scan::Job::FromJson(j)->interruption, "fail");
  j["interruption"] = "later";
  const auto bad = scan::Job::FromJson(j);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("job.interruption"), std::string::npos) << bad.message();
}
