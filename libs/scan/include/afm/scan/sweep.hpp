// Sweeps (issue 15): one base scan job and axes of values for some of its fields; each point of
// the sweep is an ordinary afm-job/1 (the base with the axes' values set), run on its own and
// gathered into one table. This file plans the points and reads their results; running them is
// the engine's (`afm sweep`, cli/cmd_sweep.cpp: a pool of `afm sim` processes).
//
// Document (schema afm-sweep/1):
//   {"schema": "afm-sweep/1",
//    "base": {afm-job/1} | "job.json" (a path, relative to the sweep file),
//    "axes": [AXIS, ...]  (1 to 8),
//    "combine": "cross" (default: every combination, the first axis slowest) | "zip" (the i-th
//               value of every axis together; all axes the same length),
//    "seed": N  (the random draws' seed, default 1; a point's job keeps its own "seed" field
//               unless an axis sets "/seed"),
//    "figures": ["/json/pointer", ...]  (what the table shows of each point's summary.json;
//               default kDefaultFigures)}
//   AXIS: {"field": "/json/pointer/into/the/job", and one of
//          "values": [v, ...]  (numbers, strings, booleans or objects, as the field takes),
//          "range": {"from": a, "to": b, "count": n >= 2, "log": false}  (evenly spaced, ends
//                   included; log: evenly spaced in log10, a and b > 0),
//          "random": {"min": a, "max": b, "count": n, "log": false, "integer": false}
//                   (uniform draws from the sweep's seed; integer: rounded to the nearest)}
// The field is an RFC 6901 pointer into the job ("/controller/params/ki", "/scan/speed_um_s");
// missing objects on its way are created. "/schema" cannot be swept. At most kMaxPoints points.
// Every point's job is checked with Job::FromJson before anything runs: a sweep with one bad
// point is refused whole, naming the point and the field.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::scan {

inline constexpr const char* kSweepSchema = "afm-sweep/1";
inline constexpr size_t kMaxSweepPoints = 100000;
// The figures a table shows when the sweep names none (pointers into afm-sim-summary/1).
inline const std::vector<std::string> kDefaultSweepFigures = {"/scan/trace/max_setpoint_error_A",
                                                              "/scan/trace/rms_setpoint_error_A",
                                                              "/scan/retrace/max_setpoint_error_A",
                                                              "/scan/trace/steps/step_height_rel_error",
                                                              "/contact_losses",
                                                              "/max_contact_force_nN",
                                                              "/scan_time_s"};

struct SweepAxis {
  std::string field;         // JSON pointer into the job
  std::vector<Json> values;  // the axis's values, in order
};

struct SweepPoint {
  size_t index = 0;
  std::vector<Json> params;  // one per axis, in axis order
  Json job;                  // the full afm-job/1 of this point
};

struct Sweep {
  Json base;
  std::vector<SweepAxis> axes;
  std::string combine = "cross";
  uint64_t seed = 1;
  std::vector<std::string> figures = kDefaultSweepFigures;

  // doc: the sweep document; dir: the folder a "base" path is relative to.
  static Result<Sweep> FromJson(const Json& doc, const std::string& dir = ".");
  static Result<Sweep> Load(const std::string& file);
  size_t PointCount() const;
  // Every point, in order (cross: the last axis fastest). Checks each point's job
  // (Job::FromJson): InvalidArgument naming the point and the field when one is refused.
  Result<std::vector<SweepPoint>> Points() const;
};

// A figure of a point's summary: the number at pointer, NaN when absent or not a number
// (booleans count 0/1).
double SweepFigure(const Json& summary, const std::string& pointer);

// A value as one table cell (numbers in shortest round-trip form, strings as they are, others
// as JSON).
std::string SweepCell(const Json& v);

}  // namespace afm::scan
