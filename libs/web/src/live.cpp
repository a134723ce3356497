#include "afm/web/live.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace afm::web {
namespace {

Json Num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json Row(const std::vector<double>& z, int64_t line, int pixels) {
  Json a = Json::array();
  for (int i = 0; i < pixels; ++i) a.push_back(Num(z[static_cast<size_t>(line) * pixels + i]));
  return a;
}

// The string value of key k of a job-list entry (from the network: any type may come), at most
// 1024 bytes; "" otherwise.
std::string Str(const Json& j, const char* k) {
  const auto it = j.find(k);
  return it != j.end() && it->is_string() ? it->get<std::string>().substr(0, 1024) : std::string();
}
double Number(const Json& j, const char* k, double dflt) {
  const auto it = j.find(k);
  return it != j.end() && it->is_number() ? it->get<double>() : dflt;
}

template <class M>
void Remember(M* map, std::vector<std::string>* order, const std::string& key, size_t max) {
  if (std::find(order->begin(), order->end(), key) == order->end()) order->push_back(key);
  while (order->size() > max) {
    map->erase(order->front());
    order->erase(order->begin());
  }
}

}  // namespace

void LiveState::OnHeartbeat(const ServiceView& s) {
  {
    std::lock_guard<std::mutex> l(mu_);
    if (services_.size() > 1024 && services_.find({s.instrument, s.service}) == services_.end()) return;  // a flood of names
    services_[{s.instrument, s.service}] = s;
  }
  hub_->Publish("heartbeat", Json{{"instrument", s.instrument},
                                  {"service", s.service},
                                  {"state", s.state},
                                  {"pid", s.pid},
                                  {"uptime_s", s.uptime_s},
                                  {"detail", s.detail}}
                                 .dump(-1, ' ', false, Json::error_handler_t::replace));
}

Json LiveState::JobJson(const JobView& j) const {
  Json o{{"job_id", j.job_id},    {"state", j.state},   {"line", j.line},       {"lines", j.lines}, {"progress", Num(j.progress)},
         {"eta_s", Num(j.eta_s)}, {"reason", j.reason}, {"out_dir", j.out_dir}, {"owner", j.owner}};
  const auto im = images_.find(j.job_id);
  o["lines_received"] = im == images_.end() ? 0 : im->second.received;
  o["result"] = results_.count(j.job_id) > 0;
  return o;
}

void LiveState::PublishJob(const JobView& j) {
  std::string data;
  {
    std::lock_guard<std::mutex> l(mu_);
    data = JobJson(j).dump(-1, ' ', false, Json::error_handler_t::replace);
  }
  hub_->Publish("status", std::move(data));
}

void LiveState::OnJobStatus(const JobView& in) {
  JobView j = in;
  {
    std::lock_guard<std::mutex> l(mu_);
    if (auto it = jobs_.find(j.job_id); it != jobs_.end() && j.owner.empty()) j.owner = it->second.owner;
    jobs_[j.job_id] = j;
    Remember(&jobs_, &job_order_, j.job_id, 10000);
  }
  PublishJob(j);
}

void LiveState::OnJobList(const Json& jobs) {
  if (!jobs.is_array()) return;
  std::vector<JobView> changed;
  {
    std::lock_guard<std::mutex> l(mu_);
    for (const Json& e : jobs) {
      if (!e.is_object()) continue;
      const std::string id = Str(e, "job_id");
      if (id.empty()) continue;
      JobView j = jobs_.count(id) ? jobs_[id] : JobView{};
      j.job_id = id;
      if (const std::string s = Str(e, "state"); !s.empty()) j.state = s;
      j.line = static_cast<int64_t>(Number(e, "line", static_cast<double>(j.line)));
      j.lines = static_cast<int64_t>(Number(e, "lines", static_cast<double>(j.lines)));
      j.eta_s = Number(e, "eta_s", j.eta_s);
      if (e.contains("reason")) j.reason = Str(e, "reason");
      if (e.contains("out_dir")) j.out_dir = Str(e, "out_dir");
      if (secure_ && j.owner.empty()) j.owner = Str(e, "client_id");
      const auto before = jobs_.find(id);
      const bool same = before != jobs_.end() && before->second.state == j.state && before->second.line == j.line &&
                        before->second.lines == j.lines && before->second.reason == j.reason && before->second.out_dir == j.out_dir &&
                        before->second.owner == j.owner;
      jobs_[id] = j;
      Remember(&jobs_, &job_order_, id, 10000);
      if (!same) changed.push_back(j);  // the list comes every 2 s: only what changed is an event
    }
  }
  for (const auto& j : changed) PublishJob(j);
}

Status LiveState::OnImageLine(const std::string& job_id, int64_t line, int64_t lines, int64_t pixels, const std::vector<double>& trace,
                              const std::vector<double>& retrace, const std::string& owner) {
  if (job_id.empty() || job_id.size() > 64) return Status::InvalidArgument("ImageLine.job_id: 1 to 64 characters expected");
  if (lines < 1 || lines > kMaxImageLines)
    return Status::InvalidArgument("ImageLine.lines: " + std::to_string(lines) + " outside [1, " + std::to_string(kMaxImageLines) + "]");
  if (pixels < 1 || pixels > kMaxImagePixels)
    return Status::InvalidArgument("ImageLine.pixels: " + std::to_string(pixels) + " outside [1, " + std::to_string(kMaxImagePixels) + "]");
  if (lines * pixels > kMaxImageCells)
    return Status::InvalidArgument("ImageLine: lines x pixels " + std::to_string(lines * pixels) + " above " +
                                   std::to_string(kMaxImageCells));
  if (line < 0 || line >= lines)
    return Status::InvalidArgument("ImageLine.line: " + std::to_string(line) + " outside [0, " + std::to_string(lines - 1) + "]");
  if (trace.size() != static_cast<size_t>(pixels) || retrace.size() != static_cast<size_t>(pixels))
    return Status::InvalidArgument("ImageLine: trace and retrace must hold `pixels` (" + std::to_string(pixels) + ") values");
  Json ev;
  {
    std::lock_guard<std::mutex> l(mu_);
    auto it = images_.find(job_id);
    if (it != images_.end() && (it->second.lines != lines || it->second.pixels != pixels)) {
      // A job resumed with other dimensions cannot happen; a forged or mixed-up line is refused.
      return Status::InvalidArgument("ImageLine: " + std::to_string(lines) + " x " + std::to_string(pixels) + " differs from the job's " +
                                     std::to_string(it->second.lines) + " x " + std::to_string(it->second.pixels));
    }
    if (it == images_.end()) {
      LineImage im;
      im.lines = static_cast<int>(lines);
      im.pixels = static_cast<int>(pixels);
      const size_t n = static_cast<size_t>(lines * pixels);
      im.trace.assign(n, std::numeric_limits<double>::quiet_NaN());
      im.retrace.assign(n, std::numeric_limits<double>::quiet_NaN());
      im.have.assign(static_cast<size_t>(lines), false);
      im.owner = owner;
      it = images_.emplace(job_id, std::move(im)).first;
      Remember(&images_, &image_order_, job_id, kMaxImages);
      it = images_.find(job_id);
    }
    LineImage& im = it->second;
    const auto nan = std::numeric_limits<double>::quiet_NaN();
    for (int64_t i = 0; i < pixels; ++i) {
      im.trace[static_cast<size_t>(line * pixels + i)] = std::isfinite(trace[i]) ? trace[i] : nan;
      im.retrace[static_cast<size_t>(line * pixels + i)] = std::isfinite(retrace[i]) ? retrace[i] : nan;
    }
    if (!im.have[static_cast<size_t>(line)]) ++im.received;
    im.have[static_cast<size_t>(line)] = true;
    ev = Json{{"job_id", job_id},
              {"line", line},
              {"lines", lines},
              {"pixels", pixels},
              {"received", im.received},
              {"trace", Row(im.trace, line, im.pixels)},
              {"retrace", Row(im.retrace, line, im.pixels)}};
  }
  hub_->Publish("line", ev.dump(-1, ' ', false, Json::error_handler_t::replace), owner);
  return Status::Ok();
}

void LiveState::OnResult(const JobFiles& f) {
  std::string owner;
  {
    std::lock_guard<std::mutex> l(mu_);
    results_[f.job_id] = f;
    Remember(&results_, &result_order_, f.job_id, kMaxResults);
    if (auto it = jobs_.find(f.job_id); it != jobs_.end()) owner = it->second.owner;
  }
  Json names = Json::array();
  for (const auto& [n, b] : f.files) names.push_back(n);
  hub_->Publish("result", Json{{"job_id", f.job_id}, {"state", f.state}, {"ok", f.ok}, {"reason", f.reason}, {"files", names}}.dump(),
                owner);
}

void LiveState::SetOwner(const std::string& job_id, const std::string& owner) {
  std::lock_guard<std::mutex> l(mu_);
  JobView& j = jobs_[job_id];
  j.job_id = job_id;
  if (j.state.empty()) j.state = "queued";
  j.owner = owner;
  Remember(&jobs_, &job_order_, job_id, 10000);
}

Json LiveState::StateJson(double now_s, double stale_s) const {
  std::lock_guard<std::mutex> l(mu_);
  Json services = Json::array();
  std::map<std::string, Json> by_instrument;
  for (const auto& [k, s] : services_) {
    if (now_s - s.seen_s > stale_s) continue;
    Json e{{"instrument", s.instrument}, {"service", s.service}, {"state", s.state}, {"pid", s.pid},
           {"uptime_s", s.uptime_s},     {"detail", s.detail}};
    services.push_back(e);
    by_instrument[s.instrument].push_back(s.service);
  }
  Json instruments = Json::array();
  for (const auto& [name, list] : by_instrument) instruments.push_back(Json{{"name", name}, {"services", list}});
  Json jobs = Json::array();
  for (const auto& id : job_order_)
    if (auto it = jobs_.find(id); it != jobs_.end()) jobs.push_back(JobJson(it->second));
  return Json{{"services", services}, {"instruments", instruments}, {"jobs", jobs}};
}

Result<JobView> LiveState::Job(const std::string& job_id) const {
  std::lock_guard<std::mutex> l(mu_);
  const auto it = jobs_.find(job_id);
  if (it == jobs_.end()) return Status::NotFound("job '" + job_id + "' unknown");
  return it->second;
}

Result<Json> LiveState::LinesJson(const std::string& job_id, int64_t from) const {
  std::lock_guard<std::mutex> l(mu_);
  const auto it = images_.find(job_id);
  if (it == images_.end()) return Status::NotFound("no image line of job '" + job_id + "' received");
  const LineImage& im = it->second;
  Json rows = Json::array();
  for (int64_t r = std::max<int64_t>(0, from); r < im.lines; ++r)
    if (im.have[static_cast<size_t>(r)])
      rows.push_back(Json{{"line", r}, {"trace", Row(im.trace, r, im.pixels)}, {"retrace", Row(im.retrace, r, im.pixels)}});
  return Json{{"job_id", job_id}, {"lines", im.lines}, {"pixels", im.pixels}, {"received", im.received}, {"rows", rows}};
}

Result<LineImage> LiveState::Image(const std::string& job_id) const {
  std::lock_guard<std::mutex> l(mu_);
  const auto it = images_.find(job_id);
  if (it == images_.end()) return Status::NotFound("no image line of job '" + job_id + "' received");
  return it->second;
}

Result<JobFiles> LiveState::Files(const std::string& job_id) const {
  std::lock_guard<std::mutex> l(mu_);
  const auto it = results_.find(job_id);
  if (it == results_.end()) return Status::NotFound("no result of job '" + job_id + "' held");
  return it->second;
}

std::string LiveState::OwnerOf(const std::string& job_id) const {
  std::lock_guard<std::mutex> l(mu_);
  if (const auto it = jobs_.find(job_id); it != jobs_.end() && !it->second.owner.empty()) return it->second.owner;
  if (const auto it = images_.find(job_id); it != images_.end()) return it->second.owner;
  return {};
}

}  // namespace afm::web
