// The scan job (schema "afm-job/1"): one JSON document describing a whole simulated scan. The
// field-by-field reference with units and ranges is docs/job-schema.md. Every field is validated
// before anything runs; a missing, out-of-range or unknown field is refused with a message naming
// it ("job.scan.lines: ...").
#pragma once
#include <cstdint>
#include <memory>
#include <string>

#include "afm/control/controller.hpp"
#include "afm/core/json.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/profile.hpp"
#include "afm/physics/sample.hpp"
#include "afm/scan/image_png.hpp"
#include "afm/scan/sequence.hpp"
#include "afm/scan/trajectory.hpp"

namespace afm::scan {

inline constexpr const char* kJobSchema = "afm-job/1";

struct SetpointSpec {
  bool is_force = false;
  double value = 0.1;  // deflection signal above the free baseline (V), or force (N)
};

// A job's "auto_tune" (docs/job-schema.md; the procedure and the tuned job: auto_tune.hpp): true or
// {"enabled"?, "delta"?, "speed"?, "speed_fraction"?, "injection"?, "frf"?}. Before the scan, the thesis's
// 6.5 steps 2-5 run with the job's own controller holding contact during the FRF experiment; the
// scan then runs an I controller of the selected gain at the selected speed.
struct AutoTuneParams {
  bool enabled = false;
  double delta = 0.4;               // |Su| bound of 6.5 step 4, (0.001, 1]
  bool tuned_speed = true;          // "speed": "tuned" (default) | "job" (the job's own speed)
  double speed_fraction = 0.5;      // tuned speed = clamp(speed_fraction v_max, v_min, v_max), (0, 1]
  Json injection = Json::object();  // the FRF experiment's InjectionSpec (auto_tune.hpp's defaults)
  bool open_loop_frf = false;       // "frf": "closed_loop" (default) | "open_loop" (open_loop_frf.hpp, its default options)
  bool air = false;                 // "air": true runs 6.5 step 1 first (its w_r1 for the bisection; auto_tune.hpp)
};

struct Job {
  std::string profile_name;
  physics::Profile profile;
  physics::SampleParams sample;
  physics::TipParams tip;
  std::string tip_dilation = "none";  // "none" | "profile" | "full"
  RasterParams scan;
  SetpointSpec setpoint;
  EngageParams engage;
  double retract_m = 500e-9;  // retract distance after the scan
  double retract_speed_m_s = 10e-6;
  Json controller;  // {"name", "params"} as given
  bool creep_compensation = false;
  Json creep_params;  // {"pole_hz", "zero_hz", "rolloff_hz"}
  bool feedforward = false;
  Json feedforward_params;    // {"gain", "mirror"}
  bool record = false;        // options.record: the raster as afm-recording/1 (recorder.hpp)
  ImagePngOptions image_png;  // options.image_png: {"colormap", "min_long_side_px"} of the PNG figures
  // Replay job ({"schema", "replay": {"recording": PATH}, "controller"?, "seed"?}): the recorded
  // raster of PATH (written with options.record) is played instead of simulated (replay.hpp);
  // every other field is the recorded job's (its sidecar's "job").
  std::string replay_recording;
  uint64_t seed = 0;
  // What the instrument does when it interrupts the job (a service lost, disk full, afm-scan
  // restarted): "restart" (default) runs it again from its start, "fail" ends it failed with the
  // lines finished so far (marked incomplete), "resume" runs it again from the first line not
  // finished (re-engaged at that line; not with options.record or a replay). `afm sim` runs in one
  // process and is never interrupted: the field does not change its result.
  std::string interruption = "restart";
  AutoTuneParams auto_tune;
  // Set on the job a tuning produced (scan::TunedJob): written as auto_tune.json beside the
  // images by WriteOutputs ("afm-auto-tune/1": what was applied and the procedure's report).
  Json auto_tune_report;
  Json doc;  // the document as given (a tuned job: the document that was scanned)

  // The registry spec actually run: creep_comp(feedforward(controller)) as enabled.
  Json EffectiveControllerSpec() const;
  // files: how names from a request reach the file system (the profile, sample.path of a height
  // map, replay.recording: PathPolicy, refused outside its folders); null: any path (afm sim).
  static Result<Job> FromJson(const Json& j, const std::string& path = "job", const PathPolicy* files = nullptr);
  static Result<Job> Load(const std::string& file);
};

// The controller a job's loop runs: the registry's controller for spec ({"name", "params"}: a
// job's EffectiveControllerSpec(), or the spec an arm request carries), configured for the loop
// period sample_period_s and passes of at most max_samples_per_pass samples; errors name
// "job.controller.<field>". afm sim and afm-controller both build theirs here, so a spec that one
// accepts the other accepts too.
Result<std::unique_ptr<control::Controller>> CreateJobController(const Json& spec, double sample_period_s, int max_samples_per_pass);

}  // namespace afm::scan
