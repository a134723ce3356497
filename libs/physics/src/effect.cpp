#include "afm/physics/effect.hpp"

#include <sstream>

namespace afm::physics {

std::string FieldRange(double lo, double hi) {
  std::ostringstream os;
  os << "[" << lo << ", " << hi << "]";
  return os.str();
}

void Effect::Simulate(const double* v, size_t n, const double* in_contact, double* out) {
  Reset();
  if (n == 0) return;
  SetSteadyState(v[0]);
  for (size_t k = 0; k < n; ++k) {
    EffectSignals s;
    s.v = v[k];
    s.in_contact = in_contact != nullptr && in_contact[k] > 0.5;
    out[k] = Step(s);
  }
}

EffectRegistry& EffectRegistry::Get() {
  static EffectRegistry* r = [] {
    auto* x = new EffectRegistry();
    RegisterBuiltinEffects(*x);
    return x;
  }();
  return *r;
}

void EffectRegistry::Add(EffectKind k) { kinds_.push_back(std::move(k)); }

const EffectKind* EffectRegistry::Find(const std::string& name) const {
  for (const auto& k : kinds_)
    if (k.name == name) return &k;
  return nullptr;
}

std::vector<EffectConfig> ReadEffectSections(JsonReader& r, EffectSite site) {
  std::vector<EffectConfig> out;
  for (const auto& k : EffectRegistry::Get().kinds()) {
    if (k.site != site || k.lti || !k.parse || !r.has(k.name)) continue;
    const Json* j = r.object(k.name, false);
    if (j == nullptr) continue;
    auto c = k.parse(*j, r.path_of(k.name));
    if (!c.ok()) {
      r.merge(c.status());
      continue;
    }
    out.push_back(std::move(*c));
  }
  return out;
}

Result<std::vector<std::unique_ptr<Effect>>> CreateEffects(const std::vector<EffectConfig>& cs, double dt_s) {
  std::vector<std::unique_ptr<Effect>> v;
  for (const auto& c : cs) {
    const EffectKind* k = EffectRegistry::Get().Find(c.name);
    if (k == nullptr || !k->create) return Status::NotFound("effect \"" + c.name + "\" is not registered");
    auto e = k->create(c, dt_s);
    if (!e.ok()) return e.status();
    v.push_back(std::move(*e));
  }
  return v;
}

}  // namespace afm::physics
