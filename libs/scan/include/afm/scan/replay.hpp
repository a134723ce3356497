// Replay of a recorded raster: afm-plant's second backend (and `afm sim` of a replay job). A
// recording written with options.record (recorder.hpp: every channel, the job and the raster
// start in its sidecar) is played sample by sample on the plant's clock instead of simulated.
// Each SensorFrame carries the recorded sensor channels and also the recorded command
// (vz_applied_V, vz_height_V), set-point and plan fields (line, direction, x_frac), so the images
// are the recording's (to the CSV's 10 significant digits). The controller of the job (or of the
// replay job's "controller") sees every frame (the first flagged kSensorRunStart) and answers;
// its answers are reported beside the frames (RecordSample.actuator, the recorder's
// vz_command_V) but do not act: open loop, "what would this controller have commanded". There is
// no engage, settle or retract: the recording starts in the raster.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "afm/core/status.hpp"
#include "afm/physics/plant.hpp"

namespace afm::scan {

struct RasterRecording {
  std::string sidecar;
  double sample_period_s = 0;
  double vz_ref_V = 0, z_ref_m = 0, k_zp_m_per_V = 0;  // the recorded raster start
  // One entry per recorded sample.
  std::vector<double> t_s, vz_V, vz_height_V, setpoint_V, psd_V, lateral_V, x_m, y_m, z_m, x_frac;
  std::vector<double> line, direction;
  std::vector<double> force_N, height_m, deflection_m, in_contact;
  size_t size() const { return t_s.size(); }
};
// Refuses files that are not raster recordings, naming the missing column or field.
Result<RasterRecording> LoadRasterRecording(const std::string& sidecar_path);

// The recording as a plant: Step k outputs sample k's sensor channels and truth (inputs
// ignored; after the last sample it holds the last). Units and scale factors (k_zp, psd_V_per_m)
// are those of the recorded job's instrument (inner).
class ReplayPlant final : public physics::Plant {
 public:
  ReplayPlant(RasterRecording rec, std::unique_ptr<physics::Plant> inner);
  double sample_period_s() const override { return rec_.sample_period_s; }
  void Reset(uint64_t) override { k_ = 0; }
  void Step(const physics::PlantInput& in, physics::PlantOutput* out) noexcept override;
  double k_zp_m_per_V() const override { return inner_->k_zp_m_per_V(); }
  double psd_V_per_m() const override { return inner_->psd_V_per_m(); }
  physics::PlantCalibration calibration() const override { return inner_->calibration(); }
  // Preset: refused (the base class's): a recording starts where it was recorded.
  const RasterRecording& recording() const { return rec_; }
  size_t position() const { return k_; }  // samples played

 private:
  RasterRecording rec_;
  std::unique_ptr<physics::Plant> inner_;
  size_t k_ = 0;
};

}  // namespace afm::scan
