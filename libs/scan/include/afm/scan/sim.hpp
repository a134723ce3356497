// One job in one process: configure everything (plant, sample, controller, trajectory; nothing
// runs if any part fails), engage at the scan's start corner, settle at the set-point, raster
// scan, retract, then assemble the images and the summary. Deterministic for a given seed.
#pragma once
#include <array>
#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "afm/control/controller.hpp"
#include "afm/core/json.hpp"
#include "afm/loop/ports.hpp"
#include "afm/physics/plant.hpp"
#include "afm/physics/sample.hpp"
#include "afm/scan/image.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/replay.hpp"
#include "afm/scan/sequence.hpp"
#include "afm/scan/trajectory.hpp"

namespace afm::scan {

// Everything a job needs, configured and validated (nothing has run yet).
struct SimSetup {
  Job job;
  std::unique_ptr<physics::Sample> sample;
  std::unique_ptr<physics::DilatedSurface> dilated;
  std::unique_ptr<physics::Plant> plant;
  std::unique_ptr<control::Controller> controller;
  double k_xy_m_per_V = 0;
  std::string k_xy_source;
  double k_cantilever_N_per_m = 0;
  double setpoint_defl_V = 0;  // above the free baseline
  double vz_start_V = 0;       // Vz at the start of the engage (start_gap above the surface)
  // A replay job: the recording the plant plays (owned by the ReplayPlant in `plant`); else null.
  const RasterRecording* replay = nullptr;
};
Result<SimSetup> Configure(const Job& job);

// What a run of the job's sequence (engage, settle, raster, retract) gives besides the raster
// samples themselves: the calibration facts, the engage/settle/retract results and the counters.
// Together with the raster samples (fed to an ImageAssembler) it determines the images and the
// summary exactly; ToJson/FromJson round-trip every double bit for bit (shortest round-trip
// decimal form), so a service can send it to another process.
struct SequenceResult {
  // Calibration (plant facts, lateral calibration, set-point conversion).
  double psd_V_per_m = 0, k_zp_m_per_V = 0, k_xy_m_per_V = 0, k_cantilever_N_per_m = 0;
  std::string k_xy_source;
  double setpoint_defl_V = 0;
  EngageResult engage;  // engage.curve is not serialised
  RetractResult retract;
  double setpoint_V = 0, e_rms0_V = 0, n_epp_V = 0;
  double vz_ref_V = 0, z_ref_m = 0;  // image references at the start of the raster
  double scan_time_s = 0, planned_scan_time_s = 0;
  uint64_t samples = 0;         // all loop samples of the job
  uint64_t raster_samples = 0;  // samples given to the raster sink
  std::vector<double> pass_speeds_m_s;
  uint64_t saturated_samples = 0;  // closed-loop answers flagged saturated (not retracting)
  uint64_t invalid_samples = 0;    // closed-loop answers flagged invalid input
  uint64_t no_answer_samples = 0;  // closed-loop samples without an answer (command held)
  uint64_t plan_wait_samples = 0;  // raster samples held while no line plan had arrived (remote plans)
  int start_line = 0;              // the raster's first line (SequenceOptions::start_line; in the JSON when > 0)
  bool stopped = false;            // the raster ended early (stop request or lost controller)
  std::string stop_reason;
  Json ToJson() const;
  static Result<SequenceResult> FromJson(const Json& j);
};

// The loop's ports of a sequence (loop/ports.hpp: the raster start and its observer, the feedback
// link that may lose its controller), named here as the scan code spells them.
using loop::FeedbackLink;
using loop::RasterStart;
using loop::SequenceObserver;

struct SequenceOptions {
  FeedbackLink* feedback = nullptr;      // null: s.controller in this process
  SequenceObserver* observer = nullptr;  // required
  // Line plans of the raster from another process (afm-scan's RasterPlanner of the same job,
  // started from RasterStart::cal); null: planned here (RasterTrajectory).
  PlanSource* plans = nullptr;
  const std::atomic<bool>* stop = nullptr;  // set: end the settle/raster early, then retract
  // The raster begins at this line, [0, lines) (interruption "resume": the earlier lines were
  // scanned by an earlier attempt); the tip engages at its start. 0: the whole raster.
  int start_line = 0;
};

// Runs the job's sequence on s.plant: baseline and engage (open-loop ramp), bumpless hand-over
// to the feedback controller (first frame flagged kSensorRunStart), settle, raster, retract.
Result<SequenceResult> RunSequence(SimSetup& s, const SequenceOptions& o);

struct SimResult {
  EngageResult engage;
  RetractResult retract;
  double setpoint_V = 0;  // absolute PSD set-point used
  double vz_ref_V = 0;    // the height image's reference: height = -k_zp (Vz_height - vz_ref_V) (image.hpp)
  double e_rms0_V = 0, n_epp_V = 0;
  double scan_time_s = 0;                              // simulated raster time (engage, settle and retract excluded)
  double planned_scan_time_s = 0;                      // the same raster at constant speed without holds
  uint64_t samples = 0;                                // all loop samples of the job
  std::array<std::array<Image, kChannels>, 2> images;  // [direction][channel]
  std::array<PassStats, 2> stats;
  uint64_t contact_losses = 0;
  double contact_lost_s = 0;
  double max_force_N = 0;
  std::array<StepMetrics, 2> steps;
  std::vector<double> pass_speeds_m_s;
  Json summary;
};
// record_sidecar (non-empty): the raster is also recorded there as afm-recording/1 (recorder.hpp).
Result<SimResult> RunSim(SimSetup& s, const std::string& record_sidecar = "");

// Images, step metrics and the summary from a sequence result and the assembler that took its
// raster samples (RunSim = RunSequence + AssembleResult in one process).
SimResult AssembleResult(const Job& job, const SequenceResult& q, const ImageAssembler& img);

// Writes the .gsf images, PNG previews, summary.json and a line-profile CSV + SVG into dir.
Status WriteOutputs(const SimSetup& s, const SimResult& r, const std::string& dir);
Status WriteOutputs(const Job& job, const SimResult& r, const std::string& dir);

}  // namespace afm::scan
