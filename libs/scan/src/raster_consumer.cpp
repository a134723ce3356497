#include "afm/scan/raster_consumer.hpp"

namespace afm::scan {

RasterConsumer::RasterConsumer(const Job& job, std::string record_sidecar) : job_(job), record_(std::move(record_sidecar)) {}

loop::SampleSink* RasterConsumer::BeginRaster(const RasterStart& rs) {
  img_ = std::make_unique<ImageAssembler>(job_.scan, rs.k_zp_m_per_V, rs.vz_ref_V, rs.z_ref_m);
  img_->set_sample_period(rs.sample_period_s);
  if (!record_.empty()) {
    auto r = RasterRecorder::Open(record_, job_, rs);
    if (r.ok())
      rec_ = std::move(*r);
    else
      status_ = r.status();
  }
  return this;
}

void RasterConsumer::OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& truth) noexcept {
  img_->OnSample(f, a, truth);
  if (rec_) rec_->OnSample(f, a, truth);
}

Status RasterConsumer::Close() {
  if (!rec_) return Status::Ok();
  return rec_->Close();
}

}  // namespace afm::scan
