// A plant run of kind "approach" (PlantRun.kind PLANT_RUN_APPROACH; thesis 6.5 step 2, 5.2.3):
// one open-loop approach to a trigger and retract, on the job's instrument and sample, measured
// as an operator's instrument measures it (control volts and PSD volts) and written as
// force_curves.csv for the force-curve analyser (afm/tune/force_curve.hpp). afm-tuner asks for it
// (TUNE_APPROACH) and analyses the file; afm-plant runs it.
//
// job_json {"job": afm-job/1, "record_dir": absolute, inside the data folder}. From the job: the
// profile and sample; the start gap, speed and travel limit of job.engage; the trigger = the
// job's set-point as deflection above the free baseline (a force set-point through the profile's
// cantilever); the retract distance job.retract_nm below the trigger point (at least 300 nm, so
// that an adhesive contact is broken) and at least that far below the start, so the probe ends
// out of contact also when the trigger was not reached. The curve is taken where the job's engage
// starts (its first pixel), where Configure set the start gap.
#pragma once
#include <string>

#include "afm/core/path_policy.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan {

struct ApproachRun {
  Job job;
  std::string record_dir;  // canonical, inside files.write_root
};
// run_id a safe file name (it names the folder), the document within the PlantRun limits,
// record_dir inside the data folder, the job valid; refusals name the field.
Result<ApproachRun> ReadApproachRun(const std::string& run_id, const std::string& json, const PathPolicy& files);

struct ApproachRunResult {
  std::string csv;         // <dir>/force_curves.csv: point, phase(0=approach,1=retract), t_s, vz_V, psd_V
  bool triggered = false;  // the approach reached the trigger before +10 V
  size_t samples = 0;
  double seconds = 0;  // instrument time of the curve
};
// Runs the curve on s.plant (Configure(job)); the file is written also when the trigger was not
// reached (the caller reports "no contact").
Result<ApproachRunResult> RunApproachCurve(SimSetup& s, const std::string& dir);

}  // namespace afm::scan
