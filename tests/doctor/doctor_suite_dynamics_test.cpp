// Concealed dynamics: a weak extra resonance, a small delay, an amplifier lag.
#include "doctor_suite_common.hpp"

TEST(DoctorSuite, WeakExtraMode) { ExpectSuiteCasePasses("weak_extra_mode"); }
TEST(DoctorSuite, SmallDelay) { ExpectSuiteCasePasses("small_delay"); }
TEST(DoctorSuite, AmplifierLag) { ExpectSuiteCasePasses("amplifier_lag"); }
