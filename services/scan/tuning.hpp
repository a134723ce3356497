// A job's auto_tune on the networked instrument (Job::auto_tune; thesis 6.5 steps 2-5): before the
// attempt's plant run, afm-scan asks afm-tuner for TUNE_GAIN on the job's own document
// (scan::AutoTuneGainRequest: the approach and the in-contact FRF experiment, run by afm-plant with
// the job's controller holding contact) and scans scan::TunedJob of its report - the job `afm sim`
// scans after scan::AutoTuneInProcess, so that the two images are equal bit for bit.
#pragma once
#include <functional>
#include <optional>
#include <string>

#include "../common/peers.hpp"
#include "afm/core/json_limits.hpp"
#include "afm/jobs/admission.hpp"
#include "afm/scan/auto_tune.hpp"
#include "endpoints.hpp"

namespace afm::services {

struct TuningOutcome {
  enum class Kind { kTuned, kFailed, kCancelled, kStopped };
  Kind kind = Kind::kFailed;
  std::optional<scan::Job> job;  // kTuned: the job to scan (its auto_tune_report set)
  std::string reason;            // kFailed, kCancelled: why ("auto_tune: ...")
};

struct TuningOptions {
  double match_timeout_s = 10;  // for afm-tuner's request reader and result writer to match
  double limit_s = 600;         // the whole procedure (thesis-rig: ~30 s of wall time)
  double silent_s = 6;          // afm-tuner's heartbeat older than this: it stopped
  double poll_s = 0.1;
};

// The tuning of attempt `attempt` of job `job_id`. The request id "tune-<job id's first 40
// characters>-<attempt>" (a safe file name) names afm-tuner's recordings; the plant runs it starts
// are those of afm-tuner's procedures (step 1, the approach, the experiment or the open-loop
// rounds), which a cancel (cancelled() true) ends through PlantCancel. Refusals of afm-tuner (its stop
// reasons: no contact, contact lost, SNR too low, resonance not found; the probe is retracted) end
// the job failed with them; a tuner that restarts or falls silent meanwhile too (the request is
// lost with it). When afm-scan stops (g_stop): kStopped, and the attempt is interrupted. With
// admission, the tuned job is checked against the ceilings (jobs::CheckTunedJob) and fails with its
// refusal.
inline TuningOutcome RunAutoTune(transport::DdsNode& n, ScanEndpoints& io, PeerHeartbeats& peers, const scan::Job& job,
                                 const std::string& job_id, int attempt, const PathPolicy* files, const TuningOptions& o,
                                 const std::function<bool()>& cancelled, const jobs::AdmissionOptions* admission = nullptr) {
  const std::string request_id = "tune-" + job_id.substr(0, 40) + "-" + std::to_string(attempt);
  auto stop = [] { return g_stop.load(); };
  TuningOutcome out;
  auto fail = [&](std::string why) {
    out.kind = TuningOutcome::Kind::kFailed;
    out.reason = "auto_tune: " + std::move(why);
    return out;
  };
  if (!transport::WaitMatched(o.match_timeout_s, o.poll_s, stop, io.tune, io.tune_result))
    return stop() ? TuningOutcome{TuningOutcome::Kind::kStopped, std::nullopt, ""}
                  : fail("afm-tuner of instrument '" + n.instrument() + "' is not running (start it, or submit the job without auto_tune)");
  peers.Poll();
  const auto before = peers.peers().Last("afm-tuner");
  const long tuner_pid = before ? before->pid : 0;
  auto m = transport::NewMessage<msg::TuneRequest>(n);
  m.request_id(request_id);
  m.kind(msg::TUNE_GAIN);
  m.request_json(scan::AutoTuneGainRequest(job).dump());
  io.tune.Write(m);
  bool cancel_sent = false;
  msg::TuneResult res;
  for (const double t0 = NowS(); NowS() - t0 < o.limit_s;) {
    if (stop()) return {TuningOutcome::Kind::kStopped, std::nullopt, ""};
    if (!cancel_sent && cancelled()) {  // ends afm-plant's run of the procedure; afm-tuner then answers
      // afm-tuner's plant runs (services/tuner/procedures.hpp): step 1 "<id 58>-air", the approach
      // "<id 60>-a", the closed-loop experiment "<id>", the open-loop rounds "<id 56>-r<k>" (k < 8).
      io.plant_cancel.Write(PlantCancelOf(n, request_id.substr(0, 58) + "-air"));
      io.plant_cancel.Write(PlantCancelOf(n, request_id.substr(0, 60) + "-a"));
      io.plant_cancel.Write(PlantCancelOf(n, request_id));
      if (job.auto_tune.open_loop_frf)
        for (int k = 0; k < 8; ++k) io.plant_cancel.Write(PlantCancelOf(n, request_id.substr(0, 56) + "-r" + std::to_string(k)));
      cancel_sent = true;
    }
    io.tune_result.Wait(std::chrono::milliseconds(static_cast<int>(o.poll_s * 1000)));
    while (io.tune_result.Take(&res)) {
      if (!transport::ForMe(n, res) || res.request_id() != request_id) continue;
      if (cancel_sent) return {TuningOutcome::Kind::kCancelled, std::nullopt, "cancelled during auto_tune"};
      if (!res.ok()) return fail(res.reason());
      auto report = ParseJsonText(res.report_json(), kReplyJsonLimits, "TuneResult.report_json");
      if (!report.ok()) return fail(report.message());
      auto tuned = scan::TunedJob(job, *report, files);
      if (!tuned.ok()) return {TuningOutcome::Kind::kFailed, std::nullopt, tuned.message()};  // "auto_tune: ..."
      if (admission != nullptr)  // the tuned speed against the ceilings (jobs::CheckTunedJob)
        if (Status st = jobs::CheckTunedJob(*tuned, *admission); !st.ok())
          return {TuningOutcome::Kind::kFailed, std::nullopt, st.message()};
      AFM_LOG("afm-scan", "%s: auto_tune: ki %.6g 1/s, speed %.4g um/s", job_id.c_str(),
              tuned->auto_tune_report["applied"]["ki_per_s"].get<double>(), tuned->auto_tune_report["applied"]["speed_um_s"].get<double>());
      out.kind = TuningOutcome::Kind::kTuned;
      out.job = std::move(*tuned);
      return out;
    }
    peers.Poll();
    const auto seen = peers.peers().Last("afm-tuner");
    if (seen && tuner_pid != 0 && seen->pid != tuner_pid)
      return fail("afm-tuner restarted during the tuning (pid " + std::to_string(tuner_pid) + " -> " + std::to_string(seen->pid) +
                  "); the procedure is lost");
    if (NowS() - t0 > o.silent_s && !peers.Fresh("afm-tuner", o.silent_s))
      return fail("no heartbeat of afm-tuner for " + FormatNumber(o.silent_s) + " s: it stopped during the tuning");
  }
  return fail("afm-tuner gave no result within " + FormatNumber(o.limit_s) + " s");
}

}  // namespace afm::services
