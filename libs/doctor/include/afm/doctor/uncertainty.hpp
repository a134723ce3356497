// The uncertainty of a fitted model's parameters (issue 14 part 3: "the fitted model with its
// parameters and their uncertainty"): the linearised least-squares covariance of the effect
// parameters of a ModelSpec on the fitting samples,
//
//   J_ij = d r_i / d p_j   (r = y - yhat, the linear part a, o, drift re-solved at every p:
//                           the other parameters' profile; central differences, step 1e-3 |p_j|)
//   cov  = s^2 tau (J^T J)^-1,   s^2 = sum r_i^2 / (N - k),
//
// tau the residual's integrated autocorrelation time in samples (FitContext::tau_noise), which
// widens the white-noise covariance by the samples' correlation. Reported per parameter: value,
// standard deviation (1 sigma) and unit. Parameters: the creep poles and fractions, the extra
// delay and lag, the extra modes' and moved zeros' / poles' frequencies and dampings, the
// sensitivity coefficients - those the model uses (non-zero). The hysteresis weights and the
// restoring force's parameters are not included (many and strongly correlated; reported as fitted).
#pragma once
#include "afm/core/json.hpp"
#include "afm/doctor/candidates.hpp"

namespace afm::doctor {

// {"method", "parameters": [{"name", "value", "std", "unit"}]} for spec on c; "parameters" empty
// when the model has none of those parameters, or J^T J is singular (the note says so).
Json ParameterUncertainty(const FitContext& c, const ModelSpec& spec, int effect_params);

}  // namespace afm::doctor
