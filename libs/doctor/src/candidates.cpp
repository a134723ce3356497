// The candidate list (candidates.hpp); each candidate lives in its own cand_*.cpp.
#include "afm/doctor/candidates.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/signal/optimize.hpp"
#include "afm/signal/spectra.hpp"
#include "fit_util.hpp"

namespace afm::doctor {

using namespace fitutil;
using Vec = Eigen::VectorXd;

std::vector<std::unique_ptr<Candidate>> MakeCandidates() {
  std::vector<std::unique_ptr<Candidate>> v;
  v.push_back(MakeCreepCandidate());
  v.push_back(MakeHysteresisCandidate());
  v.push_back(MakeSensitivityCandidate());
  v.push_back(MakeDriftCandidate());
  v.push_back(MakeModeCandidate());
  v.push_back(MakeLagCandidate());
  v.push_back(MakeContactCandidate());
  v.push_back(MakeBoucWenCandidate());
  v.push_back(MakeDuffingCandidate());
  v.push_back(MakeLateralCandidate());
  for (const auto& k : physics::EffectRegistry::Get().kinds())
    if (IsSensorCandidate(k)) v.push_back(MakeSensorEffectCandidate(k));
  return v;
}

double LoopWidthFraction(const PlayHysteresis& h, const PolySensitivity& s, double u_lo, double u_hi, double* gap_input_units) {
  if (gap_input_units) *gap_input_units = 0.0;
  if (!h.enabled() || !(u_hi > u_lo)) return 0.0;
  const int n = 400;
  std::vector<double> u(3 * n);
  for (int i = 0; i < 3 * n; ++i) {
    const double ph = static_cast<double>(i % n) / n;  // triangle: up on [0, .5), down on [.5, 1)
    const double tri = ph < 0.5 ? 2.0 * ph : 2.0 - 2.0 * ph;
    u[i] = u_lo + (u_hi - u_lo) * tri;
  }
  PlayHysteresis hh = h;
  hh.initial_memory = 0;
  std::vector<double> v(u.begin(), u.end());
  hh.AddTo(u.data(), u.size(), v.data());
  s.AddTo(u.data(), u.size(), v.data());
  // Third cycle: up branch i in [2n, 2.5n), down branch mirrored.
  double vmin = 1e300, vmax = -1e300, gap = 0;
  for (int i = 2 * n; i < 3 * n; ++i) {
    vmin = std::min(vmin, v[i]);
    vmax = std::max(vmax, v[i]);
  }
  for (int k = 1; k < n / 2; ++k) {
    const double up = v[2 * n + k], down = v[3 * n - k];
    gap = std::max(gap, std::fabs(down - up));
  }
  if (gap_input_units) *gap_input_units = gap;
  return vmax > vmin ? gap / (vmax - vmin) : 0.0;
}

}  // namespace afm::doctor
