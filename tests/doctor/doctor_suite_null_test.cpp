// Null recordings: the nominal explains them to within the noise, so mismatch = false and the
// list is empty, including when the nominal's gain and offset are wrong (calibration) and at the
// extreme sample rates; several seeds (a tool that always finds something is wrong half the time).
#include "doctor_suite_common.hpp"

TEST(DoctorSuite, NullNoise) { ExpectSuiteCasePasses("null_noise"); }
TEST(DoctorSuite, NullNoiseSeed2) { ExpectSuiteCasePasses("null_noise", 2); }
TEST(DoctorSuite, NullNoiseSeed3) { ExpectSuiteCasePasses("null_noise", 3); }
TEST(DoctorSuite, NullSteps2kHz) { ExpectSuiteCasePasses("null_steps_2kHz"); }
TEST(DoctorSuite, NullMiscalibratedGainAndOffset) { ExpectSuiteCasePasses("null_miscalibrated"); }
TEST(DoctorSuite, Null100Hz) { ExpectSuiteCasePasses("null_100Hz"); }
