// One job in one process: configure everything (plant, sample, controller, trajectory; nothing
// runs if any part fails), engage at the scan's start corner, settle at the set-point, raster
// scan, retract, then assemble the images and the summary. Deterministic for a given seed.
#pragma once
#include <array>
#include <memory>
#include <vector>
#include <string>

#include "afm/control/controller.hpp"
#include "afm/core/json.hpp"
#include "afm/physics/plant.hpp"
#include "afm/physics/sample.hpp"
#include "afm/scan/image.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/sequence.hpp"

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
  double setpoint_defl_V = 0;     // above the free baseline
  double vz_start_V = 0;          // Vz at the start of the engage (start_gap above the surface)
};
Result<SimSetup> Configure(const Job& job);

struct SimResult {
  EngageResult engage;
  RetractResult retract;
  double setpoint_V = 0;          // absolute PSD set-point used
  double e_rms0_V = 0, n_epp_V = 0;
  double scan_time_s = 0;         // simulated raster time (engage, settle and retract excluded)
  double planned_scan_time_s = 0; // the same raster at constant speed without holds
  uint64_t samples = 0;           // all loop samples of the job
  std::array<std::array<Image, kChannels>, 2> images;  // [direction][channel]
  std::array<PassStats, 2> stats;
  uint64_t contact_losses = 0;
  double contact_lost_s = 0;
  double max_force_N = 0;
  std::array<StepMetrics, 2> steps;
  std::vector<double> pass_speeds_m_s;
  Json summary;
};
Result<SimResult> RunSim(SimSetup& s);

// Writes the .gsf images, PNG previews, summary.json and a line-profile CSV + SVG into dir.
Status WriteOutputs(const SimSetup& s, const SimResult& r, const std::string& dir);

}  // namespace afm::scan
