// afm-tuner: home of the automatic procedures and the model doctor on the networked instrument.
// Serves TuneRequest over DDS:
//   kind "doctor": request_json {"recording": sidecar path on this machine (afm-recording/1),
//                  optional "options": {"held_out_fraction", "max_effects", "candidates": [...]}}
//                  -> TuneResult.report_json = the doctor's report (afm doctor).
// Other kinds are refused with the list of the supported ones.
#include <cstdio>
#include <string>

#include "../common/service.hpp"
#include "afm/core/json.hpp"
#include "afm/doctor/doctor.hpp"

namespace {

constexpr const char* kSvc = "afm-tuner";

afm::Result<afm::Json> Doctor(const afm::Json& req) {
  using namespace afm;
  if (!req.is_object()) return Status::Error("request_json: expected an object");
  JsonReader r(req, "request");
  const std::string rec_path = r.string_or("recording", "");
  doctor::Options o;
  if (const Json* oj = r.object("options", false)) {
    JsonReader orr(*oj, "request.options");
    o.held_out_fraction = orr.number_or("held_out_fraction", o.held_out_fraction, 0.25, 0.5);
    o.max_effects = static_cast<int>(orr.number_or("max_effects", o.max_effects, 1, 3));
    if (const Json* c = orr.array("candidates", false)) {
      for (const auto& v : *c) {
        if (!v.is_string()) {
          orr.fail("candidates", "expected an array of effect names");
          break;
        }
        o.candidates.push_back(v.get<std::string>());
      }
    }
    orr.reject_unknown();
    if (!orr.ok()) return orr.status();
  }
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if (rec_path.empty()) return Status::Error("request.recording: required (path of an afm-recording/1 sidecar)");
  AFM_RETURN_IF_ERROR(o.Validate());
  auto rec = doctor::LoadRecording(rec_path);
  if (!rec.ok()) return rec.status();
  auto rep = doctor::Diagnose(*rec, o);
  if (!rep.ok()) return rep.status();
  return rep->ToJson();
}

int Main(int argc, char** argv) {
  using namespace afm;
  services::InstallSignals();
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("usage: afm-tuner\n  serves TuneRequest (kind \"doctor\") over DDS.\n"
                  "Environment: AFM_INSTRUMENT, AFM_DDS_DOMAIN, AFM_DDS_INTERFACES, AFM_DDS_PEERS.\n");
      return 0;
    }
    std::fprintf(stderr, "afm-tuner: unknown option '%s' (see --help)\n", a.c_str());
    return 2;
  }
  auto cfg = transport::DdsConfig::FromEnv();
  if (!cfg.ok()) {
    std::fprintf(stderr, "afm-tuner: %s\n", cfg.message().c_str());
    return 2;
  }
  auto node = transport::DdsNode::Create(*cfg, kSvc);
  if (!node.ok()) {
    std::fprintf(stderr, "afm-tuner: %s\n", node.message().c_str());
    return 1;
  }
  transport::DdsNode& n = **node;
  auto req_r = n.MakeReader<msg::TuneRequest>(transport::topics::kTuneRequest);
  auto res_w = n.MakeWriter<msg::TuneResult>(transport::topics::kTuneResult);
  if (!req_r.ok() || !res_w.ok()) {
    std::fprintf(stderr, "afm-tuner: cannot create the DDS endpoints\n");
    return 1;
  }
  services::Heartbeat hb(&n, kSvc);
  AFM_LOG(kSvc, "ready (instrument %s, DDS domain %d)", cfg->instrument.c_str(), cfg->domain_id);
  msg::TuneRequest req;
  uint64_t served = 0;
  while (!services::g_stop.load()) {
    hb.Tick("idle", "served " + std::to_string(served));
    if (!req_r->Wait(std::chrono::milliseconds(100))) continue;
    while (req_r->Take(&req)) {
      if (!transport::ForMe(n, req)) continue;
      msg::TuneResult res;
      res.schema(transport::kSchemaVersion);
      res.instrument(n.instrument());
      res.request_id(req.request_id());
      hb.Tick("busy", req.kind() + " " + req.request_id(), true);
      Result<Json> out = Status::Error("kind: '" + req.kind() + "' (supported: doctor)");
      if (req.kind() == "doctor") {
        try {
          out = Doctor(Json::parse(req.request_json()));
        } catch (const std::exception& e) {
          out = Status::Error(std::string("request_json: ") + e.what());
        }
      }
      res.ok(out.ok());
      res.reason(out.ok() ? "" : out.message());
      res.report_json(out.ok() ? out->dump() : "");
      res_w->Write(res);
      ++served;
      AFM_LOG(kSvc, "%s %s: %s", req.kind().c_str(), req.request_id().c_str(), out.ok() ? "ok" : out.message().c_str());
    }
  }
  AFM_LOG(kSvc, "stopped");
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return Main(argc, argv); }
