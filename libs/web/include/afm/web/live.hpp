// What the web view knows of the instrument, fed by the adapter from DDS (heartbeats, JobStatus,
// JobList, ImageLine, JobResult) and read by the API: the services of every instrument heard on
// the domain, the jobs, each job's image as its lines arrive, and the finished jobs' files.
// Every change is published into the EventHub as an event (names and JSON in docs/web.md).
// Thread-safe: the DDS reader thread writes, HTTP threads read.
#pragma once
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/web/sse.hpp"

namespace afm::web {

// Bounds of an image the view assembles (an ImageLine outside them is refused, not stored).
inline constexpr int kMaxImagePixels = 4096;        // per line
inline constexpr int kMaxImageLines = 4096;         // per image
inline constexpr int64_t kMaxImageCells = 1 << 22;  // pixels x lines (two doubles each: 64 MiB)
inline constexpr size_t kMaxImages = 32;            // images kept (the oldest one is dropped)
inline constexpr size_t kMaxResults = 16;           // finished jobs' files kept

struct ServiceView {
  std::string instrument, service, state, detail;
  int pid = 0;
  double uptime_s = 0;
  double seen_s = 0;  // when the last heartbeat came (caller's clock)
};

struct JobView {
  std::string job_id, state, reason, out_dir;
  std::string owner;  // the identity that submitted it (secure instrument; else empty)
  int64_t line = -1, lines = -1;
  double progress = -1, eta_s = -1;
};

// One job's trace and retrace height images (metres), row-major [line * pixels + i]; a line not
// received is NaN and has have[line] false.
struct LineImage {
  int lines = 0, pixels = 0;
  std::vector<double> trace, retrace;
  std::vector<bool> have;
  int received = 0;
  std::string owner;
};

struct JobFiles {
  std::string job_id, state, reason, summary_json;
  bool ok = false;
  std::vector<std::pair<std::string, std::string>> files;  // (name, bytes)
};

class LiveState {
 public:
  explicit LiveState(EventHub* hub) : hub_(hub) {}
  // Secure instrument: afm-scan's job list names each job's owner in client_id (the identity's
  // name), which becomes JobView::owner; plain: client_id is any client's text, no owner.
  void SetSecure(bool secure) { secure_ = secure; }
  void OnHeartbeat(const ServiceView& s);
  void OnJobStatus(const JobView& j);
  // afm-scan's job list (JobList.jobs_json, already parsed): the jobs not known yet are added,
  // the known ones updated; entries that are not objects with a string job_id are skipped.
  void OnJobList(const Json& jobs);
  // InvalidArgument (naming the field and its range) for an inconsistent line: lines, pixels or
  // line out of range, a trace or retrace not of `pixels` values, or other dimensions than the
  // job's earlier lines. Non-finite heights are stored as NaN.
  Status OnImageLine(const std::string& job_id, int64_t line, int64_t lines, int64_t pixels, const std::vector<double>& trace,
                     const std::vector<double>& retrace, const std::string& owner = "");
  void OnResult(const JobFiles& f);
  void SetOwner(const std::string& job_id, const std::string& owner);

  // {"services": [...], "instruments": [{"name", "services"}], "jobs": [...]}; services heard
  // within stale_s of now.
  Json StateJson(double now_s, double stale_s = 5.0) const;
  Result<JobView> Job(const std::string& job_id) const;
  Json JobJson(const JobView& j) const;
  // {"job_id", "lines", "pixels", "received", "rows": [{"line", "trace": [...], "retrace": [...]}]}
  // for the received lines >= from; NotFound when no line of the job came.
  Result<Json> LinesJson(const std::string& job_id, int64_t from) const;
  Result<LineImage> Image(const std::string& job_id) const;
  Result<JobFiles> Files(const std::string& job_id) const;
  std::string OwnerOf(const std::string& job_id) const;

 private:
  void PublishJob(const JobView& j);
  EventHub* hub_;
  bool secure_ = false;
  mutable std::mutex mu_;
  std::map<std::pair<std::string, std::string>, ServiceView> services_;  // (instrument, service)
  std::map<std::string, JobView> jobs_;
  std::vector<std::string> job_order_;  // first seen first
  std::map<std::string, LineImage> images_;
  std::vector<std::string> image_order_;
  std::map<std::string, JobFiles> results_;
  std::vector<std::string> result_order_;
};

}  // namespace afm::web
