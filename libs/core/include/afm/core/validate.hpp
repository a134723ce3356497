// Messages of refused parameters (shared by the parameter structs' Validate methods).
#pragma once
#include <string>

#include "afm/core/status.hpp"

namespace afm {

// A number as the default stream formatting writes it (6 significant digits).
std::string FormatNumber(double v);

// "<who>: <field> = <v> out of range <range>", e.g. RangeError("noise", "psd_V2_per_Hz", -1, "[0, 1]").
Status RangeError(const std::string& who, const std::string& field, double v, const std::string& range);

}  // namespace afm
