// The job library without processes: queue order and decisions, the file store's round trip and
// recovery after a restart, retry decisions, wire names, and the raster consumer of afm-scan
// (RecordBlocks -> job folder) against the one-process `afm sim` files, byte for byte.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "afm/jobs/attempt.hpp"
#include "afm/jobs/queue.hpp"
#include "afm/jobs/restart.hpp"
#include "afm/jobs/retry.hpp"
#include "afm/jobs/wire.hpp"
#include "afm/scan/sim.hpp"
#include "job_fixtures.hpp"

using namespace afm;
using namespace afm::jobs;
using namespace afm::jobs::test_support;
namespace fs = std::filesystem;

TEST(JobsQueue, RunsInSubmissionOrderAndRefusesBadOrUsedIds) {
  auto store = MakeFileStore(TempDir("order"));
  ASSERT_TRUE(store->Open().ok());
  Queue q(store.get());
  EXPECT_EQ(q.Submit("a", "c1", TinyJob()).position, 0u);
  EXPECT_EQ(q.Submit("b", "c2", TinyJob()).position, 1u);
  EXPECT_EQ(q.Submit("c", "c1", TinyJob()).position, 2u);
  const auto dup = q.Submit("b", "c3", TinyJob(3));  // the id with another document
  EXPECT_FALSE(dup.accepted);
  EXPECT_NE(dup.reason.find("job_id: 'b'"), std::string::npos) << dup.reason;
  EXPECT_NE(dup.reason.find("different document"), std::string::npos) << dup.reason;
  EXPECT_FALSE(q.Submit("../x", "c1", TinyJob()).accepted);
  const auto bad = q.Submit("d", "c1", R"({"schema": "afm-job/1", "scan": {"lines": -3}})");
  EXPECT_FALSE(bad.accepted);
  EXPECT_FALSE(bad.reason.empty());
  EXPECT_FALSE(q.Submit("e", "c1", "{not json").accepted);
  for (const std::string& client : {std::string(), std::string(129, 'c'), std::string("a b"), std::string("\xff")}) {
    const auto r = q.Submit("f", client, TinyJob());  // the client id is checked like the job id
    EXPECT_FALSE(r.accepted);
    EXPECT_EQ(r.refusal, Refusal::kUnsafeId);
    EXPECT_NE(r.reason.find("client_id: " + std::to_string(client.size()) + " bytes (allowed: 1 to 128"), std::string::npos) << r.reason;
  }
  // A queued job cancelled leaves the queue; the others keep their order.
  EXPECT_EQ(q.Cancel("b").action, Queue::CancelAction::kCancelledQueued);
  EXPECT_EQ(q.Find("b")->state, JobState::kCancelled);
  EXPECT_EQ(*q.StartNext(), "a");
  // The running job is asked to stop, with the plant run to stop.
  q.SetRunId("run-1");
  const auto stop = q.Cancel("a");
  EXPECT_EQ(stop.action, Queue::CancelAction::kStopRunning);
  EXPECT_EQ(stop.run_id, "run-1");
  EXPECT_TRUE(q.cancel_requested());
  q.EndRunning();
  EXPECT_EQ(*q.StartNext(), "c");
  EXPECT_FALSE(q.StartNext().has_value());
  const Json list = q.List("");
  ASSERT_EQ(list.size(), 3u);
  EXPECT_EQ(list[0]["job_id"], "a");
  EXPECT_EQ(list[1]["state"], "cancelled");
  EXPECT_EQ(list[2]["lines"], 2);
}

TEST(JobsStore, RecoversAcceptedJobsInOrderAfterARestart) {
  const std::string data = TempDir("recover");
  {
    auto store = MakeFileStore(data);
    ASSERT_TRUE(store->Open().ok());
    Queue q(store.get());
    ASSERT_TRUE(q.Submit("first", "c1", TinyJob(2)).accepted);
    ASSERT_TRUE(q.Submit("second", "c2", TinyJob(3)).accepted);
    ASSERT_TRUE(q.Submit("third", "c1", TinyJob(4)).accepted);
    // "first" ran and is done (its folder holds the status); "second" was cancelled while queued.
    ASSERT_EQ(*q.StartNext(), "first");
    q.Update("first", [&](JobRecord& j) { j.out_dir = store->JobDir("first"); });
    fs::create_directories(store->JobDir("first"));
    q.Finish("first", JobState::kDone, "");
    q.Cancel("second");
    ASSERT_TRUE(store->PersistLine("third", 1, 0, EncodeLine(0, {1e-9, 2e-9}, {3e-9, 4e-9})).ok());
    ASSERT_TRUE(store->PersistLine("third", 1, 1, EncodeLine(1, {5e-9, 6e-9}, {7e-9, 8e-9})).ok());
  }  // the process dies: only the files remain
  auto store = MakeFileStore(data);
  ASSERT_TRUE(store->Open().ok());
  Queue q(store.get());
  const auto rec = q.Recover();
  ASSERT_EQ(rec.jobs.size(), 1u);
  EXPECT_TRUE(rec.skipped.empty());
  EXPECT_EQ(rec.jobs[0].id, "third");
  EXPECT_EQ(rec.jobs[0].client, "c1");
  EXPECT_EQ(rec.jobs[0].order, 2u);
  EXPECT_EQ(Json::parse(rec.jobs[0].document), Json::parse(TinyJob(4)));
  EXPECT_EQ(rec.next_order, 3u);
  // A new job after the restart comes after the recovered one, with a new order.
  const auto a = q.Submit("fourth", "c1", TinyJob());
  ASSERT_TRUE(a.accepted);
  EXPECT_EQ(a.record.order, 3u);
  EXPECT_EQ(*q.StartNext(), "third");
  // The finished job of the earlier session is found with its final state.
  const auto first = q.Find("first");
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->state, JobState::kDone);
  EXPECT_EQ(first->out_dir, store->JobDir("first"));
  // Cancelled before it ran: its tombstone (state, no results) is found too.
  const auto second = q.Find("second");
  ASSERT_TRUE(second.has_value());
  EXPECT_EQ(second->state, JobState::kCancelled);
  EXPECT_TRUE(second->out_dir.empty());
  // The persisted lines, one row per finished line.
  std::istringstream lines(Slurp(store->JobDir("third") + "/lines/attempt-1.jsonl"));
  std::string row;
  std::vector<Json> rows;
  while (std::getline(lines, row)) rows.push_back(Json::parse(row));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1]["line"], 1);
  EXPECT_EQ(rows[1]["retrace_m"][1].get<double>(), 8e-9);
}

TEST(JobsStore, SkipsAnUnreadableJournalEntry) {
  const std::string data = TempDir("skip");
  auto store = MakeFileStore(data);
  ASSERT_TRUE(store->Open().ok());
  std::ofstream(data + "/queue/000000000000-broken.json") << "{";
  Queue q(store.get());
  ASSERT_TRUE(q.Submit("ok", "c", TinyJob()).accepted);
  auto again = MakeFileStore(data);
  const auto rec = again->Recover();
  EXPECT_EQ(rec.jobs.size(), 1u);
  ASSERT_EQ(rec.skipped.size(), 1u);
  EXPECT_NE(rec.skipped[0].find("000000000000-broken.json"), std::string::npos);
}

TEST(JobsRetry, RepeatsInstrumentFaultsWithDoublingBackoffUpToTheLimit) {
  RetryOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  RetryPolicy p(o);
  EXPECT_TRUE(p.ShouldRetry(1, Fault::kControllerLost));
  EXPECT_TRUE(p.ShouldRetry(3, Fault::kPlantRestarted));
  EXPECT_FALSE(p.ShouldRetry(4, Fault::kPlantRestarted));  // max_attempts = 4
  EXPECT_FALSE(p.ShouldRetry(1, Fault::kNone));            // the job's own failure is final
  EXPECT_DOUBLE_EQ(p.BackoffS(1), 2.0);
  EXPECT_DOUBLE_EQ(p.BackoffS(2), 4.0);
  EXPECT_DOUBLE_EQ(p.BackoffS(3), 8.0);
  EXPECT_FALSE(p.ReadyToRetry(2, 3.9, true, true));
  EXPECT_TRUE(p.ReadyToRetry(2, 4.1, true, true));
  EXPECT_FALSE(p.ReadyToRetry(2, 100, false, true));
  EXPECT_NE(p.WaitingReason(1, "x", true, false).find("waiting for afm-controller"), std::string::npos);
  o.max_attempts = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("retry.max_attempts"), std::string::npos);
  o = RetryOptions();
  o.plant_silence_s = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("plant_silence_s"), std::string::npos);
}

TEST(JobsWire, EveryNameRoundTrips) {
  for (int i = 0; i <= static_cast<int>(JobState::kUnknown); ++i) {
    JobState s = JobState::kQueued;
    ASSERT_TRUE(FromWire(ToWire(static_cast<JobState>(i)), &s));
    EXPECT_EQ(static_cast<int>(s), i);
  }
  for (int i = 1; i <= static_cast<int>(Fault::kRecordStalled); ++i) {
    Fault f = Fault::kNone;
    ASSERT_TRUE(FromWire(ToWire(static_cast<Fault>(i)), &f));
    EXPECT_EQ(static_cast<int>(f), i);
  }
  JobState s = JobState::kDone;
  EXPECT_FALSE(FromWire("finished", &s));
  EXPECT_EQ(s, JobState::kDone);
}

// The files afm-scan writes from the plant's blocks are those of `afm sim`, byte for byte
// (images, summary, line profile, and the recording of a "record" job).
TEST(JobsAttempt, RasterFromRecordBlocksEqualsTheOneProcessRunBitForBit) {
  const std::string job_text = Slurp(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-variable-creep-record.json");
  auto job = scan::Job::FromJson(Json::parse(job_text), "job");
  ASSERT_TRUE(job.ok()) << job.message();
  const std::string a_dir = TempDir("sim"), data = TempDir("scan");
  {  // afm sim
    auto s = scan::Configure(*job);
    ASSERT_TRUE(s.ok()) << s.message();
    auto r = scan::RunSim(*s, a_dir + "/" + scan::kRecordingRelPath);
    ASSERT_TRUE(r.ok()) << r.message();
    ASSERT_TRUE(scan::WriteOutputs(*job, *r, a_dir).ok());
  }
  // The plant's side: the same sequence with its raster packed into blocks.
  auto s = scan::Configure(*job);
  ASSERT_TRUE(s.ok());
  BlockPacker packer("run-1");
  scan::SequenceOptions so;
  so.observer = &packer;
  auto q = scan::RunSequence(*s, so);
  ASSERT_TRUE(q.ok()) << q.message();
  ASSERT_GT(packer.blocks.size(), 2u);
  // afm-scan's side.
  auto store = MakeFileStore(data);
  ASSERT_TRUE(store->Open().ok());
  Collect out;
  Attempt a(*job, "run-1", store->JobDir("j"), RetryOptions(), 64, &out, 0.0);
  frames::RecordBlock other = packer.blocks[0];
  std::strcpy(other.run_id, "run-0");
  EXPECT_FALSE(a.OnBlock(other, 0.0));  // an earlier run's leftovers are ignored
  a.OnPlantStatus(PlantRunState::kEngaging, Fault::kNone, "", "", 0.0);
  for (const auto& b : packer.blocks) ASSERT_TRUE(a.OnBlock(b, 1.0));
  EXPECT_FALSE(a.over());
  a.OnPlantStatus(PlantRunState::kDone, Fault::kNone, "", q->ToJson().dump(), 1.0);
  ASSERT_TRUE(a.over());
  const auto c = a.Conclude(false, store.get(), "j", job_text);
  ASSERT_FALSE(c.interrupted);
  EXPECT_EQ(c.state, JobState::kDone) << c.reason;
  ASSERT_TRUE(c.outputs_written);
  EXPECT_EQ(out.started, 1);
  EXPECT_EQ(out.retracting, 1);
  ASSERT_EQ(out.lines.size(), static_cast<size_t>(job->scan.lines));
  for (int l = 0; l < job->scan.lines; ++l) EXPECT_EQ(out.lines[l], l);
  EXPECT_FALSE(out.plans.empty());
  const std::string b_dir = store->JobDir("j");
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(a_dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), a_dir).string();
    EXPECT_EQ(Slurp(e.path().string()), Slurp(b_dir + "/" + rel)) << rel;
    ++compared;
  }
  EXPECT_GT(compared, 20);
}

TEST(JobsAttempt, FaultsEndTheAttemptAsInterruptions) {
  auto job = scan::Job::FromJson(Json::parse(TinyJob()), "job");
  ASSERT_TRUE(job.ok());
  auto store = MakeFileStore(TempDir("fault"));
  Collect out;
  RetryOptions o;
  {  // the plant loses the controller: interrupted, with the plant's fault
    Attempt a(*job, "r", store->JobDir("j"), o, 64, &out, 0.0);
    a.OnPlantStatus(PlantRunState::kFailed, Fault::kControllerLost, "controller silent: no answer", "", 1.0);
    ASSERT_TRUE(a.over());
    const auto c = a.Conclude(false, store.get(), "j", TinyJob());
    EXPECT_TRUE(c.interrupted);
    EXPECT_EQ(c.fault, Fault::kControllerLost);
  }
  {  // a refused job is final
    Attempt a(*job, "r", store->JobDir("j"), o, 64, &out, 0.0);
    a.OnPlantStatus(PlantRunState::kFailed, Fault::kNone, "controller refused: ki", "", 1.0);
    const auto c = a.Conclude(false, store.get(), "j", TinyJob());
    EXPECT_FALSE(c.interrupted);
    EXPECT_EQ(c.state, JobState::kFailed);
    EXPECT_EQ(c.reason, "controller refused: ki");
  }
  {  // silence, and a restarted plant
    Attempt a(*job, "r", store->JobDir("j"), o, 64, &out, 0.0);
    a.OnTick(o.plant_silence_s - 1);
    EXPECT_FALSE(a.over());
    a.OnTick(o.plant_silence_s + 1);
    ASSERT_TRUE(a.over());
    EXPECT_EQ(a.Conclude(false, store.get(), "j", TinyJob()).fault, Fault::kPlantSilent);
    Attempt b(*job, "r", store->JobDir("j"), o, 64, &out, 0.0);
    b.OnPlantHeartbeat(PeerWatch::Seen{0.5, 100}, 1.0);
    EXPECT_FALSE(b.over());
    b.OnPlantHeartbeat(PeerWatch::Seen{0.5, 200}, 1.0);
    ASSERT_TRUE(b.over());
    const auto c = b.Conclude(false, store.get(), "j", TinyJob());
    EXPECT_EQ(c.fault, Fault::kPlantRestarted);
    EXPECT_NE(c.reason.find("100 -> 200"), std::string::npos);
  }
  {  // explicit progress: a plant whose heartbeat reports more samples (a long settle: no status,
     // no block) is not silent; the same heartbeat without new samples is
    Attempt a(*job, "r", store->JobDir("j"), o, 64, &out, 0.0);
    const double T = o.plant_silence_s;
    for (double t = 1; t < 3 * T; t += 1) {
      a.OnPlantHeartbeat(PeerWatch::Seen{t, 100, static_cast<uint64_t>(t * 60000)}, t + 0.1);
      a.OnTick(t + 0.1);
    }
    EXPECT_FALSE(a.over());
    for (double t = 3 * T; t < 5 * T && !a.over(); t += 1) {
      a.OnPlantHeartbeat(PeerWatch::Seen{t, 100, static_cast<uint64_t>(3 * T * 60000)}, t + 0.1);
      a.OnTick(t + 0.1);
    }
    ASSERT_TRUE(a.over());
    const auto c = a.Conclude(false, store.get(), "j", TinyJob());
    EXPECT_EQ(c.fault, Fault::kPlantSilent);
    EXPECT_NE(c.reason.find("made no progress for 30 s"), std::string::npos) << c.reason;
  }
}

// The supervisor's back-off: doubling from 0.5 s to the 30 s cap with exits in a row, back to
// 0.5 s after a run of 60 s; every exit counted; the options refuse what makes no sense.
TEST(RestartBackoff, DoublesToTheCapAndAStableRunResetsIt) {
  RestartBackoff b;
  double t = 0;
  const double want[] = {0.5, 1, 2, 4, 8, 16, 30, 30, 30};
  for (double w : want) {
    EXPECT_DOUBLE_EQ(b.OnExit(t, t + 1), w);  // crashed 1 s after its start
    t += 1 + w;
  }
  EXPECT_EQ(b.restarts(), 9);
  EXPECT_DOUBLE_EQ(b.OnExit(t, t + 60), 0.5);  // ran for a minute: a fresh fault
  EXPECT_EQ(b.in_a_row(), 1);
  EXPECT_DOUBLE_EQ(b.OnExit(t + 60.5, t + 61), 1.0);
  EXPECT_EQ(b.restarts(), 11);

  std::string why;
  EXPECT_TRUE(RestartOptions().IsValid(&why)) << why;
  RestartOptions o;
  o.max_backoff_s = 0.1;  // below the first delay
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("restart.max_backoff_s"), std::string::npos) << why;
  o = RestartOptions();
  o.stable_after_s = std::nan("");
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("restart.stable_after_s"), std::string::npos) << why;
}

// afm-scan stopping during an attempt (SIGTERM): over at once and an interruption (the job runs
// again after the restart), even when the cancelled plant run ended as done; the plant's sequence
// result is kept for the interruption record.
TEST(JobsAttempt, AStopOfAfmScanInterruptsTheAttemptAndKeepsThePlantsResult) {
  auto job = scan::Job::FromJson(Json::parse(TinyJob()), "job");
  ASSERT_TRUE(job.ok());
  auto store = MakeFileStore(TempDir("stop"));
  Collect out;
  Attempt a(*job, "r", store->JobDir("j"), RetryOptions(), 64, &out, 0.0);
  a.OnPlantStatus(PlantRunState::kEngaging, Fault::kNone, "", "", 0.5);
  EXPECT_FALSE(a.plant_ended());
  a.OnPlantStatus(PlantRunState::kDone, Fault::kNone, "cancelled", R"({"format":"afm-sequence-result/1","stopped":true})", 1.0);
  EXPECT_TRUE(a.plant_ended());
  a.Stop("afm-scan was stopped (SIGTERM or SIGINT) during the attempt");
  ASSERT_TRUE(a.over());
  const auto c = a.Conclude(false, store.get(), "j", TinyJob());
  EXPECT_TRUE(c.interrupted);
  EXPECT_EQ(c.fault, Fault::kScanRestarted);
  EXPECT_EQ(c.reason, "afm-scan was stopped (SIGTERM or SIGINT) during the attempt");
  EXPECT_NE(c.result_json.find("\"stopped\":true"), std::string::npos);
  EXPECT_FALSE(c.outputs_written);
  RetryOptions o;
  o.stop_retract_wait_s = 0;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("stop_retract_wait_s"), std::string::npos) << why;
}

// interruption "resume": an attempt interrupted after some lines; the next attempt's plant run
// starts its raster at the first line not finished (engaged there), afm-scan restores the lines
// before from the first attempt's persisted rows. Those lines are the one-process run's bit for
// bit; the summary says where the seam is; the new lines image the same sample.
TEST(JobsAttempt, ResumeTakesTheRasterOnAtTheFirstLineNotFinished) {
  Json doc = TinyJobDoc(8);
  doc["interruption"] = "resume";
  const std::string job_text = doc.dump();
  auto job = scan::Job::FromJson(doc, "job");
  ASSERT_TRUE(job.ok()) << job.message();
  auto sim_setup = scan::Configure(*job);
  ASSERT_TRUE(sim_setup.ok());
  auto sim = scan::RunSim(*sim_setup);
  ASSERT_TRUE(sim.ok()) << sim.message();
  const scan::Image& sim_h = sim->images[scan::kTrace][scan::kHeightVz];
  auto store = MakeFileStore(TempDir("resume"));
  ASSERT_TRUE(store->Open().ok());

  // Attempt 1: the plant's raster, cut after three finished lines (the controller lost).
  int from = 0;
  {
    auto s = scan::Configure(*job);
    BlockPacker packer("run-1");
    scan::SequenceOptions so;
    so.observer = &packer;
    ASSERT_TRUE(scan::RunSequence(*s, so).ok());
    Collect out;
    Attempt a(*job, "run-1", store->JobDir("j"), RetryOptions(), 64, &out, 0.0, {store.get(), "j", 1, true, nullptr});
    size_t k = 0;
    for (; k < packer.blocks.size() && out.lines.size() < 3; ++k) ASSERT_TRUE(a.OnBlock(packer.blocks[k], 1.0));
    frames::RecordBlock last = packer.blocks[k];  // the plant ends the raster in line 3
    last.flags |= frames::kBlockLast | frames::kBlockCut;
    ASSERT_TRUE(a.OnBlock(last, 1.0));
    EXPECT_EQ(out.lines.size(), 3u);  // the part of line 3 is not a finished line
    a.OnPlantStatus(PlantRunState::kFailed, Fault::kControllerLost, "controller silent", "", 1.0);
    ASSERT_TRUE(a.over());
    const auto c = a.Conclude(false, store.get(), "j", job_text);
    ASSERT_TRUE(c.interrupted);
    from = static_cast<int>(out.lines.size());
  }
  const auto rp = FindResumePoint(store.get(), "j", 2, 8);
  ASSERT_TRUE(rp.has_value());
  EXPECT_EQ(rp->from_line, from);
  EXPECT_EQ(rp->from_attempt, 1);
  EXPECT_FALSE(FindResumePoint(store.get(), "j", 1, 8).has_value());  // no earlier attempt

  // Attempt 2: the raster from line `from` on.
  auto s = scan::Configure(*job);
  BlockPacker packer("run-2");
  scan::SequenceOptions so;
  so.observer = &packer;
  so.start_line = from;
  auto q = scan::RunSequence(*s, so);
  ASSERT_TRUE(q.ok()) << q.message();
  EXPECT_EQ(q->start_line, from);
  Collect out;
  Attempt a(*job, "run-2", store->JobDir("j"), RetryOptions(), 64, &out, 0.0, {store.get(), "j", 2, true, &*rp});
  for (const auto& b : packer.blocks) ASSERT_TRUE(a.OnBlock(b, 1.0));
  a.OnPlantStatus(PlantRunState::kDone, Fault::kNone, "", q->ToJson().dump(), 1.0);
  ASSERT_TRUE(a.over());
  const auto c = a.Conclude(false, store.get(), "j", job_text);
  ASSERT_FALSE(c.interrupted) << c.reason;
  EXPECT_EQ(c.state, JobState::kDone) << c.reason;
  ASSERT_EQ(out.lines.size(), static_cast<size_t>(8 - from));  // only the lines scanned again are handed out
  EXPECT_EQ(out.lines.front(), from);
  ASSERT_FALSE(out.plans.empty());
  EXPECT_EQ(out.plans.front().line, from);

  // The second attempt's lines file holds the whole raster: the first lines as attempt 1 wrote them.
  std::istringstream rows1(store->Lines("j", 1)), rows2(store->Lines("j", 2));
  std::vector<std::string> l1, l2;
  for (std::string r; std::getline(rows1, r);) l1.push_back(r);
  for (std::string r; std::getline(rows2, r);) l2.push_back(r);
  ASSERT_EQ(l1.size(), static_cast<size_t>(from));
  ASSERT_EQ(l2.size(), 8u);
  double diff2 = 0, ref2 = 0;
  for (int l = 0; l < 8; ++l) {
    const Json row = Json::parse(l2[l]);
    EXPECT_EQ(row["line"].get<int>(), l);
    EXPECT_EQ(row["resume"]["attempt"].get<int>(), l < from ? 1 : 2);
    const auto trace = row["trace_m"].get<std::vector<double>>();
    ASSERT_EQ(trace.size(), 16u);
    for (int i = 0; i < 16; ++i) {
      if (l < from) {
        EXPECT_EQ(l1[l], l2[l]);
        EXPECT_EQ(trace[i], sim_h.at(i, l)) << "line " << l << " pixel " << i;  // bit for bit
      } else {
        diff2 += (trace[i] - sim_h.at(i, l)) * (trace[i] - sim_h.at(i, l));
        ref2 += sim_h.at(i, l) * sim_h.at(i, l);
      }
    }
  }
  // The lines scanned again image the same sample as the uninterrupted run: their heights differ
  // from it by the new engage's creep and noise state only.
  EXPECT_LT(std::sqrt(diff2 / (16.0 * (8 - from))), 20e-9) << "RMS difference of the resumed lines to afm sim";
  EXPECT_GT(ref2, 0.0);
  const Json summary = Json::parse(Slurp(store->JobDir("j") + "/summary.json"));
  ASSERT_TRUE(summary.contains("resumed")) << summary.dump(1);
  const Json& seam = summary["resumed"];
  EXPECT_EQ(seam["from_line"].get<int>(), from);
  EXPECT_EQ(seam["scanned_by"], Json::parse("[[1, 0, " + std::to_string(from - 1) + "], [2, " + std::to_string(from) + ", 7]]"));
  EXPECT_TRUE(seam.contains("seam_step_m"));
  // Constant speed: each line has the trace and retrace samples of the uninterrupted run.
  EXPECT_EQ(summary["scan"]["trace"]["samples"], sim->summary["scan"]["trace"]["samples"]);
  EXPECT_EQ(summary["scan"]["retrace"]["samples"], sim->summary["scan"]["retrace"]["samples"]);
  std::printf("resume at line %d: RMS difference to afm sim of the resumed lines %.3g m, seam step %.3g m (median line step %.3g m)\n",
              from, std::sqrt(diff2 / (16.0 * (8 - from))), seam["seam_step_m"].get<double>(), seam["median_line_step_m"].get<double>());
}

// A resume point is the longest run of readable lines 0, 1, ... of any earlier attempt; a row
// that cannot be read ends the run; with every line finished the last line is scanned again.
TEST(JobsResume, FindsTheLongestRunOfFinishedLinesAndStopsAtAnUnreadableRow) {
  auto store = MakeMemoryStore();
  scan::RasterParams p;
  p.lines = 4;
  p.pixels = 2;
  scan::ImageAssembler img(p, 1e-8, 0.0, 0.0);
  auto row = [&](int l, int attempt) {
    const Json st = ResumeState(img, l, attempt, 1.5, 2e-6);
    return EncodeLine(l, img.Row(scan::kTrace, scan::kHeightVz, l), img.Row(scan::kRetrace, scan::kHeightVz, l), &st);
  };
  ASSERT_TRUE(store->PersistLine("j", 1, 0, row(0, 1)).ok());
  ASSERT_TRUE(store->PersistLine("j", 1, 1, row(1, 1)).ok());
  ASSERT_TRUE(store->PersistLine("j", 2, 0, row(0, 1)).ok());  // attempt 2 ended before its first line
  auto rp = FindResumePoint(store.get(), "j", 3, 4);
  ASSERT_TRUE(rp.has_value());
  EXPECT_EQ(rp->from_line, 2);
  EXPECT_EQ(rp->from_attempt, 1);
  EXPECT_DOUBLE_EQ(rp->vz_ref_V, 1.5);
  EXPECT_DOUBLE_EQ(rp->z_ref_m, 2e-6);
  ASSERT_TRUE(store->PersistLine("j", 3, 0, row(0, 1)).ok());
  ASSERT_TRUE(store->PersistLine("j", 3, 1, row(1, 1)).ok());
  ASSERT_TRUE(store->PersistLine("j", 3, 2, "{\"line\": 2, \"trace_m\": [0, 0], \"retrace_m\": [0, 0]}\n").ok());  // no resume state
  ASSERT_TRUE(store->PersistLine("j", 3, 3, row(3, 3)).ok());
  EXPECT_EQ(FindResumePoint(store.get(), "j", 4, 4)->from_line, 2);
  for (int l = 0; l < 4; ++l) ASSERT_TRUE(store->PersistLine("j", 4, l, row(l, 4)).ok());
  rp = FindResumePoint(store.get(), "j", 5, 4);
  ASSERT_TRUE(rp.has_value());
  EXPECT_EQ(rp->from_line, 3);  // all four finished, no result: the last line again
  EXPECT_EQ(rp->rows.size(), 3u);
  // A resume job is refused with a recording or as a replay.
  Json doc = TinyJobDoc();
  doc["interruption"] = "resume";
  doc["options"] = {{"record", true}};
  auto j = scan::Job::FromJson(doc, "job");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("job.interruption"), std::string::npos) << j.message();
}
