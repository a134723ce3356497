// afm-shm-probe INSTRUMENT SECONDS [listen]: a process that tries the instrument's sample plane as whoever
// runs it (tests/system/security_test.cpp runs it as another user). It connects to RouDi,
// subscribes {"AFM", INSTRUMENT, "SensorFrame"} and offers {"AFM", INSTRUMENT, "ActuatorFrame"},
// loaning and publishing one answer per frame it gets (not with `listen`), for SECONDS, and prints
// one JSON line:
//   {"registered": bool, "received": frames, "published": answers, "loan_errors": n, "why": "..."}
// iceoryx may also end the process when it cannot map a segment (exit code != 0, no line).
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "afm/frames.hpp"
#include "iceoryx_posh/popo/publisher.hpp"
#include "iceoryx_posh/popo/subscriber.hpp"
#include "iceoryx_posh/runtime/posh_runtime.hpp"

int main(int argc, char** argv) {
  if (argc != 3 && argc != 4) {
    std::fprintf(stderr, "usage: afm-shm-probe INSTRUMENT SECONDS [listen]\n");
    return 2;
  }
  const bool answer = argc == 3;
  const std::string instrument = argv[1];
  const double seconds = std::atof(argv[2]);
  const int fd = socket(AF_UNIX, SOCK_DGRAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof(addr.sun_path), "/tmp/roudi");
  const bool reachable = connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
  close(fd);
  if (!reachable) {
    std::printf("{\"registered\": false, \"received\": 0, \"published\": 0, \"loan_errors\": 0, \"why\": \"cannot connect to RouDi\"}\n");
    return 0;
  }
  iox::runtime::PoshRuntime::initRuntime(
      iox::RuntimeName_t(iox::cxx::TruncateToCapacity, ("afm-shm-probe-" + std::to_string(getpid())).c_str()));
  auto sd = [&](const char* ev) {
    return iox::capro::ServiceDescription{iox::capro::IdString_t(iox::cxx::TruncateToCapacity, "AFM"),
                                          iox::capro::IdString_t(iox::cxx::TruncateToCapacity, instrument.c_str()),
                                          iox::capro::IdString_t(iox::cxx::TruncateToCapacity, ev)};
  };
  iox::popo::Subscriber<afm::frames::SensorFrame> sub(sd("SensorFrame"));
  iox::popo::Publisher<afm::frames::ActuatorFrame> pub(sd("ActuatorFrame"));
  unsigned long long received = 0, published = 0, loan_errors = 0;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
    auto r = sub.take();
    if (r.has_error()) {
      usleep(100);
      continue;
    }
    ++received;
    if (!answer) continue;
    auto loan = pub.loan();
    if (loan.has_error()) {
      ++loan_errors;
      continue;
    }
    loan.value()->seq = r.value()->seq;
    loan.value()->vz_V = 10.0;  // a hostile answer: full extension
    loan.value().publish();
    ++published;
  }
  std::printf("{\"registered\": true, \"received\": %llu, \"published\": %llu, \"loan_errors\": %llu, \"why\": \"\"}\n", received,
              published, loan_errors);
  return 0;
}
