// The wire names of the job states, plant-run states and faults: the one place that maps the
// enums of state.hpp to the strings of the DDS messages (idl/), so that a change of the wire
// format (IDL enums) is a change of this file and wire.cpp only.
#pragma once
#include <string>

#include "afm/core/json.hpp"
#include "afm/jobs/state.hpp"

namespace afm::jobs {

const char* ToWire(JobState s);        // "queued", "engaging", ..., "unknown"
const char* ToWire(PlantRunState s);   // "engaging", "done", "failed"
const char* ToWire(Fault f);           // "" for kNone, else e.g. "controller_lost"
// False (and *out unchanged) for a name that is not one of the above.
bool FromWire(const std::string& name, JobState* out);
bool FromWire(const std::string& name, PlantRunState* out);
bool FromWire(const std::string& name, Fault* out);

// The plant's run result as it travels in PlantRunStatus.result_json: the sequence result
// (afm-sequence-result/1, empty when the run failed before or without a raster) and the fault.
struct PlantReport {
  std::string sequence_json;
  Fault fault = Fault::kNone;
};
PlantReport ParsePlantResult(const std::string& result_json);
// The result_json of a plant run: the sequence result (JSON object or null) with "fault" added
// for a fault.
std::string MakePlantResult(const Json* sequence, Fault fault);

}  // namespace afm::jobs
