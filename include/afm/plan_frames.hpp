// Shared-memory payloads that drive afm-plant: the line plans (afm-scan plans the raster segment
// by segment, scan::RasterPlanner; afm-plant plays the segments sample by sample,
// scan::PlanPlayer) and the injection port's waveform blocks (afm-tuner -> afm-plant).
// Plain, trivially copyable, fixed layout; no library or transport include.
//
// Geometry (scanner coordinates, metres; thesis 6.5 scan geometry): the tip position at the
// fast-axis fraction f of the segment's line is
//   u = (f - 1/2) size_x_m,
//   x = center_x_m + u cos_angle - w_m sin_angle,   y = center_y_m + u sin_angle + w_m cos_angle,
// commanded as Vx = x / k_xy_m_per_V, Vy = y / k_xy_m_per_V (control volts). Sample j of a
// segment of n samples has f = (j + 1/2) / n on a trace, 1 - (j + 1/2) / n on a retrace, f = 1 in
// the turn hold and f = 0 in the line hold (at the start of the next line: the slow-axis step).
#pragma once
#include <cstdint>
#include <type_traits>

namespace afm::frames {

enum PlanSegment : uint32_t {
  kPlanTrace = 1,     // pass from f = 0 to f = 1
  kPlanTurnHold = 2,  // hold at the line end after the trace
  kPlanRetrace = 3,   // pass from f = 1 to f = 0
  kPlanLineHold = 4,  // hold at the start of segment.line (slow-axis step) before its trace
  kPlanEnd = 5,       // the raster is over (samples = 0)
};

struct LinePlan {
  uint64_t sequence;  // 0, 1, 2 ... within the run, one per segment (a gap is a lost plan)
  char run_id[64];    // NUL-terminated run id (PlantRun.job_id) the plan belongs to
  uint32_t segment;   // PlanSegment
  int32_t line;       // raster line of the segment, [0, lines)
  int32_t samples;    // samples of the segment, >= 0 (a hold may be empty)
  uint32_t reserved;
  double speed_m_s;               // tip speed of a pass (0 for holds), m/s
  double setpoint_V;              // absolute PSD set-point of the segment, volts
  double size_x_m;                // fast-axis scan size, m
  double w_m;                     // slow-axis position of the line in the scan frame, m
  double center_x_m, center_y_m;  // scan centre, m
  double cos_angle, sin_angle;    // scan angle
  double k_xy_m_per_V;            // lateral scanner gain used for the commands, m per control volt
};

static_assert(std::is_trivially_copyable_v<LinePlan> && std::is_standard_layout_v<LinePlan>);
static_assert(sizeof(LinePlan) == 160, "LinePlan layout is part of the shared-memory contract");

// The injection port's waveform (thesis Fig. 4-7: the signal analyser's source summed into Vz):
// afm-tuner streams r[k] in blocks; afm-plant adds sample k of the stream to the k-th controller
// answer of the experiment's injection phase (settle included), clamped to the DAC range.
inline constexpr uint32_t kInjectionBlockSamples = 512;
struct InjectionBlock {
  uint64_t sequence;                   // 0, 1, 2 ... within the run (a gap is a lost block)
  char run_id[64];                     // NUL-terminated run id (PlantRun.job_id) the block belongs to
  uint32_t count;                      // valid samples, [0, kInjectionBlockSamples]
  uint32_t flags;                      // kInjectionLast on the last block of the waveform
  double r_V[kInjectionBlockSamples];  // perturbation, control volts
};
inline constexpr uint32_t kInjectionLast = 1u << 0;

// afm-plant -> afm-tuner flow control: the blocks consumed so far (the tuner keeps a bounded
// number of blocks in flight).
struct InjectionCredit {
  uint64_t consumed;  // blocks of the run taken by the plant
  char run_id[64];
};

static_assert(std::is_trivially_copyable_v<InjectionBlock> && std::is_standard_layout_v<InjectionBlock>);
static_assert(std::is_trivially_copyable_v<InjectionCredit> && std::is_standard_layout_v<InjectionCredit>);
static_assert(sizeof(InjectionBlock) == 4176, "InjectionBlock layout is part of the shared-memory contract");

}  // namespace afm::frames
