// The registered effects, one line each: AFM_EFFECT(f) names a function `EffectKind f()` defined
// in the effect's own file (effect.hpp). Registry order is the order of the profile sections
// and of the doctor's candidates built from the registry.
AFM_EFFECT(CreepEffectKind)
AFM_EFFECT(HysteresisEffectKind)
AFM_EFFECT(SensitivityEffectKind)
AFM_EFFECT(BendingPsdEffectKind)
