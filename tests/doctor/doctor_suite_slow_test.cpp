// Concealed slow effects: creep under a superposed excitation, creep with two time constants,
// drift that looks like creep (quick copy of the suite; `afm doctor-suite` runs the full one).
#include "doctor_suite_common.hpp"

TEST(DoctorSuite, CreepUnderMultisine) { ExpectSuiteCasePasses("creep_under_multisine"); }
TEST(DoctorSuite, CreepTwoTimeConstants) { ExpectSuiteCasePasses("creep_two_time_constants"); }
TEST(DoctorSuite, DriftLikeCreep) { ExpectSuiteCasePasses("drift_like_creep"); }
TEST(DoctorSuite, DriftLikeCreepOtherSeed) { ExpectSuiteCasePasses("drift_like_creep", 2); }
