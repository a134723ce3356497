// Messages of refused parameters (shared by the parameter structs' Validate methods).
#pragma once
#include <string>

#include "afm/core/status.hpp"

namespace afm {

// The number formatters of the project (messages, reports, file headers): one place, so that a
// number reads the same in every message and file. C locale.
// A number with `significant` significant digits, as printf's "%.<significant>g" (and a default
// stream with that precision) writes it: FormatNumber(0.1) = "0.1", FormatNumber(1e-7) = "1e-07",
// FormatNumber(3.14159265, 4) = "3.142". The default 6 is the default stream formatting.
std::string FormatNumber(double v, int significant = 6);
// A number with a fixed count of decimals, as printf's "%.<decimals>f": FormatFixed(2.345, 1) = "2.3".
std::string FormatFixed(double v, int decimals);

// "[lo, hi]" with FormatNumber: FormatRange(1, 1e12) = "[1, 1e+12]".
std::string FormatRange(double lo, double hi);

// "<who>: <field> = <v> out of range <range>", e.g. RangeError("noise", "psd_V2_per_Hz", -1, "[0, 1]").
Status RangeError(const std::string& who, const std::string& field, double v, const std::string& range);

}  // namespace afm
