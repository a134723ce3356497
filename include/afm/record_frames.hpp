// Shared-memory payloads for recorders (afm-plant -> afm-scan, and any recorder a lab adds):
// blocks of closed-loop samples with the plant's truth. Plain, trivially copyable; no transport
// include. One block holds up to kRecordBlockSamples consecutive samples of one run.
#pragma once
#include <cstdint>
#include <type_traits>

#include "afm/frames.hpp"

namespace afm::frames {

inline constexpr uint32_t kRecordBlockSamples = 256;
inline constexpr uint32_t kNoPlan = 0xFFFFFFFFu;

struct RecordSample {
  SensorFrame sensor;
  ActuatorFrame actuator;
  double force_N;       // truth: tip-sample force (repulsive > 0)
  double height_m;      // truth: sample height under the tip
  double deflection_m;  // truth: cantilever tip deflection
  uint32_t in_contact;  // truth: 1 in contact
  uint32_t plan_seq;    // LinePlan::sequence of the segment the sample was played from
                        // (kNoPlan: planned by the plant itself)
};

enum RecordBlockFlags : uint32_t {
  kBlockFirst = 1u << 0,  // first block of the run's raster (published at the raster's start,
                          // possibly with 0 samples, so that the planner can start)
  kBlockLast = 1u << 1,   // last block of the run's raster (may hold 0 samples)
  kBlockCut = 1u << 2,    // with kBlockLast: the raster was cut (stopped, controller or plans
                          // lost, the recorder stalled); the line it ended in is not finished
};

struct RecordBlock {
  uint64_t block_seq;  // 0, 1, 2 ... within the run
  char run_id[64];     // NUL-terminated job id of the run
  uint32_t flags;      // RecordBlockFlags
  uint32_t count;      // valid samples, [0, kRecordBlockSamples]
  double vz_ref_V;     // image references at the start of the raster (scan::RasterStart)
  double z_ref_m;
  double k_zp_m_per_V;
  double sample_period_s;
  // Raster calibration measured at engage (scan::RasterCalibration): a planner of the job's line
  // plans starts from these.
  double k_xy_m_per_V;     // lateral scanner gain, m per control volt
  double setpoint_V;       // absolute PSD set-point, V
  double e_rms0_V;         // RMS set-point error at rest in contact, V
  double n_epp_V;          // peak-to-peak error noise at rest in contact, V
  double dc_gain_V_per_V;  // PSD volts per control volt in contact
  RecordSample samples[kRecordBlockSamples];
};

// Recorder -> afm-plant flow control: the blocks of the run taken so far (block_seq + 1 of the
// last block taken). afm-plant lets at most kRecordLagSamples samples (published, or in the
// block being filled) wait for the recorder: then, in real time, it stops the raster (Z
// retracted, the run fails "record consumer stalled"); in lockstep it waits for credit up to its
// record timeout first. So a recorder that stops draining ends the run within kRecordLagSamples +
// kRecordBlockSamples (5 888) samples of instrument time after the last sample it took.
struct RecordCredit {
  uint64_t taken;  // blocks of the run taken by the recorder
  char run_id[64];
};
inline constexpr uint64_t kRecordLagSamples = 22 * kRecordBlockSamples;  // 5 632 samples (94 ms at 60 kHz)
inline constexpr uint64_t kRecordLagBlocks = 48;                         // and at most 48 blocks (partial ones included) in flight

static_assert(std::is_trivially_copyable_v<RecordSample> && std::is_standard_layout_v<RecordSample>);
static_assert(std::is_trivially_copyable_v<RecordCredit> && std::is_standard_layout_v<RecordCredit>);
static_assert(std::is_trivially_copyable_v<RecordBlock> && std::is_standard_layout_v<RecordBlock>);
static_assert(sizeof(RecordSample) == 168, "RecordSample layout is part of the shared-memory contract");

}  // namespace afm::frames
