// The shared RouDi's record: contracts in roudi_lease.hpp.
#include "roudi_lease.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>

#include "afm/transport/shm.hpp"
#include "instrument.hpp"
#include "supervisor.hpp"

namespace afm::cli {
namespace {

// An exclusive flock of <record>.lock for the scope (blocking; released on close and on exit).
class RecordLock {
 public:
  RecordLock() : fd_(open((RoudiRecordPath() + ".lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0600)) {
    if (fd_ >= 0)
      while (flock(fd_, LOCK_EX) != 0 && errno == EINTR) {}
  }
  ~RecordLock() {
    if (fd_ >= 0) close(fd_);
  }
  RecordLock(const RecordLock&) = delete;
  RecordLock& operator=(const RecordLock&) = delete;

 private:
  int fd_;
};

bool Trusted(const std::string& path) {
  struct stat st {};
  if (lstat(path.c_str(), &st) != 0) return false;
  return st.st_uid == geteuid() && S_ISREG(st.st_mode) && (st.st_mode & (S_IWGRP | S_IWOTH)) == 0;
}

Json Load() {
  const std::string p = RoudiRecordPath();
  Json r;
  if (!Trusted(p) || !ReadState(p, &r) || !r.is_object()) return Json::object();
  return r;
}

void Store(Json r) {
  r["schema"] = "afm-roudi/1";
  if (auto s = WriteState(RoudiRecordPath(), r); !s.ok()) std::fprintf(stderr, "afm: %s\n", s.message().c_str());
  chmod(RoudiRecordPath().c_str(), 0600);
}

// Drops the users whose supervisor is gone.
void Prune(Json* r) {
  Json users = Json::object();
  const Json had = r->value("users", Json::object());
  if (!had.is_object()) return void((*r)["users"] = users);
  for (const auto& [name, pid] : had.items())
    if (pid.is_number_integer() && ProcessAlive(pid.get<int>())) users[name] = pid;
  (*r)["users"] = users;
}

bool Alive(const Json& r) {
  const int pid = r.value("pid", 0);
  return pid > 0 && ProcessAlive(pid) && transport::RoudiRunning();
}

}  // namespace

std::string RoudiRecordPath() {
  const char* e = std::getenv("AFM_ROUDI_RECORD");
  return e != nullptr && *e != '\0' ? e : "/tmp/afm-roudi.json";
}

Json ReadRoudiRecord() {
  RecordLock l;
  return Load();
}

bool RoudiIsShared() {
  RecordLock l;
  return Alive(Load());
}

Result<RoudiAttach> AcquireRoudi(const std::string& instrument, pid_t supervisor, const std::function<Result<pid_t>()>& start) {
  RecordLock l;
  Json r = Load();
  Prune(&r);
  RoudiAttach a;
  a.generation = r.value("generation", 0);
  if (Alive(r)) {
    r["users"][instrument] = static_cast<int>(supervisor);
    Store(r);
    a.pid = r.value("pid", 0);
    return a;
  }
  if (transport::RoudiRunning())
    return Status::FailedPrecondition(
        "a RouDi that no instrument of this user started is running on this machine (only one can run); stop it first");
  auto pid = start();
  if (!pid.ok()) return pid.status();
  a.pid = *pid;
  a.started = true;
  a.generation += 1;
  r["pid"] = static_cast<int>(a.pid);
  r["generation"] = a.generation;
  r["users"] = Json{{instrument, static_cast<int>(supervisor)}};
  Store(r);
  return a;
}

bool ReleaseRoudi(const std::string& instrument, pid_t roudi, const std::function<void()>& stop) {
  RecordLock l;
  Json r = Load();
  const bool recorded = r.value("pid", 0) == static_cast<int>(roudi);  // else only this instrument knew it
  if (recorded) {
    Prune(&r);
    r["users"].erase(instrument);
    if (!r["users"].empty()) {
      Store(r);
      return false;
    }
  }
  stop();
  if (recorded) std::remove(RoudiRecordPath().c_str());
  return true;
}

}  // namespace afm::cli
