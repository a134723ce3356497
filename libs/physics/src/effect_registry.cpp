// The built-in effects: effect_list.inc lists them, one line each.
#include "afm/physics/effect.hpp"

namespace afm::physics {

#define AFM_EFFECT(f) EffectKind f();
#include "effect_list.inc"
#undef AFM_EFFECT

void RegisterBuiltinEffects(EffectRegistry& r) {
#define AFM_EFFECT(f) r.Add(f());
#include "effect_list.inc"
#undef AFM_EFFECT
}

}  // namespace afm::physics
