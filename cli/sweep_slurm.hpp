// The slurm engine of `afm sweep` (issue 15): the pending points of a sweep run as one Slurm job
// array (`sbatch --array`), one point per task, each task an ordinary `afm sim` of the point's
// point-job.json into its folder; results gathered when the array has ended; failed points go
// into a new array, up to `retries` times.
//
// Files, under the sweep folder OUT (absolute; it and the afm executable must be on a file system
// every node of the cluster sees, at the same path):
//   OUT/slurm/task.sh              the batch script (one task: one point)
//   OUT/slurm/attempt-K.points     the point indices of attempt K, one per line (task i: line i+1)
//   OUT/slurm/array.json           afm-sweep-slurm/1 {"job_id", "attempt", "points": [...]}: the
//                                  array in flight; read by a resumed sweep (which waits for it
//                                  instead of submitting again) and by `afm sweep cancel OUT`
//   OUT/slurm/task-<job>_<task>.out  Slurm's output of each task
//   OUT/points/pNNNNN/task.json    written by the task at its end: {"exit_code", "t0_s", "t1_s"
//                                  (Unix time, s), "host", "job_id", "task"}
// The Slurm commands (sbatch, squeue, scancel) are found on PATH and read SLURM_CONF like any
// Slurm client.
#pragma once
#include <signal.h>

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::cli {

struct SlurmOptions {
  std::string partition;  // empty: the cluster's default partition
  int time_min = 0;       // each task's time limit, min (0: the partition's)
  int mem_mb = 0;         // each task's memory, MB (0: the partition's default)
  int max_parallel = 0;   // tasks at once (sbatch --array=...%N; 0: as many as the cluster runs)
  int retries = 1;        // new arrays for the points that failed
  std::string afm_bin;    // absolute path of the afm executable the tasks run
};

// What became of one point: ok when its task exited 0 and wrote summary.json; wall_s its
// task's run time; slurm {"job_id", "task", "host", "attempt"}.
struct SlurmOutcome {
  bool ok = false;
  double wall_s = 0;
  Json slurm;
  std::string reason;  // why not ok
};

// Runs `pending` (point indices whose OUT/points/pNNNNN/point-job.json is written) and returns
// each one's outcome. progress(finished, total) is called about once a second. interrupted set
// (SIGINT): returns Cancelled at once, the array left running (the same `afm sweep` gathers it;
// `afm sweep cancel OUT` cancels it). Errors: sbatch refused (its message), a folder that cannot
// be written.
Result<std::map<size_t, SlurmOutcome>> RunSlurmArray(const std::string& out, const std::vector<size_t>& pending, const SlurmOptions& o,
                                                     const volatile sig_atomic_t* interrupted,
                                                     const std::function<void(size_t, size_t)>& progress);

// `afm sweep cancel OUT`: scancel of the array in OUT/slurm/array.json, marked "cancelled" first
// (the sweep waiting for it then retries none of its points). NotFound when there is none.
Status CancelSlurmArray(const std::string& out);

// The folder of point i of the sweep in OUT: OUT/points/pNNNNN (every engine).
std::string PointDir(const std::string& out, size_t i);

// Checks the engine's options: partition names of [A-Za-z0-9_.-], 1 to 64 characters; a sweep
// folder without characters a shell script cannot quote safely (' and control characters).
Status CheckSlurm(const std::string& out, const SlurmOptions& o);

}  // namespace afm::cli
