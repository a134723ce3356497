// "No linear model explains this" (issue 14): tests on the recording itself, before any candidate
// is fitted, of whether the input-output relation is nonlinear. Two tests, either may fire:
//
//  1. NARX against ARX (any input). On the record (block-averaged by `decimation` so that the
//     fastest nominal dynamics or 99 % of the input power lie below fs / 16), a linear ARX model
//       y[k] = c + sum_{i=1..na} a_i y[k-i] + sum_{j=1..nb} b_j u[k-j]
//     (na = nb = clamp(nominal order + 2, 2, 12)) is compared with the same model plus eight
//     nonlinear regressors of the last output and input (normalised to unit RMS: Y, D = the
//     last output change, U, DU the last input change):  Y^2, Y^3, |D| Y, D |Y|, U^2, U^3,
//     |DU| U, DU |U|  (cubic stiffness, asymmetry, Bouc-Wen-like |velocity| x state terms, and
//     input-side maps). Both are fitted by least squares on two thirds of the record and scored
//     by one-step prediction on the rest (30 interleaved blocks, every third held out: a one-step
//     predictor needs no free-run state, and interleaving keeps the two sets alike under a
//     sweep or segments of different amplitude). Fires when the held-out MSE reduction is at
//     least `min_reduction` and its projection statistic (signal::CompareHeldOut) at least
//     `min_z`. For a linear system with Gaussian noise the one-step predictor is linear, so the
//     nonlinear terms fit noise only and lose on held-out data.
//  2. Lines of a periodic input (multisines, Pintelon & Schoukens). When the input repeats exactly
//     (relative RMS difference < 1e-6) with period L over at least 2 periods after the first
//     (dropped as a transient when there are 3 or more), the output spectrum is averaged over
//     periods and the noise variance of every line estimated from the periods' spread. A
//     non-excited line (input amplitude below 1e-6 of the largest) whose averaged power exceeds
//     the noise with false-alarm probability `line_alpha` (F(2, 2(P-1)) test) is a distortion
//     line; odd and even harmonic indices are counted apart. With an odd multisine (only odd
//     indices excited) odd lines come from an odd nonlinearity such as cubic stiffness and even
//     lines from an asymmetric one; with even lines excited too, the kinds cannot be told apart
//     and the report says so. Fires when the count exceeds the expected
//     false alarms by a margin (at least 5 lines and 3 times the expected count plus 3 sigma).
//
// Where it shows: time windows where the nonlinear terms' part of the NARX prediction is largest
// (local RMS above twice the median), its frequency band (central 80 % of its power), and whether
// it grows with the output amplitude (its RMS in the windows of the largest output amplitude
// against the smallest).
#pragma once
#include <string>
#include <utility>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/doctor/candidates.hpp"

namespace afm::doctor {

struct NonlinearityOptions {
  double min_reduction = 0.02;  // NARX held-out one-step MSE reduction, [0, 0.5]
  double min_z = 5.0;           // its projection statistic, [1, 100]
  double line_alpha = 1e-4;     // false-alarm probability per non-excited line, [1e-9, 0.01]
  Status Validate() const;
};

struct NonlinearityTest {
  bool detected = false;
  // NARX against ARX.
  bool narx_ran = false;
  int decimation = 1, arx_order = 0;
  double narx_reduction = 0, narx_z = 0;     // held-out one-step MSE reduction, projection z
  double narx_mse_arx = 0, narx_mse_nl = 0;  // held-out one-step MSE, output units^2
  bool narx_fires = false;
  std::vector<std::pair<double, double>> time_windows_s;  // where the nonlinear part is largest
  double band_lo_hz = 0, band_hi_hz = 0;                  // its band (0, 0: unknown)
  double amplitude_ratio = 0;                             // nonlinear-part RMS in the largest-amplitude quarter of windows / smallest
  // Periodic input.
  bool periodic = false;
  size_t period_samples = 0;
  int periods = 0;
  int excited_lines = 0, free_lines = 0, distortion_odd = 0, distortion_even = 0;
  bool odd_excitation = true;  // only odd harmonic indices excited (odd/even then tell the kind apart)
  double expected_false_lines = 0;
  double distortion_to_noise = 0;           // summed power of the distortion lines / their noise
  double lines_lo_hz = 0, lines_hi_hz = 0;  // range of the distortion lines
  bool lines_fire = false;
  std::string summary;  // in words: what, where (time, band, amplitude)
  Json ToJson() const;
};

// The tests above on c's recording (c.u, c.y, c.dt, c.n, c.nominal; the NARX test makes its own
// interleaved split).
NonlinearityTest DetectNonlinearity(const FitContext& c, const NonlinearityOptions& opt = {});

}  // namespace afm::doctor
