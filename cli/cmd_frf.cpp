// `afm frf`: frequency response of an instrument profile's Vz -> PSD path, measured by a stepped
// sine through the time-domain plant, beside the analytic transfer function and its exact ZOH
// discrete equivalent (thesis 4.6.1, 6.9.2).
#include <cmath>
#include <complex>
#include <cstdio>
#include <iostream>

#include "afm/core/plot.hpp"
#include "afm/core/units.hpp"
#include "afm/physics/modal_plant.hpp"
#include "afm/physics/profile.hpp"
#include "command.hpp"

namespace {

using afm::kPi;

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("frf", "[options]");
  a.opt("profile", "thesis-rig", "built-in profile name or JSON file (kind: modal)")
      .opt("fmin", "10", "lowest frequency, Hz")
      .opt("fmax", "20000", "highest frequency, Hz")
      .opt("points", "240", "frequencies (log spaced)")
      .opt("amplitude", "0.01", "sine amplitude, control volts")
      .opt("out", "out/frf", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  auto prof = afm::physics::LoadProfile(a.get("profile"));
  if (!prof.ok()) {
    std::cerr << "afm frf: " << prof.message() << "\n";
    return 1;
  }
  if (prof->kind != "modal") {
    std::cerr << "afm frf: profile " << prof->name << " is not a modal plant\n";
    return 1;
  }
  double fmin, fmax, pts, amp;
  if (!a.number_ok("fmin", fmin, 0.01, 1e6) || !a.number_ok("fmax", fmax, fmin, 1e6) || !a.number_ok("points", pts, 2, 2000) ||
      !a.number_ok("amplitude", amp, 1e-6, 10))
    return 2;
  if (!afm::cli::EnsureDir(a.get("out"))) return 1;
  afm::physics::ModalPlantParams m = prof->modal;
  m.noise_rms_m = 0.0;
  m.drift = {};
  auto plant = afm::physics::ModalPlant::Create(m);
  if (!plant.ok()) {
    std::cerr << "afm frf: " << plant.message() << "\n";
    return 1;
  }
  auto sys = m.tf;
  const double delay = sys.delay_s;
  sys.delay_s = 0;
  auto d = afm::signal::ZohDiscretize(*sys.ToStateSpace(), 1.0 / m.sample_rate_hz, delay);
  const double fs = m.sample_rate_hz;
  std::vector<double> f, mag_sim, ph_sim, mag_a, ph_a, mag_d, ph_d;
  for (int i = 0; i < static_cast<int>(pts); ++i) {
    double fi = fmin * std::pow(fmax / fmin, i / (pts - 1));
    if (fi >= fs / 2) break;
    // Integer number of periods in the measurement window; window >= 20 periods and >= 0.05 s.
    const int N = static_cast<int>(std::max(0.05 * fs, 20.0 * fs / fi));
    const double cycles = std::max(1.0, std::round(fi * N / fs));
    fi = cycles * fs / N;
    const int settle = static_cast<int>(0.4 * fs);
    (*plant)->Reset(0);
    (*plant)->SetSteadyState(0.0, true);
    afm::physics::PlantInput in;
    afm::physics::PlantOutput out;
    std::complex<double> acc = 0;
    for (int k = 0; k < settle + N; ++k) {
      const double ph = 2 * kPi * fi * k / fs;
      in.vz_V = amp * std::sin(ph);
      (*plant)->Step(in, &out);
      if (k >= settle) acc += (out.psd_V - m.tf.offset) * std::exp(std::complex<double>(0, -ph));
    }
    const auto hs = acc * std::complex<double>(0, 2) / (amp * N);
    const auto ha = m.tf.Response(fi);
    // Step(u[k]) returns the sample at t_{k+1}: compare with z Hd(z).
    const auto hd = d.Response(fi)(0, 0) * std::exp(std::complex<double>(0, 2 * kPi * fi / fs));
    f.push_back(fi);
    mag_sim.push_back(20 * std::log10(std::abs(hs)));
    ph_sim.push_back(std::arg(hs) * 180 / kPi);
    mag_a.push_back(20 * std::log10(std::abs(ha)));
    ph_a.push_back(std::arg(ha) * 180 / kPi);
    mag_d.push_back(20 * std::log10(std::abs(hd)));
    ph_d.push_back(std::arg(hd) * 180 / kPi);
  }
  // Unwrap phases for display.
  auto unwrap = [](std::vector<double>& p) {
    for (size_t i = 1; i < p.size(); ++i)
      while (p[i] - p[i - 1] > 180) p[i] -= 360;
    for (size_t i = 1; i < p.size(); ++i)
      while (p[i] - p[i - 1] < -180) p[i] += 360;
  };
  unwrap(ph_sim);
  unwrap(ph_a);
  unwrap(ph_d);
  const std::string dir = a.get("out");
  auto st = afm::WriteCsv(dir + "/frf.csv",
                          {"f_hz", "sim_mag_db", "sim_phase_deg", "analytic_mag_db", "analytic_phase_deg", "zoh_mag_db", "zoh_phase_deg"},
                          {f, mag_sim, ph_sim, mag_a, ph_a, mag_d, ph_d});
  afm::Figure fig;
  fig.title = "Vz -> PSD frequency response, profile " + prof->name;
  afm::Panel pm{"magnitude", "frequency (Hz)", "|G| (dB, V/V)", true, false, {}};
  pm.series = {{"analytic G(jw)", f, mag_a, "", true},
               {"exact ZOH equivalent", f, mag_d},
               {"time-domain plant (stepped sine)", f, mag_sim, "", false, true}};
  afm::Panel pp{"phase", "frequency (Hz)", "phase (deg)", true, false, {}};
  pp.series = {{"analytic G(jw)", f, ph_a, "", true},
               {"exact ZOH equivalent", f, ph_d},
               {"time-domain plant (stepped sine)", f, ph_sim, "", false, true}};
  fig.panels = {pm, pp};
  if (st.ok()) st = afm::WriteSvg(dir + "/frf.svg", fig);
  if (!st.ok()) {
    std::cerr << "afm frf: " << st.message() << "\n";
    return 1;
  }
  double worst_mag = 0, worst_ph = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    if (f[i] > 10000) continue;
    worst_mag = std::max(worst_mag, std::fabs(std::pow(10, (mag_sim[i] - mag_d[i]) / 20) - 1));
    worst_ph = std::max(worst_ph, std::fabs(ph_sim[i] - ph_d[i]));
  }
  std::printf("profile %s: DC gain %.4g V/V, order %d, relative degree %d\n", prof->name.c_str(), m.tf.gain, m.tf.order(),
              m.tf.relative_degree());
  std::printf(
      "time-domain plant vs exact ZOH equivalent up to 10 kHz: max |gain error| %.3g %%, "
      "max phase error %.3g deg\n",
      100 * worst_mag, worst_ph);
  std::printf("wrote %s/frf.csv and %s/frf.svg\n", dir.c_str(), dir.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("frf", "Vz -> PSD frequency response of a profile (stepped sine vs analytic)", Run);
