// The randomised suite's scorer (random_suite.hpp): the report against the truth, as numbers.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <thread>

#include "afm/doctor/random_suite.hpp"
#include "afm/signal/spectra.hpp"

namespace afm::doctor {

namespace {

double Num(const Json& j, const char* k) { return j.contains(k) && j.at(k).is_number() ? j.at(k).get<double>() : NAN; }

// The report's value of truth parameter `key` of effect `eff` (NaN when the report has none):
// creep's equivalent time constant sum a_i tau_i / sum a_i from its fractions and time constants;
// actuator_lag's equivalent delay is its delay or its lag time constant (the low-frequency group
// delay of either); the rest are the report's parameter of the same name.
double Reported(const std::string& eff, const std::string& key, const Json& p) {
  if (eff == "creep" && key == "equivalent_time_constant_s") {
    if (!p.contains("fractions") || !p.contains("time_constants_s")) return NAN;
    const Json &fr = p.at("fractions"), &tc = p.at("time_constants_s");
    double s = 0, st = 0;
    for (size_t i = 0; i < fr.size() && i < tc.size(); ++i) {
      s += fr[i].get<double>();
      st += fr[i].get<double>() * tc[i].get<double>();
    }
    return s > 0 ? st / s : NAN;
  }
  if (eff == "actuator_lag" && key == "equivalent_delay_s") {
    const bool delay = p.value("kind", "") == "delay";
    return delay ? Num(p, "delay_s") : Num(p, "time_constant_s");
  }
  return Num(p, key.c_str());
}

}  // namespace

RandomScore ScoreRandomCase(const RandomCase& c, const Report& r) {
  RandomScore s;
  for (const auto& f : r.missing_physics)
    if (f.selected) s.selected.push_back(f.effect);
  std::sort(s.selected.begin(), s.selected.end());
  s.effects_equal = c.truth.empty() ? (!r.mismatch && s.selected.empty()) : (r.mismatch && s.selected == c.truth);
  s.param_errors = Json::object();
  s.max_param_error = c.truth.empty() ? 0.0 : NAN;
  if (s.effects_equal && !c.truth.empty()) {
    double worst = 0;
    for (const auto& f : r.missing_physics) {
      if (!f.selected || !c.truth_parameters.contains(f.effect)) continue;
      const Json& tp = c.truth_parameters.at(f.effect);
      for (auto it = tp.begin(); it != tp.end(); ++it) {
        std::string key = it.key();
        double want = it.value().get<double>();
        if (f.effect == "sensitivity_nonlinearity") {
          // One comparable number: the slope change at the extreme where the truth's is larger.
          if (key == "slope_change_at_min_input") continue;
          const double lo = tp.at("slope_change_at_min_input").get<double>();
          if (std::fabs(lo) > std::fabs(want)) {
            key = "slope_change_at_min_input";
            want = lo;
          }
        }
        const double got = Reported(f.effect, key, f.parameters);
        const double err =
            std::isfinite(got) && want != 0 ? std::fabs(got - want) / std::fabs(want) : std::numeric_limits<double>::infinity();
        s.param_errors[f.effect + "." + key] = {
            {"got", std::isfinite(got) ? Json(got) : Json()}, {"true", want}, {"relative_error", std::isfinite(err) ? Json(err) : Json()}};
        worst = std::max(worst, err);
        ++s.comparable_params;
      }
    }
    s.max_param_error = s.comparable_params > 0 ? worst : NAN;
  }
  s.fit_best_percent = r.fit_best_percent;
  const size_t n = r.val_end > r.val_begin && r.val_end <= c.y_clean.size() ? r.val_end - r.val_begin : 0;
  s.fit_perfect_percent = n ? signal::FitPercent(c.rec.y.data() + r.val_begin, c.y_clean.data() + r.val_begin, n) : NAN;
  s.gap_points = s.fit_perfect_percent - s.fit_best_percent;
  s.seconds = r.seconds;
  return s;
}

RandomClassRates SummarizeRandomClass(const std::string& cls, const std::vector<RandomRun>& runs, double param_tolerance) {
  RandomClassRates r;
  r.cls = cls;
  std::vector<double> gaps, secs;
  for (const auto& x : runs) {
    if (x.cls != cls) continue;
    ++r.draws;
    if (!x.status.ok()) {
      ++r.errors;
      continue;
    }
    r.redraws += x.c.redraws;
    r.effects_equal += x.score.effects_equal;
    r.params_within += x.score.effects_equal && (x.score.comparable_params == 0 || x.score.max_param_error <= param_tolerance);
    if (std::isfinite(x.score.gap_points)) gaps.push_back(x.score.gap_points);
    secs.push_back(x.score.seconds);
  }
  auto median = [](std::vector<double> v) {
    if (v.empty()) return static_cast<double>(NAN);
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
  };
  r.median_gap_points = median(gaps);
  r.median_seconds = median(secs);
  return r;
}

std::vector<RandomRun> RunRandomSuite(const std::vector<std::string>& classes, int draws, uint64_t seed, const RandomSuiteOptions& o,
                                      const Options& opt, int jobs, const std::function<void(const RandomRun&)>& on_done) {
  std::vector<RandomRun> runs;
  for (const auto& cls : classes)
    for (int d = 0; d < draws; ++d) {
      RandomRun r;
      r.cls = cls;
      r.draw = d;
      runs.push_back(std::move(r));
    }
  std::atomic<size_t> next{0};
  std::mutex mu;
  // Executed draw by draw across the classes (draw 0 of every class first), so that a run cut
  // short has as many draws of every class.
  const size_t nc = classes.size(), nd = static_cast<size_t>(std::max(0, draws));
  auto work = [&] {
    for (size_t k = next++; k < runs.size(); k = next++) {
      RandomRun& r = runs[(k % nc) * nd + k / nc];
      auto c = DrawRandomCase(r.cls, seed, r.draw, o);
      if (!c.ok()) {
        r.status = c.status();
      } else {
        auto rep = Diagnose(c->rec, opt);
        if (!rep.ok()) {
          r.status = rep.status();
        } else {
          r.score = ScoreRandomCase(*c, *rep);
          r.summary = rep->summary;
        }
        r.c = std::move(*c);
        r.c.rec.u.clear();  // keep the truth and what was drawn, not the signals
        r.c.rec.y.clear();
        r.c.rec.t.clear();
        r.c.y_clean.clear();
        r.c.rec.u.shrink_to_fit();
        r.c.rec.y.shrink_to_fit();
        r.c.rec.t.shrink_to_fit();
        r.c.y_clean.shrink_to_fit();
      }
      if (on_done) {
        std::lock_guard<std::mutex> lock(mu);
        on_done(r);
      }
    }
  };
  std::vector<std::thread> pool;
  for (int j = 1; j < std::max(1, jobs); ++j) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  return runs;
}

}  // namespace afm::doctor
