"""Data-driven mixed H2/H-infinity fixed-order control from FRF data (Bagherieh & Horowitz).

Modules: :mod:`.factorizations` (Eqs. 3-11, 41), :mod:`.parameterizations` (Eqs. 12-22),
:mod:`.conditions` (Eq. 23, Theorems IV.1-IV.3, Karimi & Kammer's condition), :mod:`.conic`
(direct sparse conic programs for Clarabel), :mod:`.iterations` (the Fig. 2 iteration) and
:mod:`.strategies` (sensitivity decoupling: SIMO and sequential SISO, verification, margins).
"""

from .conditions import (
                         Loop,
                         closed_loop,
                         condition_I_holds,
                         condition_II_holds,
                         h2_true,
                         h2_upper_bound,
                         hinf_bound_holds,
                         stability_IV3_holds,
)
from .conic import ConicProgram, DesignError, is_solver_panic
from .factorizations import (
                         PlantFactors,
                         factorize_marginal,
                         factorize_stable,
                         factorize_with_controller,
                         normalize_factors,
)
from .iterations import H2Term, HinfSpec, MixedProblem, run_mixed, trapezoid_weights
from .parameterizations import ControllerParam
from .strategies import (
                         VCM_UNIT,
                         DecouplingController,
                         DesignVerification,
                         DualStageData,
                         FRFMargins,
                         WorstMargins,
                         default_weights,
                         design_sequential,
                         design_simo,
                         margins_from_frf,
                         simo_problem,
                         verify_design,
)

__all__ = [
    "Loop", "closed_loop", "condition_I_holds", "condition_II_holds", "h2_true", "h2_upper_bound",
    "hinf_bound_holds", "stability_IV3_holds", "ConicProgram", "DesignError", "is_solver_panic",
    "PlantFactors", "factorize_marginal", "factorize_stable", "factorize_with_controller", "normalize_factors",
    "H2Term", "HinfSpec", "MixedProblem", "run_mixed", "trapezoid_weights", "ControllerParam",
    "VCM_UNIT", "DecouplingController", "DualStageData", "default_weights", "design_sequential",
    "design_simo", "margins_from_frf", "simo_problem", "verify_design", "DesignVerification", "FRFMargins",
    "WorstMargins",
]

# Single-stage designs from a user's FRFs, and the lines they need (issue 14).
from .grids import (  # noqa: E402
    DataSupport,
    DataSupportError,
    DataSupportWarning,
    NyquistOnLines,
    NyquistWarning,
    append_stability_lines,
    check_data_support,
    dense_lines,
    nyquist_lines,
    nyquist_on_lines,
)
from .iterations import DesignStoppedWarning, certify_nyquist  # noqa: E402
from .single_stage import (  # noqa: E402
    SingleStageDesign,
    SingleStageReport,
    SingleStageVerification,
    design_single_stage,
    initial_controller,
    single_stage_problem,
    verify_single_stage,
)

__all__ += [
    "DataSupport", "DataSupportError", "DataSupportWarning", "append_stability_lines", "check_data_support",
    "dense_lines", "nyquist_lines", "SingleStageDesign", "SingleStageReport", "SingleStageVerification",
    "design_single_stage", "initial_controller", "single_stage_problem", "verify_single_stage", "NyquistOnLines",
    "NyquistWarning", "nyquist_on_lines", "DesignStoppedWarning", "certify_nyquist",
]
