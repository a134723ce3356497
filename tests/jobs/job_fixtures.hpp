// What the job library's tests share: scratch folders, a tiny job, the record blocks afm-plant
// would publish for a sequence (BlockPacker) and an attempt listener that keeps what it is handed
// (Collect).
#pragma once
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "afm/jobs/attempt.hpp"
#include "afm/scan/sim.hpp"

namespace afm::jobs::test_support {

namespace fs = std::filesystem;

inline std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("afm-jobs-test-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return fs::weakly_canonical(p).string();  // as a PathPolicy resolves it
}

inline std::string Slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Two lines of 16 pixels on the thesis rig: a job that runs in well under a second.
inline Json TinyJobDoc(int lines = 2) {
  return Json{{"schema", "afm-job/1"},
              {"profile", "thesis-rig"},
              {"sample", {{"builtin", "si_steps_530"}}},
              {"scan", {{"size_um", 2}, {"lines", lines}, {"pixels", 16}, {"speed_um_s", 20}}},
              {"setpoint", {{"psd_V", 0.1}}},
              {"engage", {{"start_gap_nm", 100}, {"speed_um_s", 5}, {"settle_s", 0.02}}},
              {"controller", {{"name", "i"}, {"params", {{"ki", 700}}}}},
              {"seed", 3}};
}
inline std::string TinyJob(int lines = 2) { return TinyJobDoc(lines).dump(); }

// What afm-plant's record publisher does: the raster samples in RecordBlocks (kBlockFirst at the
// raster's start, full blocks, kBlockLast at its end).
class BlockPacker final : public scan::SequenceObserver, public loop::SampleSink {
 public:
  explicit BlockPacker(const char* run) : run_(run) {}
  loop::SampleSink* BeginRaster(const scan::RasterStart& rs) override {
    rs_ = rs;
    Start(frames::kBlockFirst);
    Flush();
    Start(0);
    return this;
  }
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& o) noexcept override {
    frames::RecordSample& s = cur_.samples[cur_.count++];
    s.sensor = f;
    s.actuator = a;
    s.force_N = o.force_N;
    s.height_m = o.height_m;
    s.deflection_m = o.deflection_m;
    s.in_contact = o.in_contact ? 1 : 0;
    s.plan_seq = frames::kNoPlan;
    if (cur_.count == frames::kRecordBlockSamples) {
      Flush();
      Start(0);
    }
  }
  void EndRaster(bool complete) override {
    cur_.flags |= frames::kBlockLast | (complete ? 0u : frames::kBlockCut);
    Flush();
  }
  std::vector<frames::RecordBlock> blocks;

 private:
  void Start(uint32_t flags) {
    std::memset(&cur_, 0, sizeof(cur_));
    std::strncpy(cur_.run_id, run_, sizeof(cur_.run_id) - 1);
    cur_.block_seq = blocks.size();
    cur_.flags = flags;
    cur_.vz_ref_V = rs_.vz_ref_V;
    cur_.z_ref_m = rs_.z_ref_m;
    cur_.k_zp_m_per_V = rs_.k_zp_m_per_V;
    cur_.sample_period_s = rs_.sample_period_s;
    cur_.k_xy_m_per_V = rs_.cal.k_xy_m_per_V;
    cur_.setpoint_V = rs_.cal.setpoint_V;
    cur_.e_rms0_V = rs_.cal.e_rms0_V;
    cur_.n_epp_V = rs_.cal.n_epp_V;
    cur_.dc_gain_V_per_V = rs_.cal.dc_gain_V_per_V;
  }
  void Flush() { blocks.push_back(cur_); }
  const char* run_;
  scan::RasterStart rs_{};
  frames::RecordBlock cur_{};
};

struct Collect final : AttemptListener {
  void Publish(const frames::LinePlan& p) override { plans.push_back(p); }
  void RasterStarted() override { ++started; }
  void LineFinished(int line, int, const std::vector<double>& trace, const std::vector<double>&, double) override {
    lines.push_back(line);
    rows.push_back(trace);
  }
  void Retracting() override { ++retracting; }
  std::vector<frames::LinePlan> plans;
  std::vector<int> lines;
  std::vector<std::vector<double>> rows;
  int started = 0, retracting = 0;
};

}  // namespace afm::jobs::test_support
