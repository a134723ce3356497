// Feedforward of the trace line's control signal on the retrace (thesis 6.6, THESIS_NOTES 11).
#include <cmath>
#include <memory>

#include "afm/control/registry.hpp"
#include "afm/control/series.hpp"

namespace afm::control {

Status FeedforwardController::DoConfigure(JsonReader& r, const ControllerContext& ctx) {
  gain_ = r.number_or("gain", 1.0, 0.0, 2.0);
  by_position_ = r.choice_or("mirror", "position", {"position", "index"}) == "position";
  const Json* inner = r.object("inner", true);
  if (!r.ok()) return r.status();
  ControllerContext ic = ctx;
  ic.path = r.path_of("inner");
  auto c = ControllerRegistry::CreateFromSpec(*inner, ic);
  if (!c.ok()) return c.status();
  inner_ = std::move(c.value());
  v_.assign(static_cast<size_t>(ctx.max_samples_per_pass), 0.0);
  x_.assign(static_cast<size_t>(ctx.max_samples_per_pass), 0.0);
  return Status::Ok();
}

void FeedforwardController::DoReset() {
  inner_->Reset();
  n_ = 0;
  trace_line_ = retrace_line_ = -1;
  x_valid_ = false;
  cursor_ = retrace_count_ = 0;
  ref_ = ff_ = 0.0;
  last_phase_ = ScanPhase::kNone;
}

void FeedforwardController::DoPreset(double u, double psd, double sp) {
  inner_->Preset(u, psd, sp);
  ff_ = 0.0;
}

double FeedforwardController::Lookup(const Measurement& m) noexcept {
  if (n_ <= 0) return 0.0;
  if (!by_position_ || !x_valid_ || !std::isfinite(m.x_frac) || n_ < 2) {
    int j = m.sample_in_pass >= 0 ? m.sample_in_pass : retrace_count_;
    int i = n_ - 1 - j;
    if (i < 0) i = 0;
    if (i > n_ - 1) i = n_ - 1;
    return v_[static_cast<size_t>(i)];
  }
  // Recorded positions are monotone along the trace (either direction); move the cursor to the
  // bracketing pair [cursor, cursor + 1] and interpolate; clamp outside the recorded range.
  const double s = x_[static_cast<size_t>(n_ - 1)] >= x_[0] ? 1.0 : -1.0;
  const double q = s * m.x_frac;
  auto X = [&](int i) { return s * x_[static_cast<size_t>(i)]; };
  if (q <= X(0)) return v_[0];
  if (q >= X(n_ - 1)) return v_[static_cast<size_t>(n_ - 1)];
  int c = cursor_;
  if (c < 0) c = 0;
  if (c > n_ - 2) c = n_ - 2;
  while (c > 0 && X(c) > q) --c;
  while (c < n_ - 2 && X(c + 1) < q) ++c;
  cursor_ = c;
  const double x0 = X(c), x1 = X(c + 1);
  const double t = x1 > x0 ? (q - x0) / (x1 - x0) : 0.0;
  return v_[static_cast<size_t>(c)] + t * (v_[static_cast<size_t>(c + 1)] - v_[static_cast<size_t>(c)]);
}

double FeedforwardController::Step(const Measurement& m) noexcept {
  if (last_phase_ == ScanPhase::kRetrace && m.phase != ScanPhase::kRetrace && ff_ != 0.0) {
    // Hand the term over to the inner controller so that dropping it causes no bump.
    inner_->SetOutputLimits(lo_, hi_);
    inner_->ShiftOutput(ff_);
  }
  ff_ = 0.0;
  if (m.phase == ScanPhase::kTrace) {
    // A new trace line starts a new recording.
    if (m.line != trace_line_ || last_phase_ != ScanPhase::kTrace) {
      trace_line_ = m.line;
      n_ = 0;
      x_valid_ = true;
      retrace_line_ = -1;
    }
  } else if (m.phase == ScanPhase::kRetrace && m.line == trace_line_ && m.line >= 0 && n_ > 0) {
    if (retrace_line_ != m.line) {
      retrace_line_ = m.line;
      retrace_count_ = 0;
      cursor_ = n_ - 2 > 0 ? n_ - 2 : 0;
      ref_ = Lookup(m);
    }
    ff_ = gain_ * (Lookup(m) - ref_);
    ++retrace_count_;
  }
  last_phase_ = m.phase;
  inner_->SetOutputLimits(lo_ - ff_, hi_ - ff_);
  const double u = inner_->Update(m);
  const double out = u + ff_;
  if (m.phase == ScanPhase::kTrace && n_ < static_cast<int>(v_.size())) {
    v_[static_cast<size_t>(n_)] = out;
    x_[static_cast<size_t>(n_)] = m.x_frac;
    if (!std::isfinite(m.x_frac)) x_valid_ = false;
    ++n_;
  }
  return out;
}

Result<ControllerLti> FeedforwardController::Linearize() const { return inner_->Linearize(); }

std::vector<std::pair<std::string, double>> FeedforwardController::Internals() const {
  std::vector<std::pair<std::string, double>> v = {
      {"feedforward_V", ff_}, {"recorded_samples", static_cast<double>(n_)}, {"trace_line", static_cast<double>(trace_line_)}};
  for (auto& [k, x] : inner_->Internals()) v.push_back({"inner." + k, x});
  return v;
}

std::unique_ptr<Controller> NewFeedforwardController() { return std::make_unique<FeedforwardController>(); }

}  // namespace afm::control
