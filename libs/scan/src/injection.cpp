// Injection experiments (experiment.hpp): the spec, the waveform, the run with the injection
// port, and the FRF from its record.
#include <algorithm>
#include <cmath>
#include <complex>

#include "afm/control/controller.hpp"
#include "afm/core/rng.hpp"
#include "afm/core/units.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/sequence.hpp"
#include "afm/signal/lti.hpp"
#include "afm/signal/spectra.hpp"
#include "run_parts.hpp"

namespace afm::scan {

Json GainProcedureInjection(const Json& injection) {
  Json x = injection.is_object() ? injection : Json::object();
  if (!x.contains("duration_s")) x["duration_s"] = 12.0;
  if (!x.contains("f_max_hz")) x["f_max_hz"] = 10000.0;  // modes up to 10 kHz (a physical scanner's first may be its 4.6 kHz extension)
  return x;
}

Json AirProcedureInjection(const Json& injection) {
  Json x = injection.is_object() ? injection : Json::object();
  if (!x.contains("kind")) x["kind"] = "band_noise";
  if (!x.contains("amplitude_V")) x["amplitude_V"] = 0.2;
  if (!x.contains("duration_s")) x["duration_s"] = 8.0;
  if (!x.contains("settle_s")) x["settle_s"] = 0.2;
  if (!x.contains("f_min_hz")) x["f_min_hz"] = 50.0;
  if (!x.contains("f_max_hz")) x["f_max_hz"] = 2000.0;
  return x;
}

Status InjectionSpec::Validate(double fs) const {
  if (kind != "multisine" && kind != "noise" && kind != "band_noise" && kind != "hold" && kind != "step")
    return Status::InvalidArgument("injection.kind: '" + kind + "' (allowed: multisine, noise, band_noise, hold, step)");
  if (kind == "step") {
    if (!(amplitude_V > 0 && amplitude_V <= 10))
      return Status::InvalidArgument("injection.amplitude_V: out of range (allowed (0, 10] V for a step)");
  } else if (kind != "hold" && !(amplitude_V > 0 && amplitude_V <= 2)) {
    return Status::InvalidArgument("injection.amplitude_V: out of range (allowed (0, 2] V)");
  }
  if (!(f_min_hz > 0 && f_min_hz < f_max_hz)) return Status::InvalidArgument("injection.f_min_hz: must be > 0 and below f_max_hz");
  if (!(f_max_hz < 0.5 * fs))
    return Status::InvalidArgument("injection.f_max_hz: must be below half the sample rate (" + std::to_string(0.5 * fs) + " Hz)");
  if (lines < 4 || lines > 2000) return Status::InvalidArgument("injection.lines: out of range (allowed [4, 2000])");
  if (!(duration_s >= 0.05 && duration_s <= 600))
    return Status::InvalidArgument("injection.duration_s: out of range (allowed [0.05, 600] s)");
  if (!(settle_s >= 0 && settle_s <= 10)) return Status::InvalidArgument("injection.settle_s: out of range (allowed [0, 10] s)");
  if (kind == "step" && !(step_at_s >= 0 && step_at_s < duration_s))
    return Status::InvalidArgument("injection.step_at_s: out of range (allowed [0, duration_s) s)");
  if (!(ramp_s >= 0 && ramp_s <= 10)) return Status::InvalidArgument("injection.ramp_s: out of range (allowed [0, 10] s)");
  if (record_block < 1 || record_block > 60000)
    return Status::InvalidArgument("injection.record_block: out of range (allowed [1, 60000] samples)");
  if (static_cast<double>(record_block) > duration_s * fs)
    return Status::InvalidArgument("injection.record_block: more samples than the recording has (duration_s x the sample rate)");
  return Status::Ok();
}

Result<InjectionSpec> InjectionSpec::FromJson(const Json& j, const std::string& path) {
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected an object");
  InjectionSpec s;
  JsonReader r(j, path);
  s.kind = r.choice_or("kind", s.kind, {"multisine", "noise", "band_noise", "hold", "step"});
  s.amplitude_V = r.number_or("amplitude_V", s.amplitude_V, 1e-9, s.kind == "step" ? 10 : 2);
  s.f_min_hz = r.number_or("f_min_hz", s.f_min_hz, 1e-3, 1e7);
  s.f_max_hz = r.number_or("f_max_hz", s.f_max_hz, 1e-3, 1e7);
  s.lines = r.integer_or("lines", s.lines, 4, 2000);
  s.duration_s = r.number_or("duration_s", s.duration_s, 0.05, 600);
  s.settle_s = r.number_or("settle_s", s.settle_s, 0, 10);
  s.seed = static_cast<uint64_t>(r.number_or("seed", static_cast<double>(s.seed), 0, 9007199254740992.0));
  s.step_at_s = r.number_or("step_at_s", s.step_at_s, 0, 600);
  s.ramp_s = r.number_or("ramp_s", s.ramp_s, 0, 10);
  s.record_block = r.integer_or("record_block", s.record_block, 1, 60000);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  return s;
}

std::vector<double> InjectionWaveform(const InjectionSpec& s, double fs) {
  const size_t n = static_cast<size_t>(std::llround((s.settle_s + s.duration_s) * fs));
  std::vector<double> w(n, 0.0);
  Rng rng(s.seed, "injection");
  if (s.kind == "hold") return w;
  if (s.kind == "step") {
    // 0 until settle + step_at, then amplitude (k - k0) / n_ramp over the ramp, then amplitude.
    const double k0 = (s.settle_s + s.step_at_s) * fs, nr = s.ramp_s * fs;
    for (size_t k = 0; k < n; ++k) {
      const double dk = static_cast<double>(k) - k0;
      w[k] = dk < 0 ? 0.0 : (dk >= nr ? s.amplitude_V : s.amplitude_V * dk / nr);
    }
    return w;
  }
  if (s.kind == "noise") {
    for (double& v : w) v = s.amplitude_V * rng.Normal();
    return w;
  }
  if (s.kind == "band_noise") {
    // White Gaussian through a 4th-order Butterworth low-pass at f_max (two sections, zeta
    // 0.3827 and 0.9239; exact ZOH), scaled to the RMS amplitude over the whole waveform.
    signal::ModalTf lp;
    lp.poles = {{s.f_max_hz, 0.38268343236508984}, {s.f_max_hz, 0.92387953251128674}};
    auto ss = lp.ToStateSpace();
    if (!ss.ok() || n == 0) return w;
    signal::LtiStepper f(signal::ZohDiscretize(*ss, 1.0 / fs));
    double s2 = 0;
    for (double& v : w) {
      v = f.Advance(rng.Normal());
      s2 += v * v;
    }
    const double scale = s.amplitude_V / std::max(std::sqrt(s2 / static_cast<double>(n)), 1e-300);
    for (double& v : w) v *= scale;
    return w;
  }
  // Random-phase multisine: `lines` log-spaced frequencies in [f_min, f_max], peak-normalised.
  std::vector<double> f(s.lines), ph(s.lines);
  for (int i = 0; i < s.lines; ++i) {
    f[i] = s.f_min_hz * std::pow(s.f_max_hz / s.f_min_hz, s.lines > 1 ? double(i) / (s.lines - 1) : 0.0);
    ph[i] = 2 * kPi * rng.Uniform();
  }
  double peak = 0;
  for (size_t k = 0; k < n; ++k) {
    const double t = k / fs;
    double v = 0;
    for (int i = 0; i < s.lines; ++i) v += std::sin(2 * kPi * f[i] * t + ph[i]);
    w[k] = v;
    peak = std::max(peak, std::fabs(v));
  }
  for (double& v : w) v *= s.amplitude_V / std::max(peak, 1e-300);
  return w;
}

namespace {

// The injection port: adds r[k] to the k-th controller answer (clamped to the DAC range); r from
// the generated waveform or streamed (a lost stream ends the experiment like a lost controller).
class InjectingLink final : public FeedbackLink {
 public:
  InjectingLink(FeedbackLink* in, const std::vector<double>* r, InjectionSource* src) : in_(in), r_(r), src_(src) {}
  bool Send(const frames::SensorFrame& f) noexcept override { return in_->Send(f); }
  bool Receive(frames::ActuatorFrame* a) noexcept override {
    if (!in_->Receive(a)) return false;
    c_ = a->vz_V;
    if (src_ != nullptr) {
      double r = 0.0;
      if (!src_lost_ && !src_->Next(&r)) {
        src_lost_ = true;
        r = 0.0;
      }
      r_now_ = r;
    } else {
      r_now_ = k_ < r_->size() ? (*r_)[k_] : 0.0;
    }
    ++k_;
    a->vz_V = control::Clamp(a->vz_V + r_now_, -10.0, 10.0);
    return true;
  }
  bool lost() const noexcept override { return in_->lost() || src_lost_; }
  std::string lost_reason() const override { return in_->lost() ? in_->lost_reason() : src_->lost_reason(); }
  double controller_V() const { return c_; }
  double injection_V() const { return r_now_; }

 private:
  FeedbackLink* in_;
  const std::vector<double>* r_;
  InjectionSource* src_;
  size_t k_ = 0;
  double c_ = 0, r_now_ = 0;
  bool src_lost_ = false;
};

// Rows of `block` samples' means (block 1: every sample as it is); n rows at most.
class ExperimentSink final : public loop::SampleSink {
 public:
  ExperimentSink(ExperimentRecord* rec, const InjectingLink* link, uint64_t skip, size_t n, int block)
      : rec_(rec), link_(link), skip_(skip), block_(block) {
    for (auto* v : {&rec->t_s, &rec->r_V, &rec->vz_V, &rec->psd_V, &rec->controller_V, &rec->x_m, &rec->y_m, &rec->z_m, &rec->force_N,
                    &rec->lateral_V})
      v->reserve(n);
    rec->contact.reserve(n);
  }
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame&, const physics::PlantOutput& o) noexcept override {
    // f.vz_applied_V was the previous answer: its injection is the one applied over this sample.
    const double r_applied = r_prev_, c_applied = c_prev_;
    r_prev_ = link_->injection_V();
    c_prev_ = link_->controller_V();
    if (k_++ < skip_ || rec_->t_s.size() >= rec_->t_s.capacity()) return;
    const double v[kColumns] = {f.time_s, r_applied, f.vz_applied_V, c_applied, f.psd_V, f.x_m, f.y_m, f.z_m, o.force_N, f.lateral_psd_V};
    if (block_ == 1) {
      Push(v, o.in_contact);
      return;
    }
    for (int i = 0; i < kColumns; ++i) sum_[i] += v[i];
    all_contact_ = all_contact_ && o.in_contact;
    if (++in_block_ < block_) return;
    for (double& s : sum_) s /= block_;
    Push(sum_, all_contact_);
    for (double& s : sum_) s = 0;
    in_block_ = 0;
    all_contact_ = true;
  }

 private:
  static constexpr int kColumns = 10;
  void Push(const double* v, bool contact) {
    std::vector<double>* cols[kColumns] = {&rec_->t_s, &rec_->r_V, &rec_->vz_V, &rec_->controller_V, &rec_->psd_V,
                                           &rec_->x_m, &rec_->y_m, &rec_->z_m,  &rec_->force_N,      &rec_->lateral_V};
    for (int i = 0; i < kColumns; ++i) cols[i]->push_back(v[i]);  // within the reserved capacity: no allocation
    rec_->contact.push_back(contact ? 1 : 0);
  }
  ExperimentRecord* rec_;
  const InjectingLink* link_;
  uint64_t skip_, k_ = 0;
  int block_, in_block_ = 0;
  double sum_[kColumns] = {};
  bool all_contact_ = true;
  double r_prev_ = 0, c_prev_ = 0;
};

}  // namespace

Result<ExperimentRecord> RunInjectionExperiment(SimSetup& s, const InjectionSpec& inj, const ExperimentOptions& o) {
  physics::Plant& plant = *s.plant;
  const double T = plant.sample_period_s();
  AFM_RETURN_IF_ERROR(inj.Validate(1.0 / T));
  ExperimentRecord rec;
  rec.sample_rate_hz = 1.0 / T / inj.record_block;
  detail::InProcessFeedback local(s.controller.get());
  FeedbackLink& link = o.feedback != nullptr ? *o.feedback : local;
  loop::LoopState st;
  double vx0 = 0, vy0 = 0;
  detail::CountingSink count(nullptr);
  AFM_RETURN_IF_ERROR(detail::EngageAndSettle(s, link, o.stop, &rec.sequence, &st, &vx0, &vy0, &count));
  const std::vector<double> r = InjectionWaveform(inj, 1.0 / T);
  InjectingLink port(&link, &r, o.injection);
  const uint64_t skip = static_cast<uint64_t>(std::llround(inj.settle_s / T));
  ExperimentSink sink(&rec, &port, skip, (r.size() - skip) / static_cast<size_t>(inj.record_block), inj.record_block);
  std::vector<double> err;
  detail::HoldTrajectory hold(vx0, vy0, rec.sequence.setpoint_V, r.size(), &err);
  detail::StoppableTrajectory hold_s(&hold, o.stop, &port);
  detail::CountingSink inj_count(&sink);
  loop::RunLoop(plant, port, hold_s, &st, &inj_count);
  SequenceResult& q = rec.sequence;
  q.saturated_samples = count.saturated + inj_count.saturated;
  q.invalid_samples = count.invalid + inj_count.invalid;
  q.no_answer_samples = count.no_answer + inj_count.no_answer;
  detail::SetStopReason(port, "", o.stop, &q);
  auto ret = Retract(plant, &st, vx0, vy0, s.job.retract_m, s.job.retract_speed_m_s, q.engage.baseline_V);
  if (ret.ok()) q.retract = *ret;
  q.samples = st.seq;
  return rec;
}

double FrfRandomError(double coherence, int segments) {
  const double c2 = std::clamp(coherence, 1e-12, 1.0);
  return std::sqrt(1.0 - c2) / (std::sqrt(c2) * std::sqrt(2.0 * std::max(1, segments)));
}

MeasuredFrf FrfFromInjection(const ExperimentRecord& rec, double f_min_hz, double f_max_hz, int segment_length) {
  MeasuredFrf out;
  const size_t n = rec.r_V.size();
  if (n < 64) return out;
  signal::WelchOptions wo;
  wo.segment_length = segment_length;
  const signal::FrfEstimate hy = signal::EstimateFrf(rec.r_V.data(), rec.psd_V.data(), n, rec.sample_rate_hz, wo);
  const signal::FrfEstimate hu = signal::EstimateFrf(rec.r_V.data(), rec.vz_V.data(), n, rec.sample_rate_hz, wo);
  out.segments = hy.segments;
  for (size_t i = 0; i < hy.f_hz.size(); ++i) {
    const double f = hy.f_hz[i];
    if (f < f_min_hz || f > f_max_hz || std::abs(hu.h[i]) == 0.0) continue;
    const std::complex<double> g = hy.h[i] / hu.h[i];
    out.f_hz.push_back(f);
    out.mag.push_back(std::abs(g));
    out.phase_deg.push_back(std::arg(g) * 180.0 / kPi);
    out.coherence.push_back(hy.coherence[i]);
  }
  return out;
}

Json ToJson(const MeasuredFrf& f) {
  return Json{{"estimator", "G = P_ry / P_ru (Welch, Hann)"},
              {"segments", f.segments},
              {"f_hz", f.f_hz},
              {"mag_V_per_V", f.mag},
              {"phase_deg", f.phase_deg},
              {"coherence_ry", f.coherence}};
}

}  // namespace afm::scan
