// The slurm engine of `afm sweep`: contracts in sweep_slurm.hpp.
#include "sweep_slurm.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "instrument.hpp"

namespace afm::cli {
namespace {

namespace fs = std::filesystem;

struct Ran {
  int rc = -1;      // exit code; -1: could not start or killed
  std::string out;  // stdout and stderr together
};

// argv[0] from PATH, stdin /dev/null, output captured (at most 1 MiB kept).
Ran RunCapture(const std::vector<std::string>& argv) {
  Ran r;
  int p[2];
  if (pipe(p) != 0) return r;
  const pid_t pid = fork();
  if (pid < 0) {
    close(p[0]), close(p[1]);
    return r;
  }
  if (pid == 0) {
    dup2(p[1], 1);
    dup2(p[1], 2);
    close(p[0]), close(p[1]);
    const int nul = open("/dev/null", O_RDONLY);
    if (nul >= 0) dup2(nul, 0), close(nul);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execvp(args[0], args.data());
    std::fprintf(stderr, "%s: not found on PATH (install Slurm's client commands)\n", argv[0].c_str());
    _exit(127);
  }
  close(p[1]);
  char buf[4096];
  for (ssize_t k; (k = read(p[0], buf, sizeof buf)) != 0;) {
    if (k < 0) {
      if (errno == EINTR) continue;
      break;
    }
    if (r.out.size() < (1u << 20)) r.out.append(buf, static_cast<size_t>(k));
  }
  close(p[0]);
  int st = 0;
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {}
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::string Trim(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  size_t k = 0;
  while (k < s.size() && std::isspace(static_cast<unsigned char>(s[k]))) ++k;
  return s.substr(k);
}

// One task: line SLURM_ARRAY_TASK_ID + 1 of the attempt's list ($1) names the point.
std::string TaskScript(const std::string& out, const std::string& afm_bin) {
  return "#!/bin/sh\n"
         "# Written by afm sweep (engine slurm, cli/sweep_slurm.hpp): one array task runs one point.\n"
         "# $1: the attempt's list of point indices (task i: line i+1).\n"
         "line=$((SLURM_ARRAY_TASK_ID + 1))\n"
         "idx=$(sed -n \"${line}p\" \"$1\")\n"
         "[ -n \"$idx\" ] || { echo \"afm sweep task: no point on line $line of $1\" >&2; exit 2; }\n"
         "dir='" +
         out +
         "/points/p'$(printf %05d \"$idx\")\n"
         "t0=$(date +%s.%N)\n"
         "'" +
         afm_bin +
         "' sim --job \"$dir/point-job.json\" --out \"$dir\" > \"$dir/sim.log\" 2>&1\n"
         "rc=$?\n"
         "t1=$(date +%s.%N)\n"
         "printf '{\"exit_code\": %d, \"t0_s\": %s, \"t1_s\": %s, \"host\": \"%s\", \"job_id\": \"%s\", \"task\": %d}\\n' \\\n"
         "  \"$rc\" \"$t0\" \"$t1\" \"$(hostname)\" \"${SLURM_ARRAY_JOB_ID:-}\" \"$SLURM_ARRAY_TASK_ID\" > \"$dir/task.json.part\" &&\n"
         "  mv \"$dir/task.json.part\" \"$dir/task.json\"\n"
         "exit \"$rc\"\n";
}

bool WriteFile(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  f.close();
  return static_cast<bool>(f);
}

// True while squeue lists a task of the array; *err set when squeue itself failed for another
// reason than the job being unknown (it ended and left the controller's memory).
bool ArrayQueued(const std::string& job_id, std::string* err) {
  const Ran r = RunCapture({"squeue", "-h", "-j", job_id, "-o", "%i"});
  err->clear();
  if (r.rc == 0) return !Trim(r.out).empty();
  if (r.out.find("Invalid job id") != std::string::npos) return false;
  *err = Trim(r.out).substr(0, 300);
  return true;
}

}  // namespace

std::string PointDir(const std::string& out, size_t i) {
  char b[32];
  std::snprintf(b, sizeof b, "/points/p%05zu", i);
  return out + b;
}

Status CheckSlurm(const std::string& out, const SlurmOptions& o) {
  if (o.partition.size() > 64) return Status::InvalidArgument("--partition: at most 64 characters");
  for (char c : o.partition)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '.' && c != '-')
      return Status::InvalidArgument("--partition: '" + o.partition.substr(0, 64) + "' is not a partition name (A-Z a-z 0-9 _ . -)");
  for (const std::string* s : {&out, &o.afm_bin})
    for (char c : *s)
      if (c == '\'' || static_cast<unsigned char>(c) < 0x20)
        return Status::InvalidArgument("engine slurm: the path '" + s->substr(0, 200) +
                                       "' holds a quote or a control character (the task script cannot name it)");
  return Status::Ok();
}

Result<std::map<size_t, SlurmOutcome>> RunSlurmArray(const std::string& out, const std::vector<size_t>& pending, const SlurmOptions& o,
                                                     const volatile sig_atomic_t* interrupted,
                                                     const std::function<void(size_t, size_t)>& progress) {
  AFM_RETURN_IF_ERROR(CheckSlurm(out, o));
  const std::string sdir = out + "/slurm";
  std::error_code ec;
  fs::create_directories(sdir, ec);
  if (!WriteFile(sdir + "/task.sh", TaskScript(out, o.afm_bin))) return Status::Io("cannot write " + sdir + "/task.sh");
  fs::permissions(sdir + "/task.sh", fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec, ec);
  std::map<size_t, SlurmOutcome> result;
  std::vector<size_t> todo = pending;
  int attempt = 0;
  std::string job_id;
  // A resumed sweep: the array of an earlier run still in the queue with the same points is
  // waited for, not submitted again.
  if (auto prev = ReadJsonFile(sdir + "/array.json"); prev.ok() && prev->is_object()) {
    std::string err;
    const std::string id = prev->value("job_id", std::string());
    std::vector<size_t> pts;
    if (prev->contains("points") && (*prev)["points"].is_array())
      for (const auto& v : (*prev)["points"])
        if (v.is_number_unsigned()) pts.push_back(v.get<size_t>());
    attempt = prev->value("attempt", 0);
    if (!id.empty() && !prev->value("cancelled", false) && pts == todo && ArrayQueued(id, &err) && err.empty()) job_id = id;
  }
  for (;;) {
    if (job_id.empty()) {
      ++attempt;
      std::string list;
      for (size_t i : todo) {
        list += std::to_string(i) + "\n";
        fs::remove(PointDir(out, i) + "/task.json", ec);
      }
      const std::string plist = sdir + "/attempt-" + std::to_string(attempt) + ".points";
      if (!WriteFile(plist, list)) return Status::Io("cannot write " + plist);
      std::vector<std::string> cmd = {"sbatch", "--parsable", "--job-name=afm-sweep", "--output=" + sdir + "/task-%A_%a.out",
                                      "--cpus-per-task=1"};
      std::string range = "--array=0-" + std::to_string(todo.size() - 1);
      if (o.max_parallel > 0) range += "%" + std::to_string(o.max_parallel);
      cmd.push_back(range);
      if (!o.partition.empty()) cmd.push_back("--partition=" + o.partition);
      if (o.time_min > 0) cmd.push_back("--time=" + std::to_string(o.time_min));
      if (o.mem_mb > 0) cmd.push_back("--mem=" + std::to_string(o.mem_mb) + "M");
      cmd.push_back(sdir + "/task.sh");
      cmd.push_back(plist);
      const Ran r = RunCapture(cmd);
      const std::string got = Trim(r.out);
      job_id = got.substr(0, got.find(';'));  // "<job id>[;<cluster>]"
      bool numeric = !job_id.empty() && job_id.size() < 20;
      for (char c : job_id) numeric = numeric && std::isdigit(static_cast<unsigned char>(c));
      if (r.rc != 0 || !numeric) return Status::Unavailable("sbatch refused the array: " + got.substr(0, 500));
      Json arr = {{"schema", "afm-sweep-slurm/1"}, {"job_id", job_id}, {"attempt", attempt}, {"points", todo}};
      if (!WriteFile(sdir + "/array.json", arr.dump(2) + "\n")) return Status::Io("cannot write " + sdir + "/array.json");
    }
    // Wait for the array's end (squeue empty); the tasks' task.json files are the progress.
    double last = 0, failing_since = -1;
    for (;;) {
      if (*interrupted) return Status::Cancelled("interrupted; the Slurm array " + job_id + " keeps running");
      std::string err;
      const bool queued = ArrayQueued(job_id, &err);
      if (!err.empty()) {
        if (failing_since < 0) failing_since = Now();
        if (Now() - failing_since > 120) return Status::Unavailable("squeue failed for 2 min: " + err);
      } else {
        failing_since = -1;
        if (!queued) break;
      }
      if (Now() - last >= 1.0) {
        size_t finished = result.size();
        for (size_t i : todo) finished += fs::exists(PointDir(out, i) + "/task.json") ? 1 : 0;
        progress(finished, pending.size());
        last = Now();
      }
      SleepMs(300);
    }
    std::vector<size_t> failed;
    for (size_t i : todo) {
      SlurmOutcome oc;
      const std::string dir = PointDir(out, i);
      auto t = ReadJsonFile(dir + "/task.json");
      oc.slurm = {{"job_id", job_id}, {"attempt", attempt}};
      if (!t.ok() || !t->is_object()) {
        oc.reason = "its task did not finish (killed, over its time limit or a node failure: see " + sdir + "/task-" + job_id + "_*.out)";
      } else {
        const int rc = t->value("exit_code", -1);
        oc.wall_s = t->value("t1_s", 0.0) - t->value("t0_s", 0.0);
        oc.slurm["task"] = t->value("task", -1);
        oc.slurm["host"] = t->value("host", std::string());
        oc.ok = rc == 0 && fs::exists(dir + "/summary.json");
        if (!oc.ok) oc.reason = "afm sim exited " + std::to_string(rc) + " (see its sim.log)";
      }
      result[i] = oc;
      if (!oc.ok) failed.push_back(i);
    }
    // `afm sweep cancel` marked the array: its unfinished points stay failed, none retried.
    auto now = ReadJsonFile(sdir + "/array.json");
    const bool cancelled = now.ok() && now->is_object() && now->value("cancelled", false);
    if (cancelled)
      for (size_t i : failed) result[i].reason = "cancelled (afm sweep cancel) before it finished";
    fs::remove(sdir + "/array.json", ec);
    if (cancelled || failed.empty() || attempt > o.retries) break;
    todo = failed;
    job_id.clear();
  }
  progress(pending.size(), pending.size());
  return result;
}

Status CancelSlurmArray(const std::string& out) {
  auto a = ReadJsonFile(out + "/slurm/array.json");
  if (!a.ok() || !a->is_object() || a->value("job_id", std::string()).empty())
    return Status::NotFound("no Slurm array in flight for " + out + " (" + out + "/slurm/array.json)");
  const std::string id = a->value("job_id", std::string());
  for (char c : id)
    if (!std::isdigit(static_cast<unsigned char>(c)))
      return Status::InvalidArgument(out + "/slurm/array.json: job_id is not a Slurm job id");
  (*a)["cancelled"] = true;  // before scancel: the waiting sweep must not retry what ends now
  if (!WriteFile(out + "/slurm/array.json", a->dump(2) + "\n")) return Status::Io("cannot write " + out + "/slurm/array.json");
  const Ran r = RunCapture({"scancel", id});
  if (r.rc != 0) return Status::Unavailable("scancel " + id + ": " + Trim(r.out).substr(0, 300));
  return Status::Ok();
}

}  // namespace afm::cli
