// afm-plant's command handling as decisions (no messages, no threads): the PlantRun fields as a
// plain struct, the bounded queue of runs waiting to start and their cancellation before they
// start. afm-plant (services/plant) copies each PlantRun into PlantRunFields, offers it here and
// answers a refusal with FAULT_QUEUE_FULL; a run taken from the queue is read with
// ReadPlantRun (experiment.hpp) before anything runs.
#pragma once
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>

#include "afm/core/status.hpp"

namespace afm::scan {

// PlantRun's fields (idl/afm.idl): kind and mode are the IDL enums' values (PlantRunKind:
// 0 PLANT_RUN_JOB, 1 PLANT_RUN_EXPERIMENT, 2 PLANT_RUN_APPROACH, 3 PLANT_RUN_AIR; RunClock: 0 default, 1 lockstep, 2 real time).
struct PlantRunFields {
  std::string run_id;  // PlantRun.job_id: the run's id (afm-scan's run-<pid>-<n>, afm-tuner's request id)
  uint32_t kind = 0;
  uint32_t mode = 0;
  std::string json;        // PlantRun.job_json
  int32_t start_line = 0;  // PlantRun.start_line: a job's raster begins at this line (checked by the run)
};

class PendingRuns {
 public:
  static constexpr size_t kDefaultCapacity = 16;
  explicit PendingRuns(size_t capacity = kDefaultCapacity) : capacity_(capacity) {}
  // Queued at the end; refused when capacity runs wait already: ResourceExhausted
  // "afm-plant holds N pending runs, the limit".
  Status Offer(const PlantRunFields& r);
  // The first waiting run with this id leaves the queue (true: it is answered "cancelled before it
  // started"); false when none waits.
  bool Cancel(const std::string& run_id);
  // The oldest waiting run, taken out of the queue.
  std::optional<PlantRunFields> Next();
  size_t size() const { return q_.size(); }
  bool empty() const { return q_.empty(); }
  size_t capacity() const { return capacity_; }

 private:
  size_t capacity_;
  std::deque<PlantRunFields> q_;
};

}  // namespace afm::scan
