// The ports of a run that another process may stand behind: the controller (FeedbackLink), the
// raster's observer (SequenceObserver, fed from RasterStart), the line plans (PlanSource) and the
// identification perturbation (InjectionSource). libs/scan's sequencing talks to these; transport/
// implements them over shared memory (afm-plant's side), so transport depends on this library and
// never on libs/scan. All real-time methods return values (false, Poll::kLost) and never throw or
// allocate; the reason of a loss is formatted only when asked (lost_reason).
#pragma once
#include <string>

#include "afm/frames.hpp"
#include "afm/loop/loop.hpp"
#include "afm/plan_frames.hpp"

namespace afm::loop {

// What the scan side knows about the instrument (from calibration and engage).
struct RasterCalibration {
  double k_xy_m_per_V = 2e-6;  // lateral scanner gain, m per control volt
  double sample_period_s = 1.0 / 60000.0;
  double setpoint_V = 0.0;  // absolute PSD set-point, V
  // Variable speed only (measured in contact before the scan):
  double e_rms0_V = 0.0;         // RMS set-point error at rest in contact
  double n_epp_V = 1e-3;         // peak-to-peak error noise at rest in contact
  double dc_gain_V_per_V = 0.3;  // identified PSD volts per control volt in contact
};

// Facts a raster sink needs before the first raster sample.
struct RasterStart {
  double vz_ref_V = 0, z_ref_m = 0;  // image references (Vz and z at the end of engage; scan/image.hpp)
  double k_zp_m_per_V = 0, sample_period_s = 0;
  RasterCalibration cal;  // what a raster planner of the job needs (measured at engage)
};

// Where the raster samples go: BeginRaster returns the sink for them (may be null). Called
// outside the sample loop (may allocate); the sink's OnSample is real-time safe.
class SequenceObserver {
 public:
  virtual ~SequenceObserver() = default;
  virtual SampleSink* BeginRaster(const RasterStart& rs) = 0;
  // complete: the raster ran to its last sample (false: it was cut, by a stop request, a lost
  // controller or lost line plans; the line it ended in is not finished).
  virtual void EndRaster(bool complete) { (void)complete; }
};

// A closed-loop link that can declare its controller lost (silence): the sequence then ends the
// raster and retracts. InProcessLink never loses its controller.
class FeedbackLink : public SampleLink {
 public:
  virtual bool lost() const noexcept { return false; }
  virtual std::string lost_reason() const { return {}; }
};

// Line plans arriving from another process (afm-plant: from afm-scan over shared memory).
class PlanSource {
 public:
  enum class Poll {
    kPlan,  // *plan is the next segment of the run
    kNone,  // none yet: the trajectory holds the scanner where it is for one sample (real time)
    kLost,  // the planner is gone or a plan was lost: the raster ends (lost_reason says why)
  };
  virtual ~PlanSource() = default;
  // The source decides how long it waits (lockstep: until a plan or its timeout). Real-time safe.
  virtual Poll Take(frames::LinePlan* plan) noexcept = 0;
  virtual std::string lost_reason() const { return {}; }
};

// The perturbation of an injection experiment streamed from another process (afm-plant:
// afm-tuner's InjectionBlocks).
class InjectionSource {
 public:
  virtual ~InjectionSource() = default;
  // r for the next sample, control volts. False: the source is lost (the experiment ends and
  // retracts; lost_reason says why). The source decides how long it waits. Real-time safe.
  virtual bool Next(double* r_V) noexcept = 0;
  virtual std::string lost_reason() const { return {}; }
};

}  // namespace afm::loop
