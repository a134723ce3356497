// afm-plant: the instrument hardware of the networked instrument. Backends: the simulated
// instrument of any profile (libs/physics), and the replay of a recorded raster (replay jobs,
// scan/replay.hpp: the recording's sensor channels played open loop on the same clock). It owns the sample clock (lockstep or paced real time,
// shm.hpp) and runs a job's sequence (scan::RunSequence: engage, hand-over, settle, raster,
// retract) when afm-scan sends PlantRun over DDS; the raster's X/Y trajectory is played from the
// line plans afm-scan sends over shared memory (LinePlan, scan::PlanTrajectory). The feedback answers come from whichever
// controller serves the instrument's ActuatorFrame service (afm-controller or an external one),
// armed per run with ControllerArm; the raster samples go to recorders as RecordBlocks.
// Silence of the controller ends the raster and retracts Z (RunSequence + ShmPlantLink::lost);
// the run then fails with the reason.
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>

#include "../common/service.hpp"
#include "paced_plant.hpp"
#include "afm/core/json.hpp"
#include "afm/doctor/recording.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/sim.hpp"
#include "afm/transport/messages.hpp"
#include "afm/transport/shm.hpp"

namespace {

constexpr const char* kSvc = "afm-plant";

struct Options {
  afm::transport::ClockMode mode = afm::transport::ClockMode::kLockstep;
  double lockstep_timeout_s = 2.0;
  uint32_t silence_samples = 600;
};

int Main(int argc, char** argv) {
  using namespace afm;
  services::InstallSignals();
  Options opt;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto need = [&](const char* name) -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "afm-plant: %s needs a value\n", name);
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::printf("usage: afm-plant [--mode lockstep|realtime] [--timeout-s S] [--silence-samples N]\n"
                  "  --mode             default sample clock of runs that do not name one (lockstep)\n"
                  "  --timeout-s        lockstep: controller lost after S s without an answer, [0.01, 60] (2)\n"
                  "  --silence-samples  real time: controller lost after N missing answers, [1, 1e6] (600)\n"
                  "Environment: AFM_INSTRUMENT, AFM_DDS_DOMAIN, AFM_DDS_INTERFACES, AFM_DDS_PEERS.\n");
      return 0;
    } else if (a == "--mode") {
      auto m = transport::ParseClockMode(need("--mode"));
      if (!m.ok()) {
        std::fprintf(stderr, "afm-plant: --%s\n", m.message().c_str());
        return 2;
      }
      opt.mode = *m;
    } else if (a == "--timeout-s") {
      opt.lockstep_timeout_s = std::atof(need("--timeout-s"));
      if (!(opt.lockstep_timeout_s >= 0.01 && opt.lockstep_timeout_s <= 60)) {
        std::fprintf(stderr, "afm-plant: --timeout-s out of range (allowed [0.01, 60] s)\n");
        return 2;
      }
    } else if (a == "--silence-samples") {
      const double v = std::atof(need("--silence-samples"));
      if (!(v >= 1 && v <= 1e6)) {
        std::fprintf(stderr, "afm-plant: --silence-samples out of range (allowed [1, 1e6])\n");
        return 2;
      }
      opt.silence_samples = static_cast<uint32_t>(v);
    } else {
      std::fprintf(stderr, "afm-plant: unknown option '%s' (see --help)\n", a.c_str());
      return 2;
    }
  }
  auto cfg = transport::DdsConfig::FromEnv();
  if (!cfg.ok()) {
    std::fprintf(stderr, "afm-plant: %s\n", cfg.message().c_str());
    return 2;
  }
  if (auto st = transport::InitShm(std::string(kSvc) + "-" + cfg->instrument); !st.ok()) {
    std::fprintf(stderr, "afm-plant: %s\n", st.message().c_str());
    return 1;
  }
  auto node = transport::DdsNode::Create(*cfg, kSvc);
  if (!node.ok()) {
    std::fprintf(stderr, "afm-plant: %s\n", node.message().c_str());
    return 1;
  }
  transport::DdsNode& n = **node;
  auto run_r = n.MakeReader<msg::PlantRun>(transport::topics::kPlantRun);
  auto cancel_r = n.MakeReader<msg::PlantCancel>(transport::topics::kPlantCancel);
  auto status_w = n.MakeWriter<msg::PlantRunStatus>(transport::topics::kPlantRunStatus);
  auto arm_w = n.MakeWriter<msg::ControllerArm>(transport::topics::kControllerArm);
  auto arm_ack_r = n.MakeReader<msg::ControllerArmAck>(transport::topics::kControllerArmAck);
  if (!run_r.ok() || !cancel_r.ok() || !status_w.ok() || !arm_w.ok() || !arm_ack_r.ok()) {
    std::fprintf(stderr, "afm-plant: cannot create the DDS endpoints\n");
    return 1;
  }
  transport::PlantLinkOptions lo;
  lo.mode = opt.mode;
  lo.lockstep_timeout_s = opt.lockstep_timeout_s;
  lo.silence_samples = opt.silence_samples;
  auto link = transport::ShmPlantLink::Create(cfg->instrument, lo);
  auto rec = transport::ShmRecordPublisher::Create(cfg->instrument);
  auto plans = transport::ShmPlanSubscriber::Create(cfg->instrument);
  auto injection = transport::ShmInjectionSubscriber::Create(cfg->instrument);
  if (!link.ok() || !rec.ok() || !plans.ok() || !injection.ok()) {
    std::fprintf(stderr, "afm-plant: %s\n", !link.ok() ? link.message().c_str()
                                           : !rec.ok() ? rec.message().c_str()
                                           : !plans.ok() ? plans.message().c_str() : injection.message().c_str());
    return 1;
  }
  (*rec)->SetPlanCursor(plans->get());
  services::Heartbeat hb(&n, kSvc);
  AFM_LOG(kSvc, "ready (instrument %s, DDS domain %d, default clock %s)", cfg->instrument.c_str(), cfg->domain_id,
          opt.mode == transport::ClockMode::kLockstep ? "lockstep" : "realtime");

  std::mutex mu;  // guards the writers used by both threads
  auto send_status = [&](const std::string& job, msg::PlantRunState state, msg::Fault fault, const std::string& reason,
                         const std::string& result, uint64_t overruns) {
    auto s = transport::NewMessage<msg::PlantRunStatus>(n);
    s.job_id(job);
    s.state(state);
    s.fault(fault);
    s.reason(reason);
    s.result_json(result);
    s.overruns(overruns);
    std::lock_guard<std::mutex> l(mu);
    status_w->Write(s);
  };

  std::atomic<bool> cancel{false};
  std::atomic<bool> busy{false};
  std::string running;  // job id (worker thread owns it while busy)
  std::thread worker;

  auto run_job = [&](msg::PlantRun req) {
    const std::string id = req.job_id();
    // fault: what afm-scan branches on (an instrument fault interrupts the job, others end it).
    auto fail_as = [&](msg::Fault fault, const std::string& why) {
      AFM_LOG(kSvc, "run %s failed (%s): %s", id.c_str(), transport::ToString(fault), why.c_str());
      send_status(id, msg::PLANT_FAILED, fault, why, "", 0);
    };
    auto fail = [&](const std::string& why) { fail_as(msg::FAULT_INVALID_REQUEST, why); };
    Json doc;
    try {
      doc = Json::parse(req.job_json());
    } catch (const std::exception& e) {
      return fail(std::string("job: not JSON: ") + e.what());
    }
    const bool experiment = req.kind() == msg::PLANT_RUN_EXPERIMENT;
    if (!experiment && req.kind() != msg::PLANT_RUN_JOB)
      return fail("kind: " + std::to_string(static_cast<unsigned>(req.kind())) + " (allowed: PLANT_RUN_JOB, PLANT_RUN_EXPERIMENT)");
    scan::InjectionSpec inj;
    std::string record_dir;
    bool streamed = false;  // the waveform comes as InjectionBlocks (afm-tuner), else generated here
    if (experiment) {
      if (!doc.is_object() || !doc.contains("job") || !doc.contains("injection"))
        return fail("experiment: expected {\"job\", \"injection\", \"record_dir\"}");
      auto i = scan::InjectionSpec::FromJson(doc["injection"], "experiment.injection");
      if (!i.ok()) return fail(i.message());
      inj = *i;
      record_dir = doc.value("record_dir", std::string());
      const std::string src = doc.value("injection_source", std::string("generated"));
      if (src != "generated" && src != "shm") return fail("experiment.injection_source: '" + src + "' (allowed: generated, shm)");
      streamed = src == "shm";
      if (record_dir.empty() || record_dir[0] != '/') return fail("experiment.record_dir: an absolute directory is required");
      Json j = doc["job"];
      doc = j;
    }
    auto job = scan::Job::FromJson(doc, "job");
    if (!job.ok()) return fail(job.message());
    auto setup = scan::Configure(*job);
    if (!setup.ok()) return fail(setup.message());
    transport::PlantLinkOptions o = lo;
    if (req.mode() == msg::RUN_CLOCK_LOCKSTEP) o.mode = transport::ClockMode::kLockstep;
    else if (req.mode() == msg::RUN_CLOCK_REALTIME) o.mode = transport::ClockMode::kRealtime;
    else if (req.mode() != msg::RUN_CLOCK_DEFAULT)
      return fail("mode: " + std::to_string(static_cast<unsigned>(req.mode())) +
                  " (allowed: RUN_CLOCK_DEFAULT, RUN_CLOCK_LOCKSTEP, RUN_CLOCK_REALTIME)");
    o.sample_period_s = setup->plant->sample_period_s();
    // Arm the controller for this run and wait for its answer.
    auto arm = transport::NewMessage<msg::ControllerArm>(n);
    arm.run_id(id);
    arm.spec_json(job->EffectiveControllerSpec().dump());
    arm.sample_period_s(o.sample_period_s);
    arm.max_samples_per_pass(static_cast<uint32_t>(setup->controller->context().max_samples_per_pass));
    {
      std::lock_guard<std::mutex> l(mu);
      arm_w->Write(arm);
    }
    bool armed = false;
    msg::Fault arm_fault = msg::FAULT_CONTROLLER_ABSENT;
    std::string why = "no controller answered ControllerArm within 5 s (is afm-controller running?)";
    const double t_arm = services::NowS();
    msg::ControllerArmAck ack;
    while (!armed && services::NowS() - t_arm < 5.0 && !services::g_stop.load()) {
      arm_ack_r->Wait(std::chrono::milliseconds(100));
      while (arm_ack_r->Take(&ack)) {
        if (!transport::ForMe(n, ack) || ack.run_id() != id) continue;
        if (!ack.ok()) {
          arm_fault = msg::FAULT_CONTROLLER_REFUSED;
          why = "controller refused: " + ack.reason();
          break;
        }
        armed = true;
      }
      if (!ack.ok() && ack.run_id() == id) break;
    }
    if (!armed) return fail_as(arm_fault, why);
    if (!(*link)->controller_present())
      return fail_as(msg::FAULT_CONTROLLER_UNSUBSCRIBED, "no controller subscribes to the sensor frames");
    (*link)->Rearm(o);
    (*rec)->SetRun(id);
    send_status(id, msg::PLANT_ENGAGING, msg::FAULT_NONE, "", "", 0);
    AFM_LOG(kSvc, "run %s: %s clock, controller %s", id.c_str(),
            o.mode == transport::ClockMode::kLockstep ? "lockstep" : "realtime", ack.controller_json().c_str());
    // Real time: every sample of the run (engage and retract ramps included) is paced.
    std::unique_ptr<physics::Plant> own = std::move(setup->plant);
    services::PacedPlant* paced = nullptr;
    if (o.mode == transport::ClockMode::kRealtime) {
      auto p = std::make_unique<services::PacedPlant>(own.get());
      paced = p.get();
      setup->plant = std::move(p);
    } else {
      setup->plant = std::move(own);
    }
    // The raster's X/Y trajectory comes from afm-scan as line plans (1 s of silence in real time
    // or the lockstep timeout ends the raster and retracts).
    (*plans)->Rearm(id, o.mode, o.lockstep_timeout_s, static_cast<uint64_t>(std::llround(1.0 / o.sample_period_s)),
                    rec->get());
    scan::SequenceOptions so;
    so.feedback = link->get();
    so.observer = rec->get();
    so.plans = plans->get();
    so.stop = &cancel;
    const double t0 = services::NowS();
    if (experiment) {
      scan::ExperimentOptions eo;
      eo.feedback = link->get();
      eo.stop = &cancel;
      if (streamed) {
        (*injection)->Rearm(id, o.mode, o.lockstep_timeout_s, static_cast<uint64_t>(std::llround(1.0 / o.sample_period_s)));
        eo.injection = injection->get();
      }
      auto xr = scan::RunInjectionExperiment(*setup, inj, eo);
      const double wall = services::NowS() - t0;
      setup->plant.reset();
      own.reset();
      if (!xr.ok()) return fail_as(msg::FAULT_INTERNAL, xr.message());
      if ((*link)->lost()) return fail_as(msg::FAULT_CONTROLLER_SILENT, xr->sequence.stop_reason);
      if (streamed && (*injection)->loss().lost()) return fail_as(msg::FAULT_INJECTION_LOST, xr->sequence.stop_reason);
      // The recording (afm-recording/1): input Vz as applied, output PSD, every other channel.
      doctor::Recording r;
      r.sample_rate_hz = xr->sample_rate_hz;
      r.input_name = "vz_V";
      r.output_name = "psd_V";
      r.time_name = "t_s";
      r.experiment = "injection experiment " + id + " (" + inj.kind + ", " + std::to_string(inj.amplitude_V) +
                     " V, " + std::to_string(inj.f_min_hz) + " - " + std::to_string(inj.f_max_hz) + " Hz) on " +
                     job->profile_name + ", controller " + job->EffectiveControllerSpec().dump();
      r.u = xr->vz_V;
      r.y = xr->psd_V;
      r.t = xr->t_s;
      r.nominal_json = Json{{"profile", job->profile_name}};
      std::vector<double> contact(xr->contact.begin(), xr->contact.end());
      const std::string dir = record_dir + "/" + id;
      std::error_code ec;
      std::filesystem::create_directories(dir, ec);
      const std::string sidecar = dir + "/recording.json";
      auto st = doctor::WriteRecording(sidecar, r,
                                       {{"r_V", xr->r_V}, {"controller_V", xr->controller_V}, {"x_m", xr->x_m},
                                        {"y_m", xr->y_m}, {"z_m", xr->z_m}, {"lateral_V", xr->lateral_V},
                                        {"force_N_truth", xr->force_N}, {"in_contact_truth", contact}});
      if (!st.ok()) return fail_as(msg::FAULT_INTERNAL, st.message());
      Json res = {{"recording", sidecar}, {"samples", xr->r_V.size()}, {"sequence", xr->sequence.ToJson()},
                  {"wall_s", wall}, {"overruns", (*link)->overruns()},
                  {"injection_source", streamed ? "shm" : "generated"},
                  {"injection_late_samples", streamed ? (*injection)->late_samples() : 0}};
      AFM_LOG(kSvc, "experiment %s: %zu samples recorded in %s (%.2f s)", id.c_str(), xr->r_V.size(), sidecar.c_str(), wall);
      send_status(id, msg::PLANT_DONE, msg::FAULT_NONE, "", res.dump(), (*link)->overruns());
      return;
    }
    auto q = scan::RunSequence(*setup, so);
    const double wall = services::NowS() - t0;
    const uint64_t late = paced ? paced->late_samples() : 0;
    setup->plant.reset();  // the pacer before the plant it wraps
    own.reset();
    if (!q.ok()) return fail_as(msg::FAULT_INTERNAL, q.message());
    AFM_LOG(kSvc, "run %s: %llu samples in %.2f s (%.0f samples/s), overruns %llu, late steps %llu, stale %llu%s%s", id.c_str(),
            static_cast<unsigned long long>(q->samples), wall, q->samples / std::max(wall, 1e-9),
            static_cast<unsigned long long>((*link)->overruns()), static_cast<unsigned long long>(late), static_cast<unsigned long long>((*link)->stale()),
            q->stopped ? ", stopped: " : "", q->stop_reason.c_str());
    Json res = q->ToJson();
    res["wall_s"] = wall;
    res["overruns"] = (*link)->overruns();
    res["clock"] = o.mode == transport::ClockMode::kLockstep ? "lockstep" : "realtime";
    res["late_samples"] = late;  // real time: plant steps that ended more than a period late
    const msg::Fault fault = (*link)->lost()            ? msg::FAULT_CONTROLLER_SILENT
                             : (*plans)->loss().lost() ? msg::FAULT_PLAN_LOST
                                                       : msg::FAULT_NONE;
    const bool lost = fault != msg::FAULT_NONE;
    send_status(id, lost ? msg::PLANT_FAILED : msg::PLANT_DONE, fault,
                lost ? q->stop_reason : (q->stopped ? "cancelled" : ""), res.dump(), (*link)->overruns());
  };

  msg::PlantRun req;
  msg::PlantCancel can;
  std::deque<msg::PlantRun> pending;
  while (!services::g_stop.load()) {
    run_r->Wait(std::chrono::milliseconds(50));
    while (run_r->Take(&req))
      if (transport::ForMe(n, req)) pending.push_back(req);
    while (cancel_r->Take(&can)) {
      if (!transport::ForMe(n, can)) continue;
      for (auto it = pending.begin(); it != pending.end(); ++it)
        if (it->job_id() == can.job_id()) {
          send_status(can.job_id(), msg::PLANT_FAILED, msg::FAULT_CANCELLED, "cancelled before it started", "", 0);
          pending.erase(it);
          break;
        }
      if (busy.load()) {
        std::lock_guard<std::mutex> l(mu);
        if (running == can.job_id()) cancel.store(true);
      }
    }
    if (!busy.load() && !pending.empty()) {
      if (worker.joinable()) worker.join();
      msg::PlantRun next = pending.front();
      pending.pop_front();
      {
        std::lock_guard<std::mutex> l(mu);
        running = next.job_id();
      }
      cancel.store(false);
      busy.store(true);
      worker = std::thread([&, next] {
        run_job(next);
        busy.store(false);
      });
    }
    std::string detail;
    {
      std::lock_guard<std::mutex> l(mu);
      detail = busy.load() ? "running " + running : "no run";
    }
    std::lock_guard<std::mutex> l(mu);
    hb.Tick(busy.load() ? msg::SERVICE_BUSY : msg::SERVICE_IDLE, detail);
  }
  cancel.store(true);
  if (worker.joinable()) worker.join();
  AFM_LOG(kSvc, "stopped");
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return Main(argc, argv); }
