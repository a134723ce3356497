// The store in memory (jobs::MemoryStore): the decisions of jobs::Queue over it as over the file
// store (journal order across a restart, attempts journalled, tombstones refusing a reused id,
// a refused write as a refusal of the store), the file store's texts (the same journal entry),
// and the job folder's files (published results, lines marked incomplete).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "afm/jobs/memory_store.hpp"
#include "afm/jobs/queue.hpp"
#include "job_fixtures.hpp"

using namespace afm;
using namespace afm::jobs;
using namespace afm::jobs::test_support;
namespace fs = std::filesystem;

namespace {
std::string FileOf(const std::vector<std::pair<std::string, std::string>>& files, const std::string& name) {
  for (const auto& [n, bytes] : files)
    if (n == name) return bytes;
  return "<missing " + name + ">";
}
}  // namespace

TEST(MemoryStore, RecoversTheJournalInOrderWithItsAttemptsAfterARestart) {
  MemoryStore store;
  ASSERT_TRUE(store.Open().ok());
  {
    Queue q(&store);
    ASSERT_TRUE(q.Submit("a", "c1", TinyJob()).accepted);
    ASSERT_TRUE(q.Submit("b", "c2", TinyJob(3)).accepted);
    ASSERT_EQ(*q.StartNext(), "a");
    int attempt = 0;
    ASSERT_TRUE(q.BeginAttempt("a", &attempt).ok());
    EXPECT_EQ(attempt, 1);
  }
  EXPECT_EQ(store.journal_size(), 2u);
  Queue again(&store);
  const auto rec = again.Recover();
  ASSERT_EQ(rec.jobs.size(), 2u);
  EXPECT_TRUE(rec.skipped.empty());
  EXPECT_EQ(rec.jobs[0].id, "a");
  EXPECT_EQ(rec.jobs[0].attempts, 1);
  EXPECT_EQ(rec.jobs[0].client, "c1");
  EXPECT_EQ(rec.jobs[1].id, "b");
  EXPECT_EQ(rec.jobs[1].lines, 3);
  EXPECT_EQ(rec.next_order, 2u);
  EXPECT_EQ(*again.StartNext(), "a");
}

TEST(MemoryStore, KeepsTheFileStoresJournalEntry) {
  const std::string data = TempDir("memory-text");
  auto files = MakeFileStore(data);
  ASSERT_TRUE(files->Open().ok());
  Queue on_disk(files.get());
  ASSERT_TRUE(on_disk.Submit("same", "c", TinyJob()).accepted);
  std::string written;
  for (const auto& e : fs::directory_iterator(data + "/queue")) written = Slurp(e.path().string());
  const JobRecord r = *on_disk.Find("same");
  auto encoded = EncodeJournalEntry(r);
  ASSERT_TRUE(encoded.ok()) << encoded.message();
  EXPECT_EQ(*encoded, written);
  EXPECT_EQ(DecodeJournalEntry(Json::parse(*encoded)).document, r.document);
}

TEST(MemoryStore, ATombstoneRefusesTheIdWithAnotherDocumentAfterARestart) {
  MemoryStore store;
  {
    Queue q(&store);
    ASSERT_TRUE(q.Submit("x", "c", TinyJob()).accepted);
    ASSERT_EQ(*q.StartNext(), "x");
    q.Finish("x", JobState::kDone, "");
    q.EndRunning();
  }
  EXPECT_EQ(store.journal_size(), 0u);
  EXPECT_EQ(store.tombstones(), 1u);
  Queue q(&store);
  q.Recover();
  const auto same = q.Submit("x", "c", TinyJob());
  EXPECT_TRUE(same.accepted && same.duplicate);
  EXPECT_EQ(same.record.state, JobState::kDone);
  const auto other = q.Submit("x", "c", TinyJob(3));
  EXPECT_FALSE(other.accepted);
  EXPECT_EQ(other.refusal, Refusal::kDuplicateId);
  EXPECT_EQ(q.ResultAnswer("x").state, JobState::kDone);
}

TEST(MemoryStore, ARefusedWriteIsTheStoresRefusal) {
  MemoryStore store;
  Queue q(&store);
  store.set_fail_writes(true);
  const auto a = q.Submit("full", "c", TinyJob());
  EXPECT_FALSE(a.accepted);
  EXPECT_EQ(a.refusal, Refusal::kStore);
  EXPECT_NE(a.reason.find("No space left on device"), std::string::npos) << a.reason;
  EXPECT_EQ(store.journal_size(), 0u);
  store.set_fail_writes(false);
  ASSERT_TRUE(q.Submit("full", "c", TinyJob()).accepted);
  ASSERT_EQ(*q.StartNext(), "full");
  store.set_fail_writes(true);
  const JobRecord done = q.Finish("full", JobState::kFailed, "why");
  EXPECT_NE(done.reason.find("not retired"), std::string::npos) << done.reason;
  EXPECT_EQ(store.journal_size(), 1u);  // still journalled: it runs again after a restart
}

TEST(MemoryStore, HoldsPublishedResultsAndLinesMarkedIncomplete) {
  MemoryStore store("/mem");
  JobRecord r;
  r.id = "j";
  r.lines = 4;
  r.reason = "plant lost";
  ASSERT_TRUE(store.PersistLine("j", 1, 0, EncodeLine(0, {1e-9, 2e-9}, {3e-9, 4e-9})).ok());
  ASSERT_TRUE(store.PersistLine("j", 1, 1, EncodeLine(1, {5e-9, 6e-9}, {7e-9, 8e-9})).ok());
  ASSERT_TRUE(store.MarkIncomplete(r, 1).ok());
  const auto files = store.ResultFiles(store.JobDir("j"));
  const Json inc = Json::parse(FileOf(files, "incomplete.json"));
  EXPECT_EQ(inc["lines_done"], 2);
  EXPECT_EQ(inc["lines"], 4);
  EXPECT_EQ(inc["complete"], false);
  const std::string lines = FileOf(files, "partial_lines.jsonl");
  EXPECT_EQ(std::count(lines.begin(), lines.end(), '\n'), 2);

  auto staging = store.StagingDir("j", 2);
  ASSERT_TRUE(staging.ok());
  ASSERT_TRUE(store.WriteFile(*staging, "summary.json", R"({"ok": true})").ok());
  ASSERT_TRUE(store.PublishResult("j", *staging, TinyJob()).ok());
  EXPECT_EQ(store.Summary(store.JobDir("j")), R"({"ok": true})");
  EXPECT_EQ(Json::parse(FileOf(store.ResultFiles(store.JobDir("j")), "job.json")), Json::parse(TinyJob()));
  EXPECT_TRUE(store.ResultFiles(*staging).empty());  // the staging folder is gone
  EXPECT_EQ(store.JobDir("j"), "/mem/jobs/j");
}

// Found by tests/fuzz (crashers/scan_handlers/invalid-utf8-reason-tombstone): a reason or a
// client id that is not UTF-8 threw nlohmann's type_error 316 out of the journal and tombstone
// writes (afm-scan would have terminated). Both stores now write U+FFFD for such bytes.
TEST(MemoryStore, TextsThatAreNotUtf8AreJournalledNotThrown) {
  const std::string bad = "disk \xff full";
  for (bool on_disk : {false, true}) {
    std::unique_ptr<Store> s = on_disk ? MakeFileStore(TempDir("utf8")) : MakeMemoryStore();
    ASSERT_TRUE(s->Open().ok());
    Queue q(s.get());
    EXPECT_FALSE(q.Submit("u", "client \xfe", TinyJob()).accepted);  // a client id is printable ASCII (IsValidClientId)
    const auto a = q.Submit("u", "client-1", TinyJob());
    ASSERT_TRUE(a.accepted) << a.reason;
    ASSERT_EQ(*q.StartNext(), "u");
    JobRecord done;
    ASSERT_NO_THROW(done = q.Finish("u", JobState::kFailed, bad, 0));
    EXPECT_EQ(done.reason, bad) << "not retired?";
    auto retired = s->FindRetired("u");
    ASSERT_TRUE(retired.has_value());
    EXPECT_EQ(retired->reason, "disk \xef\xbf\xbd full");  // U+FFFD
    EXPECT_NO_THROW(Json::parse(EncodeTombstone(done)));
    JobRecord odd = done;  // a record of an older version, whose client ids were not checked
    odd.client = "client \xfe";
    Result<std::string> entry = Status::Internal("not encoded");
    ASSERT_NO_THROW(entry = EncodeJournalEntry(odd));
    ASSERT_TRUE(entry.ok()) << entry.message();
    EXPECT_NO_THROW(Json::parse(*entry));
  }
}
