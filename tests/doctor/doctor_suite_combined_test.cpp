// A pole-zero flip, and two effects at once (both must be named ahead of any other).
#include "doctor_suite_common.hpp"

TEST(DoctorSuite, PoleZeroFlip) { ExpectSuiteCasePasses("pole_zero_flip"); }
TEST(DoctorSuite, DriftAndModeBothNamedFirst) { ExpectSuiteCasePasses("drift_and_mode"); }
TEST(DoctorSuite, CreepAndHysteresisBothNamedFirst) { ExpectSuiteCasePasses("creep_and_hysteresis"); }
