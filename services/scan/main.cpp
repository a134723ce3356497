// afm-scan: scan orchestration, the DDS adapter of the job library (libs/jobs). Accepts jobs
// (JobSubmit -> JobAck; jobs::Queue validates, the store journals under <data>/queue/ before the
// acknowledgement), runs them one at a time on afm-plant (PlantRun), feeds the plant's RecordBlocks
// to a jobs::Attempt (images, line plans, finished lines), publishes what it hands out (LinePlan,
// ImageLine, JobStatus), then JobResult with the files of <data>/jobs/<job_id>/ (those of `afm
// sim`). Attempts the instrument interrupts run again (jobs::RetryPolicy). JobQuery: list, result.
#include <malloc.h>
#include <unistd.h>
#include <string>
#include <thread>

#include "afm/core/json_limits.hpp"
#include "afm/jobs/attempt.hpp"
#include "afm/jobs/queue.hpp"
#include "afm/jobs/wire.hpp"
#include "requests.hpp"
#include "tuning.hpp"

namespace {

constexpr const char* kSvc = "afm-scan";
using afm::Json;
using afm::jobs::JobRecord;
using afm::jobs::JobState;
namespace msg = afm::msg;
namespace tr = afm::transport;
using afm::services::NowS;

class ScanService final : public afm::jobs::AttemptListener {
 public:
  ScanService(tr::DdsNode* n, afm::jobs::Store* store, const afm::jobs::RetryOptions& o, const afm::jobs::AdmissionOptions& ao,
              const afm::PathPolicy* files, const std::string& audit_path)
      : n_(*n),
        store_(store),
        queue_(store, ao, files),
        policy_(o),
        files_(files),
        hb_(n, kSvc),
        requests_(n, &queue_, store, &io_, audit_path) {}

  afm::Status Init() {
    AFM_RETURN_IF_ERROR(store_->Open());
    AFM_RETURN_IF_ERROR(io_.Create(n_));
    AFM_RETURN_IF_ERROR(peers_.Create(n_));
    // Jobs accepted before a restart run again (their folder is rewritten).
    const auto rec = queue_.Recover();
    for (const auto& e : rec.jobs) AFM_LOG(kSvc, "recovered queued job %s", e.id.c_str());
    for (const auto& why : rec.skipped) AFM_LOG(kSvc, "ignoring unreadable queue file %s", why.c_str());
    return afm::Status::Ok();
  }

  void Loop() {
    std::thread worker([this] { Worker(); });
    msg::JobSubmit sub;
    msg::JobCancel can;
    msg::JobQuery q;
    tr::Requester from;  // the authenticated sender (--secure), else anonymous
    const auto wait = std::chrono::milliseconds(static_cast<int>(policy_.options().idle_poll_s * 1000));
    while (!afm::services::g_stop.load()) {
      io_.submit.Wait(wait);
      while (io_.submit.Take(&sub, &from))
        if (sub.instrument() == n_.instrument())
          requests_.OnSubmit(sub, afm::services::RequesterOf(from));  // another schema: refused there
      while (io_.cancel.Take(&can, &from))
        if (tr::ForMe(n_, can)) requests_.OnCancel(can, afm::services::RequesterOf(from));
      while (io_.query.Take(&q, &from))
        if (tr::ForMe(n_, q)) requests_.OnQuery(q, afm::services::RequesterOf(from));
      bool busy = false;
      const std::string detail = queue_.Describe(&busy);
      hb_.Tick(busy ? msg::SERVICE_BUSY : msg::SERVICE_IDLE, detail);
    }
    worker.join();
  }

 private:
  void SendStatus(const JobRecord& e) { requests_.SendStatus(e); }
  void SendResult(const JobRecord& e) { requests_.SendResult(e); }

  template <class F>
  void Update(F f) {
    SendStatus(queue_.Update(id_, f));
  }

  // incomplete_attempt > 0: the job ends without its result after that attempt (Queue::Finish).
  void Finish(JobState state, const std::string& reason, int incomplete_attempt = 0) {
    const JobRecord done = queue_.Finish(id_, state, reason, incomplete_attempt);
    SendStatus(done);
    SendResult(done);
    AFM_LOG(kSvc, "%s %s%s%s", id_.c_str(), afm::jobs::ToWire(state), reason.empty() ? "" : ": ", reason.c_str());
  }

  void Worker() {
    while (!afm::services::g_stop.load()) {
      auto id = queue_.StartNext();
      if (!id) {
        std::this_thread::sleep_for(std::chrono::duration<double>(policy_.options().idle_poll_s));
        continue;
      }
      id_ = *id;
      RunJob();
      queue_.EndRunning();
      // A job's images, PNG rasters and files are freed by now; glibc keeps freed heap in its
      // arenas (one per thread that allocated), so a service running jobs for weeks would hold
      // its largest job's memory in every arena. Give the free pages back (memory soak, issue 11).
      malloc_trim(0);
    }
  }

  bool Fresh(const std::string& svc) const { return peers_.Fresh(svc, policy_.options().peer_fresh_s); }

  // Attempts until the job ends or the policy gives up (a stop leaves it in the journal). A job
  // recovered with attempts > 0 was interrupted by afm-scan's own stop (Fault::kScanRestarted).
  void RunJob() {
    const JobRecord start = *queue_.Find(id_);
    owner_ = start.client;  // its image lines go to the owner (--secure: its partition)
    afm::jobs::Fault kind = afm::jobs::Fault::kScanRestarted;
    std::string fault = "afm-scan stopped during the attempt";
    for (int attempt = start.attempts;;) {
      if (attempt > 0) {
        AFM_LOG(kSvc, "%s: attempt %d interrupted (%s): %s", id_.c_str(), attempt, afm::jobs::ToWire(kind), fault.c_str());
        if (auto why = policy_.FailureAfter(attempt, kind, fault, start.fail_on_interruption))
          return Finish(JobState::kFailed, *why, attempt);
        if (!WaitToRetry(attempt, fault)) return;
      }
      if (RunAttempt(&attempt, &kind, &fault) || afm::services::g_stop.load()) return;
    }
  }

  // Until the next attempt may start; false: the job was cancelled meanwhile, or afm-scan stops.
  bool WaitToRetry(int attempt, const std::string& fault) {
    const bool had_controller = peers_.peers().Known("afm-controller");
    for (const double t0 = NowS(); !afm::services::g_stop.load();
         std::this_thread::sleep_for(std::chrono::duration<double>(policy_.options().retry_poll_s))) {
      peers_.Poll();
      const auto w = policy_.WaitStep(attempt, fault, NowS() - t0, queue_.TakeCancel(), Fresh("afm-plant"),
                                      !had_controller || Fresh("afm-controller"));
      if (w.step == afm::jobs::RetryWait::kRun) return true;
      if (w.step == afm::jobs::RetryWait::kCancelled) return Finish(JobState::kCancelled, w.reason, attempt), false;
      Update([&](JobRecord& j) { afm::jobs::MarkWaiting(j, w.reason); });
    }
    return false;
  }

  // One attempt: true when the job ended (Finish was called), false when the instrument
  // interrupted it (*fault says how; recorded as <job dir>/interrupted-<attempt>.json); *attempt_out: its number.
  bool RunAttempt(int* attempt_out, afm::jobs::Fault* kind, std::string* fault) {
    const JobRecord e = *queue_.Find(id_);
    int attempt = 0;
    auto interrupted = [&](afm::jobs::Fault k, const std::string& why, const std::string& result) {
      *kind = k;
      *fault = why;
      if (auto st = store_->RecordInterruption(id_, attempt, why, result); !st.ok()) AFM_LOG(kSvc, "%s", st.message().c_str());
      return false;
    };
    peers_.Poll();
    auto doc = afm::ParseJsonText(e.document, afm::kFileJsonLimits, "job");  // accepted: within the submit limits
    auto job = doc.ok() ? afm::scan::Job::FromJson(*doc, "job", files_) : afm::Result<afm::scan::Job>(doc.status());
    if (!job.ok()) return Finish(JobState::kFailed, job.message()), true;
    const afm::Status begun = queue_.BeginAttempt(id_, &attempt);  // the attempt count, journalled
    *attempt_out = attempt;
    if (!begun.ok()) return interrupted(afm::jobs::Fault::kStorage, begun.message(), "");
    Update(afm::jobs::MarkEngaging);
    std::string document = e.document;  // what afm-plant scans
    if (job->auto_tune.enabled) {       // thesis 6.5 steps 2-5 first, by afm-tuner (tuning.hpp)
      Update(afm::jobs::MarkTuning);
      auto t = afm::services::RunAutoTune(
          n_, io_, peers_, *job, id_, attempt, files_, {}, [this] { return queue_.cancel_requested(); }, &queue_.admission());
      using K = afm::services::TuningOutcome::Kind;
      if (t.kind == K::kStopped) return interrupted(afm::jobs::Fault::kScanRestarted, "afm-scan stopped during auto_tune", "");
      if (t.kind != K::kTuned) return Finish(t.kind == K::kCancelled ? JobState::kCancelled : JobState::kFailed, t.reason), true;
      *job = std::move(*t.job);
      document = job->doc.dump();
      Update(afm::jobs::MarkTuned);
    }
    // Each attempt is its own plant run (after a restart of afm-scan the plant may still be
    // finishing the previous attempt, whose status and samples must not be taken for this one).
    const std::string run_id = "run-" + std::to_string(getpid()) + "-" + std::to_string(++runs_);
    queue_.SetRunId(run_id);
    const auto& o = policy_.options();  // afm-plant may start after afm-scan
    if (!tr::WaitMatched(
            o.plant_match_timeout_s, o.idle_poll_s, [] { return afm::services::g_stop.load(); }, io_.plant_run))
      return interrupted(afm::jobs::Fault::kPlantAbsent, "afm-plant is not running", "");  // it may start after us
    const auto resume = afm::jobs::ResumePointOf(*job, store_, id_, attempt);              // "resume": from the first line not finished
    if (resume)
      AFM_LOG(kSvc, "%s: attempt %d resumes at line %d of %d (lines before from attempt %d)", id_.c_str(), attempt, resume->from_line,
              job->scan.lines, resume->from_attempt);
    io_.plant_run.Write(afm::services::PlantRunOf(n_, run_id, document, resume ? resume->from_line : 0));
    afm::jobs::Attempt a(*job, run_id, store_->JobDir(id_), policy_.options(), tr::kPlanWindow, this, NowS(),
                         {store_, id_, attempt, job->interruption == "resume", resume ? &*resume : nullptr});
    afm::services::DriveAttempt(n_, io_, peers_, a, run_id, o.block_wait_s, true, 1e300);
    if (!a.over()) {  // afm-scan stops: the plant retracts Z; the attempt is recorded as interrupted
      io_.plant_cancel.Write(afm::services::PlantCancelOf(n_, run_id));
      afm::services::DriveAttempt(n_, io_, peers_, a, run_id, o.block_wait_s, false, NowS() + o.stop_retract_wait_s);
      a.Stop(std::string("afm-scan was stopped (SIGTERM or SIGINT) during the attempt; ") +
             (a.plant_ended() ? "afm-plant ended the run" : "afm-plant did not end the run in time"));
    }
    const auto c = a.Conclude(queue_.cancel_requested(), store_, id_, e.document);
    if (c.interrupted) return interrupted(c.fault, c.reason, c.result_json);
    if (c.outputs_written) Update([&](JobRecord& j) { j.out_dir = store_->JobDir(id_); });
    return Finish(c.state, c.reason), true;
  }

  // AttemptListener: what the attempt hands out, published.
  void Publish(const afm::frames::LinePlan& p) override { io_.plans->Publish(p); }
  void RasterStarted() override { Update(afm::jobs::MarkRasterStarted); }
  void Retracting() override { Update(afm::jobs::MarkRetracting); }
  void LineFinished(int l, int lines, const std::vector<double>& trace_m, const std::vector<double>& retrace_m, double eta_s) override {
    requests_.replies().Get(owner_).line.Write(afm::services::ImageLineOf(n_, id_, l, lines, trace_m, retrace_m));  // persisted before
    Update([&](JobRecord& j) { afm::jobs::MarkLineFinished(j, l, lines, eta_s); });
  }

  tr::DdsNode& n_;
  afm::jobs::Store* store_;
  afm::jobs::Queue queue_;
  afm::jobs::RetryPolicy policy_;
  const afm::PathPolicy* files_;
  afm::services::Heartbeat hb_;
  afm::services::ScanEndpoints io_;
  afm::services::PeerHeartbeats peers_;  // polled by the worker thread only
  afm::services::ScanRequests requests_;
  std::string id_, owner_;  // the running job and its owner (worker thread only)
  uint64_t runs_ = 0;
};

int Main(int argc, char** argv) {
  using namespace afm;
  ArgParser args(kSvc, "[--data DIR] [--allow DIRS] [--max-samples N ...]");
  services::DeclareDataOptions(&args, "results root: DIR/jobs/<job_id>/, queue in DIR/queue/ ($AFM_DATA_DIR)");
  jobs::DeclareAdmissionOptions(&args);
  args.epilog(std::string(services::kServiceEnvironment) + services::kDataEnvironment);
  services::Service svc;
  jobs::AdmissionOptions admission;  // the ceilings (docs/services.md, Operations)
  auto check = [&] { return jobs::AdmissionOptionsOf(args, &admission); };
  if (int rc = services::Start(kSvc, argc, argv, &args, true, &svc, check); rc >= 0) return rc;
  jobs::RetryOptions retry;
  if (std::string why; !retry.IsValid(&why)) return services::Refuse(kSvc, why, 2);
  const PathPolicy files = services::DataPolicyOf(args);
  auto store = jobs::MakeFileStore(args.get("data"));
  ScanService scan(svc.node.get(), store.get(), retry, admission, &files, args.get("data") + "/audit.jsonl");  // audit: --secure
  if (auto st = scan.Init(); !st.ok()) return services::Refuse(kSvc, st.message());
  AFM_LOG(kSvc, "ready (instrument %s, DDS domain %d, data %s, files from %s)", svc.cfg.instrument.c_str(), svc.cfg.domain_id,
          args.get("data").c_str(), files.DescribeReadRoots().c_str());
  scan.Loop();
  AFM_LOG(kSvc, "stopped");
  return afm::services::ExitCode();
}

}  // namespace

int main(int argc, char** argv) { return Main(argc, argv); }
