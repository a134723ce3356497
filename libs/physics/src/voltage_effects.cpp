// The voltage-site effect modules (effect.hpp): creep (creep.hpp), hysteresis (hysteresis.hpp)
// and the anhysteretic sensitivity (sensitivity.hpp) as registered effects. Each maps a voltage
// to a strain-equivalent voltage of unit low-field gain, so they chain in the order
// hysteresis -> sensitivity -> creep (the plants' signal path, modal_plant.hpp,
// physical_plant.hpp).
#include <cmath>

#include "afm/physics/creep.hpp"
#include "afm/physics/effect.hpp"
#include "afm/physics/hysteresis.hpp"
#include "afm/physics/sensitivity.hpp"

namespace afm::physics {
namespace {

class CreepEffect final : public Effect {
 public:
  explicit CreepEffect(LtiCreep c) : c_(std::move(c)) {}
  void Reset() noexcept override { c_.Reset(); }
  void SetSteadyState(double v) noexcept override { c_.SetSteadyState(v); }
  double Step(const EffectSignals& s) noexcept override { return c_.Advance(s.v); }

 private:
  LtiCreep c_;
};

// V_drive / SmallSignalGain: the hysteretic map with unit slope for a small excursion from the
// demagnetised state (hysteresis.hpp: 0.5 for the Preisach reference in the electrical path).
class HysteresisEffect final : public Effect {
 public:
  explicit HysteresisEffect(HysteresisModel m) : m_(std::move(m)), inv_g0_(1.0 / m_.SmallSignalGain()) {}
  void Reset() noexcept override { m_.Reset(); }
  // Rate independent: settling at v is reaching v from the demagnetised state.
  void SetSteadyState(double v) noexcept override {
    m_.Reset();
    m_.Step(v);
  }
  double Step(const EffectSignals& s) noexcept override { return m_.Step(s.v) * inv_g0_; }

 private:
  HysteresisModel m_;
  double inv_g0_;
};

// z(V) / s1: the voltage that gives the same strain at the low-field sensitivity.
class SensitivityEffect final : public Effect {
 public:
  explicit SensitivityEffect(NonlinearSensitivity s) : s_(s) {}
  void Reset() noexcept override {}
  void SetSteadyState(double) noexcept override {}
  double Step(const EffectSignals& s) noexcept override { return s_.EvaluateNormalized(s.v); }

 private:
  NonlinearSensitivity s_;
};

template <class P>
EffectConfig Pack(const std::string& name, const P& p) {
  EffectConfig c;
  c.name = name;
  c.params = std::make_shared<P>(p);
  c.json = p.ToJson();
  return c;
}

}  // namespace

EffectKind CreepEffectKind() {
  EffectKind k =
      MakeEffectKind<LtiCreepParams>("creep", EffectSite::kVoltage,
                                     "piezo creep: after the fast response the scanner keeps moving for tens to hundreds of "
                                     "seconds, an LTI block of relative degree zero (thesis 2.3.6, 4.9)",
                                     LtiCreepParams::Fields(), [](const LtiCreepParams& p, double dt) -> Result<std::unique_ptr<Effect>> {
                                       auto c = LtiCreep::Create(p, dt);
                                       if (!c.ok()) return c.status();
                                       return std::unique_ptr<Effect>(new CreepEffect(std::move(*c)));
                                     });
  k.lti = true;
  return k;
}

EffectKind HysteresisEffectKind() {
  EffectKind k;
  k.name = "hysteresis";
  k.site = EffectSite::kVoltage;
  k.explains =
      "piezo hysteresis: the strain depends on the voltage's path, a loop between rising and "
      "falling voltage growing with the amplitude (thesis 2.3.5, 4.8)";
  k.fields = HysteresisParams().ToJson();
  k.parse = [](const Json& j, const std::string& path) -> Result<EffectConfig> {
    auto p = HysteresisParams::FromJson(j, path);
    if (!p.ok()) return p.status();
    return Pack("hysteresis", *p);
  };
  k.create = [](const EffectConfig& c, double) -> Result<std::unique_ptr<Effect>> {
    auto m = HysteresisModel::Create(*static_cast<const HysteresisParams*>(c.params.get()));
    if (!m.ok()) return m.status();
    if (!(std::fabs(m->SmallSignalGain()) > 1e-12))
      return Status::InvalidArgument("hysteresis: the law has no small-signal gain (k_h = 1 with a charge-input law?)");
    return std::unique_ptr<Effect>(new HysteresisEffect(std::move(*m)));
  };
  return k;
}

EffectKind SensitivityEffectKind() {
  return MakeEffectKind<SensitivityParams>(
      "sensitivity", EffectSite::kVoltage, "nonlinear piezo sensitivity: dz/dV grows with |V| (20-25 % over the full range, thesis 4.8)",
      SensitivityParams::Fields(), [](const SensitivityParams& p, double) -> Result<std::unique_ptr<Effect>> {
        auto s = NonlinearSensitivity::Create(p);
        if (!s.ok()) return s.status();
        return std::unique_ptr<Effect>(new SensitivityEffect(*s));
      });
}

}  // namespace afm::physics
