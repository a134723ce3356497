// One attempt of a job on a plant that runs the job's sequence and streams the raster as
// RecordBlocks (afm-plant): the raster consumer of afm-scan. Pure decisions on events, no
// transport: the service feeds it the plant's run status, the record blocks of the run, the
// plant's heartbeat and the clock, and publishes what it hands out (line plans, finished lines,
// the job's state). The images come from scan::RasterConsumer, the class `afm sim` assembles its
// images with, fed the same samples in the same order: a lockstep job's images and files are
// those of `afm sim` bit for bit.
//
// Every finished line is persisted (Store::PersistLine, synced) before it is handed out, so a line
// seen over DDS is on disk; the result files are written to a staging folder and published into
// the job folder (Store::PublishResult). A refused write (disk full, unwritable folder) ends the
// attempt as interrupted with Fault::kStorage and the store's reason: the lines already
// persisted stay, the job stays accepted and runs again (RetryPolicy).
//
// Line plans (plan_frames.hpp): planned here from the calibration the plant measured at engage
// (the first block's header), at most plan_window plans ahead of the plant (the samples' plan_seq
// say how far it is). A replay job's trajectory is the recording's: nothing is planned.
#pragma once
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "afm/jobs/peers.hpp"
#include "afm/jobs/resume.hpp"
#include "afm/jobs/retry.hpp"
#include "afm/jobs/state.hpp"
#include "afm/jobs/store.hpp"
#include "afm/plan_frames.hpp"
#include "afm/record_frames.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/raster_consumer.hpp"
#include "afm/scan/trajectory.hpp"

namespace afm::jobs {

// What an attempt hands out while it runs.
class AttemptListener {
 public:
  virtual ~AttemptListener() = default;
  // A line plan for the plant (run_id filled).
  virtual void Publish(const frames::LinePlan& plan) = 0;
  // The raster started (state kScanning, line 0).
  virtual void RasterStarted() = 0;
  // Line `line` of `lines` is finished: its trace and retrace height rows (m, the numbers of the
  // final image), the estimated time to the end of the raster.
  virtual void LineFinished(int line, int lines, const std::vector<double>& trace_m, const std::vector<double>& retrace_m,
                            double eta_s) = 0;
  // The last block arrived (state kRetracting).
  virtual void Retracting() = 0;
};

// A RecordBlock's header as the raster start (transport::ShmRecordPublisher writes it), a
// RecordSample's truth as the plant's output (the fields a raster consumer needs).
scan::RasterStart RasterStartOf(const frames::RecordBlock& b);
physics::PlantOutput TruthOf(const frames::RecordSample& s);

// Where an attempt persists its finished lines: store null persists nothing (and Conclude stages
// the result files under the job folder as attempt 0).
struct AttemptLog {
  Store* store = nullptr;
  std::string id;   // the job
  int attempt = 0;  // 1-based, counted across restarts (JobRecord::attempts)
  // Interruption "resume" (resume.hpp): each line is persisted with its resume state; resume (not
  // null: must outlive the attempt) takes the raster on at resume->from_line, the plant having
  // been asked to start its raster there (PlantRun.start_line): the lines before are restored
  // from it (and written into this attempt's lines file first), the image references kept.
  bool resumable = false;
  const ResumePoint* resume = nullptr;
};

class Attempt {
 public:
  // job: the accepted job (parsed); run_id: this attempt's plant run; dir: the job folder;
  // plan_window: plans ahead of the plant (the plan queue's depth); now_s: the clock when the
  // plant run was requested. job and out (and log.store) must outlive this.
  Attempt(const scan::Job& job, std::string run_id, std::string dir, const RetryOptions& o, uint64_t plan_window, AttemptListener* out,
          double now_s, AttemptLog log = {});

  // The plant's run status: fault is why a kFailed run failed (the service maps it from the
  // message, kNone otherwise); result_json the sequence result (afm-sequence-result/1), empty when
  // the run failed before or without a raster.
  void OnPlantStatus(PlantRunState state, Fault fault, const std::string& reason, const std::string& result_json, double now_s);
  // False: the block is not of this run (ignored).
  bool OnBlock(const frames::RecordBlock& b, double now_s);
  // No progress of the plant for plant_silence_s (no status, no block, no more samples in its
  // heartbeat): silent.
  void OnTick(double now_s);
  // The plant's latest heartbeat (nullopt: none received yet): a new pid or none for
  // plant_heartbeat_timeout_s fails the attempt; more samples (Seen::progress) are progress.
  void OnPlantHeartbeat(const std::optional<PeerWatch::Seen>& last, double now_s);

  // The attempt is over (the result may be concluded).
  bool over() const { return aborted_ || (last_block_ && (plant_done_ || plant_failed_)); }
  bool wants_blocks() const { return !last_block_; }
  // The plant reported the end of its run (done or failed).
  bool plant_ended() const { return plant_done_ || plant_failed_; }
  // afm-scan stops during the attempt (SIGTERM, SIGINT; the plant run cancelled): the attempt is
  // over and an interruption (Fault::kScanRestarted, reason), whatever the plant reported; the
  // plant's sequence result, if it came, is kept for the interruption record.
  void Stop(std::string reason);

  struct Conclusion {
    bool interrupted = false;  // by the instrument: the job may run again
    Fault fault = Fault::kNone;
    JobState state = JobState::kFailed;  // the final state when not interrupted
    std::string reason;
    std::string result_json;       // the plant's sequence result (for the interruption record)
    bool outputs_written = false;  // the job folder holds the result files
  };
  // The outcome once over(); with its result files (and the document as job.json) published into
  // the job folder by the store.
  Conclusion Conclude(bool cancel_requested, Store* store, const std::string& id, const std::string& document);

 private:
  void Fail(Fault f, std::string reason);
  void EndPlans();
  void PumpPlans();
  void EmitLine(int l, double now_s);

  const scan::Job& job_;
  std::string run_id_, dir_;
  RetryOptions o_;
  uint64_t window_;
  AttemptListener* out_;
  AttemptLog log_;
  std::unique_ptr<scan::RasterConsumer> raster_;
  double vz_ref_V_ = 0, z_ref_m_ = 0;  // the image references of the raster (a resumed one: the first raster's)
  uint64_t restored_samples_ = 0;      // raster samples of the restored lines (not this plant run's)
  std::optional<scan::RasterPlanner> planner_;
  uint64_t plans_sent_ = 0, plans_started_ = 0, next_block_ = 0;
  bool plans_ended_ = false, last_block_ = false, plant_done_ = false, plant_failed_ = false, aborted_ = false;
  Fault fault_ = Fault::kNone;
  std::string plant_reason_, result_json_;
  int cur_line_ = -1;
  double t_raster_ = 0, t_last_event_ = -1;
  long plant_pid_ = 0;
  uint64_t plant_progress_ = 0;  // the latest Heartbeat.progress of afm-plant seen
};

}  // namespace afm::jobs
