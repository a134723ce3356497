// Image assembly and image metrics.
// Pixels: the fast-axis coordinate of every trace / retrace sample is taken from the scanner's
// position sensors (x, y), rotated into the scan frame (trajectory.hpp), and the sample is
// averaged into pixel floor(u_frac * pixels) of its line; samples outside [0, 1) and holds are not
// imaged; empty pixels take the nearest imaged pixel of the line.
// Channels (per direction, trace and retrace):
//   height_vz  -k_zp (Vz_applied - Vz_ref)   m  (the image an AFM shows: control voltage through
//                                             the Z calibration; Vz_ref = Vz at the end of engage)
//   height_z   -(z - z_ref)                  m  (the scanner's true extension, for comparison)
//   error      psd - setpoint                V  (deflection error)
//   lateral    lateral PSD                   V  (friction / twist)
//   truth      sample height under the tip   m  (simulation truth, for scoring)
// Rows: row r = raster line r (line 0 at the slow-axis start, w = -size_y / 2).
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/loop/loop.hpp"
#include "afm/scan/trajectory.hpp"

namespace afm::scan {

enum Channel { kHeightVz = 0, kHeightZ, kError, kLateral, kTruth, kChannels };
enum Dir { kTrace = 0, kRetrace = 1 };
const char* ChannelName(Channel c);
const char* ChannelUnit(Channel c);  // "m" or "V"

struct Image {
  int nx = 0, ny = 0;
  double x_real_m = 0, y_real_m = 0;
  std::vector<double> z;  // row-major, z[r * nx + i]
  double at(int i, int r) const { return z[static_cast<size_t>(r) * nx + i]; }
};

// Per-direction sample statistics of the scan (set-point error over the trace / retrace passes).
struct PassStats {
  uint64_t samples = 0;
  double max_abs_error_V = 0;
  double sum_sq_error_V2 = 0;
  double rms_error_V() const { return samples ? std::sqrt(sum_sq_error_V2 / samples) : 0.0; }
};

// What an assembler has counted over the samples it took (a resumed raster carries it on from the
// attempt that scanned the lines before).
struct AssemblerTally {
  std::array<PassStats, 2> stats;
  uint64_t contact_losses = 0, lost_samples = 0, samples = 0;
  bool was_contact = true;
  double max_force_N = 0;
};

class ImageAssembler final : public loop::SampleSink {
 public:
  ImageAssembler(const RasterParams& p, double k_zp_m_per_V, double vz_ref_V, double z_ref_m);
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& truth) noexcept override;
  // Averages, fills empty pixels (non-real-time).
  Image Take(Dir d, Channel c) const;
  // One finished line of Take(d, c) (pixels values; the same numbers Take will give for it).
  std::vector<double> Row(Dir d, Channel c, int line) const;
  const PassStats& stats(Dir d) const { return stats_[d]; }
  uint64_t contact_losses() const { return losses_; }
  double contact_lost_s() const { return lost_samples_ * dt_; }
  double max_force_N() const { return max_force_; }
  uint64_t samples() const { return samples_; }
  void set_sample_period(double dt) { dt_ = dt; }
  // A resumed raster (interruption "resume"): the counts of the samples taken before, and each
  // finished line of the earlier attempt as its pixel values (Row(d, c, line) of that attempt's
  // assembler; pixels values, else InvalidArgument). Row and Take then give exactly those values.
  AssemblerTally tally() const;
  void Restore(const AssemblerTally& t);
  Status RestoreRow(Dir d, Channel c, int line, const std::vector<double>& values);

 private:
  void FillRow(Dir d, Channel c, int r, double* out) const;
  RasterParams p_;
  double kzp_, vz_ref_, z_ref_, cos_, sin_, dt_ = 1.0 / 60000.0;
  std::array<std::array<std::vector<double>, kChannels>, 2> sum_;
  std::array<std::vector<uint32_t>, 2> count_;
  std::array<PassStats, 2> stats_;
  uint64_t losses_ = 0, lost_samples_ = 0, samples_ = 0;
  bool was_contact_ = true;
  double max_force_ = 0;
};

// Subtract the least-squares plane a + b i + c r.
Image PlaneLevel(const Image& in);

// Step metrics of an image against the truth image of the same pass (thesis 6.9.2 scoring).
// Per line, pixels are top / bottom by the truth's mid level; edges are truth level crossings;
// plateaus exclude `margin` pixels next to an edge.
//  step height  mean(top) - mean(bottom) of the image over plateau pixels, against the truth's
//  slope        0.8 H / (x90 - x10), the 10-90 % rise of each edge (H the local step height),
//               separately for rising (left) and falling (right) edges in +x
//  creep        on each plateau, (image - truth) at its first 3 pixels minus at its last 3 pixels
//               in the scan direction: the relaxation after the edge (thesis Ch. 5), m
struct StepMetrics {
  int edges = 0;
  double height_image_m = 0, height_true_m = 0, height_rel_error = 0;
  double slope_rise_image = 0, slope_rise_true = 0, slope_rise_rel_error = 0;  // dimensionless
  double slope_fall_image = 0, slope_fall_true = 0, slope_fall_rel_error = 0;
  double creep_top_m = 0, creep_bottom_m = 0;  // mean |creep| on top / bottom plateaus
  Json ToJson() const;
};
StepMetrics MeasureSteps(const Image& image, const Image& truth, bool retrace, int margin_px = 0);

}  // namespace afm::scan
