// Fuzz target: the job parser. The text as afm-scan takes a JobSubmit's document (ParseJsonText
// with the job limits: 1 MiB, depth 64), then scan::Job::FromJson with a PathPolicy over the
// scratch folder (fuzz_support.hpp: FIFO, /dev/zero, a folder, a link out of it), then what
// afm-scan does with a job it accepts before it runs: the admission estimate and check, the
// controller spec it arms, the document it journals.
#include <cstdint>
#include <string_view>

#include "afm/core/json_limits.hpp"
#include "afm/jobs/admission.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const afm::PathPolicy& files = afm::fuzz::Files();
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto doc = afm::ParseJsonText(text, afm::kJobJsonLimits, "job");
  if (!doc.ok()) return 0;
  auto job = afm::scan::Job::FromJson(*doc, "job", &files);
  if (!job.ok()) return 0;
  const afm::jobs::JobEstimate e = afm::jobs::EstimateJob(*job);
  (void)e.ToJson().dump();
  (void)afm::jobs::CheckAdmission(*job, afm::jobs::AdmissionOptions{});
  (void)job->EffectiveControllerSpec().dump();
  (void)doc->dump();
  return 0;
}
