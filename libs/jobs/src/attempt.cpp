#include "afm/jobs/attempt.hpp"

#include "afm/core/json_limits.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "afm/scan/recorder.hpp"
#include "afm/scan/sim.hpp"

namespace afm::jobs {
namespace {

std::string Seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof(b), "%g", s);
  return b;
}

// The resume point's seam with its size: the mean height step (trace) from the last line taken
// over to the first line scanned again, against the median of the same step between the other
// neighbouring lines of the image.
Json SeamOf(const ResumePoint& p, int attempt, const scan::ImageAssembler& img) {
  Json seam = p.Seam(attempt);
  auto step = [&](int l) {
    const auto a = img.Row(scan::kTrace, scan::kHeightVz, l - 1), b = img.Row(scan::kTrace, scan::kHeightVz, l);
    double s = 0;
    for (size_t i = 0; i < a.size(); ++i) s += b[i] - a[i];
    return a.empty() ? 0.0 : s / static_cast<double>(a.size());
  };
  std::vector<double> others;
  for (int l = 1; l < p.lines; ++l)
    if (l != p.from_line) others.push_back(std::fabs(step(l)));
  std::sort(others.begin(), others.end());
  seam["seam_step_m"] = step(p.from_line);
  seam["median_line_step_m"] = others.empty() ? 0.0 : others[others.size() / 2];
  return seam;
}

}  // namespace

scan::RasterStart RasterStartOf(const frames::RecordBlock& b) {
  scan::RasterStart rs;
  rs.vz_ref_V = b.vz_ref_V;
  rs.z_ref_m = b.z_ref_m;
  rs.k_zp_m_per_V = b.k_zp_m_per_V;
  rs.sample_period_s = b.sample_period_s;
  rs.cal.k_xy_m_per_V = b.k_xy_m_per_V;
  rs.cal.sample_period_s = b.sample_period_s;
  rs.cal.setpoint_V = b.setpoint_V;
  rs.cal.e_rms0_V = b.e_rms0_V;
  rs.cal.n_epp_V = b.n_epp_V;
  rs.cal.dc_gain_V_per_V = b.dc_gain_V_per_V;
  return rs;
}

physics::PlantOutput TruthOf(const frames::RecordSample& s) {
  physics::PlantOutput o;
  o.psd_V = s.sensor.psd_V;
  o.lateral_psd_V = s.sensor.lateral_psd_V;
  o.x_m = s.sensor.x_m;
  o.y_m = s.sensor.y_m;
  o.z_m = s.sensor.z_m;
  o.deflection_m = s.deflection_m;
  o.force_N = s.force_N;
  o.height_m = s.height_m;
  o.in_contact = s.in_contact != 0;
  return o;
}

Attempt::Attempt(const scan::Job& job, std::string run_id, std::string dir, const RetryOptions& o, uint64_t plan_window,
                 AttemptListener* out, double now_s, AttemptLog log)
    : job_(job),
      run_id_(std::move(run_id)),
      dir_(std::move(dir)),
      o_(o),
      window_(plan_window),
      out_(out),
      log_(std::move(log)),
      t_last_event_(now_s) {}

void Attempt::Fail(Fault f, std::string reason) {
  plant_failed_ = true;
  plant_reason_ = std::move(reason);
  fault_ = f;
  aborted_ = true;
}

void Attempt::Stop(std::string reason) {
  const std::string result = result_json_;
  Fail(Fault::kScanRestarted, std::move(reason));
  result_json_ = result;
}

void Attempt::OnPlantStatus(PlantRunState state, Fault fault, const std::string& reason, const std::string& result_json, double now_s) {
  if (aborted_) return;
  t_last_event_ = now_s;
  if (state == PlantRunState::kEngaging) return;
  if (state == PlantRunState::kDone) {
    plant_done_ = true;
  } else {
    plant_failed_ = true;
    fault_ = fault;
  }
  result_json_ = result_json;
  plant_reason_ = reason;
  if (plant_failed_ && result_json_.empty()) aborted_ = true;  // failed before or without a raster
}

void Attempt::EndPlans() {
  frames::LinePlan end{};  // ends the plant's raster at once (it retracts)
  end.segment = frames::kPlanEnd;
  std::strncpy(end.run_id, run_id_.c_str(), sizeof(end.run_id) - 1);
  out_->Publish(end);
}

void Attempt::PumpPlans() {
  while (planner_ && !plans_ended_ && plans_sent_ < plans_started_ + window_) {
    frames::LinePlan lp{};
    const auto poll = planner_->Next(&lp);
    if (poll == scan::RasterPlanner::Poll::kWait) break;
    if (poll == scan::RasterPlanner::Poll::kDone) {
      lp = frames::LinePlan{};
      lp.sequence = planner_->plans_issued();
      lp.segment = frames::kPlanEnd;
      plans_ended_ = true;
    }
    std::strncpy(lp.run_id, run_id_.c_str(), sizeof(lp.run_id) - 1);
    out_->Publish(lp);
    ++plans_sent_;
  }
}

void Attempt::EmitLine(int l, double now_s) {
  const scan::ImageAssembler& img = raster_->image();
  const int lines = job_.scan.lines;
  const double el = now_s - t_raster_;
  const std::vector<double> trace = img.Row(scan::kTrace, scan::kHeightVz, l), retrace = img.Row(scan::kRetrace, scan::kHeightVz, l);
  if (log_.store) {
    const Json state = log_.resumable ? ResumeState(img, l, log_.attempt, vz_ref_V_, z_ref_m_) : Json();
    const std::string row = EncodeLine(l, trace, retrace, log_.resumable ? &state : nullptr);
    if (auto st = log_.store->PersistLine(log_.id, log_.attempt, l, row); !st.ok()) {
      Fail(Fault::kStorage, "line " + std::to_string(l) + " not persisted: " + st.message());
      EndPlans();  // the plant retracts; the lines before this one are on disk
      return;
    }
  }
  out_->LineFinished(l, lines, trace, retrace, el / (l + 1) * (lines - l - 1));
}

bool Attempt::OnBlock(const frames::RecordBlock& b, double now_s) {
  if (std::strncmp(b.run_id, run_id_.c_str(), sizeof(b.run_id)) != 0) return false;  // another run's leftovers
  if (aborted_) return true;
  t_last_event_ = now_s;
  if (b.block_seq != next_block_) {
    Fail(Fault::kRecordBlockLost, "record block " + std::to_string(next_block_) + " lost (got " + std::to_string(b.block_seq) + ")");
    return true;
  }
  ++next_block_;
  if (!raster_) {
    raster_ = std::make_unique<scan::RasterConsumer>(job_, job_.record ? dir_ + "/" + scan::kRecordingRelPath : "");
    scan::RasterStart rs = RasterStartOf(b);
    if (log_.resume) {  // the heights in the frame of the lines taken over
      rs.vz_ref_V = log_.resume->vz_ref_V;
      rs.z_ref_m = log_.resume->z_ref_m;
    }
    vz_ref_V_ = rs.vz_ref_V;
    z_ref_m_ = rs.z_ref_m;
    raster_->BeginRaster(rs);
    auto pl = scan::RasterPlanner::Create(job_.scan, rs.cal);
    if (pl.ok() && log_.resume) {
      Status st = pl->StartAt(log_.resume->from_line);
      if (st.ok()) st = log_.resume->RestoreInto(raster_->mutable_image());
      for (int l = 0; st.ok() && log_.store && l < log_.resume->from_line; ++l)
        st = log_.store->PersistLine(log_.id, log_.attempt, l, log_.resume->rows[l] + "\n");
      if (!st.ok()) {
        Fail(log_.store && st.code() == StatusCode::kIo ? Fault::kStorage : Fault::kNone,
             "resume at line " + std::to_string(log_.resume->from_line) + ": " + st.message());
        EndPlans();
        return true;
      }
      restored_samples_ = log_.resume->tally.samples;
    }
    if (!pl.ok() && job_.replay_recording.empty()) {
      Fail(Fault::kPlannerRejected, "line plans: " + pl.message());
      EndPlans();
      return true;
    }
    if (job_.replay_recording.empty()) planner_.emplace(std::move(*pl));
    if (!raster_->status().ok()) {
      Fail(Fault::kNone, raster_->status().message());
      EndPlans();
      return true;
    }
    t_raster_ = now_s;
    out_->RasterStarted();
  }
  for (uint32_t k = 0; k < b.count; ++k) {
    const frames::RecordSample& s = b.samples[k];
    const int l = s.sensor.line;
    if (log_.resume && cur_line_ < 0 && l >= 0 && l != log_.resume->from_line) {
      Fail(Fault::kNone, "resumed raster began at line " + std::to_string(l) + ", not " + std::to_string(log_.resume->from_line));
      EndPlans();
      return true;
    }
    if (l > cur_line_ && l >= 0) {
      for (int done_line = std::max(cur_line_, 0); done_line < l && cur_line_ >= 0 && !aborted_; ++done_line) EmitLine(done_line, now_s);
      if (aborted_) return true;
      cur_line_ = l;
    }
    raster_->OnSample(s.sensor, s.actuator, TruthOf(s));
    if (planner_) planner_->Observe(s.sensor);
    if (s.plan_seq != frames::kNoPlan) plans_started_ = std::max<uint64_t>(plans_started_, s.plan_seq + 1ull);
  }
  PumpPlans();
  if (b.flags & frames::kBlockLast) {
    last_block_ = true;
    // The line the raster ended in is finished only if the raster was not cut: the part of a
    // line that a stop, a lost controller or a stalled recorder cut is neither persisted nor
    // handed out.
    if (cur_line_ >= 0 && !(b.flags & frames::kBlockCut)) EmitLine(cur_line_, now_s);
    out_->Retracting();
  }
  return true;
}

void Attempt::OnTick(double now_s) {
  if (aborted_ || now_s - t_last_event_ <= o_.plant_silence_s) return;
  Fail(Fault::kPlantSilent, "afm-plant made no progress for " + Seconds(o_.plant_silence_s) + " s (no status, record block or new sample)");
}

void Attempt::OnPlantHeartbeat(const std::optional<PeerWatch::Seen>& last, double now_s) {
  if (aborted_ || plant_done_ || plant_failed_ || !last) return;
  const double age_s = now_s - last->t_s;
  const long pid = last->pid;
  if (plant_pid_ == 0) plant_pid_ = pid;
  if (pid == plant_pid_ && last->progress > plant_progress_) {  // samples advance: the plant works (a long settle, a slow retract)
    plant_progress_ = last->progress;
    t_last_event_ = std::max(t_last_event_, last->t_s);
  }
  if (age_s > o_.plant_heartbeat_timeout_s || pid != plant_pid_) {
    if (pid != plant_pid_)
      Fail(Fault::kPlantRestarted,
           "afm-plant restarted during the run (pid " + std::to_string(plant_pid_) + " -> " + std::to_string(pid) + ")");
    else
      Fail(Fault::kPlantStopped, "afm-plant stopped during the run (no heartbeat for " + Seconds(o_.plant_heartbeat_timeout_s) + " s)");
    result_json_.clear();
  }
}

Attempt::Conclusion Attempt::Conclude(bool cancel_requested, Store* store, const std::string& id, const std::string& document) {
  Conclusion c;
  auto end = [&](JobState s, std::string reason) {
    c.state = s;
    c.reason = std::move(reason);
    return c;
  };
  // An attempt that ends without its result keeps the recording of what it scanned (an
  // options.record job: the samples up to the cut, closed so that it can be read).
  auto keep_recording = [&](std::string reason) {
    if (raster_ && job_.record)
      if (auto st = raster_->Close(); !st.ok()) reason += " (the partial recording could not be closed: " + st.message() + ")";
    return reason;
  };
  if (plant_failed_ && IsInstrumentFault(fault_)) {
    c.interrupted = true;
    c.fault = fault_;
    c.reason = keep_recording(plant_reason_);
    c.result_json = result_json_;
    return c;
  }
  if ((plant_failed_ && result_json_.empty()) || !raster_)
    return end(JobState::kFailed, keep_recording(plant_reason_.empty() ? "no raster samples" : plant_reason_));
  // From the network (PlantRunStatus.result_json): bounded before it is parsed.
  auto seq = ParseJsonText(result_json_, kSequenceResultJsonLimits, "sequence result");
  if (!seq.ok()) return end(JobState::kFailed, seq.message());
  auto q = scan::SequenceResult::FromJson(*seq);
  if (!q.ok()) return end(JobState::kFailed, q.message());
  const scan::ImageAssembler& img = raster_->image();
  if (q->raster_samples != img.samples() - restored_samples_)
    return end(JobState::kFailed, "sample count mismatch: plant " + std::to_string(q->raster_samples) + ", recorded " +
                                      std::to_string(img.samples() - restored_samples_));
  if (log_.resume && q->start_line != log_.resume->from_line)
    return end(JobState::kFailed, "the plant's raster began at line " + std::to_string(q->start_line) + ", not at the resume line " +
                                      std::to_string(log_.resume->from_line));
  // A refused write: interrupted (the job runs again), what is persisted stays.
  auto storage = [&](const std::string& why) {
    c.interrupted = true;
    c.fault = Fault::kStorage;
    c.reason = why;
    c.result_json = result_json_;
    return c;
  };
  if (auto st = raster_->Close(); !st.ok()) return storage("recording: " + st.message());
  scan::SimResult r = scan::AssembleResult(job_, *q, img);
  if (log_.resume) r.summary["resumed"] = SeamOf(*log_.resume, log_.attempt, img);
  auto staging = store->StagingDir(id, log_.attempt);
  if (!staging.ok()) return storage("result files: " + staging.message());
  Status st = scan::WriteOutputs(job_, r, *staging);
  if (st.ok()) st = store->PublishResult(id, *staging, document);
  if (!st.ok()) {
    std::error_code ec;
    std::filesystem::remove_all(*staging, ec);  // frees what the half-written files took
    return storage("result files: " + st.message());
  }
  c.outputs_written = true;
  if (plant_failed_) return end(JobState::kFailed, plant_reason_);
  if (cancel_requested || q->stopped) return end(JobState::kCancelled, q->stop_reason.empty() ? "cancelled" : q->stop_reason);
  return end(JobState::kDone, "");
}

}  // namespace afm::jobs
