#include "afm/scan/recorder.hpp"

#include <filesystem>

namespace afm::scan {

Result<std::unique_ptr<RasterRecorder>> RasterRecorder::Open(const std::string& sidecar_path, const Job& job, const RasterStart& rs) {
  const double sample_period_s = rs.sample_period_s;
  if (!(sample_period_s > 0)) return Status::InvalidArgument("recording: invalid sample period");
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(sidecar_path).parent_path(), ec);
  recording::Recording meta;
  meta.sample_rate_hz = 1.0 / sample_period_s;
  meta.input_name = "vz_V";
  meta.output_name = "psd_V";
  meta.experiment = "raster of an afm-job/1 scan on " + job.profile_name + ", controller " + job.EffectiveControllerSpec().dump() +
                    ", seed " + std::to_string(job.seed) +
                    " (input: Vz applied over the sample; output: vertical PSD; *_truth: simulation truth)";
  meta.nominal_json = Json{{"profile", job.profile_name}};
  auto w = recording::RecordingWriter::Open(
      sidecar_path, meta,
      {"vz_command_V", "vz_height_V", "setpoint_V", "x_m", "y_m", "z_m", "lateral_V", "x_frac", "line", "direction", "actuator_flags",
       "force_N_truth", "height_m_truth", "deflection_m_truth", "in_contact_truth"},
      true,
      Json{{"job", job.doc}, {"raster_start", {{"vz_ref_V", rs.vz_ref_V}, {"z_ref_m", rs.z_ref_m}, {"k_zp_m_per_V", rs.k_zp_m_per_V}}}});
  if (!w.ok()) return w.status();
  std::unique_ptr<RasterRecorder> r(new RasterRecorder());
  r->w_ = std::move(*w);
  return r;
}

void RasterRecorder::OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& o) noexcept {
  const double extra[15] = {a.vz_V,
                            f.vz_height_V,
                            f.setpoint_V,
                            f.x_m,
                            f.y_m,
                            f.z_m,
                            f.lateral_psd_V,
                            f.x_frac,
                            static_cast<double>(f.line),
                            static_cast<double>(f.direction),
                            static_cast<double>(a.flags),
                            o.force_N,
                            o.height_m,
                            o.deflection_m,
                            o.in_contact ? 1.0 : 0.0};
  w_->Append(f.time_s, f.vz_applied_V, f.psd_V, extra);
}

Status RasterRecorder::Close() { return w_->Close(); }

}  // namespace afm::scan
