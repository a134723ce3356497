#include "afm/jobs/resume.hpp"

#include <sstream>

#include "afm/core/json_limits.hpp"

namespace afm::jobs {
namespace {

constexpr scan::Channel kOtherChannels[] = {scan::kHeightZ, scan::kError, scan::kLateral, scan::kTruth};
constexpr const char* kDirNames[] = {"trace", "retrace"};

Json TallyJson(const scan::AssemblerTally& t) {
  Json stats = Json::array();
  for (const auto& s : t.stats)
    stats.push_back({{"samples", s.samples}, {"max_abs_error_V", s.max_abs_error_V}, {"sum_sq_error_V2", s.sum_sq_error_V2}});
  return {{"stats", stats},       {"contact_losses", t.contact_losses}, {"lost_samples", t.lost_samples},
          {"samples", t.samples}, {"was_contact", t.was_contact},       {"max_force_N", t.max_force_N}};
}

// Throws nlohmann's exceptions on a malformed tally.
scan::AssemblerTally TallyOf(const Json& j) {
  scan::AssemblerTally t;
  const Json& stats = j.at("stats");
  if (!stats.is_array() || stats.size() != 2) throw std::runtime_error("tally.stats: not two directions");
  for (int d = 0; d < 2; ++d) {
    t.stats[d].samples = stats[d].at("samples").get<uint64_t>();
    t.stats[d].max_abs_error_V = stats[d].at("max_abs_error_V").get<double>();
    t.stats[d].sum_sq_error_V2 = stats[d].at("sum_sq_error_V2").get<double>();
  }
  t.contact_losses = j.at("contact_losses").get<uint64_t>();
  t.lost_samples = j.at("lost_samples").get<uint64_t>();
  t.samples = j.at("samples").get<uint64_t>();
  t.was_contact = j.at("was_contact").get<bool>();
  t.max_force_N = j.at("max_force_N").get<double>();
  return t;
}

// One persisted row of a resume job, read back; false (with why) when it is not one.
struct ParsedRow {
  int line = -1, attempt = 0;
  double vz_ref_V = 0, z_ref_m = 0;
  scan::AssemblerTally tally;
};
bool ParseRow(const Result<Json>& j, int pixels, ParsedRow* out) {
  if (!j.ok() || !j->is_object() || !j->contains("resume")) return false;
  try {
    const Json& r = (*j)["resume"];
    out->line = j->at("line").get<int>();
    out->attempt = r.at("attempt").get<int>();
    out->vz_ref_V = r.at("ref").at("vz_ref_V").get<double>();
    out->z_ref_m = r.at("ref").at("z_ref_m").get<double>();
    out->tally = TallyOf(r.at("tally"));
    if (j->at("trace_m").size() != static_cast<size_t>(pixels) || j->at("retrace_m").size() != static_cast<size_t>(pixels)) return false;
    for (const char* d : kDirNames)
      for (scan::Channel c : kOtherChannels)
        if (r.at("rows").at(d).at(scan::ChannelName(c)).size() != static_cast<size_t>(pixels)) return false;
  } catch (const std::exception&) {
    return false;
  }
  return true;
}

}  // namespace

Json ResumeState(const scan::ImageAssembler& img, int line, int attempt, double vz_ref_V, double z_ref_m) {
  Json rows = Json::object();
  for (int d = 0; d < 2; ++d) {
    Json dir = Json::object();
    for (scan::Channel c : kOtherChannels) dir[scan::ChannelName(c)] = img.Row(static_cast<scan::Dir>(d), c, line);
    rows[kDirNames[d]] = std::move(dir);
  }
  return {{"attempt", attempt}, {"ref", {{"vz_ref_V", vz_ref_V}, {"z_ref_m", z_ref_m}}}, {"tally", TallyJson(img.tally())}, {"rows", rows}};
}

Status ResumePoint::RestoreInto(scan::ImageAssembler* img) const {
  for (int l = 0; l < from_line; ++l) {
    auto j = ParseJsonText(rows[l], kFileJsonLimits, "line");
    if (!j.ok()) return j.status();
    try {
      const Json& r = (*j)["resume"]["rows"];
      for (int d = 0; d < 2; ++d) {
        const auto dir = static_cast<scan::Dir>(d);
        AFM_RETURN_IF_ERROR(img->RestoreRow(dir, scan::kHeightVz, l, (*j)[d == 0 ? "trace_m" : "retrace_m"].get<std::vector<double>>()));
        for (scan::Channel c : kOtherChannels)
          AFM_RETURN_IF_ERROR(img->RestoreRow(dir, c, l, r.at(kDirNames[d]).at(scan::ChannelName(c)).get<std::vector<double>>()));
      }
    } catch (const std::exception& ex) {
      return Status::InvalidArgument("persisted line " + std::to_string(l) + ": " + ex.what());
    }
  }
  img->Restore(tally);
  return Status::Ok();
}

Json ResumePoint::Seam(int attempt) const {
  Json by = Json::array();
  for (int l = 0; l < from_line; ++l) {
    if (by.empty() || by.back()[0].get<int>() != scanned_by[l])
      by.push_back({scanned_by[l], l, l});
    else
      by.back()[2] = l;
  }
  by.push_back({attempt, from_line, lines - 1});
  return {{"from_line", from_line},
          {"lines", lines},
          {"lines_from_attempt", from_attempt},
          {"scanned_by", by},
          {"note", "lines " + std::to_string(from_line) + " to " + std::to_string(lines - 1) + " were scanned by attempt " +
                       std::to_string(attempt) + " after a new engage at the start of line " + std::to_string(from_line) +
                       " (heights referenced to the first raster's Vz_ref; the creep, drift and noise state start anew there)"}};
}

std::optional<ResumePoint> FindResumePoint(Store* store, const std::string& id, int attempt, int lines) {
  std::optional<ResumePoint> best;
  int pixels = -1;
  for (int a = attempt - 1; a >= 1; --a) {
    std::istringstream in(store->Lines(id, a));
    ResumePoint p;
    p.from_attempt = a;
    p.lines = lines;
    for (std::string row; std::getline(in, row);) {
      ParsedRow r;
      auto j = ParseJsonText(row, kFileJsonLimits, "line");
      if (pixels < 0 && j.ok() && j->is_object() && j->contains("trace_m") && (*j)["trace_m"].is_array())
        pixels = static_cast<int>((*j)["trace_m"].size());
      if (!ParseRow(j, pixels, &r) || r.line != p.from_line || r.line >= lines) break;
      if (p.from_line == 0) {
        p.vz_ref_V = r.vz_ref_V;
        p.z_ref_m = r.z_ref_m;
      }
      p.tally = r.tally;
      p.rows.push_back(row);
      p.scanned_by.push_back(r.attempt);
      ++p.from_line;
    }
    if (p.from_line > 0 && (!best || p.from_line > best->from_line)) best = std::move(p);
  }
  if (best && best->from_line >= lines) {  // all finished, the result not written: the last line again
    best->from_line = lines - 1;
    best->rows.resize(lines - 1);
    best->scanned_by.resize(lines - 1);
    if (best->from_line == 0) return std::nullopt;
    auto j = ParseJsonText(best->rows.back(), kFileJsonLimits, "line");
    best->tally = TallyOf((*j)["resume"]["tally"]);  // read above
  }
  return best;
}

std::optional<ResumePoint> ResumePointOf(const scan::Job& job, Store* store, const std::string& id, int attempt) {
  if (job.interruption != "resume") return std::nullopt;
  return FindResumePoint(store, id, attempt, job.scan.lines);
}

}  // namespace afm::jobs
