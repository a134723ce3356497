#include "afm/scan/replay.hpp"

#include <algorithm>

#include "afm/core/json.hpp"
#include "afm/recording/recording.hpp"

namespace afm::scan {

Result<RasterRecording> LoadRasterRecording(const std::string& sidecar_path) {
  auto side = ReadJsonFile(sidecar_path);
  if (!side.ok()) return side.status();
  const Json& s = *side;
  if (!s.is_object() || !s.contains("raster_start") || !s["raster_start"].is_object())
    return Status::InvalidArgument(sidecar_path + ": no \"raster_start\" (not a raster recording written with options.record)");
  const std::vector<std::string> cols = {
      "vz_height_V",    "setpoint_V",         "lateral_V",       "x_m", "y_m", "z_m", "x_frac", "line", "direction", "force_N_truth",
      "height_m_truth", "deflection_m_truth", "in_contact_truth"};
  auto rec = recording::LoadRecording(sidecar_path, cols);
  if (!rec.ok()) return rec.status();
  if (rec->input_name != "vz_V" || rec->output_name != "psd_V" || rec->t.empty())
    return Status::InvalidArgument(sidecar_path + ": expected input vz_V, output psd_V and a time column");
  RasterRecording r;
  r.sidecar = sidecar_path;
  r.sample_period_s = 1.0 / rec->sample_rate_hz;
  JsonReader jr(s["raster_start"], sidecar_path + ".raster_start");
  r.vz_ref_V = jr.number("vz_ref_V", -1e3, 1e3);
  r.z_ref_m = jr.number("z_ref_m", -1.0, 1.0);
  r.k_zp_m_per_V = jr.number("k_zp_m_per_V", 0.0, 1.0);
  if (!jr.ok()) return jr.status();
  r.t_s = std::move(rec->t);
  r.vz_V = std::move(rec->u);
  r.psd_V = std::move(rec->y);
  std::vector<double>* dst[] = {&r.vz_height_V, &r.setpoint_V, &r.lateral_V, &r.x_m,      &r.y_m,          &r.z_m,       &r.x_frac,
                                &r.line,        &r.direction,  &r.force_N,   &r.height_m, &r.deflection_m, &r.in_contact};
  for (size_t i = 0; i < cols.size(); ++i) *dst[i] = std::move(rec->extra[i]);
  return r;
}

ReplayPlant::ReplayPlant(RasterRecording rec, std::unique_ptr<physics::Plant> inner) : rec_(std::move(rec)), inner_(std::move(inner)) {}

void ReplayPlant::Step(const physics::PlantInput&, physics::PlantOutput* out) noexcept {
  if (rec_.size() == 0) return;
  const size_t k = std::min(k_, rec_.size() - 1);
  out->psd_V = rec_.psd_V[k];
  out->lateral_psd_V = rec_.lateral_V[k];
  out->x_m = rec_.x_m[k];
  out->y_m = rec_.y_m[k];
  out->z_m = rec_.z_m[k];
  out->deflection_m = rec_.deflection_m[k];
  out->force_N = rec_.force_N[k];
  out->height_m = rec_.height_m[k];
  out->in_contact = rec_.in_contact[k] != 0.0;
  if (k_ < rec_.size()) ++k_;
}

}  // namespace afm::scan
