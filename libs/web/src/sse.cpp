#include "afm/web/sse.hpp"

namespace afm::web {

std::string EncodeSse(const Event& e) {
  std::string out = "id: " + std::to_string(e.id) + "\nevent: ";
  for (char c : e.name)
    if ((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_') out += c;
  out += "\ndata: ";
  for (size_t i = 0; i < e.data.size(); ++i) {
    const char c = e.data[i];
    if (c == '\r' || c == '\n') {
      if (c == '\r' && i + 1 < e.data.size() && e.data[i + 1] == '\n') ++i;
      out += "\ndata: ";
    } else {
      out += c;
    }
  }
  out += "\n\n";
  return out;
}

std::string SseKeepAlive() { return ": keep-alive\n\n"; }

uint64_t EventHub::Publish(std::string name, std::string data, std::string owner) {
  uint64_t id;
  {
    std::lock_guard<std::mutex> l(mu_);
    id = next_++;
    events_.push_back(Event{id, std::move(name), std::move(data), std::move(owner)});
    while (events_.size() > capacity_) events_.pop_front();
  }
  cv_.notify_all();
  return id;
}

std::vector<Event> EventHub::Since(uint64_t after, std::chrono::milliseconds wait, bool* lost) {
  std::unique_lock<std::mutex> l(mu_);
  cv_.wait_for(l, wait, [&] { return closed_ || next_ - 1 > after; });
  std::vector<Event> out;
  *lost = !events_.empty() && events_.front().id > after + 1;
  if (closed_) return out;
  for (const Event& e : events_)
    if (e.id > after) out.push_back(e);
  return out;
}

uint64_t EventHub::last_id() const {
  std::lock_guard<std::mutex> l(mu_);
  return next_ - 1;
}

void EventHub::Close() {
  {
    std::lock_guard<std::mutex> l(mu_);
    closed_ = true;
  }
  cv_.notify_all();
}

bool EventHub::closed() const {
  std::lock_guard<std::mutex> l(mu_);
  return closed_;
}

}  // namespace afm::web
