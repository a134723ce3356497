// Concealed input-side nonlinearities: hysteresis at noise level (Bouc-Wen), Preisach hysteresis,
// sensitivity growth.
#include "doctor_suite_common.hpp"

TEST(DoctorSuite, HysteresisAtNoiseLevel) { ExpectSuiteCasePasses("hysteresis_noise_level"); }
TEST(DoctorSuite, HysteresisPreisachSine) { ExpectSuiteCasePasses("hysteresis_preisach_sine"); }
TEST(DoctorSuite, SensitivitySine) { ExpectSuiteCasePasses("sensitivity_sine"); }
