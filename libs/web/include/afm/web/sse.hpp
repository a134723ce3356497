// Server-sent events (text/event-stream; cpp-httplib 0.11 has no WebSocket): their encoding and
// the hub the instrument's side publishes into and each open /api/events stream reads from.
#pragma once
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

namespace afm::web {

struct Event {
  uint64_t id = 0;    // increasing from 1 per hub
  std::string name;   // "status", "line", "heartbeat", "result", "jobs"
  std::string data;   // JSON text
  std::string owner;  // a DDS identity name: only its sessions (and operators) get the event; empty: all
};

// "id: N\nevent: NAME\ndata: ...\n\n": one data line per line of data (a CR or LF inside data
// starts a new data line, so no payload can end the event early or forge a field); the name keeps
// only a-z 0-9 _ (anything else is dropped).
std::string EncodeSse(const Event& e);
// A comment line that keeps idle connections (and proxies) open: ": keep-alive\n\n".
std::string SseKeepAlive();

// The last `capacity` events, in order. Publish never blocks on a reader; a reader slower than
// capacity events loses the oldest ones (Since says so: the page then reloads the state).
class EventHub {
 public:
  explicit EventHub(size_t capacity = 4096) : capacity_(capacity) {}
  uint64_t Publish(std::string name, std::string data, std::string owner = "");
  // Events with id > after, waiting up to `wait` when there are none; *lost: events after `after`
  // that are no longer held. Returns at once (empty) once Close was called.
  std::vector<Event> Since(uint64_t after, std::chrono::milliseconds wait, bool* lost);
  uint64_t last_id() const;
  void Close();
  bool closed() const;

 private:
  size_t capacity_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Event> events_;
  uint64_t next_ = 1;
  bool closed_ = false;
};

}  // namespace afm::web
