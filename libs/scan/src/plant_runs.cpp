#include "afm/scan/plant_runs.hpp"

namespace afm::scan {

Status PendingRuns::Offer(const PlantRunFields& r) {
  if (q_.size() >= capacity_) return Status::ResourceExhausted("afm-plant holds " + std::to_string(q_.size()) + " pending runs, the limit");
  q_.push_back(r);
  return Status::Ok();
}

bool PendingRuns::Cancel(const std::string& run_id) {
  for (auto it = q_.begin(); it != q_.end(); ++it)
    if (it->run_id == run_id) {
      q_.erase(it);
      return true;
    }
  return false;
}

std::optional<PlantRunFields> PendingRuns::Next() {
  if (q_.empty()) return std::nullopt;
  PlantRunFields r = std::move(q_.front());
  q_.pop_front();
  return r;
}

}  // namespace afm::scan
