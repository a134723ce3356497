// The generating instrument of the doctor's suites (suite.cpp, random_suite.cpp): the project's
// linear modal plant driven by an input that the input-side maps (hysteresis, sensitivity) have
// already transformed, written in the afm-recording/1 sample convention.
#pragma once
#include <cstdint>
#include <vector>

#include "afm/core/status.hpp"
#include "afm/physics/modal_plant.hpp"

namespace afm::doctor::suitegen {

// y[0] = the plant's settled output at v[0] (the plant starts at rest, in contact, at v[0]);
// y[k + 1] = the output sampled at t_{k+1} after v[k] was held over [t_k, t_{k+1}) (the plant
// returns the output at the end of each hold interval; the recorder writes it on the next row).
// v: control volts after the input-side maps; seed: the plant's noise and drift streams.
Result<std::vector<double>> RunModalPlant(const physics::ModalPlantParams& p, const std::vector<double>& v, uint64_t seed);

// The thesis-rig profile's modal plant at sample rate fs (Hz) with band-limited output noise of
// noise_V RMS (volts at the PSD; the noise band and X/Y band are kept below 0.4 fs).
physics::ModalPlantParams ThesisRig(double fs, double noise_V);

}  // namespace afm::doctor::suitegen
