// Full-range vertical calibration with a piezoresistive cantilever on the scanner (thesis Ch. 3,
// 3.2; THESIS_NOTES section 13), in one process: what the `calibrate` procedure of issue 13 does
// with the calibration cantilever's bridge voltage (physics/zcal_cantilever.hpp, PlantOutput::
// zcal_V) and Vz only. The plant's z is never read here; the scorer (reproduction row
// z_calibration_full_range) compares with it.
//
//  0. Far from any sample (3.2: "in air and far away from any sample surface"): the coarse stage
//     retracted by coarse_retract_um (the modal plant's gap at Vz = 0 raised by it), no topography.
//  1. The acceleration sensitivity S_a = S / w_c^2 (V per m/s^2) from gravity (3.2): the bridge's
//     mean at rest over rest_s, the cantilever mounted one way and flipped (the operator's step;
//     here a second plant with the profile's zcal.orientation negated): S_a = (V_down - V_up) / (2 g).
//  2. The cantilever's resonance f_c and Q: Vz sines of sweep_amplitude_V (a small field, where the
//     scanner is linear) at log-spaced frequencies; the ratio R(f) = |V_1| / |Vz_1| of the
//     fundamentals is K w^2 / |w_c^2 - w^2 + j w w_c / Q| (3.1) with K unknown; f_c and Q by a grid
//     search with K solved by least squares (relative error), then a finer grid around the best.
//  3. The amplitude sweep at drive_hz (3.2: 200 Hz; the scanner's first resonance 2-3 times
//     higher): for each A, Vz = A sin(w t), the bridge's fundamental V_1 gives the fundamental of
//     z_p, F(A) = |V_1| |1 - r^2 + j r / Q| / (S_a w^2), r = w / w_c.
//  4. The map z_p(Vz): an odd polynomial sum_k c_k V^k (k = 1, 3, .., poly_degree) from F(A): the
//     fundamental of c_k (A sin)^k is c_k A^k b_k, b_k = C(k, (k-1)/2) / 2^(k-1) (3/4 for k = 3,
//     5/8 for k = 5), so F(A) = sum_k c_k b_k A^k is linear in c and fitted by least squares (in
//     F: the bridge's noise is the same for every amplitude). Anhysteretic: the loops' centre
//     line; the loops themselves are not reported.
//  5. For comparison: the conventional calibration, the instrument's Z calibration k_zp as the
//     plant reports it (what a small-range step-height standard gives: the low-field
//     sensitivity, 3.1), and the cantilever's own small-range line, fitted through the origin to
//     F(A) for A up to small_range_fraction of the largest A.
#pragma once
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/profile.hpp"

namespace afm::scan {

struct ZCalOptions {
  double coarse_retract_um = 5;  // [2, 1000] um: beyond the +-10 V of Z travel
  double rest_s = 1.0;           // step 1, each orientation, [0.05, 60] s
  // Step 2, (0, 10] V: the scanner's nonlinearity scales every frequency's fundamental alike (K),
  // so a large field is allowed and gives the signal over the bridge's noise.
  double sweep_amplitude_V = 5.0;
  double sweep_f_min_hz = 150, sweep_f_max_hz = 2000;                       // step 2, 0 < min < max < fs / 4
  int sweep_points = 12;                                                    // step 2, [4, 100]
  double drive_hz = 200;                                                    // step 3, (0, fs / 20]
  std::vector<double> amplitudes_V = {0.5, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10};  // step 3, each (0, 10] V, 3 or more
  double periods = 200;                                                     // per sine, [4, 1e5]
  double settle_s = 0.05;                                                   // before each sine's record, [0, 10] s
  int poly_degree = 7;                 // step 4, odd, [1, 11] (the plant's sensitivity.hpp is of degree 5)
  double small_range_fraction = 0.15;  // step 5, (0, 1]
  uint64_t seed = 1;
  bool IsValid(std::string* why) const;
};

struct ZCalResult {
  double accel_sensitivity_V_per_m_s2 = 0;         // S_a
  double v_up_V = 0, v_down_V = 0;                 // the bridge at rest, each orientation
  double f_c_hz = 0, q = 0;                        // step 2
  std::vector<double> sweep_f_hz, sweep_ratio;     // R(f), V per V
  std::vector<double> amplitude_V, fundamental_m;  // F(A) of step 3
  std::vector<double> coeff;                       // c_1, c_3, .. (m / V^k)
  double k_conventional_m_per_V = 0;               // step 5: the instrument's k_zp
  double k_small_range_m_per_V = 0;                // step 5: the cantilever's small-range line
  double instrument_s = 0;
  double Map(double vz_V) const;  // z_p(Vz), m
  Json ToJson() const;            // afm-zcal/1
};

// profile: a modal profile with a "zcal" section (else refused, naming it).
Result<ZCalResult> RunZCalibration(const physics::Profile& profile, const ZCalOptions& o = {});

}  // namespace afm::scan
