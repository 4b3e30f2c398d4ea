"""Spectral over-bounding of FRF data (Kinney, de Callafon & de Oliveira, ACC 2007).

From a population of measured FRFs to a nominal model and a low-order, stable, minimum-phase
multiplicative-uncertainty weight:

* :mod:`.nominal` — nominal FRF minimising the worst-case relative error (Eq. 9), least-squares
  nominal model ``P_o``, multiplicative uncertainty ``delta_m`` (Eq. 10);
* :mod:`.spectral` — trigonometric polynomials, the positivity LMI of Theorem 1 (Eqs. 11-13, 17-19),
  spectral factorisation by two methods (roots, cepstral);
* :mod:`.bounds` — the gridded LP (Bayard & Chiang) and the SDP over-bound (Eqs. 7-8, 20-21) with
  bisection on gamma, relative-error and control-relevant cases, dense-grid checks and grid
  refinement (beyond the paper);
* :mod:`.robust` — a simple robustly stabilising controller designed from the weight (Fig. 4).
"""

from __future__ import annotations

from .bounds import (
    DenseCheck,
    OverboundResult,
    RefinementResult,
    check_dense,
    control_relevant_bounds,
    is_solver_panic,
    overbound,
    refine_overbound,
    relative_error_bounds,
)
from .nominal import (
    OverboundError,
    UninformativeLinesWarning,
    check_population,
    fit_nominal_model,
    model_response,
    multiplicative_uncertainty,
    nominal_frf,
    select_nominal_order,
    worst_relative_error,
)
from .spectral import (
    SpectralFactorError,
    autocorrelation,
    spectral_factor,
    spectral_factor_cepstral,
    spectral_factor_roots,
    theorem1_feasible,
    theorem1_lmi,
    trig_eval,
    trig_matrix,
    trig_min_sdp,
)

__all__ = [
    "DenseCheck", "OverboundResult", "RefinementResult", "check_dense", "control_relevant_bounds",
    "is_solver_panic", "overbound", "refine_overbound", "relative_error_bounds", "OverboundError",
    "check_population", "fit_nominal_model", "model_response", "multiplicative_uncertainty",
    "nominal_frf", "worst_relative_error", "select_nominal_order", "UninformativeLinesWarning", "SpectralFactorError", "autocorrelation",
    "spectral_factor", "spectral_factor_cepstral", "spectral_factor_roots", "theorem1_feasible",
    "theorem1_lmi", "trig_eval", "trig_matrix", "trig_min_sdp",
]
from .robust import (  # noqa: E402
    RobustDesign,
    closed_loop_stable,
    complementary_sensitivity,
    design_robust_lag,
    lag_controller,
    lowpass_controller,
)

__all__ += ["RobustDesign", "closed_loop_stable", "complementary_sensitivity", "design_robust_lag",
            "lag_controller", "lowpass_controller"]
