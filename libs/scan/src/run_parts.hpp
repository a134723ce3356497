// Pieces shared by the runs of a configured job (sequence_run.cpp, replay_run.cpp,
// injection.cpp): the settling hold, the stoppable trajectory, the answer counters, the in-process
// feedback link, engage-and-settle and the stop bookkeeping. Private to libs/scan.
#pragma once
#include <atomic>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "afm/loop/loop.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan::detail {

// Closed-loop hold at a fixed position (settling before the scan), recording the error.
class HoldTrajectory final : public loop::Trajectory {
 public:
  HoldTrajectory(double vx, double vy, double sp, uint64_t n, std::vector<double>* err) : vx_(vx), vy_(vy), sp_(sp), n_(n), err_(err) {
    err_->reserve(n);
  }
  bool Next(loop::PlanSample* p) noexcept override {
    if (k_ >= n_) return false;
    ++k_;
    p->vx_V = vx_;
    p->vy_V = vy_;
    p->setpoint_V = sp_;
    p->x_frac = std::numeric_limits<double>::quiet_NaN();
    p->line = -1;
    p->sample_in_pass = -1;
    p->direction = frames::kDirNone;
    p->flags = k_ == 1 ? frames::kSensorRunStart : 0u;
    return true;
  }
  void Observe(const frames::SensorFrame& f, const frames::ActuatorFrame&) noexcept override {
    if (err_->size() < err_->capacity()) err_->push_back(f.psd_V - f.setpoint_V);
  }

 private:
  double vx_, vy_, sp_;
  uint64_t n_, k_ = 0;
  std::vector<double>* err_;
};

// Ends a run early when a stop is requested or the feedback link lost its controller.
class StoppableTrajectory final : public loop::Trajectory {
 public:
  StoppableTrajectory(loop::Trajectory* in, const std::atomic<bool>* stop, const FeedbackLink* link) : in_(in), stop_(stop), link_(link) {}
  bool Next(loop::PlanSample* p) noexcept override {
    if (stop_ != nullptr && stop_->load(std::memory_order_relaxed)) return false;
    if (link_ != nullptr && link_->lost()) return false;
    return in_->Next(p);
  }
  void Observe(const frames::SensorFrame& f, const frames::ActuatorFrame& a) noexcept override { in_->Observe(f, a); }

 private:
  loop::Trajectory* in_;
  const std::atomic<bool>* stop_;
  const FeedbackLink* link_;
};

// Counts the answers' status flags (the controller's own counters live in another process when
// the link is remote).
class CountingSink final : public loop::SampleSink {
 public:
  explicit CountingSink(loop::SampleSink* next) : next_(next) {}
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& o) noexcept override {
    Count(a);
    if (next_) next_->OnSample(f, a, o);
  }
  void Count(const frames::ActuatorFrame& a) noexcept {
    if (a.flags & frames::kActNoAnswer) ++no_answer;
    if ((a.flags & (frames::kActSaturatedHigh | frames::kActSaturatedLow)) && !(a.flags & frames::kActRetracted)) ++saturated;
    if (a.flags & frames::kActInvalidInput) ++invalid;
  }
  uint64_t saturated = 0, invalid = 0, no_answer = 0;

 private:
  loop::SampleSink* next_;
};

class InProcessFeedback final : public FeedbackLink {
 public:
  explicit InProcessFeedback(control::Controller* c) : link_(c) {}
  bool Send(const frames::SensorFrame& f) noexcept override { return link_.Send(f); }
  bool Receive(frames::ActuatorFrame* a) noexcept override { return link_.Receive(a); }

 private:
  loop::InProcessLink link_;
};

bool StopRequested(const SequenceOptions& o);

// Calibration facts, reset, baseline + engage, bumpless hand-over to the feedback link (first
// frame flagged kSensorRunStart) and settling at the set-point: the start of every run. The tip
// engages at the start of raster line start_line (x_frac 0; a resumed job's first line), *vx0 and
// *vy0 that position (control volts).
Status EngageAndSettle(SimSetup& s, FeedbackLink& link, const std::atomic<bool>* stop, SequenceResult* rp, loop::LoopState* stp,
                       double* vx0, double* vy0, CountingSink* count, int start_line = 0);

// The raster at constant speed without holds, s (the reference of the scan-time overhead).
double PlannedScanTime(const RasterParams& sp, const RasterTrajectory& t, double T);

// Why a run ended early, in order of precedence: a lost controller, a lost stream (plans,
// injection: other_lost), a stop request.
void SetStopReason(const FeedbackLink& link, const std::string& other_lost, const std::atomic<bool>* stop, SequenceResult* r);

// A replay job's "sequence": the recorded raster played open loop (replay.hpp).
Result<SequenceResult> RunReplay(SimSetup& s, const SequenceOptions& o);

}  // namespace afm::scan::detail
