#include "afm/physics/bending_psd.hpp"

#include <cmath>

#include "afm/signal/lti.hpp"

namespace afm::physics {

const FieldTable<BendingPsdParams>& BendingPsdParams::Fields() {
  static const FieldTable<BendingPsdParams> t{
      "bending_psd",
      {{"f_hz", "Hz", 1.0, 1e5, &BendingPsdParams::f_hz, "natural frequency of the scanner's first bending mode (thesis Fig. 4-3: 380 Hz)"},
       {"zeta", "1", 1e-4, 1.0, &BendingPsdParams::zeta, "damping ratio of that mode"},
       {"strength_V_per_V", "V/V", -10.0, 10.0, &BendingPsdParams::strength_V_per_V,
        "static PSD volts per control volt of Vz (eccentric tube: Vz tilts the holder)"},
       {"in_contact_fraction", "1", 0.0, 1.0, &BendingPsdParams::in_contact_fraction,
        "share of the path the PSD sees in contact (0: out of contact only)"}},
      {}};
  return t;
}

Status BendingPsdParams::Validate() const { return ValidateFields(Fields(), *this); }

Result<BendingPsdParams> BendingPsdParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  BendingPsdParams p;
  ReadFields(Fields(), r, p);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

namespace {

class BendingPsd final : public Effect {
 public:
  BendingPsd(const BendingPsdParams& p, const signal::DiscreteStateSpace& d) : frac_(p.in_contact_fraction), s_(d) {}
  void Reset() noexcept override { s_.Reset(); }
  void SetSteadyState(double v) noexcept override { s_.SetSteadyState(v); }
  double Step(const EffectSignals& in) noexcept override {
    const double b = s_.Advance(in.v);
    return in.in_contact ? frac_ * b : b;
  }

 private:
  double frac_;
  signal::LtiStepper s_;
};

}  // namespace

EffectKind BendingPsdEffectKind() {
  EffectKind k = MakeEffectKind<BendingPsdParams>(
      "bending_psd", EffectSite::kSensor,
      "the scanner's first bending mode seen by the PSD out of contact: the eccentric tube tilts "
      "the holder with Vz and the free cantilever's beam turns with it (thesis 2.3, Fig. 4-3)",
      BendingPsdParams::Fields(),
      [](const BendingPsdParams& p, double dt) -> Result<std::unique_ptr<Effect>> {
        if (!(dt > 0)) return Status::InvalidArgument("bending_psd: sample period must be > 0");
        signal::ModalTf tf;
        tf.gain = p.strength_V_per_V;
        tf.poles = {{p.f_hz, p.zeta}};
        auto ss = tf.ToStateSpace();
        if (!ss.ok()) return ss.status();
        return std::unique_ptr<Effect>(new BendingPsd(p, signal::ZohDiscretize(*ss, dt)));
      },
      /*linear_index=*/2);
  k.fitted = {0, 1};  // f_hz, zeta
  // Starts: the residual's coherent peaks below Nyquist (else a log grid), three dampings.
  k.starts = [](const std::vector<double>& peaks_hz, double nyquist_hz) {
    std::vector<double> fs;
    for (double f : peaks_hz)
      if (f > 1.0 && f < 0.95 * nyquist_hz) fs.push_back(f);
    if (fs.empty())
      for (int i = 0; i < 24; ++i) fs.push_back(10.0 * std::pow(0.9 * nyquist_hz / 10.0, i / 23.0));
    std::vector<std::vector<double>> v;
    for (double f : fs)
      for (double z : {0.01, 0.03, 0.1}) v.push_back({f, z, 1.0, 0.0});
    return v;
  };
  return k;
}

}  // namespace afm::physics
