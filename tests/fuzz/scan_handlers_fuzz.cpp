// Fuzz target: afm-scan's command handlers as decisions over a store in memory (jobs::Queue on a
// jobs::MemoryStore: the file store's texts, no data folder). Input lines (fuzz_support.hpp):
//   submit <id> <client> <job JSON>   JobSubmit: Queue::Submit; the ack's reason and log line
//   cancel <id>                       JobCancel: Queue::Cancel
//   list <id>                         JobQuery list: Queue::List, dumped as ListOf sends it
//   result <id>                       JobQuery result: Queue::ResultAnswer (+ the result files)
//   start                             the worker takes the next job and begins an attempt
//   line <n>                          the running job finished line n mod lines (persisted first)
//   finish <state 0-2> <incomplete attempt> <reason>   the running job ends (done|failed|cancelled)
//   disk <0|1>                        the data folder refuses every write from now on (or not)
//   restart                           afm-scan restarts: a new Queue recovers the same store
// Checked: no exception leaves a handler; an accepted new job is queued with its document's hash;
// unfinished jobs never exceed queue_capacity; a result query of an unfinished job has no files
// and says "not finished"; what the services send as JSON (the list, the journal) encodes; while
// every write succeeds, the journal holds exactly the unfinished jobs.
#include <cstdint>
#include <memory>
#include <string>

#include "afm/jobs/memory_store.hpp"
#include "afm/jobs/queue.hpp"
#include "afm/jobs/wire.hpp"
#include "fuzz_support.hpp"

using afm::jobs::JobRecord;
using afm::jobs::JobState;

namespace {

size_t Unfinished(const afm::Json& list) {
  size_t n = 0;
  for (const auto& j : list) {
    JobState s = JobState::kUnknown;
    afm::jobs::FromWire(j.at("state").get<std::string>(), &s);
    n += afm::jobs::IsFinal(s) ? 0 : 1;
  }
  return n;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const afm::PathPolicy& files = afm::fuzz::Files();
  afm::jobs::AdmissionOptions o;
  o.queue_capacity = 4;  // small, so that the bounds are reached
  o.retained_finished = 3;
  afm::jobs::MemoryStore store;
  auto q = std::make_unique<afm::jobs::Queue>(&store, o, &files);
  std::string running;
  int attempt = 0;
  bool writes_failed = false;
  for (const std::string_view line : afm::fuzz::Lines(data, size)) {
    const auto f = afm::fuzz::Split(line, 4);
    const std::string& verb = f[0];
    if (verb == "submit") {
      const auto a = q->Submit(f[1], f[2], f[3]);
      (void)a.Describe(f[1], f[2]);
      if (a.accepted && !a.duplicate) {
        auto rec = q->Find(f[1]);
        AFM_FUZZ_CHECK(rec && rec->state == JobState::kQueued, "an accepted job is not queued");
        AFM_FUZZ_CHECK(rec->document_hash == afm::jobs::DocumentHash(rec->document), "journalled hash differs from the document's");
      }
      if (a.ResendsResult()) (void)store.ResultFiles(a.record.out_dir);
    } else if (verb == "cancel") {
      const auto a = q->Cancel(f[1]);
      if (a.action == afm::jobs::Queue::CancelAction::kCancelledQueued)
        AFM_FUZZ_CHECK(a.record.state == JobState::kCancelled, "a cancelled queued job is not cancelled");
    } else if (verb == "list") {
      (void)q->List(f[1]).dump(-1, ' ', false, afm::Json::error_handler_t::replace);  // as ListOf sends it
    } else if (verb == "result") {
      const JobRecord r = q->ResultAnswer(f[1]);
      if (!afm::jobs::IsFinal(r.state) && r.state != JobState::kUnknown) {
        AFM_FUZZ_CHECK(r.out_dir.empty(), "an unfinished job's result names files");
        AFM_FUZZ_CHECK(r.reason.rfind("not finished", 0) == 0, "an unfinished job's result does not say so: " + r.reason);
      }
      if (!r.out_dir.empty()) (void)store.ResultFiles(r.out_dir);
    } else if (verb == "start" && running.empty()) {
      if (auto id = q->StartNext()) {
        running = *id;
        if (q->BeginAttempt(running, &attempt).ok()) q->Update(running, afm::jobs::MarkEngaging);
      }
    } else if (verb == "line" && !running.empty()) {
      const JobRecord r = *q->Find(running);
      if (r.lines > 0) {
        const int l = static_cast<int>(afm::fuzz::Count(f[1]) % static_cast<uint64_t>(r.lines));
        if (store
                .PersistLine(running, attempt, l,
                             afm::jobs::EncodeLine(l, std::vector<double>(4, 1e-9 * l), std::vector<double>(4, -1e-9 * l)))
                .ok())
          q->Update(running, [&](JobRecord& j) { afm::jobs::MarkLineFinished(j, l, r.lines, 0.5); });
      }
    } else if (verb == "finish" && !running.empty()) {
      static const JobState kFinal[] = {JobState::kDone, JobState::kFailed, JobState::kCancelled};
      const JobState s = kFinal[afm::fuzz::Count(f[1]) % 3];
      const int inc = static_cast<int>(afm::fuzz::Count(f[2]) % 3) == 0 ? 0 : attempt;
      const JobRecord done = q->Finish(running, s, f[3], inc);
      AFM_FUZZ_CHECK(done.state == s, "a finished job has another state");
      q->EndRunning();
      running.clear();
    } else if (verb == "disk") {
      const bool fail = f[1] == "1";
      writes_failed = writes_failed || fail;
      store.set_fail_writes(fail);
    } else if (verb == "restart") {
      q = std::make_unique<afm::jobs::Queue>(&store, o, &files);
      (void)q->Recover();
      running.clear();
    }
    const afm::Json all = q->List("");
    const size_t unfinished = Unfinished(all);
    AFM_FUZZ_CHECK(unfinished <= static_cast<size_t>(o.queue_capacity), "more unfinished jobs than queue_capacity");
    if (!writes_failed) AFM_FUZZ_CHECK(store.journal_size() == unfinished, "the journal does not hold exactly the unfinished jobs");
  }
  return 0;
}
