// Fuzz target: afm-tuner's TuneRequest validation as decisions, before afm-plant or the doctor
// runs anything. Input lines (fuzz_support.hpp):
//   tune <request id> <kind> <request_json>
// scan::ReadTuneEnvelope (request id, kind, document bounds), then by kind
// doctor::ReadDoctorRequest (recording through the PathPolicy of the scratch folder, or an
// experiment; nominal; options), scan::ReadApproachRequest and its job, scan::ReadGainRequest /
// ReadRaocRequest, or scan::ReadFrfRequest, and the experiment's
// scan::ReadExperimentPlan (job and injection). Checked: an accepted request has a safe id (it
// names a folder) and a known kind; a doctor request names exactly one of recording and
// experiment, a recording the policy allows.
#include <cstdint>
#include <string>

#include "afm/doctor/request.hpp"
#include "afm/scan/tune_request.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const afm::PathPolicy& files = afm::fuzz::Files();
  for (const std::string_view line : afm::fuzz::Lines(data, size)) {
    const auto f = afm::fuzz::Split(line, 4);
    if (f[0] != "tune") continue;
    const afm::scan::TuneRequestFields t{f[1], static_cast<uint32_t>(afm::fuzz::Count(f[2])), f[3]};
    auto doc = afm::scan::ReadTuneEnvelope(t);
    if (!doc.ok()) continue;
    AFM_FUZZ_CHECK(afm::IsSafeId(t.request_id), "an unsafe request id accepted");
    AFM_FUZZ_CHECK(t.kind == afm::scan::kTuneDoctor || t.kind == afm::scan::kTuneFrf || t.kind == afm::scan::kTuneApproach ||
                       t.kind == afm::scan::kTuneGain || t.kind == afm::scan::kTuneRaoc || t.kind == afm::scan::kTuneAir ||
                       t.kind == afm::scan::kTuneCreep,
                   "an unknown kind accepted");
    if (t.kind == afm::scan::kTuneDoctor) {
      auto d = afm::doctor::ReadDoctorRequest(*doc, files);
      if (!d.ok()) continue;
      AFM_FUZZ_CHECK(d->recording.empty() == d->experiment, "a doctor request with both or neither of recording and experiment");
      if (!d->experiment) {
        AFM_FUZZ_CHECK(files.ResolveFile(d->recording, "recording").ok(), "a recording outside the policy accepted");
        continue;
      }
      (void)afm::scan::ReadExperimentPlan({d->experiment_job, d->experiment_injection}, "request.experiment", files);
    } else if (t.kind == afm::scan::kTuneGain || t.kind == afm::scan::kTuneRaoc) {
      auto g = t.kind == afm::scan::kTuneGain ? afm::scan::ReadGainRequest(*doc) : afm::scan::ReadRaocRequest(*doc);
      if (!g.ok()) continue;
      AFM_FUZZ_CHECK(g->delta > 0 && g->delta <= 1, "a gain request with delta outside (0, 1] accepted");
      AFM_FUZZ_CHECK(g->min_gain_margin_db >= 0 && g->min_gain_margin_db <= 40, "a raoc request with a margin outside [0, 40] dB accepted");
      (void)afm::scan::ReadExperimentPlan(g->experiment, "request", files);
    } else if (t.kind == afm::scan::kTuneCreep) {  // {"job", "options"?}; the options' reader: tests/scan/creep_procedure_test.cpp
      auto c = afm::scan::ReadCreepRequest(*doc);
      if (!c.ok()) continue;
      AFM_FUZZ_CHECK(c->options.is_object(), "a creep request whose options are not an object accepted");
      (void)afm::scan::Job::FromJson(c->job, "request.job", &files);
    } else if (t.kind == afm::scan::kTuneApproach) {
      auto job = afm::scan::ReadApproachRequest(*doc);
      if (!job.ok()) continue;
      (void)afm::scan::Job::FromJson(*job, "request.job", &files);
    } else {  // TUNE_FRF ({"job", "injection"?, "open_loop"?, "open_loop_options"?}) and TUNE_AIR ({"job", "injection"?})
      bool open_loop = false;
      afm::Json options;
      auto x = t.kind == afm::scan::kTuneFrf ? afm::scan::ReadFrfRequest(*doc, &open_loop, &options) : afm::scan::ReadFrfRequest(*doc);
      if (!x.ok()) continue;
      (void)afm::scan::ReadExperimentPlan(*x, "request", files);
    }
  }
  return 0;
}
