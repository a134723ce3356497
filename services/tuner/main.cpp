// afm-tuner: home of the automatic procedures and the model doctor on the networked instrument.
// Serves TuneRequest over DDS:
//   kind TUNE_DOCTOR: request_json {"recording": sidecar path on this machine (afm-recording/1) |
//                  "experiment": {"job", "injection"} (recorded by afm-plant first, as "frf"),
//                  optional "nominal": the nominal model (afm-recording/1 nominal forms; default
//                  the recording's), optional "options": doctor::Options::FromJson (the
//                  options of `afm doctor`)}
//                  -> TuneResult.report_json = the doctor's report (afm doctor) + "recording".
//   kind TUNE_FRF: request_json {"job": afm-job/1 (profile, sample, set-point, the controller that
//                  holds contact), "injection": scan::InjectionSpec JSON (optional)}
//                  -> afm-plant runs the injection experiment (engage, hold with r[k] added to
//                  Vz; r streamed from here as InjectionBlocks over shared memory) and records
//                  it under <data>/recordings/<request_id>/ (afm-recording/1);
//                  the reply has the FRF Vz -> PSD (G = P_ry / P_ru) and the recording's path.
//   kind TUNE_APPROACH: request_json {"job": afm-job/1} -> afm-plant runs one open-loop approach
//                  to the job's set-point and retract (thesis 6.5 step 2) and writes
//                  <data>/recordings/<request_id>/force_curves.csv; the reply (afm-approach/1) has
//                  the analysis: contact point, DC gain near zero force, pull-off, noise p-p / RMS.
//                  "no contact" when the trigger was not reached.
//   kind TUNE_GAIN: request_json {"job", "injection"?, "delta"?, "setpoint"?, "frf"?, "air"?} ->
//                  ("air": true: step 1 first, as TUNE_AIR) the approach, the FRF experiment, the
//                  first modes and the 6.5 gain selection (afm-gain/1).
//   kind TUNE_RAOC: request_json TUNE_GAIN's and "min_gain_margin_db"? -> the same measurements,
//                  then the first pole-zero pair with its dampings fitted to the measured FRF, the
//                  RAOC's parameters and projection bounds (6.9.1), its frozen loop's gain margin,
//                  the speed 4 R_p f_r1 and the smallest set-point (6.97) (afm-raoc/1).
//   kind TUNE_AIR: request_json {"job", "injection"?} -> afm-plant excites Vz out of contact
//                  (PLANT_RUN_AIR); the first bending resonance and its peak (afm-air/1).
//   kind TUNE_CREEP: request_json {"job", "options"?} -> thesis 5.2.3: the approach, the drift out
//                  of contact, a Vz step in contact; the 4th-6th order creep model and the job's
//                  creep_compensation that inverts it (afm-creep/1).
// Other kinds are refused with the list of the supported ones.
#include "procedures.hpp"

namespace {

using namespace afm_tuner;

int Main(int argc, char** argv) {
  using namespace afm;
  ArgParser args(kSvc,
                 "[--data DIR] [--allow DIRS]  (serves TuneRequest, kinds \"doctor\", \"frf\", \"approach\", \"gain\", \"raoc\", "
                 "\"air\" and \"creep\", over DDS)");
  services::DeclareDataOptions(&args, "recordings go to DIR/recordings/<request_id>/ ($AFM_DATA_DIR)");
  args.epilog(std::string(services::kServiceEnvironment) + services::kDataEnvironment);
  services::Service svc;
  if (int rc = services::Start(kSvc, argc, argv, &args, true, &svc); rc >= 0) return rc;
  std::error_code ec;
  std::filesystem::create_directories(args.get("data") + "/recordings", ec);
  const PathPolicy files = services::DataPolicyOf(args);
  transport::DdsNode& n = *svc.node;
  auto req_r = n.MakeReader<msg::TuneRequest>(transport::topics::kTuneRequest);
  auto res_w = n.MakeWriter<msg::TuneResult>(transport::topics::kTuneResult);
  PlantPort plant;
  {
    auto w = n.MakeWriter<msg::PlantRun>(transport::topics::kPlantRun);
    auto r = n.MakeReader<msg::PlantRunStatus>(transport::topics::kPlantRunStatus);
    if (w.ok() && r.ok()) {
      plant.run = *w;
      plant.status = *r;
    }
  }
  if (!req_r.ok() || !res_w.ok() || !plant.run.valid()) return services::Refuse(kSvc, "cannot create the DDS endpoints");
  auto inj = transport::ShmInjectionPublisher::Create(svc.cfg.instrument);
  if (!inj.ok()) return services::Refuse(kSvc, inj.message());
  plant.injection = std::move(*inj);
  services::HeartbeatThread hb(&n, kSvc);  // ticks during long experiments too
  AFM_LOG(kSvc, "ready (instrument %s, DDS domain %d, files from %s)", svc.cfg.instrument.c_str(), svc.cfg.domain_id,
          files.DescribeReadRoots().c_str());
  msg::TuneRequest req;
  uint64_t served = 0;
  while (!services::g_stop.load()) {
    hb.Set(msg::SERVICE_IDLE, "served " + std::to_string(served));
    if (!req_r->Wait(std::chrono::milliseconds(100))) continue;
    while (req_r->Take(&req)) {
      if (!transport::ForMe(n, req)) continue;
      auto res = transport::NewMessage<msg::TuneResult>(n);
      res.request_id(req.request_id());
      const std::string kind = transport::ToString(req.kind());
      hb.Set(msg::SERVICE_BUSY, kind + " " + req.request_id());
      Result<Json> out = Status::Internal("request not served");
      auto doc = scan::ReadTuneEnvelope({req.request_id(), static_cast<uint32_t>(req.kind()), req.request_json()});
      try {
        if (!doc.ok())
          out = doc.status();
        else if (req.kind() == msg::TUNE_DOCTOR)
          out = Doctor(n, plant, *doc, req.request_id(), files);
        else if (req.kind() == msg::TUNE_APPROACH)
          out = Approach(n, plant, *doc, req.request_id(), files);
        else if (req.kind() == msg::TUNE_GAIN)
          out = Gain(n, plant, *doc, req.request_id(), files);
        else if (req.kind() == msg::TUNE_RAOC)
          out = Raoc(n, plant, *doc, req.request_id(), files);
        else if (req.kind() == msg::TUNE_AIR)
          out = Air(n, plant, *doc, req.request_id(), files);
        else if (req.kind() == msg::TUNE_CREEP)
          out = Creep(n, plant, *doc, req.request_id(), files);
        else
          out = Frf(n, plant, *doc, req.request_id(), files);
      } catch (const std::exception& e) {
        out = Status::InvalidArgument(std::string("request_json: ") + e.what());
      }
      res.ok(out.ok());
      res.reason(out.ok() ? "" : out.message());
      res.report_json(out.ok() ? out->dump() : "");
      res_w->Write(res);
      ++served;
      AFM_LOG(kSvc, "%s %s: %s", kind.c_str(), req.request_id().c_str(), out.ok() ? "ok" : out.message().c_str());
    }
  }
  AFM_LOG(kSvc, "stopped");
  return services::ExitCode();
}

}  // namespace

int main(int argc, char** argv) { return Main(argc, argv); }
