// Pieces shared by the reproduction items (reproduce*.cpp): the job spec and the run of one
// afm-job/1 scan, the row and figure helpers, and the context an item fills. Private to libs/scan.
#pragma once
#include <algorithm>
#include <complex>
#include <cstdint>
#include <string>
#include <vector>

#include "afm/control/loop_analysis.hpp"
#include "afm/core/json.hpp"
#include "afm/core/plot.hpp"
#include "afm/core/status.hpp"
#include "afm/core/validate.hpp"
#include "afm/physics/profile.hpp"
#include "afm/scan/image.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/reproduce.hpp"
#include "afm/scan/sim.hpp"
#include "afm/signal/optimize.hpp"

namespace afm::scan {
struct GainProcedureResult;  // auto_tune.hpp
}  // namespace afm::scan

namespace afm::scan::repro {

// A number for the JSON documents: null when not finite.
Json Num(double x);
constexpr double kPiR = 3.14159265358979323846;
using cdd = std::complex<double>;

// Steady clock, s (wall-clock durations of the runs).
double Now();

// The result of one job run and the plant constants needed to express its errors in A.
struct Run {
  SimResult r;
  double spm = 0;  // PSD V per m
  double k_zp = 0;
  double seconds = 0;
  double MaxErrA(int d) const { return r.stats[d].max_abs_error_V / spm * 1e10; }
  double MaxErrAllA() const { return std::max(MaxErrA(0), MaxErrA(1)); }
};

// The afm-job/1 document of a reproduction run (thesis-rig, steps or grating, tip dilation on).
struct JobSpec {
  std::string profile = "thesis-rig";
  Json sample;
  double size_um = 10;
  int lines = 1, pixels = 256;
  double speed_um_s = 10;
  double setpoint_psd_V = 0.1;
  Json controller;
  Json options = Json::object();
  double start_gap_nm = 20, settle_s = 0.05;
  std::string kind = "triangle";
  double flyback = 10;
  uint64_t seed = 1;
  Json ToJson() const {
    Json scan = {{"size_um", size_um}, {"lines", lines}, {"pixels", pixels}, {"speed_um_s", speed_um_s}, {"angle_deg", 0}, {"kind", kind}};
    if (kind == "ramp") scan["flyback_factor"] = flyback;
    Json opt = {{"tip_dilation", "profile"}};
    for (auto it = options.begin(); it != options.end(); ++it) opt[it.key()] = it.value();
    return Json{{"schema", kJobSchema},
                {"profile", profile},
                {"sample", sample},
                {"scan", scan},
                {"setpoint", {{"psd_V", setpoint_psd_V}}},
                {"engage", {{"start_gap_nm", start_gap_nm}, {"speed_um_s", 2}, {"settle_s", settle_s}}},
                {"controller", controller},
                {"options", opt},
                {"seed", seed}};
  }
};

// One afm-job/1 scan of js through afm sim's code (Configure, RunSequence, AssembleResult);
// verbose: one progress line on stderr, labelled.
Result<Run> RunJob(const JobSpec& js, bool verbose, const std::string& label);

// Pixel positions (um) and one row of an image.
std::vector<double> RowX(const Image& im);
std::vector<double> RowOf(const Image& im, int r, double scale);
// Height image minus the truth on a row, the row's mean difference removed (nm).
std::vector<double> HeightErrRow(const Run& run, int d, int r);
// RMS over all rows of the height error (per-row mean removed), m.
double HeightErrRms(const Run& run, int d);
// The auto_tune rows' |Su| criterion on a loop report of the true plant: max |Su| dc_gain above
// w0_hz, and the procedure's gain margin (tune::GainInputs' default) as part of it - a margin
// below it scores as above 0.4 by the ratio of |L| at the phase crossing to its limit.
double SuCriterion(const control::LoopReport& r, double w0_hz, double dc_gain);

Series MkSeries(const std::string& label, std::vector<double> x, std::vector<double> y, const std::string& color = "", bool dashed = false);

// Experiment e ("raoc", "creep", "pid", "ff", "vs", "tune", "zcal") selected by o.only (empty: all).
bool Wanted(const ReproduceOptions& o, const std::string& e);

// A table row; thr ("op value", op one of >=, >, <=, <, or a range as conditions joined by "and",
// e.g. ">= 2 and <= 8"; "" for none) sets has_threshold and pass (every condition holds; false
// when ours is not finite or thr does not parse). The one place a row's pass is computed.
ReproRow Row(const std::string& id, const std::string& q, const std::string& unit, double thesis, double ours, const std::string& thr,
             const std::string& note);

// Calibration steps, 10 um pitch, duty 0.5, vertical sidewalls (the tip dilation limits the slope
// to cot 20 deg = 2.75). phase_um 0: a 10 um line centred at 0 has a bottom plateau, the rising
// edge at x = 0 and a top plateau (creep); -2.5: a 5 um wide step in the middle with both sides
// (slopes, "image of a step", thesis Fig. 6-27).
Json SampleSteps(double height_nm, double phase_um = 0, double pitch_um = 10);

// What the reproduction items share, and the items: the options, the reproduction being filled
// (each item appends its rows, figures, details and identification entries in the order it runs),
// the thesis-rig profile, the plant identified on it and the 6 dB-margin I controller built from
// it. One member function per item; Reproduce() calls them in order (see reproduce.hpp for each
// item's contract).
struct ReproContext {
  const ReproduceOptions& o;
  Reproduction& rep;
  const physics::Profile& prof;  // thesis-rig
  bool v = false;                // verbose: progress lines on stderr
  PlantId pid;                   // identified on thesis-rig by Identify (when any item needs it)
  Json i6;                       // the I with a 6 dB gain margin: {"name": "i", "params": {"ki": pid.ki_6db}}

  // Identification on thesis-rig (thesis 6.5 step 3; items 1 to 4): fills pid, one
  // identification entry, details["identification"]["plant"], the FRF figure, and i6.
  Status Identify();
  // Item 1: RAOC vs the 6 dB-margin I (reproduce_raoc.cpp).
  Status Raoc();
  // Item 2: creep compensation on thesis-rig-creep, the creep model identified first (reproduce_creep.cpp).
  Status Creep();
  // Item 3: vendor PID vs the I tuned by thesis 6.5 (reproduce_pid.cpp).
  Status Pid();
  // Item 4a: feedforward (reproduce_ff.cpp).
  Status Feedforward();
  // Item 4b: variable scan speed (reproduce_vs.cpp).
  Status VariableSpeed();
  // Item "tune": the thesis's 6.5 tuning example from its printed inputs (reproduce_tune.cpp).
  Status TuningExample();
  // Item "tune": the instrument's own 6.5 procedure on thesis-rig in one process (reproduce_autotune.cpp).
  Status AutoTune();
  // The auto_tune_thesis_rig[_open_loop] rows of one gain procedure run (reproduce_autotune.cpp).
  Status ScoreAutoTune(const JobSpec& js, const GainProcedureResult& g, bool open_loop);
  // Item "tune": the same procedure on the physical appendix-a, row auto_tune_physical (reproduce_autotune_physical.cpp).
  Status AutoTunePhysical();
  // Item "tune": the air procedure (6.5 step 1) on thesis-rig-air and appendix-a in one process (reproduce_air.cpp).
  Status Air();
  Status ZCal();
};

}  // namespace afm::scan::repro
