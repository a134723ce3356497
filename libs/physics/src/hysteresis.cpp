#include "afm/physics/hysteresis.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <string>

#include "afm/core/units.hpp"
#include "afm/core/validate.hpp"
#include "afm/signal/optimize.hpp"

namespace afm::physics {
namespace {

Status Bad(const std::string& field, const std::string& what) { return Status::InvalidArgument("hysteresis: " + field + " " + what); }

bool In(double x, double lo, double hi) { return std::isfinite(x) && x >= lo && x <= hi; }

}  // namespace

const char* HysteresisLawName(HysteresisLaw law) {
  switch (law) {
    case HysteresisLaw::kBoucWen:
      return "bouc_wen";
    case HysteresisLaw::kDahl:
      return "dahl";
    case HysteresisLaw::kColemanHodgdon:
      return "coleman_hodgdon";
    case HysteresisLaw::kPreisach:
      return "preisach";
  }
  return "?";
}

const char* HysteresisDriveName(HysteresisDrive d) {
  return d == HysteresisDrive::kElectricalPath ? "electrical_path" : "input_derivative";
}

// ---- parameters -------------------------------------------------------------------------------
double BoucWenParams::Saturation() const { return std::pow(a / (beta + gamma), 1.0 / n); }

// Field tables (effect.hpp): the static ranges of every numeric parameter, which drive Validate,
// FromJson, ToJson and their messages; the checks between fields follow them in Validate.
const FieldTable<BoucWenParams>& BoucWenParams::Fields() {
  static const FieldTable<BoucWenParams> t{
      "hysteresis",
      {{"a", "1", 1e-12, 100, &BoucWenParams::a, "A, initial slope dy/du"},
       {"beta_per_v_n", "1/V^n", 1e-15, 1e6, &BoucWenParams::beta, "beta"},
       {"gamma_per_v_n", "1/V^n", -1e6, 1e6, &BoucWenParams::gamma, "gamma, also |gamma| <= beta and beta + gamma > 0 (bounded loop)"},
       {"n", "1", 1, 10, &BoucWenParams::n, "exponent n"}},
      {},
      {},
      "bouc_wen."};
  return t;
}

const FieldTable<DahlParams>& DahlParams::Fields() {
  static const FieldTable<DahlParams> t{"hysteresis",
                                        {{"sigma", "1", 1e-12, 100, &DahlParams::sigma, "initial slope dy/du"},
                                         {"fc_v", "V", 1e-9, 1e4, &DahlParams::fc_V, "saturation Fc"},
                                         {"exponent", "1", 0.1, 10, &DahlParams::exponent, "i in thesis eq. 2.67"}},
                                        {},
                                        {},
                                        "dahl."};
  return t;
}

const FieldTable<ColemanHodgdonParams>& ColemanHodgdonParams::Fields() {
  static const FieldTable<ColemanHodgdonParams> t{
      "hysteresis",
      {{"alpha_per_v", "1/V", 1e-12, 10, &ColemanHodgdonParams::alpha_per_V, "rate of approach to the branch asymptotes"},
       {"a", "1", 1e-12, 100, &ColemanHodgdonParams::a, "anhysteretic slope"},
       {"b", "1", 0, 100, &ColemanHodgdonParams::b, "slope at a reversal, also in [a/2, a] (monotone, dissipative branches)"}},
      {},
      {},
      "coleman_hodgdon."};
  return t;
}

const FieldTable<PreisachParams>& PreisachParams::Fields() {
  static const FieldTable<PreisachParams> t{"hysteresis",
                                            {{"range_v", "V", 1e-9, 1e5, &PreisachParams::range_V, "thresholds within [-range, range]"},
                                             {"linear_gain", "1", 0, 100, &PreisachParams::linear_gain, "c, reversible slope dy/du"}},
                                            {{"weights_v", nullptr, "V", 0, 1e5, 0, 400 * 401 / 2, &PreisachParams::weights_V,
                                              "explicit relay weights, levels (levels + 1)/2 values row by row (empty: the density)"}},
                                            {{"levels", "1", 2, 400, &PreisachParams::levels, "threshold levels of the grid"}},
                                            "preisach."};
  return t;
}

// The density's parameters, checked only when weights_v is empty (they are unused otherwise).
const FieldTable<PreisachParams>& PreisachParams::DensityFields() {
  static const FieldTable<PreisachParams> t{
      "hysteresis",
      {{"saturation_v", "V", 1e-12, 1e5, &PreisachParams::saturation_V, "sum of the weights"},
       {"coercive_mean_v", "V", 0, 1e5, &PreisachParams::coercive_mean_V, "mean coercive half-width h, also <= range_v"},
       {"coercive_std_v", "V", 1e-9, 1e5, &PreisachParams::coercive_std_V, "std of h"},
       {"bias_std_v", "V", 1e-9, 1e5, &PreisachParams::bias_std_V, "std of the bias m"}},
      {},
      {},
      "preisach."};
  return t;
}

const FieldTable<HysteresisParams>& HysteresisParams::Fields() {
  static const FieldTable<HysteresisParams> t{
      "hysteresis",
      {{"k_h", "1", 0, 1, &HysteresisParams::k_h, "hysteretic fraction of the material"},
       {"max_substep_v", "V", 1e-9, 100, &HysteresisParams::max_substep_V, "ODE laws: largest RK4 step in V"}},
      {},
      {{"max_substeps", "1", 1, 10000000, &HysteresisParams::max_substeps, "ODE laws: cap of substeps per Step"}}};
  return t;
}

Status BoucWenParams::Validate() const {
  AFM_RETURN_IF_ERROR(ValidateFields(Fields(), *this));
  if (!In(gamma, -beta, beta))
    return Bad("bouc_wen.gamma_per_v_n",
               "= " + FormatNumber(gamma) + " out of range [-beta, beta] = [" + FormatNumber(-beta) + ", " + FormatNumber(beta) + "]");
  if (!(beta + gamma > 0)) return Bad("bouc_wen.gamma_per_v_n", "must satisfy beta + gamma > 0 (bounded loop)");
  return Status::Ok();
}

Status DahlParams::Validate() const { return ValidateFields(Fields(), *this); }

Status ColemanHodgdonParams::Validate() const {
  AFM_RETURN_IF_ERROR(ValidateFields(Fields(), *this));
  if (!In(b, 0.5 * a, a))
    return Bad("coleman_hodgdon.b", "= " + FormatNumber(b) + " out of range [a/2, a] = [" + FormatNumber(0.5 * a) + ", " + FormatNumber(a) +
                                        "] (monotone, dissipative branches)");
  return Status::Ok();
}

Status PreisachParams::Validate() const {
  AFM_RETURN_IF_ERROR(ValidateFields(Fields(), *this));
  if (weights_V.empty()) {
    AFM_RETURN_IF_ERROR(ValidateFields(DensityFields(), *this));
    if (!In(coercive_mean_V, 0, range_V))
      return Bad("preisach.coercive_mean_v", "= " + FormatNumber(coercive_mean_V) + " out of range [0, range_v]");
  } else {
    if (static_cast<int>(weights_V.size()) != relays())
      return Bad("preisach.weights_v",
                 "has " + std::to_string(weights_V.size()) + " entries, expected levels (levels + 1)/2 = " + std::to_string(relays()));
    double sum = 0;
    for (double w : weights_V) sum += w;
    if (!(sum > 0)) return Bad("preisach.weights_v", "must not all be zero");
  }
  return Status::Ok();
}

Status HysteresisParams::Validate() const {
  AFM_RETURN_IF_ERROR(ValidateFields(Fields(), *this));
  AFM_RETURN_IF_ERROR(bouc_wen.Validate());
  AFM_RETURN_IF_ERROR(dahl.Validate());
  AFM_RETURN_IF_ERROR(coleman_hodgdon.Validate());
  AFM_RETURN_IF_ERROR(preisach.Validate());
  return Status::Ok();
}

namespace {

// Reads an optional law block `key` of r with its field tables into q.
template <class Q>
void ReadBlock(JsonReader& r, const char* key, Q& q, std::initializer_list<const FieldTable<Q>*> tables) {
  const Json* b = r.object(key, false);
  if (b == nullptr) return;
  JsonReader br(*b, r.path_of(key));
  for (const FieldTable<Q>* t : tables) ReadFields(*t, br, q);
  br.reject_unknown();
  r.merge(br.status());
}

}  // namespace

Result<HysteresisParams> HysteresisParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  HysteresisParams p;
  const std::string law = r.choice_or("law", HysteresisLawName(p.law), {"bouc_wen", "dahl", "coleman_hodgdon", "preisach"});
  for (HysteresisLaw l : {HysteresisLaw::kBoucWen, HysteresisLaw::kDahl, HysteresisLaw::kColemanHodgdon, HysteresisLaw::kPreisach})
    if (law == HysteresisLawName(l)) p.law = l;
  const std::string drive = r.choice_or("drive", HysteresisDriveName(p.drive), {"electrical_path", "input_derivative"});
  p.drive = drive == "input_derivative" ? HysteresisDrive::kInputDerivative : HysteresisDrive::kElectricalPath;
  ReadFields(Fields(), r, p);
  ReadBlock(r, "bouc_wen", p.bouc_wen, {&BoucWenParams::Fields()});
  ReadBlock(r, "dahl", p.dahl, {&DahlParams::Fields()});
  ReadBlock(r, "coleman_hodgdon", p.coleman_hodgdon, {&ColemanHodgdonParams::Fields()});
  ReadBlock(r, "preisach", p.preisach, {&PreisachParams::Fields(), &PreisachParams::DensityFields()});
  r.reject_unknown();
  if (!r.ok()) return r.status();
  Status s = p.Validate();
  if (!s.ok()) return s.WithPrefix(path);
  return p;
}

Json HysteresisParams::ToJson() const {
  Json j = FieldsToJson(Fields(), *this);
  j["law"] = HysteresisLawName(law);
  j["drive"] = HysteresisDriveName(drive);
  j["bouc_wen"] = FieldsToJson(BoucWenParams::Fields(), bouc_wen);
  j["dahl"] = FieldsToJson(DahlParams::Fields(), dahl);
  j["coleman_hodgdon"] = FieldsToJson(ColemanHodgdonParams::Fields(), coleman_hodgdon);
  Json q = FieldsToJson(PreisachParams::Fields(), preisach);
  q.update(FieldsToJson(PreisachParams::DensityFields(), preisach));
  if (preisach.weights_V.empty()) q.erase("weights_v");
  j["preisach"] = q;
  return j;
}

// ---- model ------------------------------------------------------------------------------------
Result<HysteresisModel> HysteresisModel::Create(const HysteresisParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  HysteresisModel m;
  m.p_ = p;
  if (p.law == HysteresisLaw::kPreisach) {
    const PreisachParams& q = p.preisach;
    const int N = q.levels;
    m.nl_ = N;
    const double d = 2.0 * q.range_V / N;
    m.t_.resize(N);
    for (int i = 0; i < N; ++i) m.t_[i] = -q.range_V + (i + 0.5) * d;
    m.w_.assign(q.relays(), 0.0);
    if (!q.weights_V.empty()) {
      m.w_ = q.weights_V;
    } else {
      // Midpoint rule over the cells of the (alpha, beta) half plane; diagonal cells are halves.
      double sum = 0;
      for (int i = 0; i < N; ++i)
        for (int j = 0; j <= i; ++j) {
          const double h = 0.5 * (m.t_[i] - m.t_[j]), b = 0.5 * (m.t_[i] + m.t_[j]);
          const double zh = (h - q.coercive_mean_V) / q.coercive_std_V, zb = b / q.bias_std_V;
          const double w = std::exp(-0.5 * (zh * zh + zb * zb)) * (i == j ? 0.5 : 1.0);
          m.w_[i * (i + 1) / 2 + j] = w;
          sum += w;
        }
      if (!(sum > 0)) return Bad("preisach", "density vanishes on the grid (check coercive_mean_v, range_v)");
      for (double& w : m.w_) w *= q.saturation_V / sum;
    }
    m.s_.assign(q.relays(), 0.0);
    m.cap_up_.assign(N, 0.0);
    m.cap_dn_.assign(N, 0.0);
    double total = 0;
    for (double w : m.w_) total += w;
    m.tiny_ = 1e-12 * total;
  }
  m.Reset();
  return m;
}

void HysteresisModel::Reset() noexcept {
  v_ = u_ = y_ = 0.0;
  if (p_.law != HysteresisLaw::kPreisach) return;
  const int N = nl_;
  const double d = N > 0 ? t_[1] - t_[0] : 1.0;
  std::fill(cap_up_.begin(), cap_up_.end(), 0.0);
  std::fill(cap_dn_.begin(), cap_dn_.end(), 0.0);
  relay_sum_ = 0.0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j <= i; ++j) {
      const int k = i * (i + 1) / 2 + j;
      const double m = t_[i] + t_[j];
      const double s = std::fabs(m) < 1e-9 * d ? 0.0 : (m < 0 ? 1.0 : -1.0);
      s_[k] = s;
      cap_up_[i] += w_[k] * (1.0 - s);
      cap_dn_[j] += w_[k] * (1.0 + s);
    }
  // Output relative to the demagnetised state (y = 0 at V = 0 even for asymmetric weights).
  relay_sum_ = 0.0;
}

double HysteresisModel::vh_V() const {
  if (p_.drive == HysteresisDrive::kElectricalPath) return charge_input() ? y_ : u_;
  return charge_input() ? y_ : v_ - y_;
}

double HysteresisModel::charge_V() const { return v_ - vh_V(); }

double HysteresisModel::SmallSignalGain() const {
  double f0 = 0;
  switch (p_.law) {
    case HysteresisLaw::kBoucWen:
      f0 = p_.bouc_wen.a;
      break;
    case HysteresisLaw::kDahl:
      f0 = p_.dahl.sigma;
      break;
    case HysteresisLaw::kColemanHodgdon:
      f0 = p_.coleman_hodgdon.b;
      break;
    case HysteresisLaw::kPreisach:
      f0 = p_.preisach.linear_gain;
      break;
  }
  const double k = p_.k_h;
  if (p_.drive == HysteresisDrive::kElectricalPath) return charge_input() ? 1.0 - k * f0 / (1.0 + f0) : 1.0 - k / (1.0 + f0);
  return charge_input() ? 1.0 - k * f0 : (1.0 - k) + k * f0;
}

double HysteresisModel::Slope(double u, double y, double dir) const noexcept {
  double f = 0;
  switch (p_.law) {
    case HysteresisLaw::kBoucWen: {
      const BoucWenParams& b = p_.bouc_wen;
      const double ay = std::fabs(y);
      const double pw = b.n == 1.0 ? ay : std::pow(ay, b.n);
      const double sgn_dy = (y > 0) - (y < 0);
      f = b.a - (b.beta * dir * sgn_dy + b.gamma) * pw;
      break;
    }
    case HysteresisLaw::kDahl: {
      const DahlParams& d = p_.dahl;
      const double r = 1.0 - y / d.fc_V * dir;
      const double ar = std::fabs(r);
      f = d.sigma * (d.exponent == 1.0 ? ar : std::pow(ar, d.exponent)) * ((r > 0) - (r < 0));
      break;
    }
    case HysteresisLaw::kColemanHodgdon: {
      const ColemanHodgdonParams& c = p_.coleman_hodgdon;
      f = c.alpha_per_V * dir * (c.a * u - y) + c.b;
      break;
    }
    case HysteresisLaw::kPreisach:
      f = p_.preisach.linear_gain;
      break;
  }
  return f > 0 ? f : 0.0;  // incremental stiffness / capacitance of the element is never negative
}

void HysteresisModel::StepOde(double v) noexcept {
  const double dv = v - v_;
  if (dv == 0.0) return;
  const double dir = dv > 0 ? 1.0 : -1.0;
  const bool path = p_.drive == HysteresisDrive::kElectricalPath;
  double nsub = std::ceil(std::fabs(dv) / p_.max_substep_V);
  if (nsub > p_.max_substeps) nsub = p_.max_substeps;
  if (nsub < 1) nsub = 1;
  const int ns = static_cast<int>(nsub);
  const double h = dv / ns;
  auto deriv = [&](double u, double y, double& du, double& dy) {
    const double f = Slope(u, y, dir);
    if (path) {
      du = 1.0 / (1.0 + f);
      dy = f * du;
    } else {
      du = 1.0;
      dy = f;
    }
  };
  // Bounds the exact solution never leaves (they keep the explicit integration stable even when
  // max_substeps forces substeps far beyond the law's own voltage scale): Bouc-Wen and Dahl
  // approach their saturation monotonically; Coleman-Hodgdon's distance from the anhysteretic
  // line, e = y - a u, approaches -+(a - b)/alpha monotonically.
  double ybound = std::numeric_limits<double>::infinity();
  double ebound = std::numeric_limits<double>::infinity();
  if (p_.law == HysteresisLaw::kBoucWen) ybound = std::max(std::fabs(y_), p_.bouc_wen.Saturation());
  if (p_.law == HysteresisLaw::kDahl) ybound = std::max(std::fabs(y_), p_.dahl.fc_V);
  if (p_.law == HysteresisLaw::kColemanHodgdon) {
    const ColemanHodgdonParams& c = p_.coleman_hodgdon;
    ebound = std::max(std::fabs(y_ - c.a * u_), (c.a - c.b) / c.alpha_per_V);
  }
  auto clamp_state = [&](double u, double& y) {
    if (y > ybound) y = ybound;
    if (y < -ybound) y = -ybound;
    if (ebound < std::numeric_limits<double>::infinity()) {
      const double au = p_.coleman_hodgdon.a * u;
      y = std::clamp(y, au - ebound, au + ebound);
    }
  };
  double u = u_, y = y_;
  for (int k = 0; k < ns; ++k) {
    double du1, dy1, du2, dy2, du3, dy3, du4, dy4;
    deriv(u, y, du1, dy1);
    deriv(u + 0.5 * h * du1, y + 0.5 * h * dy1, du2, dy2);
    deriv(u + 0.5 * h * du2, y + 0.5 * h * dy2, du3, dy3);
    deriv(u + h * du3, y + h * dy3, du4, dy4);
    u += h / 6.0 * (du1 + 2 * du2 + 2 * du3 + du4);
    y += h / 6.0 * (dy1 + 2 * dy2 + 2 * dy3 + dy4);
    clamp_state(u, y);
  }
  // Enforce the algebraic constraint exactly: V = u + y (path) or u = V (input derivative).
  if (path) {
    const double err = v - (u + y);
    const double f = Slope(u, y, dir);
    u += err / (1.0 + f);
    y += err * f / (1.0 + f);
    clamp_state(u, y);
    u = v - y;
  } else {
    u = v;
  }
  u_ = u;
  y_ = y;
  v_ = v;
}

void HysteresisModel::SetRelay(int i, int j, double s) noexcept {
  const int k = i * (i + 1) / 2 + j;
  const double ds = s - s_[k];
  if (ds == 0.0) return;
  s_[k] = s;
  const double dw = w_[k] * ds;
  relay_sum_ += dw;
  cap_up_[i] -= dw;
  cap_dn_[j] += dw;
}

void HysteresisModel::StepPreisach(double v) noexcept {
  const bool path = p_.drive == HysteresisDrive::kElectricalPath;
  const double c = p_.preisach.linear_gain;
  const int N = nl_;
  // need: the change of V still to be accommodated (path: by u and the switched charge; input
  // derivative: by u alone). gain: dV per du between thresholds.
  const double gain = path ? 1.0 + c : 1.0;
  double need = path ? v - v_ : v - u_;
  if (need > 0) {
    int i = static_cast<int>(std::lower_bound(t_.begin(), t_.end(), u_) - t_.begin());
    while (need > 0) {
      while (i < N && cap_up_[i] <= tiny_) ++i;
      if (i == N) {
        u_ += need / gain;
        break;
      }
      const double dist = (t_[i] - u_) * gain;
      if (dist > need) {
        u_ += need / gain;
        break;
      }
      need -= std::max(dist, 0.0);
      u_ = std::max(u_, t_[i]);
      const double C = cap_up_[i];
      if (path && C > need) {  // partial switching of level i supplies the remaining charge
        const double frac = need / C;
        for (int j = 0; j <= i; ++j) {
          const double s = s_[i * (i + 1) / 2 + j];
          SetRelay(i, j, s + (1.0 - s) * frac);
        }
        need = 0;
        break;
      }
      for (int j = 0; j <= i; ++j) SetRelay(i, j, 1.0);
      cap_up_[i] = 0.0;
      if (path) need -= C;
    }
  } else if (need < 0) {
    need = -need;
    int j = static_cast<int>(std::upper_bound(t_.begin(), t_.end(), u_) - t_.begin()) - 1;
    while (need > 0) {
      while (j >= 0 && cap_dn_[j] <= tiny_) --j;
      if (j < 0) {
        u_ -= need / gain;
        break;
      }
      const double dist = (u_ - t_[j]) * gain;
      if (dist > need) {
        u_ -= need / gain;
        break;
      }
      need -= std::max(dist, 0.0);
      u_ = std::min(u_, t_[j]);
      const double C = cap_dn_[j];
      if (path && C > need) {
        const double frac = need / C;
        for (int i = j; i < N; ++i) {
          const double s = s_[i * (i + 1) / 2 + j];
          SetRelay(i, j, s - (1.0 + s) * frac);
        }
        need = 0;
        break;
      }
      for (int i = j; i < N; ++i) SetRelay(i, j, -1.0);
      cap_dn_[j] = 0.0;
      if (path) need -= C;
    }
  }
  if (!path) u_ = v;
  y_ = c * u_ + relay_sum_;
  v_ = v;
}

double HysteresisModel::Step(double v) noexcept {
  if (!std::isfinite(v)) return output_V();
  if (p_.law == HysteresisLaw::kPreisach)
    StepPreisach(v);
  else
    StepOde(v);
  return output_V();
}

// ---- Prandtl-Ishlinskii form ------------------------------------------------------------------
void PlayHysteresis::Play(const double* u, size_t n, double r, double p0, double* out) {
  double p = p0;
  for (size_t k = 0; k < n; ++k) {
    const double x = u[k];
    if (p < x - r)
      p = x - r;
    else if (p > x + r)
      p = x + r;
    out[k] = p;
  }
}

void PlayHysteresis::AddTo(const double* u, size_t n, double* v) const {
  if (n == 0) return;
  const double u0 = u[0];
  if (linear_weight != 1.0)
    for (size_t k = 0; k < n; ++k) v[k] += (linear_weight - 1.0) * u[k];
  for (size_t i = 0; i < radii.size(); ++i) {
    const double r = radii[i], w = weights[i];
    if (w == 0) continue;
    double p = std::clamp(u0 + initial_memory, u0 - r, u0 + r);
    for (size_t k = 0; k < n; ++k) {
      const double x = u[k];
      if (p < x - r)
        p = x - r;
      else if (p > x + r)
        p = x + r;
      v[k] += w * p;
    }
  }
}

// ---- loops ------------------------------------------------------------------------------------
Result<LoopMetrics> ComputeLoopMetrics(const std::vector<double>& v, const std::vector<double>& out) {
  const int n = static_cast<int>(v.size());
  if (n < 8 || out.size() != v.size()) return Bad("loop", "needs >= 8 samples of v and out of equal length");
  const int imin = static_cast<int>(std::min_element(v.begin(), v.end()) - v.begin());
  const int imax = static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin());
  const double vmin = v[imin], vmax = v[imax];
  if (!(vmax > vmin)) return Bad("loop", "input does not vary");
  // Branches (cyclic): ascending imin -> imax, descending imax -> imin; both sorted by v ascending.
  auto branch = [&](int from, int to, bool ascending, std::vector<double>& bv, std::vector<double>& bo) -> bool {
    bv.clear();
    bo.clear();
    for (int k = from;; k = (k + 1) % n) {
      bv.push_back(v[k]);
      bo.push_back(out[k]);
      if (k == to) break;
    }
    if (!ascending) {
      std::reverse(bv.begin(), bv.end());
      std::reverse(bo.begin(), bo.end());
    }
    for (size_t k = 1; k < bv.size(); ++k)
      if (bv[k] < bv[k - 1]) return false;
    return true;
  };
  std::vector<double> av, ao, dv, dO;
  if (!branch(imin, imax, true, av, ao) || !branch(imax, imin, false, dv, dO))
    return Bad("loop", "input is not a simple loop (v must rise monotonically to its maximum and fall back)");
  auto interp = [](const std::vector<double>& bv, const std::vector<double>& bo, double x) {
    auto it = std::upper_bound(bv.begin(), bv.end(), x);
    if (it == bv.begin()) return bo.front();
    if (it == bv.end()) return bo.back();
    const size_t k = static_cast<size_t>(it - bv.begin());
    const double x0 = bv[k - 1], x1 = bv[k];
    return x1 > x0 ? bo[k - 1] + (bo[k] - bo[k - 1]) * (x - x0) / (x1 - x0) : bo[k];
  };
  LoopMetrics m;
  m.amplitude_V = 0.5 * (vmax - vmin);
  m.centre_V = 0.5 * (vmax + vmin);
  m.centre_out = 0.5 * (out[imax] + out[imin]);
  m.average_slope = (out[imax] - out[imin]) / (vmax - vmin);
  const int M = 401;
  for (int k = 0; k < M; ++k) {
    const double x = vmin + (vmax - vmin) * k / (M - 1);
    m.width = std::max(m.width, std::fabs(interp(dv, dO, x) - interp(av, ao, x)));
  }
  const double span = std::fabs(out[imax] - out[imin]);
  m.relative_width = span > 0 ? m.width / span : 0.0;
  return m;
}

Loop RunSineLoop(HysteresisModel& m, double amplitude_V, double freq_hz, double sample_rate_hz, int periods, double offset_V) {
  m.Reset();
  Loop loop;
  const int N = std::max(8, static_cast<int>(std::lround(sample_rate_hz / freq_hz)));
  periods = std::max(periods, 1);
  loop.v.reserve(N);
  loop.out.reserve(N);
  for (int k = 0; k < periods * N; ++k) {
    const double vk = offset_V + amplitude_V * std::sin(2.0 * kPi * k / N);
    const double o = m.Step(vk);
    if (k >= (periods - 1) * N) {
      loop.v.push_back(vk);
      loop.out.push_back(o);
    }
  }
  return loop;
}

// ---- fit experiment ---------------------------------------------------------------------------
Status HysteresisFitOptions::Validate() const {
  if (!In(fit_amplitude_V, 1e-3, 1e5)) return Bad("fit.fit_amplitude_v", "out of range (0, 1e5] V");
  if (!In(predict_amplitude_V, 1e-3, 1e5)) return Bad("fit.predict_amplitude_v", "out of range (0, 1e5] V");
  if (samples_per_period < 40 || samples_per_period > 100000) return Bad("fit.samples_per_period", "out of range [40, 1e5]");
  return Status::Ok();
}

namespace {

struct CandidateSpec {
  std::string name;
  int np;
  signal::Vec lo, hi;
  std::vector<signal::Vec> starts;
  // Parameter vector -> model parameters and output gain; false if not representable.
  std::function<bool(const signal::Vec&, HysteresisParams&, double&)> build;
};

double PeakToPeak(const std::vector<double>& x) {
  const auto [a, b] = std::minmax_element(x.begin(), x.end());
  return *b - *a;
}

signal::Vec V(std::initializer_list<double> l) {
  signal::Vec v(static_cast<int>(l.size()));
  int i = 0;
  for (double x : l) v[i++] = x;
  return v;
}

// Bouc-Wen from (A, ln saturation, r = gamma/beta, n).
void SetBoucWen(BoucWenParams& b, double A, double ln_sat, double r, double n) {
  b.a = A;
  b.n = n;
  b.beta = A / (std::pow(std::exp(ln_sat), n) * (1.0 + r));
  b.gamma = r * b.beta;
}

}  // namespace

Result<HysteresisFitExperiment> RunHysteresisFitExperiment(const HysteresisParams& truth, const HysteresisFitOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  auto tm = HysteresisModel::Create(truth);
  if (!tm.ok()) return tm.status();
  const double f = 10.0, fs = f * o.samples_per_period;  // 10 Hz sine as in the thesis
  HysteresisFitExperiment ex;
  ex.true_fit_loop = RunSineLoop(*tm, o.fit_amplitude_V, f, fs);
  ex.true_predict_loop = RunSineLoop(*tm, o.predict_amplitude_V, f, fs);
  auto m1 = ComputeLoopMetrics(ex.true_fit_loop.v, ex.true_fit_loop.out);
  auto m2 = ComputeLoopMetrics(ex.true_predict_loop.v, ex.true_predict_loop.out);
  if (!m1.ok()) return m1.status();
  if (!m2.ok()) return m2.status();
  ex.true_fit_metrics = *m1;
  ex.true_predict_metrics = *m2;
  const double pp_fit = PeakToPeak(ex.true_fit_loop.out), pp_pred = PeakToPeak(ex.true_predict_loop.out);
  const double A = o.fit_amplitude_V;
  const double d0 = pp_fit / (2.0 * A);

  std::vector<CandidateSpec> specs;
  {
    CandidateSpec s;
    s.name = "bouc_wen/input_derivative";
    s.np = 5;  // d, A, ln saturation, gamma/beta, n
    s.lo = V({0.01, 0.01, std::log(0.01 * A), -0.95, 1.0});
    s.hi = V({10.0, 20.0, std::log(2.0 * A), 0.95, 6.0});
    for (double n0 : {1.0, 2.0, 4.0}) s.starts.push_back(V({d0 * 1.5, 0.5, std::log(0.2 * A), 0.3, n0}));
    s.build = [](const signal::Vec& p, HysteresisParams& h, double& d) {
      h.law = HysteresisLaw::kBoucWen;
      h.drive = HysteresisDrive::kInputDerivative;
      h.k_h = 1.0;
      SetBoucWen(h.bouc_wen, p[1], p[2], p[3], p[4]);
      d = p[0];
      return true;
    };
    specs.push_back(s);
  }
  {
    CandidateSpec s;
    s.name = "coleman_hodgdon/input_derivative";
    s.np = 3;  // alpha, a, b fraction: b = a (1/2 + q/2)
    s.lo = V({1e-4, 1e-3, 0.0});
    s.hi = V({5.0, 20.0, 1.0});
    for (double al : {1.0 / A, 5.0 / A})
      for (double q : {0.3, 0.8}) s.starts.push_back(V({al, d0, q}));
    s.build = [](const signal::Vec& p, HysteresisParams& h, double& d) {
      h.law = HysteresisLaw::kColemanHodgdon;
      h.drive = HysteresisDrive::kInputDerivative;
      h.k_h = 1.0;
      h.coleman_hodgdon.alpha_per_V = p[0];
      h.coleman_hodgdon.a = p[1];
      h.coleman_hodgdon.b = p[1] * (0.5 + 0.5 * std::clamp(p[2], 0.0, 1.0));
      d = 1.0;
      return true;
    };
    specs.push_back(s);
  }
  {
    CandidateSpec s;
    s.name = "bouc_wen/electrical_path";
    s.np = 6;  // d, A, ln saturation, gamma/beta, n, k_h
    s.lo = V({0.01, 0.01, std::log(0.01 * A), -0.95, 1.0, 0.0});
    s.hi = V({10.0, 20.0, std::log(2.0 * A), 0.95, 6.0, 1.0});
    for (double n0 : {1.0, 2.0, 4.0}) s.starts.push_back(V({d0 * 2.0, 1.0, std::log(0.2 * A), 0.3, n0, 1.0}));
    s.build = [](const signal::Vec& p, HysteresisParams& h, double& d) {
      h.law = HysteresisLaw::kBoucWen;
      h.drive = HysteresisDrive::kElectricalPath;
      h.k_h = std::clamp(p[5], 0.0, 1.0);
      SetBoucWen(h.bouc_wen, p[1], p[2], p[3], p[4]);
      d = p[0];
      return true;
    };
    specs.push_back(s);
  }

  {
    // The electrical-path model with the physics of the reference: relays switching at the
    // voltage across the element, on its own grid (100 levels over +-fit amplitude) with a
    // parametric density fitted to the same single loop.
    CandidateSpec s;
    s.name = "preisach/electrical_path";
    s.np = 6;  // d, linear_gain, ln saturation, coercive mean, ln coercive std, ln bias std
    s.lo = V({0.05, 0.01, std::log(0.01 * A), 0.0, std::log(0.01 * A), std::log(0.01 * A)});
    s.hi = V({10.0, 20.0, std::log(20.0 * A), A, std::log(5.0 * A), std::log(5.0 * A)});
    for (double hc : {0.2, 0.6}) s.starts.push_back(V({1.0, 1.0, std::log(A), hc * A, std::log(0.4 * A), std::log(0.4 * A)}));
    s.build = [A](const signal::Vec& p, HysteresisParams& h, double& d) {
      h.law = HysteresisLaw::kPreisach;
      h.drive = HysteresisDrive::kElectricalPath;
      h.k_h = 1.0;
      h.preisach.levels = 100;
      h.preisach.range_V = A;
      h.preisach.linear_gain = p[1];
      h.preisach.saturation_V = std::exp(p[2]);
      h.preisach.coercive_mean_V = std::clamp(p[3], 0.0, A);
      h.preisach.coercive_std_V = std::exp(p[4]);
      h.preisach.bias_std_V = std::exp(p[5]);
      d = p[0];
      return true;
    };
    specs.push_back(s);
  }

  for (const CandidateSpec& spec : specs) {
    HysteresisParams base;  // defaults for the other laws' blocks, coarse enough substeps
    base.max_substep_V = std::max(0.25, o.fit_amplitude_V / 200.0);
    auto simulate = [&](const signal::Vec& p, double amp, Loop& loop, double& d) -> bool {
      HysteresisParams h = base;
      if (!spec.build(p, h, d)) return false;
      auto m = HysteresisModel::Create(h);
      if (!m.ok()) return false;
      loop = RunSineLoop(*m, amp, f, fs);
      return true;
    };
    const signal::ResidualFn res = [&](const signal::Vec& p, signal::Vec& r) {
      const int n = static_cast<int>(ex.true_fit_loop.out.size());
      r.resize(n);
      Loop loop;
      double d = 1;
      if (!simulate(p, o.fit_amplitude_V, loop, d)) {
        r.setConstant(std::nan(""));
        return;
      }
      for (int k = 0; k < n; ++k) r[k] = (d * loop.out[k] - ex.true_fit_loop.out[k]) / pp_fit;
    };
    signal::LeastSquaresOptions lm;
    lm.max_iterations = 300;
    lm.function_tolerance = 1e-10;
    lm.parameter_scale = signal::Vec::Ones(spec.np);
    lm.relative_step = 1e-5;
    HysteresisFitCandidate best;
    best.name = spec.name;
    double best_cost = std::numeric_limits<double>::infinity();
    signal::Vec best_p;
    for (signal::Vec p : spec.starts) {
      p = p.cwiseMax(spec.lo).cwiseMin(spec.hi);
      const signal::OptimizerSummary s = signal::SolveLeastSquares(res, p, spec.lo, spec.hi, lm);
      if (s.usable() && s.final_cost < best_cost) {
        best_cost = s.final_cost;
        best_p = p;
        best.summary = s.BriefReport();
      }
    }
    if (best_p.size() == 0) return Bad("fit " + spec.name, "failed from every start");
    double d = 1;
    HysteresisParams h = base;
    spec.build(best_p, h, d);
    best.params = h;
    best.output_gain = d;
    Loop lf, lp;
    simulate(best_p, o.fit_amplitude_V, lf, d);
    simulate(best_p, o.predict_amplitude_V, lp, d);
    for (double& x : lf.out) x *= d;
    for (double& x : lp.out) x *= d;
    auto rms = [](const std::vector<double>& a, const std::vector<double>& b) {
      double s = 0;
      for (size_t k = 0; k < a.size(); ++k) s += (a[k] - b[k]) * (a[k] - b[k]);
      return std::sqrt(s / a.size());
    };
    best.error_fit = rms(lf.out, ex.true_fit_loop.out) / pp_fit;
    best.error_predict = rms(lp.out, ex.true_predict_loop.out) / pp_pred;
    auto mf = ComputeLoopMetrics(lf.v, lf.out);
    auto mp = ComputeLoopMetrics(lp.v, lp.out);
    if (mf.ok()) best.fit_metrics = *mf;
    if (mp.ok()) best.predict_metrics = *mp;
    best.fit_loop = std::move(lf);
    best.predict_loop = std::move(lp);
    ex.candidates.push_back(std::move(best));
  }
  return ex;
}

}  // namespace afm::physics
