// The raster consumer: where a job's raster samples become images (and, with the job's option
// "record", an afm-recording/1 file). One class for every place a raster is assembled: `afm sim`
// (RunSim), `afm reproduce` and afm-scan (jobs::Attempt, from the plant's RecordBlocks), so the
// images of a lockstep job on the networked instrument are the one-process images bit for bit.
// Per sample: ImageAssembler::OnSample first, then RasterRecorder::OnSample (the order of the
// one-process run).
#pragma once
#include <memory>
#include <string>

#include "afm/core/status.hpp"
#include "afm/loop/loop.hpp"
#include "afm/scan/image.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/recorder.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan {

class RasterConsumer final : public SequenceObserver, public loop::SampleSink {
 public:
  // record_sidecar: where the recording goes (empty: no recording). The job must outlive this.
  explicit RasterConsumer(const Job& job, std::string record_sidecar = "");
  // Creates the assembler (references from rs) and opens the recorder; a recorder that cannot be
  // opened is reported by status() (the images are still assembled).
  loop::SampleSink* BeginRaster(const RasterStart& rs) override;
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& truth) noexcept override;
  bool started() const { return img_ != nullptr; }
  const ImageAssembler& image() const { return *img_; }   // requires started()
  ImageAssembler* mutable_image() { return img_.get(); }  // a resumed raster's restored lines (null before BeginRaster)
  // Ok, or why the recorder could not be opened.
  const Status& status() const { return status_; }
  // Closes the recording (no-op without one): its files are complete after an Ok.
  Status Close();

 private:
  const Job& job_;
  std::string record_;
  std::unique_ptr<ImageAssembler> img_;
  std::unique_ptr<RasterRecorder> rec_;
  Status status_ = Status::Ok();
};

}  // namespace afm::scan
