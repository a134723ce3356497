// Thesis 6.5 step 2 and 5.2.3 (Fig. 6-21): what one approach/retract tells about the probe and
// the sample, from the measured curve alone.
//
// A curve is two branches of (z, y): z the scanner coordinate (m, or control volts when the Z
// calibration is unknown), increasing towards the sample on the approach; y the deflection signal
// (PSD volts) or the force (N), increasing with repulsion. The analyser reads:
//  - baseline: y = b0 + b1 z fitted, with one 3-sigma rejection pass, on the approach before
//    contact (up to the contact estimate minus a margin); its residual gives the out-of-contact
//    noise (RMS and peak-to-peak, the thesis's y_n).
//  - contact point: from the end of the approach backwards, the last sample within
//    k_sigma * RMS of the baseline is where the signal leaves it for good; the point is then moved
//    back to the baseline along the local in-contact slope (the line through the first rise, from
//    k_sigma to 2 k_sigma RMS above the baseline, at least 3 samples), which removes the
//    threshold's bias of threshold / slope.
//  - slope (DC gain near zero force): least squares of y on z over the part of the approach whose
//    height above the baseline is in [slope_from, slope_to] of the approach's total rise. For z in
//    control volts and y in PSD volts this is the DC gain Vz -> PSD (V/V) of the thesis.
//  - pull-in: the most negative y - baseline(z) on the approach before contact, if below
//    -k_sigma RMS.
//  - pull-off: the most negative y - baseline(z) on the retract (the thesis's y_po, negative for
//    adhesion), where it occurs, and where the signal is back within k_sigma RMS of the baseline
//    after it (release).
// Units: every length and signal is in the units of the input (SI when the input says m, V, N);
// the result says which.
#pragma once
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::tune {

// What the columns hold. kLength: z in m; kControl: z in control volts (Vz). kDeflection: y in
// PSD volts; kForce: y in N.
enum class ZKind { kLength, kControl };
enum class YKind { kDeflection, kForce };

struct ForceCurveData {
  std::vector<double> approach_z, approach_y;  // approach (extend), in the order measured
  std::vector<double> retract_z, retract_y;    // retract, in the order measured
  ZKind z_kind = ZKind::kLength;
  YKind y_kind = YKind::kDeflection;
  std::string source;  // file name or experiment, for reports
  // Each branch at least 20 samples, equal lengths per branch, all finite; the approach's z
  // spans a non-zero range and ends nearer the sample than it starts.
  Status Validate() const;
};

struct ForceCurveOptions {
  double k_sigma = 3.0;     // threshold in baseline RMS, [1, 20]
  double slope_from = 0.2;  // fraction of the approach's rise where the slope fit starts, [0, 1)
  double slope_to = 0.9;    // ... and ends, (slope_from, 1]
  double margin = 0.05;     // fraction of the approach's z span kept out of the baseline fit, [0, 0.5]
  Status Validate() const;
};

struct ForceCurveAnalysis {
  ZKind z_kind = ZKind::kLength;
  YKind y_kind = YKind::kDeflection;
  double baseline_offset = 0, baseline_slope = 0;  // y = offset + slope z on the free part
  double noise_rms = 0, noise_pp = 0;              // baseline residual (y units)
  double contact_z = 0;                            // z at the contact point
  double contact_threshold_z = 0;                  // z where the signal leaves the baseline for good (before extrapolation)
  double rise = 0;                                 // y - baseline at the approach's end
  double slope = 0;                                // in-contact slope, y units per z unit
  int slope_points = 0;
  bool pull_in = false;
  double pull_in_y = 0, pull_in_z = 0;  // most negative y - baseline before contact
  bool adhesion = false;                // pull-off below -k_sigma RMS
  double pull_off_y = 0, pull_off_z = 0;
  bool released = false;  // the retract returned to the baseline after the pull-off
  double release_z = 0;
  Json ToJson() const;  // with the unit of every number
};

Result<ForceCurveAnalysis> AnalyzeForceCurve(const ForceCurveData& d, const ForceCurveOptions& o = {});

// The cantilever's stiffness from its thermal noise out of contact (equipartition, thesis 2.5:
// <z^2> = kB T / kc): deflection noise RMS in PSD volts, the optical-lever sensitivity in PSD
// volts per metre of deflection (on a hard sample the in-contact slope per metre of scanner
// travel), temperature in K. Valid when the free noise is the cantilever's thermal motion.
Result<double> ThermalStiffness(double noise_rms_V, double sensitivity_V_per_m, double temperature_K);

}  // namespace afm::tune
