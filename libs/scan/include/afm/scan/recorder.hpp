// A scan job's raster recorded as afm-recording/1 (job option "record": true), the same file from
// `afm sim` and from the networked instrument (afm-scan writes it from afm-plant's RecordBlocks):
// input vz_V (the Vz applied over the sample), output psd_V, time t_s (run time of the sample,
// s), then every other channel:
//   vz_command_V (the controller's answer), vz_height_V (the height command held over the
//   sample: before any creep-compensation filter), setpoint_V, x_m, y_m, z_m (scanner sensors),
//   lateral_V, x_frac, line, direction (frames::Direction), actuator_flags,
//   force_N_truth, height_m_truth, deflection_m_truth, in_contact_truth (simulation truth).
// The nominal is {"profile": <the job's profile>}, so `afm doctor` runs on it directly. The
// sidecar also holds the job ("job") and the raster start ("raster_start": {"vz_ref_V",
// "z_ref_m", "k_zp_m_per_V"}), so the recording can be replayed (replay.hpp).
#pragma once
#include <memory>
#include <string>

#include "afm/core/status.hpp"
#include "afm/loop/loop.hpp"
#include "afm/recording/recording.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan {

// Where a job folder keeps its recording (relative to the folder).
inline constexpr const char* kRecordingRelPath = "recording/recording.json";

class RasterRecorder final : public loop::SampleSink {
 public:
  // Creates the sidecar's folder and opens the files.
  static Result<std::unique_ptr<RasterRecorder>> Open(const std::string& sidecar_path, const Job& job, const RasterStart& rs);
  // File IO: for one-process runs and recorders, not for a real-time loop.
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& o) noexcept override;
  Status Close();
  uint64_t rows() const { return w_->rows(); }

 private:
  RasterRecorder() = default;
  std::unique_ptr<recording::RecordingWriter> w_;
};

}  // namespace afm::scan
