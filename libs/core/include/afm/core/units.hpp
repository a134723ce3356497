// Physical constants and unit factors. Everything inside the libraries is SI; names or comments
// say the unit wherever a value crosses a boundary (files, CLI, plots).
#pragma once
#include <numbers>

namespace afm {
inline constexpr double kPi = std::numbers::pi;
inline constexpr double kBoltzmann = 1.380649e-23;                       // J/K
inline constexpr double kElementaryCharge = 1.602176634e-19;             // C
inline constexpr double kGravity = 9.80665;                              // m/s^2
inline constexpr double kNm = 1e-9;                                      // m per nm
inline constexpr double kUm = 1e-6;                                      // m per um
inline constexpr double kAngstrom = 1e-10;                               // m per Angstrom
inline constexpr double kNanoNewton = 1e-9;                              // N per nN
inline constexpr double TwoPi(double f_hz) { return 2.0 * kPi * f_hz; }  // rad/s from Hz
}  // namespace afm
