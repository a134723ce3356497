// Fuzz target: afm-plant's command handlers as decisions (scan::PendingRuns, scan::ReadPlantRun).
// Input lines (fuzz_support.hpp):
//   run <run id> <kind> <mode> <job_json>   PlantRun: offered to the bounded queue of pending runs
//   cancel <run id>                         PlantCancel of a pending run
//   next                                    the plant is free: the oldest pending run is read
//                                           (kind, then ReadPlantRun: id, document bounds, an
//                                           experiment's record_dir inside the data folder, the job)
// Checked: the queue never holds more than its capacity and refuses with the limit named; runs
// start in the order they came; a cancelled run never starts; an accepted experiment records
// inside the data folder.
#include <algorithm>
#include <cstdint>
#include <deque>
#include <string>

#include "afm/scan/approach_run.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/plant_runs.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const afm::PathPolicy& files = afm::fuzz::Files();
  afm::scan::PendingRuns pending(4);
  std::deque<std::string> expected;  // the run ids in the order they must start
  for (const std::string_view line : afm::fuzz::Lines(data, size)) {
    const auto f = afm::fuzz::Split(line, 5);
    if (f[0] == "run") {
      const afm::scan::PlantRunFields r{f[1], static_cast<uint32_t>(afm::fuzz::Count(f[2])), static_cast<uint32_t>(afm::fuzz::Count(f[3])),
                                        f[4]};
      const afm::Status st = pending.Offer(r);
      if (st.ok()) {
        expected.push_back(r.run_id);
      } else {
        AFM_FUZZ_CHECK(st.message().find("pending runs, the limit") != std::string::npos, st.message());
        AFM_FUZZ_CHECK(pending.size() == pending.capacity(), "a run refused below the capacity");
      }
    } else if (f[0] == "cancel") {
      const bool dropped = pending.Cancel(f[1]);
      auto it = std::find(expected.begin(), expected.end(), f[1]);
      AFM_FUZZ_CHECK(dropped == (it != expected.end()), "cancel disagrees with the pending runs");
      if (dropped) expected.erase(it);
    } else if (f[0] == "next") {
      auto r = pending.Next();
      AFM_FUZZ_CHECK(r.has_value() == !expected.empty(), "next disagrees with the pending runs");
      if (!r) continue;
      AFM_FUZZ_CHECK(r->run_id == expected.front(), "runs start out of order");
      expected.pop_front();
      if (r->kind > 2) continue;  // refused by afm-plant (KindRefusal) before anything is read
      if (r->kind == 2) {
        auto ar = afm::scan::ReadApproachRun(r->run_id, r->json, files);
        if (!ar.ok()) continue;
        AFM_FUZZ_CHECK(afm::IsSafeId(r->run_id), "an approach with an unsafe id accepted");
        AFM_FUZZ_CHECK(ar->record_dir.rfind(files.write_root, 0) == 0, "an approach writes outside the data folder: " + ar->record_dir);
        continue;
      }
      auto rq = afm::scan::ReadPlantRun(r->run_id, r->kind == 1, r->json, files);
      if (!rq.ok()) continue;
      AFM_FUZZ_CHECK(afm::IsSafeId(r->run_id), "a run with an unsafe id accepted");
      if (rq->experiment)
        AFM_FUZZ_CHECK(rq->x.record_dir.rfind(files.write_root, 0) == 0,
                       "an experiment records outside the data folder: " + rq->x.record_dir);
    }
    AFM_FUZZ_CHECK(pending.size() <= pending.capacity(), "more pending runs than the capacity");
    AFM_FUZZ_CHECK(pending.size() == expected.size(), "pending runs lost or duplicated");
  }
  return 0;
}
