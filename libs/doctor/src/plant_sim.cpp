#include "plant_sim.hpp"

#include <algorithm>

#include "afm/physics/profile.hpp"

namespace afm::doctor::suitegen {

Result<std::vector<double>> RunModalPlant(const physics::ModalPlantParams& p, const std::vector<double>& v, uint64_t seed) {
  auto plant = physics::ModalPlant::Create(p);
  if (!plant.ok()) return plant.status();
  std::vector<double> y(v.size());
  if (v.empty()) return y;
  (*plant)->Reset(seed);
  (*plant)->SetSteadyState(v[0], true);
  physics::PlantOutput out;
  (*plant)->Step(physics::PlantInput{0, 0, v[0]}, &out);  // output at t_0 (steady)
  y[0] = out.psd_V;
  for (size_t k = 0; k + 1 < v.size(); ++k) {
    (*plant)->Step(physics::PlantInput{0, 0, v[k]}, &out);
    y[k + 1] = out.psd_V;  // sampled at t_{k+1}
  }
  return y;
}

physics::ModalPlantParams ThesisRig(double fs, double noise_V) {
  auto p = physics::LoadProfile("thesis-rig");
  physics::ModalPlantParams m = p.ok() ? p->modal : physics::ModalPlantParams{};
  m.sample_rate_hz = fs;
  m.noise_bandwidth_hz = std::min(10e3, 0.4 * fs);
  m.xy_bandwidth_hz = std::min(m.xy_bandwidth_hz, 0.4 * fs);
  m.noise_rms_m = noise_V / m.psd_V_per_m();
  return m;
}

}  // namespace afm::doctor::suitegen
