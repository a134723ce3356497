#include "afm/core/validate.hpp"

#include <sstream>

namespace afm {

std::string FormatNumber(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

Status RangeError(const std::string& who, const std::string& field, double v, const std::string& range) {
  return Status::Error(who + ": " + field + " = " + FormatNumber(v) + " out of range " + range);
}

}  // namespace afm
