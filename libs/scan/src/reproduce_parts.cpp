// Helpers of the reproduction items (see reproduce_parts.hpp).
#include "reproduce_parts.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "afm/scan/raster_consumer.hpp"
#include "afm/tune/gain.hpp"

namespace afm::scan::repro {

Json Num(double x) { return std::isfinite(x) ? Json(x) : Json(nullptr); }

double Now() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}

Result<Run> RunJob(const JobSpec& js, bool verbose, const std::string& label) {
  const double t0 = Now();
  auto job = Job::FromJson(js.ToJson(), "job");
  if (!job.ok()) return job.status().WithPrefix(label);
  auto setup = Configure(*job);
  if (!setup.ok()) return setup.status().WithPrefix(label);
  RasterConsumer obs(setup->job);  // images exactly as RunSim's
  SequenceOptions so;
  so.observer = &obs;
  auto q = RunSequence(*setup, so);
  if (!q.ok()) return q.status().WithPrefix(label);
  if (!obs.started()) return Status::FailedPrecondition(label + ": the raster did not start");
  Run run;
  run.r = AssembleResult(setup->job, *q, obs.image());
  run.spm = setup->plant->psd_V_per_m();
  run.k_zp = setup->plant->k_zp_m_per_V();
  run.seconds = Now() - t0;
  if (verbose)
    std::fprintf(stderr, "  %-34s %6.1f s  %9llu samples  max err trace %.1f A retrace %.1f A\n", label.c_str(), run.seconds,
                 static_cast<unsigned long long>(run.r.samples), run.MaxErrA(0), run.MaxErrA(1));
  return run;
}

// Pixel positions (um) and one row of an image.
std::vector<double> RowX(const Image& im) {
  std::vector<double> x(im.nx);
  for (int i = 0; i < im.nx; ++i) x[i] = (i + 0.5) / im.nx * im.x_real_m * 1e6;
  return x;
}
std::vector<double> RowOf(const Image& im, int r, double scale) {
  std::vector<double> v(im.nx);
  for (int i = 0; i < im.nx; ++i) v[i] = im.at(i, r) * scale;
  return v;
}
// Height image minus the truth on a row, the row's mean difference removed (nm).
std::vector<double> HeightErrRow(const Run& run, int d, int r) {
  const Image& h = run.r.images[d][kHeightVz];
  const Image& t = run.r.images[d][kTruth];
  std::vector<double> e(h.nx);
  double m = 0;
  for (int i = 0; i < h.nx; ++i) m += (e[i] = h.at(i, r) - t.at(i, r));
  m /= h.nx;
  for (double& v : e) v = (v - m) * 1e9;
  return e;
}
// RMS over all rows of the height error (per-row mean removed), m.
double HeightErrRms(const Run& run, int d) {
  const Image& h = run.r.images[d][kHeightVz];
  double s = 0;
  size_t n = 0;
  for (int r = 0; r < h.ny; ++r)
    for (double v : HeightErrRow(run, d, r)) {
      s += v * v * 1e-18;
      ++n;
    }
  return n ? std::sqrt(s / n) : 0.0;
}

double SuCriterion(const control::LoopReport& r, double w0_hz, double dc_gain) {
  double m = 0;
  for (size_t i = 0; i < r.f_hz.size(); ++i)
    if (r.f_hz[i] > w0_hz) m = std::max(m, std::abs(r.Su[i]) * dc_gain);
  const double lim = std::pow(10.0, -tune::GainInputs{}.min_gain_margin_db / 20.0), lpc = std::pow(10.0, -r.margins.gain_margin_db / 20.0);
  if (std::isfinite(r.margins.gain_margin_db) && lpc >= lim) m = std::max(m, 0.4 * lpc / lim);
  return m;
}

Series MkSeries(const std::string& label, std::vector<double> x, std::vector<double> y, const std::string& color, bool dashed) {
  return Series{label, std::move(x), std::move(y), color, dashed};
}

bool Wanted(const ReproduceOptions& o, const std::string& e) {
  return o.only.empty() || std::find(o.only.begin(), o.only.end(), e) != o.only.end();
}

ReproRow Row(const std::string& id, const std::string& q, const std::string& unit, double thesis, double ours, const std::string& thr,
             const std::string& note) {
  ReproRow r{
      .id = id, .quantity = q, .unit = unit, .thesis = thesis, .ours = ours, .threshold = thr, .has_threshold = !thr.empty(), .note = note};
  if (r.has_threshold) {
    // "op v" or a range as conditions joined by "and" (">= 2 and <= 8"): all must hold.
    std::istringstream is(thr);
    std::string op, word;
    double v = 0;
    r.pass = true;
    bool any = false, dangling = false;  // dangling: an "and" without a condition after it
    while (is >> op >> v) {
      any = true;
      dangling = false;
      if (op == ">=")
        r.pass = r.pass && ours >= v;
      else if (op == ">")
        r.pass = r.pass && ours > v;
      else if (op == "<=")
        r.pass = r.pass && ours <= v;
      else if (op == "<")
        r.pass = r.pass && ours < v;
      else
        r.pass = false;
      if (!(is >> word)) break;
      if (word != "and") {
        r.pass = false;
        break;
      }
      dangling = true;
    }
    if (!any || dangling || !std::isfinite(ours)) r.pass = false;
  }
  return r;
}

Json SampleSteps(double height_nm, double phase_um, double pitch_um) {
  return Json{{"type", "steps"}, {"height_nm", height_nm}, {"pitch_um", pitch_um}, {"duty", 0.5}, {"phase_um", phase_um}};
}

}  // namespace afm::scan::repro
