// Real-time options of a loop thread: contracts in afm/core/realtime.hpp.
#include "afm/core/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <sstream>

namespace afm {
namespace {

thread_local bool t_fifo = false;

int Cpus() {
  const long n = sysconf(_SC_NPROCESSORS_CONF);
  return n > 0 ? static_cast<int>(n) : 1;
}

bool WholeNumber(const std::string& s, int lo, int hi, int* v) {
  if (s.empty() || s.size() > 6) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  *v = std::stoi(s);
  return *v >= lo && *v <= hi;
}

}  // namespace

Status RealtimeOptions::Validate(const std::string& field) const {
  if (fifo_priority != 0 && (fifo_priority < 1 || fifo_priority > 98))
    return Status::InvalidArgument(field + ": fifo=" + std::to_string(fifo_priority) + " out of range [1, 98]");
  if (cpu != -1 && (cpu < 0 || cpu >= Cpus()))
    return Status::InvalidArgument(field + ": cpu=" + std::to_string(cpu) + " out of range [0, " + std::to_string(Cpus() - 1) + "]");
  return Status::Ok();
}

Result<RealtimeOptions> RealtimeOptions::Parse(const std::string& spec, const std::string& field) {
  RealtimeOptions o;
  if (spec.empty() || spec == "off") return o;
  if (spec.size() > 200) return Status::InvalidArgument(field + ": longer than 200 characters");
  std::stringstream ss(spec);
  for (std::string item; std::getline(ss, item, ',');) {
    const std::string key = item.substr(0, item.find('=')),
                      val = item.find('=') == std::string::npos ? "" : item.substr(item.find('=') + 1);
    if (key == "fifo") {
      if (!WholeNumber(val, 1, 98, &o.fifo_priority))
        return Status::InvalidArgument(field + ": fifo='" + val.substr(0, 20) + "' (allowed a whole number in [1, 98])");
    } else if (key == "cpu") {
      if (!WholeNumber(val, 0, Cpus() - 1, &o.cpu))
        return Status::InvalidArgument(field + ": cpu='" + val.substr(0, 20) + "' (allowed a whole number in [0, " +
                                       std::to_string(Cpus() - 1) + "])");
    } else if (key == "mlock" && item == "mlock") {
      o.lock_memory = true;
    } else {
      return Status::InvalidArgument(field + ": '" + item.substr(0, 40) + "' unknown (allowed fifo=P, cpu=C, mlock, or off)");
    }
  }
  return o;
}

std::string RealtimeOptions::ToString() const {
  if (!enabled()) return "off";
  std::string s;
  auto add = [&](const std::string& p) { s += (s.empty() ? "" : ",") + p; };
  if (fifo_priority > 0) add("fifo=" + std::to_string(fifo_priority));
  if (cpu >= 0) add("cpu=" + std::to_string(cpu));
  if (lock_memory) add("mlock");
  return s;
}

std::vector<std::string> ApplyRealtime(const RealtimeOptions& o) {
  std::vector<std::string> w;
  if (o.lock_memory && mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
    w.push_back(std::string("mlock refused (") + std::strerror(errno) + "; RLIMIT_MEMLOCK or CAP_IPC_LOCK): memory may page");
  if (o.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(o.cpu, &set);
    if (const int e = pthread_setaffinity_np(pthread_self(), sizeof set, &set); e != 0)
      w.push_back("cpu=" + std::to_string(o.cpu) + " refused (" + std::strerror(e) + "): the thread runs on any CPU");
  }
  if (o.fifo_priority > 0) {
    sched_param p{};
    p.sched_priority = o.fifo_priority;
    if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p); e != 0)
      w.push_back("fifo=" + std::to_string(o.fifo_priority) + " refused (" + std::strerror(e) +
                  "; needs CAP_SYS_NICE or an RLIMIT_RTPRIO): the normal scheduler");
    else
      t_fifo = true;
  }
  return w;
}

bool InRealtimeThread() noexcept { return t_fifo; }

void ReleaseRealtime() {
  t_fifo = false;
  sched_param p{};
  p.sched_priority = 0;
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &p);
  cpu_set_t set;
  CPU_ZERO(&set);
  for (int c = 0; c < Cpus() && c < CPU_SETSIZE; ++c) CPU_SET(c, &set);
  pthread_setaffinity_np(pthread_self(), sizeof set, &set);  // the kernel keeps those of the process's set
}

}  // namespace afm
