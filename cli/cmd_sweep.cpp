// `afm sweep SWEEP.json [--out DIR] [--jobs N] [--engine local|instrument|slurm]`: the points of a
// sweep (afm/scan/sweep.hpp) run as `afm sim` processes (engine local), as jobs submitted with `afm
// submit --wait` to running instruments (engine instrument), at most N at a time, or as the tasks
// of a Slurm job array (engine slurm, sweep_slurm.hpp), each in DIR/points/pNNNNN/ with
// its point-job.json; a point whose point.json says done for the same job is skipped (an interrupted
// sweep resumes); the table DIR/sweep.csv + sweep.json (the point's parameters, status and
// figures) and DIR/sweep.svg (each figure against the first axis) gathered at the end. Each point
// is an ordinary `afm sim` run, so its files are those of running it alone.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <thread>

#include "afm/core/json.hpp"
#include "afm/core/plot.hpp"
#include "afm/scan/sweep.hpp"
#include "command.hpp"
#include "instrument.hpp"
#include "sweep_slurm.hpp"

namespace {

namespace fs = std::filesystem;
using afm::Json;

volatile sig_atomic_t g_interrupted = 0;
void OnInt(int) { g_interrupted = 1; }

using afm::cli::PointDir;

bool Done(const std::string& dir, const Json& job) {
  auto pj = afm::ReadJsonFile(dir + "/point.json");
  return pj.ok() && pj->value("status", std::string()) == "done" && pj->contains("job") && (*pj)["job"] == job &&
         fs::exists(dir + "/summary.json");
}

// "sw-<16 hex of FNV-1a over the point's job>-p<index>": at most 63 characters of afm-scan's set.
std::string PointJobId(const afm::scan::SweepPoint& p) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : p.job.dump()) h = (h ^ c) * 1099511628211ull;
  char b[64];
  std::snprintf(b, sizeof b, "sw-%016llx-p%zu", static_cast<unsigned long long>(h), p.index);
  return b;
}

std::string Csv(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string Eta(double s) {
  char b[32];
  if (!std::isfinite(s) || s < 0) return "?";
  std::snprintf(b, sizeof b, "%d:%02d", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  return b;
}

int Sweep(const std::vector<std::string>& argv) {
  afm::cli::Args a("sweep", "SWEEP.json [--out DIR] [--jobs N] [--engine local|instrument|slurm] [--quiet] | cancel DIR");
  a.opt("out", "", "the sweep's folder (default out/sweeps/<name of SWEEP.json>)")
      .opt("engine", "local",
           "local (a pool of afm sim processes) | instrument (jobs submitted to running instruments over DDS) | slurm (a Slurm job "
           "array, one point per task)")
      .opt("instruments", "", "engine instrument: comma-separated instrument names, points dealt round-robin (default $AFM_INSTRUMENT)")
      .opt("jobs", "0", "points run at once, [0, 256] (0: local one per core, instrument one per instrument, slurm no limit)")
      .opt("partition", "", "engine slurm: the partition (default the cluster's)")
      .opt("time-min", "0", "engine slurm: each task's time limit, min, [0, 525600] (0: the partition's)")
      .opt("mem-mb", "0", "engine slurm: each task's memory, MB, [0, 4194304] (0: the partition's default)")
      .opt("retries", "1", "engine slurm: new arrays for failed points, [0, 10]")
      .flag("quiet", "no progress line");
  if (!a.parse(argv)) return a.exit_code();
  if (a.positional().size() == 2 && a.positional()[0] == "cancel") {
    const auto st = afm::cli::CancelSlurmArray(fs::absolute(a.positional()[1]).lexically_normal().string());
    if (!st.ok()) {
      std::cerr << "afm sweep cancel: " << st.message() << "\n";
      return st.code() == afm::StatusCode::kNotFound ? 1 : 2;
    }
    std::printf("afm sweep cancel: cancelled the Slurm array of %s\n", a.positional()[1].c_str());
    return 0;
  }
  if (a.positional().size() != 1) {
    std::cerr << "afm sweep: expected one sweep file (schema afm-sweep/1; see --help and afm/scan/sweep.hpp), or cancel DIR\n";
    return 2;
  }
  double jobs_d = 0, time_min = 0, mem_mb = 0, retries = 1;
  if (!a.number_ok("jobs", jobs_d, 0, 256) || !a.number_ok("time-min", time_min, 0, 525600) || !a.number_ok("mem-mb", mem_mb, 0, 4194304) ||
      !a.number_ok("retries", retries, 0, 10))
    return 2;
  const std::string engine = a.get("engine");
  if (engine != "local" && engine != "instrument" && engine != "slurm") {
    std::cerr << "afm sweep: --engine: '" << engine << "' unknown (allowed local, instrument, slurm)\n";
    return 2;
  }
  std::vector<std::string> instruments;
  if (engine == "instrument") {
    std::string list = a.get("instruments");
    if (list.empty()) list = std::getenv("AFM_INSTRUMENT") != nullptr ? std::getenv("AFM_INSTRUMENT") : "afm";
    std::stringstream ss(list);
    for (std::string item; std::getline(ss, item, ',');) {
      bool ok = !item.empty() && item.size() <= 32;
      for (char ch : item) ok = ok && (std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-');
      if (!ok) {
        std::cerr << "afm sweep: --instruments: '" << item.substr(0, 40) << "' is not an instrument name (1 to 32 of A-Z a-z 0-9 _ -)\n";
        return 2;
      }
      instruments.push_back(item);
    }
    if (instruments.empty() || instruments.size() > 64) {
      std::cerr << "afm sweep: --instruments: 1 to 64 names\n";
      return 2;
    }
  }
  int jobs = static_cast<int>(jobs_d);
  if (jobs == 0 && engine != "slurm")
    jobs = engine == "local" ? std::max(1u, std::thread::hardware_concurrency()) : static_cast<int>(instruments.size());
  auto sweep = afm::scan::Sweep::Load(a.positional()[0]);
  if (!sweep.ok()) {
    std::cerr << "afm sweep: refused: " << sweep.message() << "\n";
    return 2;
  }
  auto points = sweep->Points();
  if (!points.ok()) {
    std::cerr << "afm sweep: refused: " << points.message() << "\n";
    return 2;
  }
  std::string out = a.get("out").empty() ? "out/sweeps/" + fs::path(a.positional()[0]).stem().string() : a.get("out");
  const std::string afm_bin = afm::cli::ExeDir() + "/afm";
  afm::cli::SlurmOptions so;
  if (engine == "slurm") {  // the tasks run elsewhere: absolute paths
    out = fs::absolute(out).lexically_normal().string();
    so.partition = a.get("partition");
    so.time_min = static_cast<int>(time_min);
    so.mem_mb = static_cast<int>(mem_mb);
    so.retries = static_cast<int>(retries);
    so.max_parallel = jobs;
    so.afm_bin = afm_bin;
    if (const auto st = afm::cli::CheckSlurm(out, so); !st.ok()) {
      std::cerr << "afm sweep: " << st.message() << "\n";
      return 2;
    }
  }
  if (!afm::cli::EnsureDir(out + "/points")) return 1;
  const bool quiet = a.has("quiet");
  const size_t n = points->size();
  std::vector<std::string> status(n, "pending");
  std::vector<double> wall(n, 0);
  size_t skipped = 0;
  for (const auto& p : *points)
    if (Done(PointDir(out, p.index), p.job)) status[p.index] = "done", ++skipped;
  struct Running {
    size_t index;
    double t0;
  };
  std::map<pid_t, Running> running;
  signal(SIGINT, OnInt);
  signal(SIGTERM, OnInt);
  const double t_start = afm::cli::Now();
  size_t next = 0, finished = 0, failed = 0;
  double last_print = 0;
  auto progress = [&](bool force) {
    if (quiet || (!force && afm::cli::Now() - last_print < 1.0)) return;
    last_print = afm::cli::Now();
    const size_t to_run = n - skipped, left = to_run - finished;
    const double per = finished > 0 ? (afm::cli::Now() - t_start) / finished : NAN;
    std::fprintf(stderr, "\rafm sweep: %zu/%zu points (%zu running, %zu failed, %zu done before), ETA %s   ", finished, to_run,
                 running.size(), failed, skipped, Eta(per * left).c_str());
  };
  // The point's point.json: what became of it (extra: engine-specific fields).
  auto record = [&](const afm::scan::SweepPoint& p, bool ok, double wall_s, const Json& extra) {
    status[p.index] = ok ? "done" : "failed";
    wall[p.index] = wall_s;
    Json pj = {{"schema", "afm-sweep-point/1"}, {"index", p.index}, {"status", status[p.index]}, {"wall_s", wall_s}, {"job", p.job}};
    Json params = Json::object();
    for (size_t k = 0; k < sweep->axes.size(); ++k) params[sweep->axes[k].field] = p.params[k];
    pj["params"] = params;
    for (const auto& [k, v] : extra.items()) pj[k] = v;
    if (!ok) pj["log_tail"] = afm::cli::TailFile(PointDir(out, p.index) + "/sim.log", 5);
    std::ofstream(PointDir(out, p.index) + "/point.json") << pj.dump(2) << "\n";
    ++finished;
    failed += ok ? 0 : 1;
  };
  // A point about to run. Engine slurm: a task of an earlier run's array may still run it (a
  // resumed sweep waits for that array), so its log stays and its job file is written only when
  // it changed (never truncated under a reader).
  auto prepare = [&](const afm::scan::SweepPoint& p) {
    const std::string dir = PointDir(out, p.index), text = p.job.dump(2) + "\n";
    std::error_code ec;
    fs::create_directories(dir, ec);
    fs::remove(dir + "/point.json", ec);
    if (engine == "slurm") {
      std::ifstream in(dir + "/point-job.json");
      std::stringstream had;
      had << in.rdbuf();
      if (had.str() == text) return;
    } else {
      fs::remove(dir + "/sim.log", ec);
    }
    std::ofstream(dir + "/point-job.json") << text;
  };
  if (engine == "slurm") {
    std::vector<size_t> pending;
    for (const auto& p : *points)
      if (status[p.index] != "done") prepare(p), pending.push_back(p.index), status[p.index] = "running";
    if (!pending.empty()) {
      auto got = afm::cli::RunSlurmArray(out, pending, so, &g_interrupted, [&](size_t done, size_t total) {
        if (quiet) return;
        const double el = afm::cli::Now() - t_start;
        std::fprintf(stderr, "\rafm sweep: %zu/%zu points on Slurm (%zu done before), ETA %s   ", done, total, skipped,
                     Eta(done > 0 ? el / done * (total - done) : NAN).c_str());
      });
      if (!got.ok()) {
        if (!quiet) std::fprintf(stderr, "\n");
        if (got.status().code() == afm::StatusCode::kCancelled) {
          std::cerr << "afm sweep: " << got.message() << "; run the same command again to gather it, or afm sweep cancel " << out
                    << " to cancel it\n";
          return 130;
        }
        std::cerr << "afm sweep: " << got.message() << "\n";
        return 1;
      }
      for (const auto& [i, oc] : *got) {
        Json extra = {{"engine", "slurm"}, {"slurm", oc.slurm}};
        if (!oc.ok) extra["reason"] = oc.reason;
        record((*points)[i], oc.ok, oc.wall_s, extra);
      }
    }
  }
  while (!g_interrupted && engine != "slurm") {
    while (running.size() < static_cast<size_t>(jobs) && next < n) {
      const auto& p = (*points)[next++];
      if (status[p.index] == "done") continue;
      const std::string dir = PointDir(out, p.index);
      prepare(p);
      // local: afm sim; instrument: afm submit --wait to the point's instrument (round-robin), job
      // id from the point's job (a resubmission of the same point is the same job to afm-scan,
      // which answers with its state and result; a changed point is a new job).
      auto pid = engine == "local"
                     ? afm::cli::SpawnDetached({afm_bin, "sim", "--job", dir + "/point-job.json", "--out", dir}, dir + "/sim.log")
                     : afm::cli::SpawnDetached(
                           {afm_bin, "submit", dir + "/point-job.json", "--wait", "--quiet", "--id", PointJobId(p), "--out", dir},
                           dir + "/sim.log", {{"AFM_INSTRUMENT", instruments[p.index % instruments.size()]}});
      if (!pid.ok()) {
        std::cerr << "afm sweep: " << pid.message() << "\n";
        status[p.index] = "failed";
        ++failed, ++finished;
        continue;
      }
      running[*pid] = {p.index, afm::cli::Now()};
      status[p.index] = "running";
    }
    if (running.empty()) break;
    int st = 0;
    const pid_t pid = waitpid(-1, &st, 0);
    if (pid < 0) continue;  // EINTR (a signal): the loop checks g_interrupted
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const auto& p = (*points)[it->second.index];
    const double wall_s = afm::cli::Now() - it->second.t0;
    running.erase(it);
    record(p, WIFEXITED(st) && WEXITSTATUS(st) == 0, wall_s, Json::object());
    progress(false);
  }
  if (g_interrupted) {
    for (const auto& [pid, r] : running) kill(pid, SIGTERM);
    for (const auto& [pid, r] : running) waitpid(pid, nullptr, 0);
    if (!quiet) std::fprintf(stderr, "\n");
    std::cerr << "afm sweep: interrupted; " << finished << " point(s) finished this time; run the same command again to resume\n";
    return 130;
  }
  if (engine != "slurm") progress(true);
  if (!quiet) std::fprintf(stderr, "\n");
  // The table.
  std::ofstream csv(out + "/sweep.csv");
  csv << "point";
  for (const auto& ax : sweep->axes) csv << "," << Csv(ax.field);
  csv << ",status";
  for (const auto& f : sweep->figures) csv << "," << Csv(f);
  csv << "\n";
  Json rows = Json::array();
  std::vector<std::vector<double>> fig(sweep->figures.size(), std::vector<double>(n, NAN));
  for (const auto& p : *points) {
    const std::string dir = PointDir(out, p.index);
    Json summary;
    if (status[p.index] == "done") {
      auto s = afm::ReadJsonFile(dir + "/summary.json");
      if (s.ok()) summary = *s;
    }
    csv << p.index;
    Json row = {{"point", p.index}, {"dir", dir}, {"status", status[p.index]}};
    Json params = Json::object(), figs = Json::object();
    for (size_t k = 0; k < sweep->axes.size(); ++k) {
      csv << "," << Csv(afm::scan::SweepCell(p.params[k]));
      params[sweep->axes[k].field] = p.params[k];
    }
    csv << "," << status[p.index];
    for (size_t k = 0; k < sweep->figures.size(); ++k) {
      const double v = afm::scan::SweepFigure(summary, sweep->figures[k]);
      fig[k][p.index] = v;
      csv << ",";
      if (std::isfinite(v)) csv << afm::scan::SweepCell(Json(v));
      figs[sweep->figures[k]] = std::isfinite(v) ? Json(v) : Json();
    }
    csv << "\n";
    row["params"] = params;
    row["figures"] = figs;
    rows.push_back(row);
  }
  csv.close();
  Json table = {{"schema", "afm-sweep-table/1"}, {"engine", engine}, {"points", rows}, {"failed", failed}, {"skipped", skipped}};
  std::ofstream(out + "/sweep.json") << table.dump(2) << "\n";
  // Each figure against the first axis (when it is numeric); one series per value of the others.
  bool numeric = true;
  for (const auto& v : sweep->axes[0].values) numeric = numeric && v.is_number();
  if (numeric) {
    afm::Figure f;
    f.title = "afm sweep: " + fs::path(a.positional()[0]).filename().string();
    for (size_t k = 0; k < sweep->figures.size() && k < 8; ++k) {
      afm::Panel pn{.title = sweep->figures[k], .xlabel = sweep->axes[0].field, .ylabel = sweep->figures[k]};
      std::map<std::string, afm::Series> by;
      for (const auto& p : *points) {
        std::string key;
        for (size_t q = 1; q < sweep->axes.size(); ++q)
          key += (q > 1 ? ", " : "") + sweep->axes[q].field + " = " + afm::scan::SweepCell(p.params[q]);
        auto& s = by[key];
        s.label = key.empty() ? sweep->figures[k] : key;
        s.markers = true;
        if (std::isfinite(fig[k][p.index])) {
          s.x.push_back(p.params[0].get<double>());
          s.y.push_back(fig[k][p.index]);
        }
      }
      for (auto& [key, s] : by)
        if (!s.x.empty()) pn.series.push_back(s);
      if (!pn.series.empty()) f.panels.push_back(pn);
    }
    if (!f.panels.empty()) {
      auto st = afm::WriteSvg(out + "/sweep.svg", f);
      if (!st.ok()) std::cerr << "afm sweep: " << st.message() << "\n";
    }
  }
  std::printf("afm sweep: %zu points: %zu run now, %zu done before, %zu failed; table %s/sweep.csv (.json, .svg)\n", n, finished, skipped,
              failed, out.c_str());
  return failed > 0 ? 1 : 0;
}

}  // namespace

AFM_COMMAND("sweep", "run a sweep of scan jobs (afm-sweep/1: a base job and axes) on a pool of afm sim processes; resumes", Sweep);
