// Recordings in the afm-recording/1 format (model-doctor issue): a JSON sidecar plus a CSV file.
// A library of its own: the doctor and a replay job read recordings; afm-plant, afm-scan and a
// scan job's recorder write them (none of those needs the doctor).
//
//   {"format": "afm-recording/1", "sample_rate_hz": 60000, "data": "rec.csv",
//    "input": "vz_V", "output": "psd_V", "time": "t_s" (optional), "experiment": "free text",
//    "nominal": {linear modal model, afm::signal::ModalTf JSON} | {"profile": "thesis-rig"}
//               | {"transfer_function": {ModalTf JSON}},
//    "job": the afm-job/1 document that produced it (optional; scan recordings)}
//
// `data` is relative to the sidecar. The CSV has one header line of column names and one row per
// sample (more columns than the two diagnosed are allowed). The input is held between samples
// (zero-order hold). If `time` names a column, it must increase strictly and agree with the
// sample rate (each step within 50 % of 1/fs, the mean step within 1 %).
// Reading streams the CSV (linear time, memory ~ 8 bytes x rows x columns used); malformed files
// are refused with a message naming the file and line or the JSON field.
#pragma once
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/signal/lti.hpp"

namespace afm::recording {

inline constexpr const char* kRecordingFormat = "afm-recording/1";
inline constexpr double kMinSampleRateHz = 1.0;  // accepted range of sample_rate_hz
inline constexpr double kMaxSampleRateHz = 10e6;
inline constexpr size_t kMinRows = 64;  // fewer samples cannot be diagnosed

struct Recording {
  std::string sidecar_path;   // as given (empty for recordings built in memory)
  std::string data_path;      // CSV path, resolved against the sidecar's directory
  double sample_rate_hz = 0;  // Hz
  std::string input_name, output_name, time_name, experiment;
  std::vector<double> u;              // input column (units as named, e.g. V)
  std::vector<double> y;              // output column
  std::vector<double> t;              // time column (s) when `time` is given, else empty
  signal::ModalTf nominal;            // input units -> output units, with offset and delay
  Json nominal_json;                  // the sidecar's nominal object as written
  std::string nominal_form;           // "modal" | "profile <name>" | "transfer_function"
  std::vector<std::string> warnings;  // e.g. sidecar fields this reader does not know (ignored)
  // Further columns read on request (ParseRecording's extra_columns), in that order.
  std::vector<std::string> extra_names;
  std::vector<std::vector<double>> extra;

  size_t size() const { return u.size(); }
  double dt() const { return 1.0 / sample_rate_hz; }
};

// Read a recording from its sidecar. Errors name the file and the JSON field or CSV line.
// extra_columns: further CSV columns to read into Recording::extra (each must exist).
Result<Recording> LoadRecording(const std::string& sidecar_path, const std::vector<std::string>& extra_columns = {});
// Parse a sidecar document whose `data` path is relative to base_dir (origin names it in errors).
Result<Recording> ParseRecording(const Json& sidecar, const std::string& base_dir, const std::string& origin,
                                 const std::vector<std::string>& extra_columns = {});
// Parse the nominal object alone (the three forms above).
Result<signal::ModalTf> ParseNominal(const Json& nominal, const std::string& path, std::string* form = nullptr);

// Write `rec` as sidecar + CSV (columns time_s, input, output, then extra columns). The sidecar's
// `data` is the CSV's file name (written beside the sidecar). The nominal is written as
// rec.nominal_json when set, else as rec.nominal's ModalTf JSON.
struct ExtraColumn {
  std::string name;
  std::vector<double> values;  // same length as rec.u
};
Status WriteRecording(const std::string& sidecar_path, const Recording& rec, const std::vector<ExtraColumn>& extra = {},
                      bool write_time = true);

// The same files written row by row, for recordings too long to hold in memory (a scan job's
// raster). Open writes the sidecar (meta's sample rate, names, experiment, nominal; its u/y are
// not used) and the CSV header; Append adds one row (extra: extra_names.size() values; t_s only
// used with write_time); Close flushes and reports any write error. Not real-time safe (file IO).
class RecordingWriter {
 public:
  // sidecar_fields: further members of the sidecar object (e.g. "job"; readers ignore them).
  static Result<std::unique_ptr<RecordingWriter>> Open(const std::string& sidecar_path, const Recording& meta,
                                                       const std::vector<std::string>& extra_names, bool write_time = true,
                                                       const Json& sidecar_fields = Json());
  ~RecordingWriter();
  void Append(double t_s, double u, double y, const double* extra);
  Status Close();
  uint64_t rows() const { return rows_; }
  const std::string& csv_path() const { return csv_path_; }

 private:
  RecordingWriter() = default;
  std::FILE* f_ = nullptr;
  std::vector<char> buf_;
  std::string csv_path_;
  size_t n_extra_ = 0;
  bool time_ = true;
  uint64_t rows_ = 0;
};

}  // namespace afm::recording
