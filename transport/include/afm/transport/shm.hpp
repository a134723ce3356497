// Shared-memory sample plane of the networked instrument (iceoryx 2.0 with RouDi started from
// deploy/roudi.toml). Services of one instrument meet at the iceoryx services
//   {"AFM", <instrument>, "SensorFrame"}    afm-plant -> controller     frames.hpp, one per sample
//   {"AFM", <instrument>, "ActuatorFrame"}  controller -> afm-plant     frames.hpp, one per sample
//   {"AFM", <instrument>, "RecordBlock"}    afm-plant -> recorders      record_frames.hpp, blocks
//   {"AFM", <instrument>, "LinePlan"}       afm-scan -> afm-plant       plan_frames.hpp, one per segment
//   {"AFM", <instrument>, "InjectionBlock"} afm-tuner -> afm-plant      plan_frames.hpp, 512 samples
//   {"AFM", <instrument>, "InjectionCredit"} afm-plant -> afm-tuner     plan_frames.hpp, per block taken
// Real-time methods (Send, Receive, TakeFrame, Answer, OnSample, Take, Next) never allocate or
// throw; errors are values (false, counters, LossInfo). Text is formatted only when asked
// (lost_reason, Describe), off the real-time path.
#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "afm/core/status.hpp"
#include "afm/frames.hpp"
#include "afm/loop/loop.hpp"
#include "afm/loop/ports.hpp"
#include "afm/physics/plant.hpp"
#include "afm/plan_frames.hpp"
#include "afm/record_frames.hpp"

namespace afm::transport {

// True when a RouDi daemon accepts connections on this machine (its UNIX socket is live).
bool RoudiRunning();
// Registers this process with RouDi under app_name (unique per running process). Refused when
// RouDi is not running (iceoryx itself would wait 60 s).
Status InitShm(const std::string& app_name);

enum class ClockMode {
  kLockstep,  // one sample per controller answer, as fast as possible (deterministic)
  kRealtime,  // the plant is paced at the sample period (afm-plant); a late answer is an overrun
              // (last command held)
};
Result<ClockMode> ParseClockMode(const std::string& s);  // "lockstep" | "realtime"

// How a stream of numbered items (line plans, injection blocks) was lost: a code and its numbers,
// recorded on the real-time path without allocating. Describe* turns it into text when asked.
enum class LossKind : uint8_t {
  kNone,     // not lost
  kGap,      // item `expected` did not come; `got` came instead
  kSilence,  // real time: nothing for more than `samples` consecutive samples
  kTimeout,  // lockstep: nothing within `timeout_ms`
};
struct LossInfo {
  LossKind kind = LossKind::kNone;
  uint64_t expected = 0, got = 0;  // kGap
  uint64_t samples = 0;            // kSilence
  int64_t timeout_ms = 0;          // kTimeout
  bool lost() const noexcept { return kind != LossKind::kNone; }
};
// "line plan 3 lost (got 5); Z retracted", "no line plan from afm-scan for 60000 samples; Z
// retracted", "no line plan from afm-scan within 2000 ms; Z retracted"; empty when not lost.
std::string DescribePlanLoss(const LossInfo& l);
// "injection block 3 lost (got 5)", "no injection block from afm-tuner for N samples", "... within
// M ms"; empty when not lost.
std::string DescribeInjectionLoss(const LossInfo& l);

struct PlantLinkOptions {
  ClockMode mode = ClockMode::kLockstep;
  double sample_period_s = 1.0 / 60000.0;
  // Lockstep: the controller is declared lost after this wall time without an answer, s.
  double lockstep_timeout_s = 2.0;
  // Real time: answer budget within the sample period (fraction of it), and when the controller
  // is declared lost: a miss debt grows by 4 per sample without an answer and shrinks by 1 per
  // answer (never below 0); lost at 4 x silence_samples. So silence_samples misses in a row
  // (from no debt) lose it, and so does a controller answering fewer than 80 % of the samples
  // for long enough (answering a fraction p < 0.8: within 4 silence_samples / (4 - 5 p) samples).
  double answer_budget = 0.8;
  uint32_t silence_samples = 600;  // 10 ms at 60 kHz
  // Lockstep: a recorder kRecordLagSamples behind that takes no block for this wall time stops
  // the run (ShmRecordPublisher), s. Real time stops at once.
  double record_timeout_s = 10.0;
};

// afm-plant's side of the feedback loop: publishes SensorFrames, takes ActuatorFrames.
class ShmPlantLink final : public loop::FeedbackLink {
 public:
  static Result<std::unique_ptr<ShmPlantLink>> Create(const std::string& instrument, const PlantLinkOptions& o);
  ~ShmPlantLink() override;
  // Before a run: clears the lost state and the counters, restarts the real-time clock.
  void Rearm(const PlantLinkOptions& o);
  bool Send(const frames::SensorFrame& f) noexcept override;
  bool Receive(frames::ActuatorFrame* a) noexcept override;
  bool lost() const noexcept override { return lost_; }
  std::string lost_reason() const override;
  uint64_t overruns() const { return overruns_; }
  // Controller loss, measured: samples sent after the last one answered (the raster ends and Z
  // retraction starts at the next sample) and the wall time from that answer to the loss, s.
  uint64_t samples_after_last_answer() const { return sent_ - answered_at_; }
  double wall_after_last_answer_s() const { return lost_ && answered_ns_ > 0 ? (lost_ns_ - answered_ns_) * 1e-9 : 0.0; }
  // Frames sent in this run so far; safe to read from another thread (a heartbeat's progress).
  uint64_t progress() const noexcept { return progress_.load(std::memory_order_relaxed); }  // real time: answers that missed the budget
  uint64_t stale() const { return stale_; }                                                 // answers discarded for a wrong seq
  bool controller_present() const;                                                          // a controller subscribes to the frames

 private:
  ShmPlantLink() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  PlantLinkOptions o_;
  bool lost_ = false;
  uint64_t overruns_ = 0, stale_ = 0, consecutive_missing_ = 0, miss_debt_ = 0, expected_seq_ = 0, sent_ = 0;
  std::atomic<uint64_t> progress_{0};  // sent_, for other threads
  uint64_t answered_at_ = 0;           // sent_ when the last answer came
  int64_t answered_ns_ = 0, lost_ns_ = 0;
  int64_t send_ns_ = 0;
};

// A controller's side: takes SensorFrames, publishes ActuatorFrames. (An external controller
// does the same with iceoryx directly, see examples/external-controller.)
class ShmControllerPort {
 public:
  static Result<std::unique_ptr<ShmControllerPort>> Create(const std::string& instrument);
  ~ShmControllerPort();
  bool TakeFrame(frames::SensorFrame* f) noexcept;  // false: none available now
  bool Answer(const frames::ActuatorFrame& a) noexcept;
  // Sleeps (not spinning) until a frame may be available or timeout_ms passed.
  void WaitFrame(int timeout_ms);

 private:
  ShmControllerPort() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// afm-plant's recorder output: the raster samples in RecordBlocks. Publishing never blocks: the
// recorder's credits (frames::RecordCredit) bound the samples waiting for it to
// frames::kRecordLagSamples; past that (record_frames.hpp) real time stops the raster at once and
// lockstep waits up to the record timeout for credit first, then stops it. Stopping sets the
// run's stop flag (the raster ends at the next sample and Z is retracted) and stalled() is true.
// With no recorder subscribed nothing is bounded (no one to wait for).
class ShmRecordPublisher final : public loop::SequenceObserver, public loop::SampleSink {
 public:
  static Result<std::unique_ptr<ShmRecordPublisher>> Create(const std::string& instrument);
  ~ShmRecordPublisher() override;
  // A new run: its id, clock, lockstep wait for credit (s, > 0) and the stop flag to raise when
  // the recorder stalls (the one the run's sequence watches; may be null in tests).
  void SetRun(const std::string& run_id, ClockMode mode = ClockMode::kLockstep, double record_timeout_s = 10.0,
              std::atomic<bool>* stop = nullptr);
  // The recorder stopped draining during the run (the stop flag was raised); why, with the
  // samples it had not taken (at most kRecordLagSamples + kRecordBlockSamples).
  bool stalled() const { return stalled_; }
  uint64_t stalled_samples() const { return stalled_samples_; }
  std::string stall_reason() const;
  loop::SampleSink* BeginRaster(const loop::RasterStart& rs) override;
  void EndRaster(bool complete) override;
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& truth) noexcept override;
  uint64_t loan_failures() const { return loan_failures_; }
  bool recorder_present() const;
  // Publishes the block being filled now, even if not full (a planner waits for its samples).
  void FlushPartial() noexcept;
  // Stamps every sample with plan->current_seq() (RecordSample::plan_seq); null: kNoPlan.
  void SetPlanCursor(const class ShmPlanSubscriber* plans) { plans_ = plans; }

 private:
  ShmRecordPublisher() = default;
  void Flush(bool last) noexcept;
  // Before a block of `count` samples is published: takes credits; false when the recorder lags
  // too far (after the lockstep wait): the run is stopped.
  bool CreditAllows(uint32_t count) noexcept;
  void TakeCredits() noexcept;
  bool StartBlock() noexcept;  // loans the next block and writes its header; false: no chunk
  struct Impl;
  std::unique_ptr<Impl> impl_;
  char run_id_[64] = {0};
  loop::RasterStart rs_{};
  frames::RecordBlock* block_ = nullptr;  // loaned chunk being filled
  uint64_t block_seq_ = 0, loan_failures_ = 0;
  bool first_ = true;
  const ShmPlanSubscriber* plans_ = nullptr;
  ClockMode mode_ = ClockMode::kLockstep;
  int64_t record_timeout_ns_ = 10'000'000'000;
  std::atomic<bool>* stop_ = nullptr;
  // Credit: blocks taken by the recorder; cumulative samples published after each of the last 64
  // blocks (cum_[seq % 64]); samples published in all.
  uint64_t taken_ = 0, published_samples_ = 0, cum_[64] = {0};
  bool stalled_ = false;
  bool cut_ = false;  // EndRaster(false): the last block is flagged kBlockCut
  uint64_t stalled_samples_ = 0, stalled_blocks_ = 0;
};

class ShmRecordSubscriber {
 public:
  static Result<std::unique_ptr<ShmRecordSubscriber>> Create(const std::string& instrument);
  ~ShmRecordSubscriber();
  // Takes the next block (copied into out); waits up to timeout_ms. False: none in time.
  bool Take(frames::RecordBlock* out, int timeout_ms);

 private:
  ShmRecordSubscriber() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// afm-scan's side of the line plans. Publish never blocks: the sender keeps at most
// kPlanWindow plans ahead of the plant (RecordSample::plan_seq says how far it is).
inline constexpr uint64_t kPlanWindow = 64;
class ShmPlanPublisher {
 public:
  static Result<std::unique_ptr<ShmPlanPublisher>> Create(const std::string& instrument);
  ~ShmPlanPublisher();
  bool Publish(const frames::LinePlan& p) noexcept;
  bool plant_present() const;

 private:
  ShmPlanPublisher() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// afm-plant's side: the plans of one run at a time (others' are dropped), checked for gaps.
// Lockstep: Take spins until a plan arrives, lost after lockstep_timeout_s. Real time: Take never
// waits (kNone: the trajectory holds), lost after silence_samples consecutive kNone. Before the
// first wait of a gap it flushes the recorder so that the planner sees the samples it waits for.
class ShmPlanSubscriber final : public loop::PlanSource {
 public:
  static Result<std::unique_ptr<ShmPlanSubscriber>> Create(const std::string& instrument);
  ~ShmPlanSubscriber() override;
  void Rearm(const std::string& run_id, ClockMode mode, double lockstep_timeout_s, uint64_t silence_samples, ShmRecordPublisher* flush);
  Poll Take(frames::LinePlan* plan) noexcept override;
  const LossInfo& loss() const noexcept { return loss_; }
  std::string lost_reason() const override { return DescribePlanLoss(loss_); }
  // LinePlan::sequence of the segment being played (frames::kNoPlan before the first).
  uint32_t current_seq() const { return current_; }

 private:
  ShmPlanSubscriber() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  char run_id_[64] = {0};
  ClockMode mode_ = ClockMode::kLockstep;
  int64_t timeout_ns_ = 2000000000LL;
  uint64_t silence_ = 60000, none_ = 0, expected_ = 0;
  uint32_t current_ = frames::kNoPlan;
  ShmRecordPublisher* flush_ = nullptr;
  LossInfo loss_;
};

// afm-tuner's side of the injection port: streams a waveform for one run, at most kInjectionWindow
// blocks ahead of what the plant has taken (InjectionCredit). Not real-time (a service thread).
inline constexpr uint64_t kInjectionWindow = 16;
class ShmInjectionPublisher {
 public:
  static Result<std::unique_ptr<ShmInjectionPublisher>> Create(const std::string& instrument);
  ~ShmInjectionPublisher();
  // Sends r in blocks; returns when all were sent, or false when *stop turned true or the plant
  // took nothing for stall_timeout_s.
  bool Stream(const std::string& run_id, const std::vector<double>& r, const std::atomic<bool>* stop, double stall_timeout_s = 30.0);

 private:
  ShmInjectionPublisher() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// afm-plant's side: the waveform of one run at a time (others' blocks dropped), checked for gaps.
// Lockstep: Next spins until a block arrives, lost after lockstep_timeout_s. Real time: Next never
// waits (a missing sample is injected as 0 and counted as late), lost after silence_samples
// consecutive missing samples. After the last block r = 0.
class ShmInjectionSubscriber final : public loop::InjectionSource {
 public:
  static Result<std::unique_ptr<ShmInjectionSubscriber>> Create(const std::string& instrument);
  ~ShmInjectionSubscriber() override;
  void Rearm(const std::string& run_id, ClockMode mode, double lockstep_timeout_s, uint64_t silence_samples);
  bool Next(double* r_V) noexcept override;
  const LossInfo& loss() const noexcept { return loss_; }
  std::string lost_reason() const override { return DescribeInjectionLoss(loss_); }
  uint64_t late_samples() const { return late_; }

 private:
  ShmInjectionSubscriber() = default;
  bool TakeBlock() noexcept;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  char run_id_[64] = {0};
  ClockMode mode_ = ClockMode::kLockstep;
  int64_t timeout_ns_ = 2000000000LL;
  uint64_t silence_ = 60000, missing_ = 0, late_ = 0, expected_ = 0;
  frames::InjectionBlock block_{};
  uint32_t idx_ = 0;
  bool have_ = false, ended_ = false;
  LossInfo loss_;
};

}  // namespace afm::transport
