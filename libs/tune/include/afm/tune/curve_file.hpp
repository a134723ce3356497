// Force-curve files read into ForceCurveData (SI units):
//  - AFM Workshop "Force-Distance Curve" exports (File Format 3): a text header, then the columns
//    Extend Z-Sense (nm), Extend T-B (V) or Extend Force (nN), Retract Z-Sense (nm), Retract ...
//    (Z-Sense grows towards the sample on the extend). z -> m, T-B -> PSD volts, force -> N.
//  - this project's `afm spectroscopy` force_curves.csv: the first point's approach and retract,
//    z = vz_V (control volts), y = psd_V (so the slope is the DC gain Vz -> PSD, V/V).
// A file larger than 64 MiB, over 2 million rows, a row of other column counts or a cell that is
// not a finite number is refused with the line number.
#pragma once
#include <string>

#include "afm/core/status.hpp"
#include "afm/tune/force_curve.hpp"

namespace afm::tune {

Result<ForceCurveData> ReadForceCurveFile(const std::string& path);
// The same from the file's text (name for messages).
Result<ForceCurveData> ParseForceCurveText(const std::string& text, const std::string& name);

}  // namespace afm::tune
