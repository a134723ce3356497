// Force-curve analysis (thesis 6.5 step 2, Fig. 6-21); the contracts are in force_curve.hpp.
#include "afm/tune/force_curve.hpp"

#include <algorithm>
#include <cmath>

namespace afm::tune {
namespace {

constexpr double kBoltzmann = 1.380649e-23;  // J/K

struct Line {
  double a = 0, b = 0;  // y = a + b z
  double rms = 0;
  int n = 0;
  double at(double z) const { return a + b * z; }
};

// Least squares y = a + b z over the selected samples (keep[i]); n < 2 or no z spread: the mean.
Line Fit(const std::vector<double>& z, const std::vector<double>& y, const std::vector<char>& keep) {
  double sz = 0, sy = 0, szz = 0, szy = 0;
  int n = 0;
  for (size_t i = 0; i < z.size(); ++i)
    if (keep[i]) {
      sz += z[i];
      sy += y[i];
      szz += z[i] * z[i];
      szy += z[i] * y[i];
      ++n;
    }
  Line l;
  l.n = n;
  if (n == 0) return l;
  const double mz = sz / n, my = sy / n;
  const double vzz = szz / n - mz * mz;
  l.b = (n >= 2 && vzz > 1e-300 * (1 + mz * mz)) ? (szy / n - mz * my) / vzz : 0.0;
  l.a = my - l.b * mz;
  double ss = 0;
  for (size_t i = 0; i < z.size(); ++i)
    if (keep[i]) ss += (y[i] - l.at(z[i])) * (y[i] - l.at(z[i]));
  l.rms = std::sqrt(ss / n);
  return l;
}

// Fit, drop samples beyond 3 RMS, fit again.
Line RobustFit(const std::vector<double>& z, const std::vector<double>& y, std::vector<char> keep) {
  Line l = Fit(z, y, keep);
  if (l.n < 4 || !(l.rms > 0)) return l;
  int dropped = 0;
  for (size_t i = 0; i < z.size(); ++i)
    if (keep[i] && std::fabs(y[i] - l.at(z[i])) > 3 * l.rms) {
      keep[i] = 0;
      ++dropped;
    }
  return dropped > 0 && l.n - dropped >= 4 ? Fit(z, y, keep) : l;
}

bool AllFinite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

const char* ZUnit(ZKind k) { return k == ZKind::kLength ? "m" : "V"; }
const char* YUnit(YKind k) { return k == YKind::kDeflection ? "V" : "N"; }

}  // namespace

Status ForceCurveData::Validate() const {
  if (approach_z.size() != approach_y.size()) return Status::InvalidArgument("force curve: approach z and y differ in length");
  if (retract_z.size() != retract_y.size()) return Status::InvalidArgument("force curve: retract z and y differ in length");
  if (approach_z.size() < 20) return Status::InvalidArgument("force curve: the approach needs at least 20 samples");
  if (retract_z.size() < 20) return Status::InvalidArgument("force curve: the retract needs at least 20 samples");
  if (!AllFinite(approach_z) || !AllFinite(approach_y) || !AllFinite(retract_z) || !AllFinite(retract_y))
    return Status::InvalidArgument("force curve: a sample is not a finite number");
  if (!(approach_z.back() > approach_z.front()))
    return Status::InvalidArgument("force curve: the approach's z must increase towards the sample (its last z above its first)");
  return Status::Ok();
}

Status ForceCurveOptions::Validate() const {
  if (!(k_sigma >= 1 && k_sigma <= 20)) return Status::InvalidArgument("force_curve.k_sigma: out of range (allowed [1, 20])");
  if (!(slope_from >= 0 && slope_from < 1)) return Status::InvalidArgument("force_curve.slope_from: out of range (allowed [0, 1))");
  if (!(slope_to > slope_from && slope_to <= 1))
    return Status::InvalidArgument("force_curve.slope_to: out of range (allowed (slope_from, 1])");
  if (!(margin >= 0 && margin <= 0.5)) return Status::InvalidArgument("force_curve.margin: out of range (allowed [0, 0.5])");
  return Status::Ok();
}

Result<ForceCurveAnalysis> AnalyzeForceCurve(const ForceCurveData& d, const ForceCurveOptions& o) {
  AFM_RETURN_IF_ERROR(d.Validate());
  AFM_RETURN_IF_ERROR(o.Validate());
  const std::vector<double>& z = d.approach_z;
  const std::vector<double>& y = d.approach_y;
  const size_t n = z.size();
  const double span = z.back() - z.front();
  ForceCurveAnalysis r;
  r.z_kind = d.z_kind;
  r.y_kind = d.y_kind;

  // The last sample at or below the threshold above the baseline; n when none is.
  auto last_below = [&](const Line& b, double thr) {
    for (size_t i = n; i-- > 0;)
      if (y[i] - b.at(z[i]) <= thr) return i;
    return n;
  };
  // First baseline: the first fifth of the approach; then the free part before the contact seen
  // with it, less the margin (twice: the first contact estimate may sit inside the snap-in).
  std::vector<char> keep(n, 0);
  for (size_t i = 0; i < std::max<size_t>(10, n / 5); ++i) keep[i] = 1;
  Line base = RobustFit(z, y, keep);
  for (int pass = 0; pass < 2; ++pass) {
    const size_t i = last_below(base, o.k_sigma * std::max(base.rms, 1e-300));
    const double z_free = (i < n ? z[i] : z.back()) - o.margin * span;
    std::fill(keep.begin(), keep.end(), 0);
    int m = 0;
    for (size_t k = 0; k < n; ++k)
      if (z[k] <= z_free) {
        keep[k] = 1;
        ++m;
      }
    if (m < 10)
      for (size_t k = 0; k < 10; ++k) keep[k] = 1;
    base = RobustFit(z, y, keep);
  }
  r.baseline_offset = base.a;
  r.baseline_slope = base.b;
  r.noise_rms = base.rms;
  double lo = 0, hi = 0;
  bool first = true;
  for (size_t k = 0; k < n; ++k)
    if (keep[k]) {
      const double e = y[k] - base.at(z[k]);
      lo = first ? e : std::min(lo, e);
      hi = first ? e : std::max(hi, e);
      first = false;
    }
  r.noise_pp = hi - lo;

  const double thr = o.k_sigma * r.noise_rms;
  r.rise = y.back() - base.at(z.back());
  const size_t ib = last_below(base, thr);
  if (ib >= n - 1 || !(r.rise > 2 * thr))
    return Status::FailedPrecondition("force curve: no contact - the approach never rises " + std::to_string(2 * o.k_sigma) +
                                      " RMS of the baseline noise above the baseline and stays there");
  const size_t ic = ib + 1;  // first sample of the sustained rise
  // Between the last sample below and the first above, where the threshold is crossed.
  {
    const double e0 = y[ib] - base.at(z[ib]), e1 = y[ic] - base.at(z[ic]);
    const double f = e1 > e0 ? std::clamp((thr - e0) / (e1 - e0), 0.0, 1.0) : 1.0;
    r.contact_threshold_z = z[ib] + f * (z[ic] - z[ib]);
  }
  // Back to the baseline along the local slope of the first rise.
  {
    std::vector<char> kk(n, 0);
    int m = 0;
    const double top = 2 * thr;
    for (size_t k = ic; k < n && (y[k] - base.at(z[k]) <= top || m < 3); ++k) {
      kk[k] = 1;
      ++m;
    }
    std::vector<double> h(n);
    for (size_t k = 0; k < n; ++k) h[k] = y[k] - base.at(z[k]);
    const Line l = Fit(z, h, kk);
    r.contact_z = r.contact_threshold_z;
    if (l.b > 0) {
      const double z0 = -l.a / l.b;
      // Never beyond the threshold crossing nor before the free part.
      r.contact_z = std::clamp(z0, r.contact_threshold_z - 0.25 * span, r.contact_threshold_z);
    }
  }
  // The in-contact slope over [slope_from, slope_to] of the rise.
  {
    std::vector<char> kk(n, 0);
    int m = 0;
    for (size_t k = ic; k < n; ++k) {
      const double h = y[k] - base.at(z[k]);
      if (h >= o.slope_from * r.rise && h <= o.slope_to * r.rise) {
        kk[k] = 1;
        ++m;
      }
    }
    if (m < 3) return Status::FailedPrecondition("force curve: fewer than 3 samples on the in-contact part chosen for the slope");
    const Line l = Fit(z, y, kk);
    r.slope = l.b;
    r.slope_points = m;
  }
  // Pull-in: just before contact (twice the margin).
  for (size_t k = 0; k < ic; ++k) {
    if (z[k] < r.contact_threshold_z - 2 * o.margin * span) continue;
    const double e = y[k] - base.at(z[k]);
    if (e < r.pull_in_y) {
      r.pull_in_y = e;
      r.pull_in_z = z[k];
    }
  }
  r.pull_in = r.pull_in_y < -thr;
  // Retract: pull-off and release.
  const std::vector<double>& rz = d.retract_z;
  const std::vector<double>& ry = d.retract_y;
  size_t imin = 0;
  for (size_t k = 0; k < rz.size(); ++k)
    if (ry[k] - base.at(rz[k]) < ry[imin] - base.at(rz[imin])) imin = k;
  r.pull_off_y = std::min(0.0, ry[imin] - base.at(rz[imin]));
  r.pull_off_z = rz[imin];
  r.adhesion = r.pull_off_y < -thr;
  for (size_t k = imin; k < rz.size(); ++k)
    if (ry[k] - base.at(rz[k]) > -thr) {
      r.released = true;
      r.release_z = rz[k];
      break;
    }
  return r;
}

Json ForceCurveAnalysis::ToJson() const {
  const std::string zu = ZUnit(z_kind), yu = YUnit(y_kind);
  return Json{{"z_unit", zu},
              {"y_unit", yu},
              {"baseline", {{"offset_" + yu, baseline_offset}, {"slope_" + yu + "_per_" + zu, baseline_slope}}},
              {"noise_rms_" + yu, noise_rms},
              {"noise_pp_" + yu, noise_pp},
              {"contact_z_" + zu, contact_z},
              {"contact_threshold_z_" + zu, contact_threshold_z},
              {"rise_" + yu, rise},
              {"slope_" + yu + "_per_" + zu, slope},
              {"slope_points", slope_points},
              {"pull_in", pull_in},
              {"pull_in_" + yu, pull_in_y},
              {"pull_in_z_" + zu, pull_in_z},
              {"adhesion", adhesion},
              {"pull_off_" + yu, pull_off_y},
              {"pull_off_z_" + zu, pull_off_z},
              {"released", released},
              {"release_z_" + zu, release_z}};
}

Result<double> ThermalStiffness(double noise_rms_V, double sensitivity_V_per_m, double temperature_K) {
  if (!(noise_rms_V > 0 && std::isfinite(noise_rms_V))) return Status::InvalidArgument("thermal stiffness: noise_rms_V must be > 0");
  if (!(sensitivity_V_per_m > 0 && std::isfinite(sensitivity_V_per_m)))
    return Status::InvalidArgument("thermal stiffness: sensitivity_V_per_m must be > 0");
  if (!(temperature_K > 0 && temperature_K < 1000))
    return Status::InvalidArgument("thermal stiffness: temperature_K out of range (0, 1000)");
  const double z_rms = noise_rms_V / sensitivity_V_per_m;
  return kBoltzmann * temperature_K / (z_rms * z_rms);
}

}  // namespace afm::tune
