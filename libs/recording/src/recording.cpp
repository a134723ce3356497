#include "afm/recording/recording.hpp"

#include <sys/stat.h>
#include <charconv>
#include <cmath>
#include <cstdio>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "afm/physics/profile.hpp"

namespace afm::recording {

namespace {

std::string Trim(std::string_view s) {
  size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t' || s[a] == '\r' || s[a] == '\n')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r' || s[b - 1] == '\n')) --b;
  s = s.substr(a, b - a);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return std::string(s);
}

// Parse a numeric cell; false if not a finite number (empty, text, nan, inf).
bool ParseCell(std::string_view cell, double& out, std::string& why) {
  size_t a = 0, b = cell.size();
  while (a < b && (cell[a] == ' ' || cell[a] == '\t' || cell[a] == '"')) ++a;
  while (b > a && (cell[b - 1] == ' ' || cell[b - 1] == '\t' || cell[b - 1] == '\r' || cell[b - 1] == '"')) --b;
  if (a == b) {
    why = "empty cell";
    return false;
  }
  const char* first = cell.data() + a;
  const char* last = cell.data() + b;
  if (*first == '+') ++first;
  auto res = std::from_chars(first, last, out);
  if (res.ec != std::errc() || res.ptr != last) {
    why = "not a number: \"" + std::string(cell.substr(a, b - a)) + "\"";
    return false;
  }
  if (!std::isfinite(out)) {
    why = "not a finite number: \"" + std::string(cell.substr(a, b - a)) + "\"";
    return false;
  }
  return true;
}

std::string Num(double x) {
  char b[64];
  std::snprintf(b, sizeof b, "%.9g", x);
  return b;
}

}  // namespace

Result<signal::ModalTf> ParseNominal(const Json& nominal, const std::string& path, std::string* form) {
  if (!nominal.is_object()) return Status::InvalidArgument(path + ": must be an object (a linear modal model or {\"profile\": name})");
  if (nominal.contains("profile")) {
    JsonReader r(nominal, path);
    const std::string name = r.string("profile");
    r.reject_unknown();
    if (!r.ok()) return r.status();
    auto prof = physics::LoadProfile(name);
    if (!prof.ok()) return prof.status().WithPrefix(path + ".profile");
    if (prof->kind != "modal")
      return Status::InvalidArgument(path + ".profile: \"" + name + "\" is a " + prof->kind +
                                     " profile; the doctor needs a linear modal one");
    if (form) *form = "profile " + name;
    return prof->modal.tf;
  }
  if (nominal.contains("transfer_function")) {
    JsonReader r(nominal, path);
    const Json* tf = r.object("transfer_function", true);
    r.reject_unknown();
    if (!r.ok()) return r.status();
    if (form) *form = "transfer_function";
    return signal::ModalTf::FromJson(*tf, path + ".transfer_function");
  }
  if (nominal.contains("gain")) {
    if (form) *form = "modal";
    return signal::ModalTf::FromJson(nominal, path);
  }
  std::string keys;
  for (auto it = nominal.begin(); it != nominal.end(); ++it) keys += (keys.empty() ? "" : ", ") + it.key();
  return Status::InvalidArgument(path + ": unknown nominal form (fields: " + (keys.empty() ? "none" : keys) +
                                 "); expected a linear modal model {\"gain\", \"offset\", \"delay_s\", \"poles\", "
                                 "\"zeros\", \"real_poles_hz\", \"real_zeros_hz\"} or {\"profile\": name}");
}

Result<Recording> ParseRecording(const Json& j, const std::string& base_dir, const std::string& origin,
                                 const std::vector<std::string>& extra_columns) {
  JsonReader r(j, origin);
  Recording rec;
  const std::string fmt = r.string("format");
  if (r.ok() && fmt != kRecordingFormat) r.fail("format", "\"" + fmt + "\" is not \"" + kRecordingFormat + "\"");
  rec.sample_rate_hz = r.number("sample_rate_hz", kMinSampleRateHz, kMaxSampleRateHz);
  const std::string data = r.string("data");
  rec.input_name = r.string("input");
  rec.output_name = r.string("output");
  rec.time_name = r.string_or("time", "");
  rec.experiment = r.string_or("experiment", "");
  const Json* nom = r.object("nominal", true);
  if (!r.ok()) return r.status();
  if (rec.input_name.empty()) return Status::InvalidArgument(r.path_of("input") + ": empty column name");
  if (rec.output_name.empty()) return Status::InvalidArgument(r.path_of("output") + ": empty column name");
  // Fields this reader does not know are reported, not fatal: a recording written by a newer
  // service may carry more metadata.
  for (auto it = j.begin(); it != j.end(); ++it) {
    static const char* known[] = {"format", "sample_rate_hz", "data", "input", "output", "time", "experiment", "nominal", "comment", "job"};
    bool k = it.key().rfind("_", 0) == 0;
    for (const char* s : known) k = k || it.key() == s;
    if (!k) rec.warnings.push_back(r.path_of(it.key()) + ": unknown field ignored");
  }
  auto tf = ParseNominal(*nom, r.path_of("nominal"), &rec.nominal_form);
  if (!tf.ok()) return tf.status();
  rec.nominal = *tf;
  rec.nominal_json = *nom;

  namespace fs = std::filesystem;
  fs::path dp(data);
  if (dp.is_relative() && !base_dir.empty()) dp = fs::path(base_dir) / dp;
  rec.data_path = dp.string();
  // A regular file only (a FIFO or device named by a sidecar is refused, never waited on).
  struct stat st;
  if (stat(rec.data_path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    return Status::InvalidArgument(r.path_of("data") + ": \"" + rec.data_path + "\" is not a regular file");
  std::ifstream in(rec.data_path, std::ios::binary);
  if (!in) return Status::NotFound(r.path_of("data") + ": cannot open \"" + rec.data_path + "\"");
  std::vector<char> iobuf(1 << 20);
  in.rdbuf()->pubsetbuf(iobuf.data(), static_cast<std::streamsize>(iobuf.size()));
  const std::string& csv = rec.data_path;

  std::string line;
  size_t lineno = 0;
  // Header (skip leading blank lines).
  std::vector<std::string> cols;
  while (std::getline(in, line)) {
    ++lineno;
    if (Trim(line).empty()) continue;
    if (lineno == 1 && line.size() >= 3 && static_cast<unsigned char>(line[0]) == 0xEF) line = line.substr(3);
    size_t p = 0;
    while (true) {
      size_t q = line.find(',', p);
      cols.push_back(Trim(std::string_view(line).substr(p, q == std::string::npos ? std::string::npos : q - p)));
      if (q == std::string::npos) break;
      p = q + 1;
    }
    break;
  }
  if (cols.empty()) return Status::DataLoss(csv + ": empty file (expected a header line of column names)");
  auto find = [&](const std::string& name) -> int {
    for (size_t i = 0; i < cols.size(); ++i)
      if (cols[i] == name) return static_cast<int>(i);
    return -1;
  };
  std::string have;
  for (const auto& c : cols) have += (have.empty() ? "" : ", ") + c;
  const int iu = find(rec.input_name), iy = find(rec.output_name);
  const int it = rec.time_name.empty() ? -1 : find(rec.time_name);
  if (iu < 0)
    return Status::InvalidArgument(csv + ": line " + std::to_string(lineno) + ": no column \"" + rec.input_name + "\" (named by " +
                                   r.path_of("input") + "); columns are: " + have);
  if (iy < 0)
    return Status::InvalidArgument(csv + ": line " + std::to_string(lineno) + ": no column \"" + rec.output_name + "\" (named by " +
                                   r.path_of("output") + "); columns are: " + have);
  if (!rec.time_name.empty() && it < 0)
    return Status::InvalidArgument(csv + ": line " + std::to_string(lineno) + ": no column \"" + rec.time_name + "\" (named by " +
                                   r.path_of("time") + "); columns are: " + have);
  std::vector<int> ie;
  for (const auto& name : extra_columns) {
    const int k = find(name);
    if (k < 0)
      return Status::InvalidArgument(csv + ": line " + std::to_string(lineno) + ": no column \"" + name +
                                     "\" (needed here); columns are: " + have);
    ie.push_back(k);
  }
  rec.extra_names = extra_columns;
  rec.extra.assign(extra_columns.size(), {});
  const int ncol = static_cast<int>(cols.size());
  std::vector<std::string_view> cells(ncol);
  size_t blank_at = 0;  // first blank line seen (allowed only at the end)
  std::string why;
  const double dt = 1.0 / rec.sample_rate_hz;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    bool blank = true;
    for (char c : line)
      if (c != ' ' && c != '\t') {
        blank = false;
        break;
      }
    if (blank) {
      if (!blank_at) blank_at = lineno;
      continue;
    }
    if (blank_at) return Status::DataLoss(csv + ": line " + std::to_string(blank_at) + ": empty row inside the data");
    int n = 0;
    size_t p = 0;
    const std::string_view lv(line);
    while (true) {
      size_t q = lv.find(',', p);
      if (n < ncol) cells[n] = lv.substr(p, q == std::string_view::npos ? std::string_view::npos : q - p);
      ++n;
      if (q == std::string_view::npos) break;
      p = q + 1;
    }
    if (n != ncol)
      return Status::DataLoss(csv + ": line " + std::to_string(lineno) + ": " + std::to_string(n) + " cells, the header has " +
                              std::to_string(ncol));
    double vu, vy;
    if (!ParseCell(cells[iu], vu, why))
      return Status::DataLoss(csv + ": line " + std::to_string(lineno) + ", column \"" + rec.input_name + "\": " + why);
    if (!ParseCell(cells[iy], vy, why))
      return Status::DataLoss(csv + ": line " + std::to_string(lineno) + ", column \"" + rec.output_name + "\": " + why);
    if (it >= 0) {
      double vt;
      if (!ParseCell(cells[it], vt, why))
        return Status::DataLoss(csv + ": line " + std::to_string(lineno) + ", column \"" + rec.time_name + "\": " + why);
      if (!rec.t.empty()) {
        const double step = vt - rec.t.back();
        if (!(step > 0))
          return Status::DataLoss(csv + ": line " + std::to_string(lineno) + ", column \"" + rec.time_name +
                                  "\": time goes back or stands still (" + Num(rec.t.back()) + " s -> " + Num(vt) + " s)");
        if (step < 0.5 * dt || step > 1.5 * dt)
          return Status::DataLoss(csv + ": line " + std::to_string(lineno) + ", column \"" + rec.time_name + "\": time step " + Num(step) +
                                  " s disagrees with sample_rate_hz = " + Num(rec.sample_rate_hz) + " (1/fs = " + Num(dt) + " s)");
      }
      rec.t.push_back(vt);
    }
    for (size_t e = 0; e < ie.size(); ++e) {
      double v;
      if (!ParseCell(cells[ie[e]], v, why))
        return Status::DataLoss(csv + ": line " + std::to_string(lineno) + ", column \"" + extra_columns[e] + "\": " + why);
      rec.extra[e].push_back(v);
    }
    rec.u.push_back(vu);
    rec.y.push_back(vy);
  }
  if (in.bad()) return Status::Io(csv + ": read error after line " + std::to_string(lineno));
  if (rec.u.size() < kMinRows)
    return Status::InvalidArgument(csv + ": " + std::to_string(rec.u.size()) + " data rows; at least " + std::to_string(kMinRows) +
                                   " are needed");
  if (!rec.t.empty()) {
    const double mean = (rec.t.back() - rec.t.front()) / static_cast<double>(rec.t.size() - 1);
    if (std::fabs(mean - dt) > 0.01 * dt)
      return Status::InvalidArgument(csv + ": column \"" + rec.time_name + "\": mean time step " + Num(mean) + " s disagrees with " +
                                     r.path_of("sample_rate_hz") + " = " + Num(rec.sample_rate_hz) + " Hz by more than 1 %");
  }
  return rec;
}

Result<Recording> LoadRecording(const std::string& sidecar_path, const std::vector<std::string>& extra_columns) {
  auto j = ReadJsonFile(sidecar_path);
  if (!j.ok()) return j.status();
  const std::string dir = std::filesystem::path(sidecar_path).parent_path().string();
  auto r = ParseRecording(*j, dir, sidecar_path, extra_columns);
  if (!r.ok()) return r.status();
  r->sidecar_path = sidecar_path;
  return r;
}

Result<std::unique_ptr<RecordingWriter>> RecordingWriter::Open(const std::string& sidecar_path, const Recording& meta,
                                                               const std::vector<std::string>& extra_names, bool write_time,
                                                               const Json& sidecar_fields) {
  namespace fs = std::filesystem;
  const fs::path sp(sidecar_path);
  const std::string csv_name = sp.stem().string() + ".csv";
  const fs::path csv_path = sp.parent_path() / csv_name;
  Json j;
  j["format"] = kRecordingFormat;
  j["sample_rate_hz"] = meta.sample_rate_hz;
  j["data"] = csv_name;
  j["input"] = meta.input_name;
  j["output"] = meta.output_name;
  if (write_time) j["time"] = "t_s";
  j["experiment"] = meta.experiment;
  j["nominal"] = meta.nominal_json.is_object() ? meta.nominal_json : meta.nominal.ToJson();
  if (sidecar_fields.is_object())
    for (auto it = sidecar_fields.begin(); it != sidecar_fields.end(); ++it) j[it.key()] = it.value();
  AFM_RETURN_IF_ERROR(WriteJsonFile(sidecar_path, j));
  std::unique_ptr<RecordingWriter> w(new RecordingWriter());
  w->csv_path_ = csv_path.string();
  w->f_ = std::fopen(w->csv_path_.c_str(), "w");
  if (!w->f_) return Status::Io(w->csv_path_ + ": cannot write");
  w->buf_.resize(1 << 20);
  std::setvbuf(w->f_, w->buf_.data(), _IOFBF, w->buf_.size());
  w->n_extra_ = extra_names.size();
  w->time_ = write_time;
  if (write_time) std::fprintf(w->f_, "t_s,");
  std::fprintf(w->f_, "%s,%s", meta.input_name.c_str(), meta.output_name.c_str());
  for (const auto& e : extra_names) std::fprintf(w->f_, ",%s", e.c_str());
  std::fprintf(w->f_, "\n");
  return w;
}

RecordingWriter::~RecordingWriter() {
  if (f_) std::fclose(f_);
}

void RecordingWriter::Append(double t_s, double u, double y, const double* extra) {
  if (!f_) return;
  if (time_) std::fprintf(f_, "%.10g,", t_s);
  std::fprintf(f_, "%.10g,%.10g", u, y);
  for (size_t k = 0; k < n_extra_; ++k) std::fprintf(f_, ",%.10g", extra[k]);
  std::fprintf(f_, "\n");
  ++rows_;
}

Status RecordingWriter::Close() {
  if (!f_) return Status::FailedPrecondition(csv_path_ + ": not open");
  const bool ok = std::ferror(f_) == 0;
  const bool closed = std::fclose(f_) == 0;
  f_ = nullptr;
  return ok && closed ? Status::Ok() : Status::Io(csv_path_ + ": write failed");
}

Status WriteRecording(const std::string& sidecar_path, const Recording& rec, const std::vector<ExtraColumn>& extra, bool write_time) {
  for (const auto& e : extra)
    if (e.values.size() != rec.u.size()) return Status::InvalidArgument("WriteRecording: column " + e.name + " has the wrong length");
  if (rec.y.size() != rec.u.size()) return Status::InvalidArgument("WriteRecording: input and output lengths differ");
  std::vector<std::string> names;
  for (const auto& e : extra) names.push_back(e.name);
  auto w = RecordingWriter::Open(sidecar_path, rec, names, write_time);
  if (!w.ok()) return w.status();
  const double dt = 1.0 / rec.sample_rate_hz;
  std::vector<double> row(extra.size());
  for (size_t i = 0; i < rec.u.size(); ++i) {
    for (size_t k = 0; k < extra.size(); ++k) row[k] = extra[k].values[i];
    (*w)->Append(i * dt, rec.u[i], rec.y[i], row.data());
  }
  return (*w)->Close();
}

}  // namespace afm::recording
