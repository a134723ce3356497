#include "afm/core/validate.hpp"

#include <cstdio>

namespace afm {

std::string FormatNumber(double v, int significant) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", significant, v);
  return b;
}

std::string FormatFixed(double v, int decimals) {
  char b[352];  // "%.*f" of 1e308 with up to 30 decimals
  std::snprintf(b, sizeof b, "%.*f", decimals < 0 ? 0 : decimals > 30 ? 30 : decimals, v);
  return b;
}

std::string FormatRange(double lo, double hi) { return "[" + FormatNumber(lo) + ", " + FormatNumber(hi) + "]"; }

Status RangeError(const std::string& who, const std::string& field, double v, const std::string& range) {
  return Status::InvalidArgument(who + ": " + field + " = " + FormatNumber(v) + " out of range " + range);
}

}  // namespace afm
