// afm-plant's service object (services/plant/main.cpp): its run queue, the arm handshake with the
// controller, the run of a sequence, an experiment or an approach on the sample clock, and the
// end of each run with its fault. Included once, by main.cpp.
#pragma once
#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <string>
#include <thread>
#include "afm/core/realtime.hpp"
#include "afm/scan/air_run.hpp"
#include "afm/scan/approach_run.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/paced_plant.hpp"
#include "afm/scan/plant_runs.hpp"
#include "afm/transport/messages.hpp"
#include "endpoints.hpp"

namespace afm_plant {

constexpr const char* kSvc = "afm-plant";
using afm::Json;
namespace msg = afm::msg;
namespace tr = afm::transport;
using afm::services::NowS;

constexpr double kArmTimeoutS = 5.0;    // how long afm-plant waits for a ControllerArmAck, s
constexpr size_t kMaxPendingRuns = 16;  // PlantRuns waiting to run; more are refused (FAULT_QUEUE_FULL)

class PlantService {
 public:
  PlantService(tr::DdsNode* n, tr::PlantLinkOptions lo, const afm::PathPolicy* files) : n_(*n), lo_(lo), files_(*files), hb_(n, kSvc) {}
  // Real-time options of each run's thread (configured before Loop).
  void set_realtime(const afm::RealtimeOptions& o) { rt_ = o; }

  afm::Status Init() { return io_.Create(n_, lo_); }
  void Loop() {
    msg::PlantRun req;
    msg::PlantCancel can;
    afm::scan::PendingRuns pending(kMaxPendingRuns);
    while (!afm::services::g_stop.load()) {
      io_.run.Wait(std::chrono::milliseconds(50));
      while (io_.run.Take(&req)) {
        if (!tr::ForMe(n_, req)) continue;
        if (auto st = pending.Offer(afm::services::FieldsOf(req)); !st.ok())
          Fail(req.job_id().substr(0, 63), st.message(), msg::FAULT_QUEUE_FULL);
      }
      while (io_.cancel.Take(&can)) {
        if (!tr::ForMe(n_, can)) continue;
        if (std::lock_guard<std::mutex> l(mu_); busy_.load() && running_ == can.job_id()) cancel_.store(true);
        if (pending.Cancel(can.job_id()))  // the running one, or unknown: nothing pending to answer
          SendStatus(can.job_id(), msg::PLANT_FAILED, msg::FAULT_CANCELLED, "cancelled before it started", "", 0);
      }
      if (!busy_.load() && !pending.empty()) {
        if (worker_.joinable()) worker_.join();
        const afm::scan::PlantRunFields next = *pending.Next();
        {
          std::lock_guard<std::mutex> l(mu_);
          running_ = next.run_id;
        }
        cancel_.store(false);
        busy_.store(true);
        worker_ = std::thread([this, next] {
          // The run thread answers the samples: its real-time options (afm-plant --rt).
          for (const std::string& w : afm::ApplyRealtime(rt_)) AFM_LOG(kSvc, "warning: --rt %s: %s", rt_.ToString().c_str(), w.c_str());
          Run(next);
          busy_.store(false);
        });
      }
      std::lock_guard<std::mutex> l(mu_);
      // progress: the run's samples (afm-scan tells a long settle or slow retract from a stuck plant)
      hb_.Tick(busy_.load() ? msg::SERVICE_BUSY : msg::SERVICE_IDLE, busy_.load() ? "running " + running_ : "no run", false,
               busy_.load() ? io_.link->progress() : 0);
    }
    cancel_.store(true);
    if (worker_.joinable()) worker_.join();
  }

 private:
  void SendStatus(const std::string& job, msg::PlantRunState state, msg::Fault fault, const std::string& reason, const std::string& result,
                  uint64_t overruns) {
    const auto s = afm::services::PlantRunStatusOf(n_, job, state, fault, reason, result, overruns);
    std::lock_guard<std::mutex> l(mu_);
    io_.status.Write(s);
  }
  // fault: what receivers branch on; sequence: the run's sequence result when the raster ran.
  void Fail(const std::string& id, const std::string& why, msg::Fault f = msg::FAULT_INVALID_REQUEST, const Json* sequence = nullptr) {
    AFM_LOG(kSvc, "run %s failed (%s): %s", id.c_str(), tr::ToString(f), why.c_str());
    SendStatus(id, msg::PLANT_FAILED, f, why, sequence != nullptr ? sequence->dump() : "", sequence != nullptr ? io_.link->overruns() : 0);
  }
  void Done(const std::string& id, const std::string& reason, const Json& result) {
    SendStatus(id, msg::PLANT_DONE, msg::FAULT_NONE, reason, result.dump(), io_.link->overruns());
  }

  // Arms the controller for the run and waits for its answer; Ok with its description.
  afm::Result<std::string> Arm(const std::string& id, const afm::scan::Job& job, const afm::scan::SimSetup& setup, double T,
                               msg::Fault* fault) {
    const auto arm = afm::services::ArmOf(n_, id, job.EffectiveControllerSpec(), T,
                                          static_cast<uint32_t>(setup.controller->context().max_samples_per_pass));
    {
      std::lock_guard<std::mutex> l(mu_);
      io_.arm.Write(arm);
    }
    msg::ControllerArmAck ack;
    for (const double t0 = NowS(); NowS() - t0 < kArmTimeoutS && !afm::services::g_stop.load();) {
      io_.arm_ack.Wait(std::chrono::milliseconds(100));
      while (io_.arm_ack.Take(&ack)) {
        if (!tr::ForMe(n_, ack) || ack.run_id() != id) continue;
        if (!ack.ok()) {
          *fault = msg::FAULT_CONTROLLER_REFUSED;
          return afm::Status::InvalidArgument("controller refused: " + ack.reason());
        }
        if (!io_.link->controller_present()) {
          *fault = msg::FAULT_CONTROLLER_UNSUBSCRIBED;
          return afm::Status::Unavailable("no controller subscribes to the sensor frames");
        }
        return ack.controller_json();
      }
    }
    *fault = msg::FAULT_CONTROLLER_ABSENT;
    return afm::Status::Unavailable("no controller answered ControllerArm within " + afm::FormatNumber(kArmTimeoutS) +
                                    " s (is afm-controller running?)");
  }

  // PLANT_RUN_APPROACH (scan/approach_run.hpp): open loop, no controller armed.
  void RunApproach(const afm::scan::PlantRunFields& req) {
    const std::string id = req.run_id;
    auto rq = afm::scan::ReadApproachRun(id, req.json, files_);
    if (!rq.ok()) return Fail(id.substr(0, 63), rq.message());
    auto setup = afm::scan::Configure(rq->job);
    if (!setup.ok()) return Fail(id, setup.message());
    tr::PlantLinkOptions o = lo_;
    if (auto st = afm::services::ApplyRunClock(static_cast<msg::RunClock>(req.mode), &o.mode); !st.ok()) return Fail(id, st.message());
    if (o.mode != tr::ClockMode::kLockstep) setup->plant = std::make_unique<afm::scan::PacedPlant>(std::move(setup->plant));
    SendStatus(id, msg::PLANT_ENGAGING, msg::FAULT_NONE, "", "", 0);
    const double t0 = NowS();
    auto r = afm::scan::RunApproachCurve(*setup, rq->record_dir + "/" + id);
    const double wall = NowS() - t0;
    setup->plant.reset();
    if (!r.ok()) return Fail(id, r.message(), msg::FAULT_INTERNAL);
    if (afm::services::g_stop.load()) return Fail(id, afm::services::kPlantStopping, msg::FAULT_PLANT_STOPPING);
    AFM_LOG(kSvc, "approach %s: %zu samples (%.3f s of instrument time) in %s, trigger %s", id.c_str(), r->samples, r->seconds,
            r->csv.c_str(), r->triggered ? "reached" : "not reached");
    Done(id, "",
         Json{{"curve", r->csv}, {"triggered", r->triggered}, {"samples", r->samples}, {"instrument_s", r->seconds}, {"wall_s", wall}});
  }

  // PLANT_RUN_AIR (scan/air_run.hpp): Vz excited out of contact, no controller armed; the
  // waveform from the injection port (afm-tuner) or generated here; recorded as an experiment.
  void RunAir(const afm::scan::PlantRunFields& req) {
    const std::string id = req.run_id;
    auto rq = afm::scan::ReadPlantRun(id, true, req.json, files_);
    if (!rq.ok()) return Fail(id.substr(0, 63), rq.message());
    const afm::scan::ExperimentRequest& x = rq->x;
    if (!rq->job.replay_recording.empty()) return Fail(id, "job.replay: the air run excites the instrument, not a replay");
    auto setup = afm::scan::Configure(rq->job);
    if (!setup.ok()) return Fail(id, setup.message());
    tr::PlantLinkOptions o = lo_;
    if (auto st = afm::services::ApplyRunClock(static_cast<msg::RunClock>(req.mode), &o.mode); !st.ok()) return Fail(id, st.message());
    o.sample_period_s = setup->plant->sample_period_s();
    if (o.mode != tr::ClockMode::kLockstep) setup->plant = std::make_unique<afm::scan::PacedPlant>(std::move(setup->plant));
    afm::scan::InjectionSource* src = nullptr;
    if (x.streamed) {
      io_.injection->Rearm(id, o.mode, o.lockstep_timeout_s, static_cast<uint64_t>(std::llround(1.0 / o.sample_period_s)));
      src = io_.injection.get();
    }
    SendStatus(id, msg::PLANT_ENGAGING, msg::FAULT_NONE, "", "", 0);
    const double t0 = NowS();
    auto r = afm::scan::RunAirExperiment(*setup, x.injection, src, &cancel_);
    const double wall = NowS() - t0;
    setup->plant.reset();
    if (!r.ok()) return Fail(id, r.message(), msg::FAULT_INTERNAL);
    if (afm::services::g_stop.load()) return Fail(id, afm::services::kPlantStopping, msg::FAULT_PLANT_STOPPING);
    if (x.streamed && io_.injection->loss().lost()) return Fail(id, r->stop_reason + "; the probe is retracted", msg::FAULT_INJECTION_LOST);
    if (cancel_.load()) return Fail(id, "cancelled; the probe is retracted", msg::FAULT_CANCELLED);
    auto sidecar = afm::scan::WriteExperimentRecording(r->rec, x.injection, rq->job, id, x.record_dir + "/" + id);
    if (!sidecar.ok()) return Fail(id, sidecar.message(), msg::FAULT_INTERNAL);
    AFM_LOG(kSvc, "air %s: %zu samples recorded in %s (%.3f s of instrument time, %.2f s)", id.c_str(), r->rec.r_V.size(), sidecar->c_str(),
            r->seconds, wall);
    Json res = afm::scan::AirRunJson(*r, *sidecar);
    res["wall_s"] = wall;
    res["injection_source"] = x.streamed ? "shm" : "generated";
    Done(id, "", res);
  }

  void Run(const afm::scan::PlantRunFields& req) {
    const std::string id = req.run_id;
    const auto kind = static_cast<msg::PlantRunKind>(req.kind);
    if (kind == msg::PLANT_RUN_APPROACH) return RunApproach(req);
    if (kind == msg::PLANT_RUN_AIR) return RunAir(req);
    const bool experiment = kind == msg::PLANT_RUN_EXPERIMENT;
    if (!experiment && kind != msg::PLANT_RUN_JOB) return Fail(id, afm::services::KindRefusal(kind));
    auto rq = afm::scan::ReadPlantRun(id, experiment, req.json, files_);
    if (!rq.ok()) return Fail(id.substr(0, 63), rq.message());
    const afm::scan::ExperimentRequest& x = rq->x;
    const bool streamed = x.streamed;  // the waveform comes as InjectionBlocks (afm-tuner)
    const afm::scan::Job* job = &rq->job;
    if (req.start_line != 0 && (experiment || !job->replay_recording.empty() || req.start_line < 0 || req.start_line >= job->scan.lines))
      return Fail(id, "start_line: " + std::to_string(req.start_line) + " (allowed: 0, or [0, " + std::to_string(job->scan.lines) +
                          ") for a scan job that is not a replay)");
    auto setup = afm::scan::Configure(*job);
    if (!setup.ok()) return Fail(id, setup.message());
    tr::PlantLinkOptions o = lo_;
    if (auto st = afm::services::ApplyRunClock(static_cast<msg::RunClock>(req.mode), &o.mode); !st.ok()) return Fail(id, st.message());
    o.sample_period_s = setup->plant->sample_period_s();
    msg::Fault fault = msg::FAULT_INTERNAL;
    auto ctl = Arm(id, *job, *setup, o.sample_period_s, &fault);
    if (!ctl.ok()) return Fail(id, ctl.message(), fault);
    io_.link->Rearm(o);
    io_.records->SetRun(id, o.mode, o.record_timeout_s, &cancel_);
    SendStatus(id, msg::PLANT_ENGAGING, msg::FAULT_NONE, "", "", 0);
    const bool lockstep = o.mode == tr::ClockMode::kLockstep;
    AFM_LOG(kSvc, "run %s: %s clock, controller %s%s", id.c_str(), lockstep ? "lockstep" : "realtime", ctl->c_str(),
            req.start_line > 0 ? (", raster from line " + std::to_string(req.start_line)).c_str() : "");
    // Real time: every sample of the run (engage and retract ramps included) is paced.
    afm::scan::PacedPlant* paced = nullptr;
    if (!lockstep) {
      auto p = std::make_unique<afm::scan::PacedPlant>(std::move(setup->plant));
      paced = p.get();
      setup->plant = std::move(p);
    }
    // The raster's X/Y trajectory comes from afm-scan as line plans (1 s of silence in real time
    // or the lockstep timeout ends the raster and retracts).
    const uint64_t one_s = static_cast<uint64_t>(std::llround(1.0 / o.sample_period_s));
    io_.plans->Rearm(id, o.mode, o.lockstep_timeout_s, one_s, io_.records.get());
    const double t0 = NowS();
    if (experiment) {
      afm::scan::ExperimentOptions eo;
      eo.feedback = io_.link.get();
      eo.stop = &cancel_;
      if (streamed) {
        io_.injection->Rearm(id, o.mode, o.lockstep_timeout_s, one_s);
        eo.injection = io_.injection.get();
      }
      auto xr = afm::scan::RunInjectionExperiment(*setup, x.injection, eo);
      const double wall = NowS() - t0;
      setup->plant.reset();
      if (!xr.ok()) return Fail(id, xr.message(), msg::FAULT_INTERNAL);
      if (afm::services::g_stop.load()) return Fail(id, afm::services::kPlantStopping, msg::FAULT_PLANT_STOPPING);
      if (io_.link->lost()) return Fail(id, xr->sequence.stop_reason, msg::FAULT_CONTROLLER_SILENT);
      if (streamed && io_.injection->loss().lost()) return Fail(id, xr->sequence.stop_reason, msg::FAULT_INJECTION_LOST);
      auto sidecar = afm::scan::WriteExperimentRecording(*xr, x.injection, *job, id, x.record_dir + "/" + id);
      if (!sidecar.ok()) return Fail(id, sidecar.message(), msg::FAULT_INTERNAL);
      AFM_LOG(kSvc, "experiment %s: %zu samples recorded in %s (%.2f s)", id.c_str(), xr->r_V.size(), sidecar->c_str(), wall);
      return Done(id, "",
                  Json{{"recording", *sidecar},
                       {"samples", xr->r_V.size()},
                       {"sequence", xr->sequence.ToJson()},
                       {"wall_s", wall},
                       {"overruns", io_.link->overruns()},
                       {"injection_source", streamed ? "shm" : "generated"},
                       {"injection_late_samples", streamed ? io_.injection->late_samples() : 0}});
    }
    afm::scan::SequenceOptions so;
    so.feedback = io_.link.get();
    so.observer = io_.records.get();
    so.plans = io_.plans.get();
    so.stop = &cancel_;
    so.start_line = req.start_line;
    auto q = afm::scan::RunSequence(*setup, so);
    const double wall = NowS() - t0;
    const uint64_t late = paced ? paced->late_samples() : 0;
    setup->plant.reset();
    if (!q.ok()) return Fail(id, q.message(), msg::FAULT_INTERNAL);
    AFM_LOG(kSvc, "run %s: %llu samples in %.2f s (%.0f samples/s), overruns %llu, late steps %llu, stale %llu%s%s", id.c_str(),
            static_cast<unsigned long long>(q->samples), wall, q->samples / std::max(wall, 1e-9),
            static_cast<unsigned long long>(io_.link->overruns()), static_cast<unsigned long long>(late),
            static_cast<unsigned long long>(io_.link->stale()), q->stopped ? ", stopped: " : "", q->stop_reason.c_str());
    Json res = q->ToJson();
    res["wall_s"] = wall;
    res["overruns"] = io_.link->overruns();
    res["clock"] = lockstep ? "lockstep" : "realtime";
    res["late_samples"] = late;  // real time: plant steps that ended more than a period late
    const auto end = afm::services::EndOfRun(io_, q->stop_reason, o.sample_period_s, afm::services::g_stop.load(), &res);
    if (end.fault != msg::FAULT_NONE) return Fail(id, end.reason, end.fault, &res);
    Done(id, q->stopped ? "cancelled" : "", res);
  }

  tr::DdsNode& n_;
  tr::PlantLinkOptions lo_;
  const afm::PathPolicy& files_;
  afm::services::Heartbeat hb_;
  afm::services::PlantEndpoints io_;
  std::mutex mu_;  // guards the writers used by both threads, and running_
  std::atomic<bool> cancel_{false}, busy_{false};
  std::string running_;
  std::thread worker_;
  afm::RealtimeOptions rt_;
};

}  // namespace afm_plant
