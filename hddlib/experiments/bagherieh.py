"""The Bagherieh & Horowitz (2018) chapter: data, designs and their checks on the true drives.

Everything *Mixed H2/H-infinity data-driven control design for hard disk drives* computes in this
book, apart from its drawing (``hddlib.figures.bagherieh`` takes these results and draws them):

* :func:`chapter_data`, :func:`noise_models`, :func:`subsampled_data`, :func:`true_frf`: the
  five drives measured by the simulated rig (Fig. 4), the run-out and noise spectra (Fig. 5), a
  smaller data set for the exercises and the true drives on a dense grid (verification only);
* :func:`design_outcome`, :func:`design`, :func:`use_design`, :func:`precompute_designs`: the
  designs of Table I (conditions I and II, the default weights and the Fig. 13 set
  :func:`fig13_weights`), as a :class:`DesignOutcome` that also records a failed design;
* :func:`history`, :func:`loops`, :func:`compensators`, :func:`weight_bounds`,
  :func:`closed_loop_at`: what Figs. 6-11, 14 and 16-21 draw;
* :func:`verification`, :func:`margins`, :func:`table1` - :func:`table3`,
  :func:`scenario_metrics`: the checks with the true models and Tables I-III;
* :func:`reduction`, :func:`reduced_controller`, :func:`certify_controller`, :func:`h2_values`,
  :func:`reduced_check`: the order reduction of Fig. 12 and its certificate;
* :func:`fig13_experiment`: SIMO against sequential SISO with the stringent bound (Fig. 13);
* :func:`shadow_designs`, :func:`stop_decision`, :func:`stop_knife_edge`: how firmly rounding
  fixes the iteration counts of Fig. 14;
* :func:`metrics`: the numbers ``python -m hddlib reproduce bagherieh`` records.

Data (what a designer would have): five VCM and five milli-actuator (PZT) FRFs measured by the
simulated rig (:func:`hddlib.hardware.rig.measure_population`) on the paper's linear grid of 200
points from 10 Hz to 19 kHz, plus 63 lines from 19.1 kHz to just below Nyquist (25.2 kHz) where only
the H-infinity constraints are imposed (see the chapter: without them the designs were unstable),
and the run-out / noise spectra R and N of :mod:`hddlib.hardware.disturbances`. The true models
are used only to verify. Every design is computed by :mod:`hddlib.datadriven` at run time.

Two kinds of verdict appear in the results: **exact** (certified: from the state-space models of
the true drives, over the whole unit circle, :mod:`hddlib.lti`) and **on the measured lines** (the
FRF data, or a stated grid): what happens between the lines is not seen. Each field says which.

Units: positions in nm (the paper plots in units of 10 nm), the VCM input in "V" =
:data:`hddlib.datadriven.VCM_UNIT` benchmark drive units, the MA input in nm of static stroke.

Caching: every function that computes a result is cached per process and per argument set
(``functools.lru_cache``, arguments checked and normalised first, so that ``design("SIMO2")`` and
``design("SIMO2", "I", "default", SEED)`` share one entry); a call that raises is not cached. A
design that fails (:class:`~hddlib.datadriven.DesignError`) is a result, not an exception: its
:class:`DesignOutcome` records the status and the message, and :func:`design` raises a new
``DesignError`` from them at every call. Designs computed elsewhere (an explicit call of the
chapter, :func:`use_design`; worker processes, :func:`precompute_designs`) are registered and
returned instead of a new computation. :func:`clear_caches` empties it all. The results are
frozen dataclasses, shared between callers: do not modify their arrays in place.
"""

from __future__ import annotations

import functools
import os
import pickle
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..datadriven import VCM_UNIT, DataSupportWarning, DesignError, DualStageData, default_weights
from ..datadriven.iterations import DESIGN_TOL, HinfSpec
from ..datadriven.strategies import (
    STOP_RTOL,
    TF_LABELS,
    DesignVerification,
    closed_loops_frf,
    controller_at,
    design_sequential,
    design_simo,
    hinf_on_grid,
    km_pointwise_floor,
    margins_from_frf,
    verify_design,
)
from ..frequency import db, evaluate, linear_grid
from ..validation import check_choice, check_int

__all__ = [
    "SEED", "SCENARIOS", "CONDITIONS", "WEIGHT_SETS", "LOOP_TFS", "TF_LABELS", "PAPER_TABLE2", "PAPER_TABLE3",
    "N_DESIGN", "F_MIN", "F_MAX", "N_ITER_MAX", "REPRODUCE_DESIGNS", "DESIGN_SECONDS", "SHADOW_TOL",
    "KNIFE_EDGE_SPREADS", "FIG13_F_MAX", "MA_DUTY_DB_AT_10HZ", "STRINGENT_WV_UM",
    "ChapterData", "NoiseModels", "DesignOutcome", "IterationHistory", "ScenarioLoops", "Compensators",
    "WeightBound", "ClosedLoopView", "Verification", "Margins", "ScenarioMetrics", "Reduction", "Certificate",
    "H2Values", "ReducedLoop", "ReducedCheck", "ShadowDesign", "StopDecision", "PointwiseFloor",
    "Fig13Experiment", "Fig15Disk",
    "chapter_data", "noise_models", "subsampled_data", "true_frf", "fig13_weights", "design_kwargs",
    "design_outcome", "design", "use_design", "iterations", "precompute_designs", "history", "loops",
    "compensators", "weight_bounds", "closed_loop_at", "verification", "margins", "table1", "table2", "table3",
    "scenario_metrics", "reduction", "reduced_controller", "certify_controller", "h2_values", "reduced_check",
    "fig13_experiment", "fig15_disk", "shadow_designs", "stop_decision", "stop_knife_edge", "metrics", "clear_caches",
]

#: Seed of the drives and of the rig (explicit, reproducible).
SEED = 2018
#: Table I of the paper: name -> (strategy, sqrt(eta_ym) in nm, marker)
SCENARIOS = {
    "SIMO1": ("SIMO", 44.0, "+"),
    "SIMO2": ("SIMO", 42.0, "x"),
    "SIMO3": ("SIMO", 40.0, "<"),
    "SIMO4": ("SIMO", 38.0, ">"),
    "SISO1": ("sequential SISO", 44.0, "o"),
}
#: The H-infinity conditions a design can use (condition I: Eq. 31; II: Karimi and Kammer's).
CONDITIONS = ("I", "II")
#: The weight sets: ``"default"`` (:func:`~hddlib.datadriven.default_weights`) and ``"fig13"``
#: (:func:`fig13_weights`, the stringent set of the Fig. 13 experiment).
WEIGHT_SETS = ("default", "fig13")
#: The closed loops of :func:`~hddlib.datadriven.strategies.closed_loops_frf`, per loop.
LOOP_TFS = {
    "single": ("S", "T", "U_r_u0", "E_w0_e", "U_w0_u0"),
    "dual": ("S", "T", "E_w_e", "U_r_u", "U_w_u", "E_w0_e", "E_w1_e", "U_r_u0", "U_r_u1", "Y_r_y1",
             "Y_r_y0", "U_w0_u0", "U_w1_u0", "U_w0_u1", "U_w1_u1"),
}
#: Tables II and III of the paper (worst case over the five data sets):
#: peak of E r->e (dB), GM (dB), PM (deg), w_GM (Hz), w_PM (Hz)
PAPER_TABLE2 = {"SIMO1": (9.97, 3.45, 25.83, 2206, 1242), "SIMO2": (10.01, 3.30, 28.55, 2319, 1230),
                "SIMO3": (10.17, 3.22, 31.17, 2427, 1244), "SIMO4": (10.03, 3.28, 32.46, 2548, 1276),
                "SISO1": (10.10, 3.28, 31.45, 2493, 1344)}
PAPER_TABLE3 = {"SIMO1": (9.63, 8.85, 19.13, 12392, 4924), "SIMO2": (9.62, 8.85, 19.14, 12393, 4922),
                "SIMO3": (9.55, 8.86, 19.36, 12390, 4914), "SIMO4": (9.43, 8.87, 19.74, 12401, 4884),
                "SISO1": (9.58, 8.90, 19.23, 12377, 4857)}
#: The paper's design grid: ``N_DESIGN`` linear points from ``F_MIN`` to ``F_MAX`` (Hz).
N_DESIGN = 200
F_MIN, F_MAX = 10.0, 19000.0
#: Every design iterates until :func:`~hddlib.datadriven.strategies.stopping_rule` holds with
#: ``STOP_RTOL`` (relative objective change below 1e-3 over two iterations, H2 constraints met),
#: at most this many iterations (the paper stops at 10 for every scenario).
N_ITER_MAX = 30
#: Every design ``hddlib.figures.bagherieh.reproduce`` draws from, as :func:`design` keys
#: ``(name, condition, weight_set)``, the longest first (condition II needs 20-21 iterations,
#: condition I 13-14).
REPRODUCE_DESIGNS = (("SIMO1", "II", "default"), ("SIMO2", "II", "default"), ("SIMO3", "II", "default"),
                     ("SIMO4", "II", "default"), ("SIMO1", "I", "default"), ("SIMO2", "I", "default"),
                     ("SIMO3", "I", "default"), ("SIMO4", "I", "default"), ("SIMO1", "I", "fig13"),
                     ("SISO1", "I", "default"), ("SISO1", "I", "fig13"))
#: Seconds each design took where :func:`precompute_designs` computed it, keyed
#: ``(name, condition, weight_set)``.
DESIGN_SECONDS: dict = {}
#: Solver tolerance of the shadow designs of :func:`stop_decision`: 100 times tighter than the
#: design's :data:`~hddlib.datadriven.iterations.DESIGN_TOL`, a perturbation of each iterate of
#: the size that rounding on another machine makes.
SHADOW_TOL = DESIGN_TOL / 100
#: A stopping decision is a knife edge when a deciding change lies within this many times the
#: measured spread (design against shadow) of the stopping threshold.
KNIFE_EDGE_SPREADS = 3.0
#: The pointwise check of :func:`fig13_experiment` runs up to here, Hz (the stringent bound ends
#: at 1 kHz).
FIG13_F_MAX = 2000.0
#: Fig. 13 experiment: the dual-stage sensitivity bound is ``MA_DUTY_DB_AT_10HZ`` at 10 Hz, rising at
#: 40 dB/decade up to the 10 dB of :func:`~hddlib.datadriven.default_weights`. From about 100 to
#: 400 Hz this is 3-5 dB below what the sequential design's VCM loop reaches alone, so the MA has
#: work there.
MA_DUTY_DB_AT_10HZ: float = -65.0
#: Fig. 13 experiment: the stringent ``U_{wv->um}`` bound, ``(level dB below f1, f1 Hz, f2 Hz)``;
#: log-linear from the level at ``f1`` back to the 46 dB of the default weights at ``f2``.
STRINGENT_WV_UM: tuple = (30.0, 300.0, 1000.0)


# ------------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class ChapterData:
    """The five drives and their rig measurement (:func:`chapter_data`, Fig. 4).

    Attributes
    ----------
    plants : tuple
        The five true dual-stage drives (``DualStagePlant``: ``vcm_d``, ``pzt_d`` discrete, the
        VCM in benchmark drive units): verification only, the designs never see them.
    data : DualStageData
        What the designs see: ``Gv`` (nm/V, "V" = ``VCM_UNIT``), ``Gm`` (nm/nm) on the
        :data:`N_DESIGN` design lines with the spectra ``R``, ``N`` (one-sided PSDs, nm^2/Hz), and
        the extra lines above 19 kHz (``stab_freq_hz``, ``stab_Gv``, ``stab_Gm``).
    vcm_frf, ma_frf : FRFData
        The rig's measurements on every line (design lines, then the extra lines), VCM in
        benchmark drive units per nm, with the rig's coherence and settings.
    f : ndarray
        The design lines, Hz (shape ``(200,)``).
    Ts : float
        Sampling time, s.
    runout, noise : object
        The run-out and measurement-noise spectra (:func:`hddlib.hardware.disturbances.bagherieh_runout`,
        :func:`~hddlib.hardware.disturbances.bagherieh_noise`), with their ``psd`` and ``variance``.
    """

    plants: tuple = field(repr=False)
    data: DualStageData = field(repr=False)
    vcm_frf: object = field(repr=False)
    ma_frf: object = field(repr=False)
    f: np.ndarray = field(repr=False)
    Ts: float
    runout: object = field(repr=False)
    noise: object = field(repr=False)

    @property
    def lines(self) -> tuple:
        """``(f, Gv, Gm)`` on every measured line (the design lines, then the extra lines to
        25.19 kHz): Hz, nm/V, nm/nm."""
        f, Gv, Gm, *_ = self.data.design_grid()
        return f, Gv, Gm

    @property
    def vcm_response(self) -> np.ndarray:
        """The measured VCM FRFs on every line in the design unit, nm/V (``VCM_UNIT``)."""
        return self.vcm_frf.response * VCM_UNIT


@dataclass(frozen=True)
class NoiseModels:
    """The run-out and measurement-noise shaping filters (:func:`noise_models`, Fig. 5).

    Attributes
    ----------
    f : ndarray
        The design lines, Hz.
    R, N : ndarray
        ``|R|`` and ``|N|`` on them (:func:`hddlib.hardware.disturbances.bagherieh_spectra`), in
        units of 10 nm, as the paper plots them.
    sigma_r_nm, sigma_n_nm : float
        1-sigma levels of the run-out and of the measurement noise, nm (their variances at ``Ts``).
    Ts : float
        Sampling time, s.
    """

    f: np.ndarray = field(repr=False)
    R: np.ndarray = field(repr=False)
    N: np.ndarray = field(repr=False)
    sigma_r_nm: float
    sigma_n_nm: float
    Ts: float


@dataclass(frozen=True)
class DesignOutcome:
    """What one design call ended with (:func:`design_outcome`): the design, or why it failed.

    Attributes
    ----------
    name : str
        Scenario of Table I (:data:`SCENARIOS`).
    condition : str
        ``"I"`` or ``"II"`` (:data:`CONDITIONS`).
    weight_set : str
        ``"default"`` or ``"fig13"`` (:data:`WEIGHT_SETS`).
    seed : int
        Seed of the data (:func:`chapter_data`).
    feasible : bool
        ``True``: the design finished and ``design`` holds it; ``False``: a synthesis step failed
        (a :class:`~hddlib.datadriven.DesignError`), ``design`` is ``None``. A statement about
        the program on the measured lines.
    design : DecouplingDesign or None
        The finished design (controller, history per iteration, bounds, timings).
    status : str
        ``"feasible"``, or the solver status of the failed step (``"PrimalInfeasible"``, ``"Solved,
        margin -0.2 <= 0"``, ...; its digits can differ between machines).
    message : str or None
        The failure's message (without the status), ``None`` when feasible.
    iteration, stage : int or None
        Where the failure happened (iteration and stage of the failed step), ``None`` when
        feasible or unknown.
    margin : float or None
        For a stage 1 that found no positive margin, the best margin it reached, else ``None``.
    """

    name: str
    condition: str
    weight_set: str
    seed: int
    feasible: bool
    design: object = field(repr=False)
    status: str
    message: str | None
    iteration: int | None
    stage: int | None
    margin: float | None

    def error(self) -> DesignError:
        """A new :class:`~hddlib.datadriven.DesignError` equal to the one the design raised
        (``ValueError`` for a feasible outcome)."""
        if self.feasible:
            raise ValueError(f"{self.name} condition {self.condition} ({self.weight_set}) is feasible: no error")
        return DesignError(self.message, self.status, self.iteration, self.stage, self.margin)


@dataclass(frozen=True)
class IterationHistory:
    """The H2 quantities of one design over its iterations (:func:`history`; Figs. 6, 8, 9, 14).

    Every value is the averaged RMS over the five drives **on the design lines** (FRF data).

    Attributes
    ----------
    name, condition : str
        Scenario and H-infinity condition.
    rms : dict
        Quantity -> RMS after each iteration (array over iterations): ``"e_dual"``,
        ``"e_single"``, ``"ym"`` in nm, ``"uv_dual"``, ``"uv_single"`` in V.
    bound : dict
        Quantity -> the Theorem IV.2 upper bound of the same RMS after each iteration (``nan``
        where the quantity is not in the program).
    converged : bool
        The stopping rule was met (:func:`~hddlib.datadriven.strategies.stopping_rule`).
    stopped : str or None
        Why the design ended before the rule (the last certified iterate kept), else ``None``.
    iterations : int
        Iterations run (the longest step for the sequential strategy).
    """

    name: str
    condition: str
    rms: dict = field(repr=False)
    bound: dict = field(repr=False)
    converged: bool
    stopped: str | None
    iterations: int


@dataclass(frozen=True)
class ScenarioLoops:
    """The closed loops of one final design (:func:`loops`; Figs. 7, 10, 16-21).

    Attributes
    ----------
    name, condition : str
        Scenario and H-infinity condition.
    Ts : float
        Sampling time, s.
    f : ndarray
        Every measured line, Hz (the design lines, then the extra lines to 25.19 kHz).
    lines : dict
        ``"single"`` / ``"dual"`` -> closed-loop name (:data:`LOOP_TFS`) -> complex array on the
        lines, shape ``(5, F)`` for SISO maps, ``(5, a, b, F)`` for the MIMO ones: the FRF data,
        **on the measured lines**.
    f_true : ndarray
        The dense grid of :func:`true_frf`, Hz (1 Hz to Nyquist).
    true_S_single, true_S_dual : ndarray
        The single- and dual-stage sensitivity with the true drives on that grid, complex,
        shape ``(5, F_true)``: sampled, not a certificate.
    """

    name: str
    condition: str
    Ts: float
    f: np.ndarray = field(repr=False)
    lines: dict = field(repr=False)
    f_true: np.ndarray = field(repr=False)
    true_S_single: np.ndarray = field(repr=False)
    true_S_dual: np.ndarray = field(repr=False)

    def response(self, loop: str, tf: str) -> np.ndarray:
        """Closed loop ``tf`` of ``loop`` on the lines: the complex values of a SISO map, the
        largest singular value over the directions of a MIMO one (shape ``(5, F)``)."""
        check_choice(loop, "loop", tuple(LOOP_TFS))
        check_choice(tf, f"tf (a closed loop of the {loop} loop)", LOOP_TFS[loop])
        H = self.lines[loop][tf]
        if H.ndim > 2:
            H = np.linalg.svd(np.moveaxis(H, -1, 1), compute_uv=False)[..., 0]
        return H


@dataclass(frozen=True)
class Compensators:
    """The two compensators of one final design (:func:`compensators`, Fig. 11).

    Attributes
    ----------
    name : str
        Scenario.
    f : ndarray
        600 log-spaced frequencies from 10 Hz to 25 kHz.
    kv, km : ndarray
        ``K_v`` (V/nm) and ``K_m`` (nm/nm) on them, complex (exact evaluation of the controller).
    """

    name: str
    f: np.ndarray = field(repr=False)
    kv: np.ndarray = field(repr=False)
    km: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class WeightBound:
    """The bound an H-infinity weight puts on its closed loop (:func:`weight_bounds`).

    Attributes
    ----------
    loop, tf, label : str
        The constraint: loop, closed loop and label of its ``HinfSpec``.
    f : ndarray
        The lines, Hz (every measured line).
    inv_min_db : ndarray
        ``1/|W|`` (SISO) or ``1/sigma_min(W)`` (matrix weights: the paper's dotted line, a
        necessary bound on ``sigma_max(H)``) in dB; ``1/||W||`` for ``E_w_e``.
    inv_max_db : ndarray
        ``1/sigma_max(W)`` in dB (a sufficient bound); equal to ``inv_min_db`` for SISO weights.
    mimo : bool
        A matrix weight whose two bounds differ (all but ``E_w_e``).
    """

    loop: str
    tf: str
    label: str
    f: np.ndarray = field(repr=False)
    inv_min_db: np.ndarray = field(repr=False)
    inv_max_db: np.ndarray = field(repr=False)
    mimo: bool


@dataclass(frozen=True)
class ClosedLoopView:
    """One closed loop of a design after a chosen iteration (:func:`closed_loop_at`, the widget).

    Attributes
    ----------
    name : str
        Scenario.
    k : int
        The iteration (clipped to the design's last).
    loop, tf : str
        The closed loop.
    feasible : bool
        The design exists (``False``: nothing else is set).
    Ts : float or None
        Sampling time, s.
    f : ndarray or None
        Every measured line, Hz.
    H : ndarray or None
        The closed loop on the lines after iteration ``k`` (complex for SISO, ``sigma_max`` for
        MIMO), shape ``(5, F)``; on the measured lines.
    bound_db : ndarray or None
        ``1/|W|`` of its H-infinity constraint in dB, ``None`` if it has none.
    """

    name: str
    k: int
    loop: str
    tf: str
    feasible: bool
    Ts: float | None
    f: np.ndarray | None = field(repr=False)
    H: np.ndarray | None = field(repr=False)
    bound_db: np.ndarray | None = field(repr=False)


#: A design checked with the true drives (:func:`verification`): the core's record, returned as
#: :func:`~hddlib.datadriven.strategies.verify_design` makes it.
Verification = DesignVerification


@dataclass(frozen=True)
class Margins:
    """Worst-case margins of a design (Eqs. 61-65; :func:`margins`, Tables II and III).

    Each entry is a pair (single stage, dual stage) of
    :class:`~hddlib.datadriven.strategies.FRFMargins` of
    :func:`~hddlib.datadriven.strategies.margins_from_frf` (``worst``: peak of ``|S|``, GM in dB,
    PM in deg, their frequencies in Hz, over the five drives).

    Attributes
    ----------
    name, condition : str
        Scenario and H-infinity condition.
    data : tuple
        From the FRF data **on the measured lines** (263 lines, 9.8 Hz to 25.19 kHz).
    true : tuple
        With the true drives on the dense grid of :func:`true_frf` (1 Hz to Nyquist, about 1.3 Hz
        apart): sampled, not exact.
    """

    name: str
    condition: str
    data: tuple = field(repr=False)
    true: tuple = field(repr=False)


@dataclass(frozen=True)
class ScenarioMetrics:
    """The numbers of one scenario that ``reproduce`` records (:func:`scenario_metrics`).

    Attributes
    ----------
    dual_e_rms, single_e_rms : float
        Final error RMS of the dual- and single-stage loops, nm, on the design lines.
    dual_uv_rms, single_uv_rms : float
        Final VCM input RMS, V, on the design lines.
    ym_rms : float
        Final MA output RMS, nm, on the design lines.
    max_cl_pole_radius : float
        Largest closed-loop pole radius, both loops, true drives (exact).
    worst_gm_db, worst_pm_deg : float
        Smallest gain (dB) and phase (deg) margin over both loops, on every measured line.
    s_peak_db : float
        Largest ``|S|`` over both loops, dB, on every measured line.
    true_worst_gm_db, true_worst_pm_deg, true_s_peak_db : float
        The same with the true drives on the dense grid of :func:`true_frf` (sampled).
    iterations : int
        Iterations the design ran.
    converged : bool
        The stopping rule was met.
    worst_hinf_dense : float
        Worst ``sigma(W H)`` with the true drives over the whole circle (:class:`Verification`).
    worst_hinf_label : str
        Its constraint.
    seconds : float
        Wall time of the design, s.
    """

    dual_e_rms: float
    single_e_rms: float
    dual_uv_rms: float
    single_uv_rms: float
    ym_rms: float
    max_cl_pole_radius: float
    worst_gm_db: float
    worst_pm_deg: float
    s_peak_db: float
    true_worst_gm_db: float
    true_worst_pm_deg: float
    true_s_peak_db: float
    iterations: int
    converged: bool
    worst_hinf_dense: float
    worst_hinf_label: str
    seconds: float


@dataclass(frozen=True)
class Reduction:
    """The Fig. 12 reduction of a design's compensators (:func:`reduction`).

    Attributes
    ----------
    name, condition : str
        Scenario and H-infinity condition.
    order_kv, order_km : int
        The truncation orders asked for (``K_v`` without its integrator).
    kv, km : StateSpace
        The reduced compensators, discrete (``K_v`` without its integrator), after the pair rule.
    kv_full, km_full : StateSpace
        The full-order ones (``K_v`` without its integrator).
    pairs_kv, pairs_km : tuple
        The cancelled near pole-zero pairs ``(pole, zero, change)``: ``change`` is the largest
        relative change of the response on the unit circle (exact bound, at most
        :data:`hddlib.reduction.PAIR_REL_CHANGE`).
    states_kv, states_km : int
        States of the reduced compensators (``K_v`` without its integrator).
    kv_pole_radius : float
        Largest pole modulus of the reduced ``K_v`` (exact).
    hsv_kv, hsv_km : ndarray
        Hankel singular values of the full-order ``K_v`` (without integrator) and ``K_m``.
    Ts : float
        Sampling time, s.
    f : ndarray
        500 log-spaced frequencies from 10 Hz to 25 kHz.
    kv_full_frf, kv_reduced_frf : ndarray
        Full and reduced ``K_v`` (integrator included) on ``f``, complex, V/nm.
    km_full_frf, km_reduced_frf : ndarray
        Full and reduced ``K_m`` on ``f``, complex, nm/nm.
    max_rel_err_kv, max_rel_err_km : float
        Largest relative error of the reduced ``K_v`` and ``K_m`` on ``f`` (sampled).
    """

    name: str
    condition: str
    order_kv: int
    order_km: int
    kv: object = field(repr=False)
    km: object = field(repr=False)
    kv_full: object = field(repr=False)
    km_full: object = field(repr=False)
    pairs_kv: tuple = field(repr=False)
    pairs_km: tuple = field(repr=False)
    states_kv: int
    states_km: int
    kv_pole_radius: float
    hsv_kv: np.ndarray = field(repr=False)
    hsv_km: np.ndarray = field(repr=False)
    Ts: float
    f: np.ndarray = field(repr=False)
    kv_full_frf: np.ndarray = field(repr=False)
    kv_reduced_frf: np.ndarray = field(repr=False)
    km_full_frf: np.ndarray = field(repr=False)
    km_reduced_frf: np.ndarray = field(repr=False)
    max_rel_err_kv: float
    max_rel_err_km: float


@dataclass(frozen=True)
class Certificate:
    """A controller certified with the true drives (:func:`certify_controller`).

    Every value is exact (state-space models, :mod:`hddlib.lti`), worst over the drives.

    Attributes
    ----------
    radius : float
        Largest closed-loop pole modulus over both loops (eigenvalues, nothing cancelled).
    radius_f_hz : float
        The frequency of that pole, Hz.
    s_peak_single_db, s_peak_dual_db : float
        Peak of ``|S|`` over the whole unit circle (:func:`hddlib.lti.peak_gain`, level sets), dB.
    s_peak_single_f_hz, s_peak_dual_f_hz : float
        Where those peaks are, Hz.
    stable : bool
        ``radius < 1``.
    """

    radius: float
    radius_f_hz: float
    s_peak_single_db: float
    s_peak_single_f_hz: float
    s_peak_dual_db: float
    s_peak_dual_f_hz: float
    stable: bool


@dataclass(frozen=True)
class H2Values:
    """Averaged RMS values of a controller (Eqs. 50-55; :func:`h2_values`), **on the design
    lines** of the FRF data (the design's quadrature: trapezoid over the lines, one-sided PSDs).

    Attributes
    ----------
    e_dual, e_single : float
        Error RMS of the dual- and single-stage loops, nm.
    uv_dual, uv_single : float
        VCM input RMS, V.
    ym : float
        MA output RMS, nm.
    """

    e_dual: float
    e_single: float
    uv_dual: float
    uv_single: float
    ym: float


@dataclass(frozen=True)
class ReducedLoop:
    """A full-order or reduced controller closed around the true drives (:class:`ReducedCheck`).

    Attributes
    ----------
    max_pole_radius, radius : float
        Largest closed-loop pole modulus, both loops (exact; the two names hold the same value).
    radius_f_hz : float
        Frequency of that pole, Hz.
    s_peak_single_db, s_peak_dual_db : float
        Peaks of ``|S|`` over the whole circle, dB (exact).
    s_peak_single_f_hz, s_peak_dual_f_hz : float
        Their frequencies, Hz.
    stable : bool
        ``radius < 1``.
    worst_hinf : float
        Worst ``sigma(W H)`` of the default constraints with the true drives (exact peaks,
        :func:`~hddlib.datadriven.strategies.verify_design`).
    worst_label : str
        Its constraint.
    e_dual, e_single, ym : float
        RMS values on the design lines, nm (:func:`h2_values`).
    uv_dual, uv_single : float
        VCM input RMS on the design lines, V.
    states_kv, states_km : int
        States of ``K_v`` (integrator not counted) and ``K_m``.
    kv_pole_radius : float
        Largest pole modulus of ``K_v`` without its integrator (the designs keep it inside
        :data:`~hddlib.datadriven.strategies.KV_POLE_RADIUS_CHECK`).
    pairs_kv, pairs_km : tuple
        The near pole-zero pairs the rule removed (empty for the full order).
    """

    max_pole_radius: float
    radius: float
    radius_f_hz: float
    s_peak_single_db: float
    s_peak_single_f_hz: float
    s_peak_dual_db: float
    s_peak_dual_f_hz: float
    stable: bool
    worst_hinf: float
    worst_label: str
    e_dual: float
    e_single: float
    uv_dual: float
    uv_single: float
    ym: float
    states_kv: int
    states_km: int
    kv_pole_radius: float
    pairs_kv: tuple
    pairs_km: tuple


@dataclass(frozen=True)
class ReducedCheck:
    """The Fig. 12 reduced controller of a scenario beside the full order (:func:`reduced_check`).

    Attributes
    ----------
    name : str
        Scenario.
    order_kv, order_km : int
        Truncation orders.
    full, reduced : ReducedLoop
        The full-order and the reduced controller with the true drives.
    """

    name: str
    order_kv: int
    order_km: int
    full: ReducedLoop
    reduced: ReducedLoop


@dataclass(frozen=True)
class ShadowDesign:
    """A SIMO design solved again with the tighter tolerance :data:`SHADOW_TOL`
    (:func:`shadow_designs`).

    Attributes
    ----------
    name, condition : str
        Scenario and H-infinity condition.
    seed : int
        Seed of the data.
    feasible : bool
        The shadow finished (``False``: a step failed, ``objective`` is ``None``).
    objective : ndarray or None
        The objective (dual-stage error variance, nm^2, on the design lines) after each iteration.
    converged : bool
        The shadow met the stopping rule.
    status : str
        ``"feasible"`` or the solver status of the failed step.
    """

    name: str
    condition: str
    seed: int
    feasible: bool
    objective: np.ndarray | None = field(repr=False)
    converged: bool
    status: str


@dataclass(frozen=True)
class StopDecision:
    """How firmly the arithmetic fixes a design's iteration count (:func:`stop_decision`).

    Attributes
    ----------
    iterations : int
        Iterations of the design.
    shadow_iterations : int
        Iterations of its shadow.
    spread : float
        Largest difference, relative to the threshold, between the last four relative objective
        changes of the design and of its shadow.
    margin : float
        Smallest ``|change / STOP_RTOL - 1|`` of the three deciding changes.
    knife_edge : bool
        The shadow stops elsewhere, the run did not converge, or ``margin`` is within
        :data:`KNIFE_EDGE_SPREADS` spreads.
    label : str
        The count as printed: ``"14"``, or ``"≈20"`` (rounded to 5) for a knife edge.
    """

    iterations: int
    shadow_iterations: int
    spread: float
    margin: float
    knife_edge: bool
    label: str


@dataclass(frozen=True)
class PointwiseFloor:
    """What any ``K_m`` can do with a fixed ``K_v`` (:func:`~hddlib.datadriven.strategies.km_pointwise_floor`),
    **on the design lines** up to :data:`FIG13_F_MAX`, against the Fig. 13 stringent set.

    Attributes
    ----------
    freq_hz : ndarray
        The lines, Hz.
    mu : ndarray
        ``min_k max sigma(W H)`` over the dual-stage constraints (``> 1``: no ``K_m`` meets them
        at that line; up to the search grid of ``k``).
    floor_db : ndarray
        The smallest ``max_i |U_{wv->um}|`` (dB) any ``k`` meeting the other bounds reaches
        (``+inf`` if none does).
    k_best : ndarray
        The ``k = K_m(e^{jw})`` that attains ``mu``, complex.
    ewv_single_db : ndarray
        The single-stage ``|E_{wv->e}| = |G_v S_v|`` of the fixed ``K_v``, max over the drives, dB.
    """

    freq_hz: np.ndarray = field(repr=False)
    mu: np.ndarray = field(repr=False)
    floor_db: np.ndarray = field(repr=False)
    k_best: np.ndarray = field(repr=False)
    ewv_single_db: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Fig13Experiment:
    """SIMO1 and SISO1 with the stringent Fig. 13 weights (:func:`fig13_experiment`).

    Attributes
    ----------
    simo_ok, seq_ok : bool
        SIMO1 / SISO1 designed with the stringent set finished (feasible on the lines).
    simo_status, seq_status : str
        ``"feasible"`` or the status of the failed step.
    tableI_vs_loose : dict
        ``"SIMO1"`` / ``"SISO1"`` (Table I designs) -> their worst ``sigma(W H)`` against the
        less stringent set, on the design lines.
    pointwise : dict
        ``"SISO1"`` and ``"SIMO1 (stringent)"`` (if feasible) -> :class:`PointwiseFloor` of its ``K_v``.
    f : ndarray
        The design lines, Hz.
    loose_bound_db, tight_bound_db : ndarray
        ``1/|W|`` of the less and the more stringent ``U_{wv->um}`` bound on them, dB.
    simo_curve : ndarray or None
        ``U_{wv->um}`` of the stringent SIMO1 on the design lines, complex, ``(5, F)``.
    simo_e_rms : float or None
        Its final dual-stage error RMS on the design lines, nm.
    simo_max_pole_radius : float or None
        Its largest closed-loop pole radius with the true drives (exact).
    simo_worst_hinf : float or None
        Its worst ``sigma(W H)`` with the true drives against the stringent set (exact for constant
        weights, on a dense grid for the shaped ones).
    simo_worst_label : str or None
        That constraint.
    """

    simo_ok: bool
    seq_ok: bool
    simo_status: str
    seq_status: str
    tableI_vs_loose: dict
    pointwise: dict = field(repr=False)
    f: np.ndarray = field(repr=False)
    loose_bound_db: np.ndarray = field(repr=False)
    tight_bound_db: np.ndarray = field(repr=False)
    simo_curve: np.ndarray | None = field(repr=False)
    simo_e_rms: float | None
    simo_max_pole_radius: float | None
    simo_worst_hinf: float | None
    simo_worst_label: str | None


@dataclass(frozen=True)
class Fig15Disk:
    """The illustrative disk of Fig. 15 (appendix proof of Theorem IV.1), :func:`fig15_disk`.

    At one frequency the disk centred at ``z0 = Ñ X + M̃ Y`` with radius ``r = γ⁻¹ σ̄(W X Ñ)``
    excludes the origin; turning the axes by ``f(jω) = conj(z0)/|z0|`` puts it in the open right
    half plane, the linear condition ``Re(f z0) > r``. Illustrative values, not data.

    Attributes
    ----------
    center : complex
        The disk's centre ``z0``.
    radius : float
        Its radius ``r`` (> 0).
    margin : float
        Distance of the disk from the origin, ``|z0| - r`` (> 0: the origin is excluded).
    """

    center: complex
    radius: float
    margin: float


# ------------------------------------------------------------------------------ argument checks
def _name(name) -> str:
    if not isinstance(name, str) or name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    return name


def _condition(condition) -> str:
    if condition not in CONDITIONS or not isinstance(condition, str):
        raise ValueError(f"condition must be 'I' or 'II', got {condition!r}")
    return condition


def _weight_set(weight_set) -> str:
    if weight_set not in WEIGHT_SETS or not isinstance(weight_set, str):
        raise ValueError(f"weight_set must be 'default' or 'fig13', got {weight_set!r}")
    return weight_set


def _seed(seed) -> int:
    return check_int(seed, "seed", min_value=0)


def _key(name, condition, weight_set, seed) -> tuple:
    return _name(name), _condition(condition), _weight_set(weight_set), _seed(seed)


def _weights(weight_set: str) -> list:
    return default_weights() if _weight_set(weight_set) == "default" else fig13_weights(stringent=True)


# ---------------------------------------------------------------------------------- the data
def _grid_request(Ts: float) -> np.ndarray:
    """The requested lines: the paper's 200-point grid, then 63 stability/robustness lines to Nyquist."""
    return np.concatenate([linear_grid(F_MIN, F_MAX, N_DESIGN), np.linspace(19100.0, 25100.0, 61),
                           [25150.0, 25190.0]])


def chapter_data(seed: int = SEED, n_avg: int = 32) -> ChapterData:
    """The five drives (:func:`hddlib.hardware.population.dual_stage_sets`) measured by the rig.

    Parameters
    ----------
    seed : int
        Seed of the drives and of the rig.
    n_avg : int
        Averaged periods of the multisine (>= 1).

    Returns
    -------
    ChapterData
        Cached per ``(seed, n_avg)``.

    Raises
    ------
    TypeError, ValueError
        ``seed`` not an integer >= 0, ``n_avg`` not an integer >= 1.
    """
    return _chapter_data(_seed(seed), check_int(n_avg, "n_avg", min_value=1))


@functools.lru_cache(maxsize=4)
def _chapter_data(seed: int, n_avg: int) -> ChapterData:
    from ..hardware import rig
    from ..hardware.disturbances import (
        bagherieh_noise,
        bagherieh_runout,
        ieej_fan_vibration,
        ieej_sensor_noise,
    )
    from ..hardware.population import dual_stage_sets

    plants = dual_stage_sets(5, seed=seed)
    Ts = plants[0].Ts
    fr = _grid_request(Ts)
    noise = [ieej_fan_vibration(), ieej_sensor_noise()]
    kw = dict(noise=noise, n_avg=n_avg, target_rms_nm=50.0)
    vcm = rig.measure_population([p.vcm for p in plants], fr, Ts, seed=seed + 1,
                                 line_weights=rig.double_integrator_weights(fr), **kw)
    ma = rig.measure_population([p.pzt for p in plants], fr, Ts, seed=seed + 2, **kw)
    f_all = vcm.freq_hz
    f = f_all[:N_DESIGN]
    runout, meas = bagherieh_runout(Ts=Ts), bagherieh_noise(Ts=Ts)
    R, N = runout.psd(f), meas.psd(f)
    data = DualStageData(f, Ts, vcm.response[:, :N_DESIGN] * VCM_UNIT, ma.response[:, :N_DESIGN], R, N,
                         f_all[N_DESIGN:], vcm.response[:, N_DESIGN:] * VCM_UNIT, ma.response[:, N_DESIGN:])
    return ChapterData(tuple(plants), data, vcm, ma, f, Ts, runout, meas)


def noise_models(seed: int = SEED) -> NoiseModels:
    """The magnitudes of the run-out and noise shaping filters on the design lines (Fig. 5).

    Parameters
    ----------
    seed : int
        Seed of the data (:func:`chapter_data`).

    Returns
    -------
    NoiseModels
        Cached per seed.
    """
    return _noise_models(_seed(seed))


@functools.lru_cache(maxsize=2)
def _noise_models(seed: int) -> NoiseModels:
    from ..hardware.disturbances import bagherieh_spectra

    ch = chapter_data(seed)
    R, N = bagherieh_spectra(ch.f, ch.Ts)
    return NoiseModels(ch.f, R, N, float(np.sqrt(ch.runout.variance(ch.Ts))),
                       float(np.sqrt(ch.noise.variance(ch.Ts))), ch.Ts)


def subsampled_data(step: int = 4, stab_step: int = 3, n_plants: int = 5) -> DualStageData:
    """The chapter's data on every ``step``-th design line and every ``stab_step``-th extra line
    (the first ``n_plants`` drives): a smaller problem for quick experiments (the exercises).

    Parameters
    ----------
    step, stab_step : int
        Keep every ``step``-th design line and every ``stab_step``-th extra line (>= 1).
    n_plants : int
        The first ``n_plants`` drives (1 to 5).

    Returns
    -------
    DualStageData
        A new object at every call (cheap; not cached).

    Raises
    ------
    ValueError
        An argument out of range.
    """
    d = chapter_data().data
    if int(step) < 1 or int(stab_step) < 1 or not 1 <= int(n_plants) <= d.n_plants:
        raise ValueError(f"step, stab_step >= 1 and 1 <= n_plants <= {d.n_plants}; got "
                         f"{step!r}, {stab_step!r}, {n_plants!r}")
    i = slice(None, None, int(step))
    j = slice(None, None, int(stab_step))
    p = slice(0, int(n_plants))
    return DualStageData(d.freq_hz[i], d.Ts, d.Gv[p, i], d.Gm[p, i], d.R[i], d.N[i],
                         d.stab_freq_hz[j], d.stab_Gv[p, j], d.stab_Gm[p, j])


def true_frf(n_lin: int = 20001) -> tuple:
    """The five true drives on a dense grid from 1 Hz to Nyquist (verification only).

    Parameters
    ----------
    n_lin : int
        Linear points above 100 Hz (about 1.3 Hz apart for the default); 200 log-spaced points
        lie below 100 Hz.

    Returns
    -------
    (f, Gv, Gm) : tuple of ndarray
        Hz, nm/V (design unit), nm/nm; cached per ``n_lin``.
    """
    return _true_frf(check_int(n_lin, "n_lin", min_value=2))


@functools.lru_cache(maxsize=2)
def _true_frf(n_lin: int):
    import control

    ch = chapter_data()
    Ts = ch.Ts
    fn = 0.5 / Ts
    fd = np.unique(np.concatenate([np.geomspace(1.0, 100.0, 200), np.linspace(100.0, fn * (1 - 1e-6), n_lin)]))
    Gv, Gm = [], []
    for p in ch.plants:
        vd = control.ss(p.vcm_d.A, p.vcm_d.B * VCM_UNIT, p.vcm_d.C, p.vcm_d.D * VCM_UNIT, Ts)
        Gv.append(evaluate(vd, fd))
        Gm.append(evaluate(p.pzt_d, fd))
    return fd, np.array(Gv), np.array(Gm)


# ------------------------------------------------------------------------------- the weights
def _weight_shaped(lo_db: float, hi_db: float, f1: float, f2: float):
    """``1/|W|`` equal to ``lo_db`` below ``f1``, ``hi_db`` above ``f2``, log-linear between."""
    def fn(f):
        f = np.asarray(f, float)
        x = np.clip((np.log10(np.maximum(f, 1e-9)) - np.log10(f1)) / (np.log10(f2) - np.log10(f1)), 0, 1)
        return 10 ** (-(lo_db + (hi_db - lo_db) * x) / 20)
    return fn


def _sd_duty(db_at_10hz: float):
    def fn(f):
        f = np.maximum(np.asarray(f, float), 1e-9)
        return 10 ** (-np.minimum(10.0, db_at_10hz + 40.0 * np.log10(f / 10.0)) / 20)
    return fn


def fig13_weights(stringent: bool = True) -> list[HinfSpec]:
    """The weights of this book's Fig. 13 experiment: :func:`~hddlib.datadriven.default_weights`
    with two changes.

    1. ``d: E r→e`` becomes ``|S_d| <= min(10 dB, MA_DUTY_DB_AT_10HZ + 40 log10(f/10 Hz))``: a
       dual-stage loop that must reject run-out better than the VCM loop alone (100-400 Hz). With
       the default set ``K_m = 0`` meets every dual-stage bound (the dual-stage loop is then the
       single-stage loop), so no tightening of a bound on ``K_m`` alone could make the sequential
       step infeasible; this requirement removes that escape.
    2. ``stringent=True``: ``d: U wv→um`` is lowered from 46 dB to :data:`STRINGENT_WV_UM` (30 dB
       below 300 Hz, back to 46 dB at 1 kHz), where ``U_{wv->um} ~ G_v S_v (1 - S_m)/G_m`` is
       fixed by ``K_v`` once the MA must act (see
       :func:`~hddlib.datadriven.strategies.km_pointwise_floor`).

    Parameters
    ----------
    stringent : bool
        Lower the ``U_{wv->um}`` bound as well (the more stringent set of Fig. 13).

    Returns
    -------
    list of HinfSpec
        The constraints, in the order and with the labels of the default set.

    Raises
    ------
    TypeError
        ``stringent`` not a bool.
    """
    if not isinstance(stringent, (bool, np.bool_)):
        raise TypeError(f"stringent must be a bool, got {stringent!r}")
    out = []
    for w in default_weights():
        if w.label == "d: E r→e":
            w = HinfSpec("dual", "S", _sd_duty(MA_DUTY_DB_AT_10HZ), "d: E r→e")
        elif w.label == "d: U wv→um" and stringent:
            lo, f1, f2 = STRINGENT_WV_UM
            w = HinfSpec("dual", "U_w0_u1", _weight_shaped(lo, 46.0, f1, f2), "d: U wv→um")
        out.append(w)
    return out


def _bound_db(spec, f, which="min"):
    """``1/|W|`` (SISO) or, for matrix weights, ``1/sigma_min(W)`` (``which="min"``, the paper's
    dotted line: a necessary bound on ``sigma_max(H)``) or ``1/sigma_max(W)`` (``"max"``:
    sufficient) in dB. ``sigma_max(W H) <= 1`` binds between the two, depending on the direction
    of ``H``."""
    w = spec.weight_on(f)
    Wm = np.asarray(w)
    if Wm.ndim == 2:
        sv = np.linalg.svd(Wm, compute_uv=False)
        s = np.linalg.norm(Wm) if spec.tf == "E_w_e" else (sv[-1] if which == "min" else sv[0])
        return np.full(f.shape, -20 * np.log10(s))
    return -db(w)


def weight_bounds() -> dict:
    """The bounds ``1/|W|`` of the default H-infinity constraints on every measured line
    (Figs. 16-21).

    Returns
    -------
    dict
        ``(loop, tf)`` -> :class:`WeightBound`; cached.
    """
    return _weight_bounds()


@functools.lru_cache(maxsize=1)
def _weight_bounds() -> dict:
    f = chapter_data().lines[0]
    out = {}
    for sp in default_weights():
        mimo = np.ndim(sp.weight_on(f[:1])) == 2 and sp.tf != "E_w_e"
        out[(sp.loop, sp.tf)] = WeightBound(sp.loop, sp.tf, sp.label, f, _bound_db(sp, f), _bound_db(sp, f, "max"),
                                            bool(mimo))
    return out


# ------------------------------------------------------------------------------- the designs
def design_kwargs(name: str, condition: str = "I") -> dict:
    """The keyword arguments :func:`design` passes to ``design_simo`` / ``design_sequential``
    for scenario ``name`` (besides the data and the weights).

    ``require_data_support=False``: the paper's linear grid (one line below 100 Hz, 95 Hz apart)
    fails :func:`~hddlib.datadriven.grids.check_data_support`
    (:func:`~hddlib.datadriven.strategies.data_support`); the chapter designs on it anyway, as
    the paper does, and certifies every design on the true models with :mod:`hddlib.lti`.

    Parameters
    ----------
    name : str
        Scenario of :data:`SCENARIOS`.
    condition : str
        ``"I"`` or ``"II"``.

    Returns
    -------
    dict
        ``eta_ym`` (nm^2), ``condition``, ``n_iter``, ``stop_rtol``, ``require_data_support``.

    Raises
    ------
    ValueError
        An unknown scenario or condition.
    """
    return {"eta_ym": SCENARIOS[_name(name)][1] ** 2, "condition": _condition(condition), "n_iter": N_ITER_MAX,
            "stop_rtol": STOP_RTOL, "require_data_support": False}


#: Outcomes computed elsewhere (:func:`use_design`, :func:`precompute_designs`), keyed
#: ``(name, condition, weight_set, seed)``: returned by :func:`design_outcome` before its cache.
_GIVEN: dict = {}


def design_outcome(name: str, condition: str = "I", weight_set: str = "default",
                   seed: int = SEED) -> DesignOutcome:
    """The design of scenario ``name`` (Table I) with the given condition and weights, or why it
    failed.

    Parameters
    ----------
    name : str
        Scenario of :data:`SCENARIOS` (``"SISO1"`` is the sequential strategy, the others SIMO).
    condition : str
        ``"I"`` or ``"II"``.
    weight_set : str
        ``"default"`` (:func:`~hddlib.datadriven.default_weights`) or ``"fig13"`` (the stringent
        set of the Fig. 13 experiment, :func:`fig13_weights`).
    seed : int
        Seed of the data (:func:`chapter_data`).

    Returns
    -------
    DesignOutcome
        Cached per argument set (a design registered by :func:`use_design` or
        :func:`precompute_designs` is returned instead).

    Raises
    ------
    ValueError
        An unknown scenario, condition or weight set, or a bad seed (before any computation).
    """
    key = _key(name, condition, weight_set, seed)
    if key in _GIVEN:
        return _GIVEN[key]
    return _design_outcome(*key)


@functools.lru_cache(maxsize=32)
def _design_outcome(name: str, condition: str, weight_set: str, seed: int) -> DesignOutcome:
    W = _weights(weight_set)
    kw = design_kwargs(name, condition)
    data = chapter_data(seed).data
    try:
        with warnings.catch_warnings():  # the failed check is stated once, in design.summary()
            warnings.simplefilter("ignore", DataSupportWarning)
            if SCENARIOS[name][0] == "SIMO":
                d = design_simo(data, weights=W, **kw)
            else:
                d = design_sequential(data, weights=W, **kw)
    except DesignError as e:  # a failed design is a result: its status and message, no exception object
        return DesignOutcome(name, condition, weight_set, seed, False, None, e.status, getattr(e, "_message", str(e)),
                             e.iteration, e.stage, e.margin)
    return DesignOutcome(name, condition, weight_set, seed, True, d, "feasible", None, None, None, None)


def design(name: str, condition: str = "I", weight_set: str = "default", seed: int = SEED):
    """The finished design of scenario ``name`` (see :func:`design_outcome`).

    Parameters
    ----------
    name, condition, weight_set, seed
        As for :func:`design_outcome`.

    Returns
    -------
    DecouplingDesign
        Shared with every caller (cached).

    Raises
    ------
    ValueError
        Bad arguments (before any computation).
    hddlib.datadriven.DesignError
        The design failed (a new exception at every call, made from the cached outcome).
    """
    out = design_outcome(name, condition, weight_set, seed)
    if not out.feasible:
        raise out.error()
    return out.design


def _ok(name, condition="I"):
    """The design, or ``None`` if it failed."""
    out = design_outcome(name, condition)
    return out.design if out.feasible else None


def use_design(name: str, d, condition: str = "I", weight_set: str = "default", seed: int = SEED) -> None:
    """Let :func:`design` (and every result built on it) reuse a design computed by an explicit call.

    Parameters
    ----------
    name, condition, weight_set, seed
        As for :func:`design_outcome`.
    d : DecouplingDesign
        The design; it must have been made with the arguments :func:`design` would use
        (strategy, eta_ym, condition, maximum iterations and stopping tolerance).

    Raises
    ------
    ValueError
        Bad arguments, or ``d`` made with other settings.
    """
    key = _key(name, condition, weight_set, seed)
    want = design_kwargs(name, condition)
    strat = SCENARIOS[name][0]
    got = {"eta_ym": d.params.get("eta_ym"), "condition": d.params.get("condition"),
           "n_iter": d.params.get("n_iter_max"), "stop_rtol": d.params.get("stop_rtol"),
           "require_data_support": d.params.get("require_data_support")}
    if d.strategy != strat or got != want:
        raise ValueError(f"design for {name!r} must be {strat} with {want}, got {d.strategy} with {got}")
    _GIVEN[key] = DesignOutcome(*key, True, d, "feasible", None, None, None, None)


def iterations(name: str, condition: str = "I") -> int:
    """Iterations the design of ``name`` ran (the longest step for the sequential strategy).

    Parameters
    ----------
    name, condition : str
        As for :func:`design`.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        As for :func:`design`.
    hddlib.datadriven.DesignError
        The design failed (as for :func:`design`).
    """
    d = design(name, condition)
    return max(len(r.records) for r in d.results)


def _timed_design(key: tuple, serialise: bool = False):
    t0 = time.perf_counter()
    d = _design_outcome(*key)
    sec = time.perf_counter() - t0
    if serialise:  # the design's weights and problem hold closures: cloudpickle (a dask dependency)
        import cloudpickle

        d = cloudpickle.dumps(d)
    return key, d, sec


def precompute_designs(keys=REPRODUCE_DESIGNS, workers: int | None = None, seed: int = SEED) -> dict:
    """Compute the designs ``keys`` in ``workers`` processes and let :func:`design` return them.

    The designs are independent, so on a machine with two cores two run at a time (the order of
    ``keys`` is the order they start: longest first keeps both cores busy to the end). Worker
    processes use one BLAS thread, as the book's notebooks and tests do, so a design is the same
    to the last digit wherever it was computed. Keys already registered (:func:`use_design`, an
    earlier call) are skipped.

    Parameters
    ----------
    keys : sequence of tuple
        ``(name, condition, weight_set)`` per design.
    workers : int, optional
        Processes (default: the number of cores, at most the number of designs); 1 computes them
        here, one after the other.
    seed : int
        Seed of the data.

    Returns
    -------
    dict
        ``{(name, condition, weight_set): seconds}`` for the designs computed by this call.

    Raises
    ------
    ValueError
        A bad key (scenario, condition, weight set) or ``workers < 1``, before any computation.
    """
    seed = _seed(seed)
    keys = [(str(n), str(c), str(w)) for n, c, w in keys]
    for n, c, w in keys:
        if n not in SCENARIOS:
            raise ValueError(f"unknown scenario {n!r} in keys; choose from {', '.join(SCENARIOS)}")
        if c not in CONDITIONS:
            raise ValueError(f"condition must be 'I' or 'II' in keys, got {c!r}")
        _weight_set(w)
    todo = [k for k in dict.fromkeys(keys) if (*k, seed) not in _GIVEN]
    if workers is None:
        workers = os.cpu_count() or 1
    if int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    workers = min(int(workers), len(todo))
    out = {}
    if workers <= 1:
        for k in todo:
            _, d, sec = _timed_design((*k, seed))
            _GIVEN[(*k, seed)] = d
            out[k] = DESIGN_SECONDS[k] = sec
        return out
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from ..reproduce import one_blas_thread_env

    with one_blas_thread_env(), ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
        for key, d, sec in ex.map(_timed_design, [(*k, seed) for k in todo], [True] * len(todo)):
            _GIVEN[key] = pickle.loads(d)
            out[key[:3]] = DESIGN_SECONDS[key[:3]] = sec
    return out


def fig15_disk(center: complex = 2.0 + 1.2j, radius: float = 1.1) -> Fig15Disk:
    """The disk Fig. 15 draws, checked: it must exclude the origin (``|center| > radius > 0``),
    the premise of the construction (Theorem IV.1). Raises ``ValueError`` otherwise."""
    center = complex(center)
    radius = float(radius)
    if not (np.isfinite(center) and np.isfinite(radius) and radius > 0):
        raise ValueError(f"center must be a finite complex number and radius a positive number, got "
                         f"{center!r} and {radius!r}")
    if abs(center) <= radius:
        raise ValueError("center must lie outside the disk (|center| > radius) for the construction")
    return Fig15Disk(center, radius, abs(center) - radius)


# ---------------------------------------------------------------------- what the figures show
def history(name: str, condition: str = "I") -> IterationHistory:
    """The H2 quantities of a design over its iterations (Figs. 6, 8, 9, 14).

    Parameters
    ----------
    name, condition : str
        As for :func:`design`.

    Returns
    -------
    IterationHistory
        Cached per argument set.

    Raises
    ------
    ValueError
        As for :func:`design`.
    hddlib.datadriven.DesignError
        The design failed (as for :func:`design`).
    """
    return _history(_name(name), _condition(condition))


@functools.lru_cache(maxsize=16)
def _history(name: str, condition: str) -> IterationHistory:
    d = design(name, condition)
    rms = {q: np.sqrt(np.array(v)) for q, v in d.history.items()}
    bound = {q: np.sqrt(np.array(d.bounds[q])) for q in d.history if q in d.bounds}
    return IterationHistory(name, condition, rms, bound, bool(d.params.get("converged")), d.params.get("stopped"),
                            max(len(r.records) for r in d.results))


def loops(name: str, condition: str = "I") -> ScenarioLoops:
    """The closed loops of a final design on every measured line, and its sensitivities with the
    true drives on the dense grid of :func:`true_frf` (Figs. 7, 10, 16-21).

    Parameters
    ----------
    name, condition : str
        As for :func:`design`.

    Returns
    -------
    ScenarioLoops
        Cached per argument set.

    Raises
    ------
    ValueError
        As for :func:`design`.
    hddlib.datadriven.DesignError
        The design failed (as for :func:`design`).
    """
    return _loops(_name(name), _condition(condition))


@functools.lru_cache(maxsize=16)
def _loops(name: str, condition: str) -> ScenarioLoops:
    d = design(name, condition)
    ch = chapter_data()
    f, Gv, Gm = ch.lines
    cl = closed_loops_frf(d.controller, f, Gv, Gm)
    fd, Gvt, Gmt = true_frf()
    clt = closed_loops_frf(d.controller, fd, Gvt, Gmt)
    return ScenarioLoops(name, condition, ch.Ts, f, cl, fd, clt["single"]["S"], clt["dual"]["S"])


def compensators(name: str, condition: str = "I") -> Compensators:
    """``K_v`` and ``K_m`` of a final design from 10 Hz to 25 kHz (Fig. 11).

    Parameters
    ----------
    name, condition : str
        As for :func:`design`.

    Returns
    -------
    Compensators
        Cached per argument set.

    Raises
    ------
    ValueError
        As for :func:`design`.
    hddlib.datadriven.DesignError
        The design failed (as for :func:`design`).
    """
    return _compensators(_name(name), _condition(condition))


@functools.lru_cache(maxsize=16)
def _compensators(name: str, condition: str) -> Compensators:
    d = design(name, condition)
    f = np.geomspace(10, 25000, 600)
    return Compensators(name, f, d.controller.kv(f), d.controller.km(f))


def closed_loop_at(name: str, k: int, loop: str, tf: str) -> ClosedLoopView:
    """One closed loop of scenario ``name`` (condition I) after iteration ``k``, on every measured
    line (the widget of the chapter).

    Parameters
    ----------
    name : str
        Scenario.
    k : int
        Iteration (>= 1; beyond the last it is the last).
    loop : str
        ``"single"`` or ``"dual"``.
    tf : str
        A closed loop of that loop (:data:`LOOP_TFS`).

    Returns
    -------
    ClosedLoopView
        Cached per argument set (``feasible=False`` if the design failed).

    Raises
    ------
    ValueError, TypeError
        Bad arguments, before any computation.
    """
    name = _name(name)
    k = check_int(k, "k (the iteration)", min_value=1)
    check_choice(loop, "loop", tuple(LOOP_TFS))
    check_choice(tf, f"tf (a closed loop of the {loop} loop)", LOOP_TFS[loop])
    return _closed_loop_at(name, k, loop, tf)


@functools.lru_cache(maxsize=64)
def _closed_loop_at(name: str, k: int, loop: str, tf: str) -> ClosedLoopView:
    d = _ok(name)
    if d is None:
        return ClosedLoopView(name, k, loop, tf, False, None, None, None, None)
    ch = chapter_data()
    f, Gv, Gm = ch.lines
    k = min(int(k), iterations(name))
    ctrl = controller_at(d, k)
    H = closed_loops_frf(ctrl, f, Gv, Gm)[loop][tf]
    if H.ndim > 2:
        H = np.linalg.svd(np.moveaxis(H, -1, 1), compute_uv=False)[..., 0]
    wb = weight_bounds().get((loop, tf))
    return ClosedLoopView(name, k, loop, tf, True, ch.Ts, f, H, None if wb is None else wb.inv_min_db)


# --------------------------------------------------------------------------- the verification
def verification(name: str, condition: str = "I", seed: int = SEED, weight_set: str = "default") -> Verification:
    """:func:`~hddlib.datadriven.strategies.verify_design` of a design with the true drives
    (10x denser grid, whole circle), against the weights the design was made with.

    Parameters
    ----------
    name, condition, seed, weight_set
        As for :func:`design_outcome`.

    Returns
    -------
    Verification
        Cached per argument set.

    Raises
    ------
    ValueError
        As for :func:`design`.
    hddlib.datadriven.DesignError
        The design failed (as for :func:`design`).
    """
    return _verification(*_key(name, condition, weight_set, seed))


@functools.lru_cache(maxsize=16)
def _verification(name: str, condition: str, weight_set: str, seed: int) -> Verification:
    d = design(name, condition, weight_set=weight_set, seed=seed)
    ch = chapter_data(seed)
    return verify_design(d, ch.plants, ch.f, weights=_weights(weight_set))


def _margins_on(ctrl, f, Gv, Gm):
    Ls = Gv * ctrl.kv(f)[None]
    kb = ctrl.kbar(f)
    Ld = Gv * kb[0][None] + Gm * kb[1][None]
    return margins_from_frf(f, Ls), margins_from_frf(f, Ld)


def margins(name: str, condition: str = "I") -> Margins:
    """Worst-case margins (Eqs. 61-65) of a design on every measured line and with the true drives.

    Parameters
    ----------
    name, condition : str
        As for :func:`design`.

    Returns
    -------
    Margins
        Cached per argument set.

    Raises
    ------
    ValueError
        As for :func:`design`.
    hddlib.datadriven.DesignError
        The design failed (as for :func:`design`).
    """
    return _margins(_name(name), _condition(condition))


@functools.lru_cache(maxsize=16)
def _margins(name: str, condition: str) -> Margins:
    ctrl = design(name, condition).controller
    return Margins(name, condition, _margins_on(ctrl, *chapter_data().lines), _margins_on(ctrl, *true_frf()))


def table1() -> tuple:
    """Table I: the design scenarios.

    Returns
    -------
    (header, rows) : tuple
        Column names and one row of strings and numbers per scenario.
    """
    header = ["index", "scenario", "strategy", "eta_ym (nm^2)", "marker"]
    rows = [[i + 1, n, s, f"{e:.0f}^2", mk] for i, (n, (s, e, mk)) in enumerate(SCENARIOS.items())]
    return header, rows


def _margin_table(which):
    """Rows per scenario: the paper, ours on every measured line, ours with the true models."""
    paper = PAPER_TABLE2 if which == 0 else PAPER_TABLE3
    header = ["scenario", "source", "peak dB", "GM dB", "PM deg", "f_GM Hz", "f_PM Hz"]
    fmts = ("{:.2f}", "{:.2f}", "{:.1f}", "{:.0f}", "{:.0f}")
    rows = []
    for n in SCENARIOS:
        if _ok(n) is None:
            continue
        m = margins(n)
        rows.append([n, "paper"] + [fm.format(p) for p, fm in zip(paper[n], fmts)])
        for src, pair in (("data", m.data), ("true", m.true)):
            w = pair[which].worst
            ours = (w.peak_db, w.gm_db, w.pm_deg, w.f_gm, w.f_pm)
            rows.append(["", src] + [fm.format(o) for o, fm in zip(ours, fmts)])
    return header, rows


def table2() -> tuple:
    """Table II: worst-case single-stage margins (Eqs. 61-65): the paper; ours from the FRF data on
    every measured line (9.8 Hz to 25.19 kHz); ours with the true models (1 Hz to Nyquist).

    Returns
    -------
    (header, rows) : tuple
        Column names and three rows of strings per feasible scenario.
    """
    return _margin_table(0)


def table3() -> tuple:
    """Table III: worst-case dual-stage margins (open loop r -> y), as :func:`table2`.

    Returns
    -------
    (header, rows) : tuple
        Column names and three rows of strings per feasible scenario.
    """
    return _margin_table(1)


def scenario_metrics(name: str) -> ScenarioMetrics:
    """RMS values (design lines, FRF data), true-model pole radius and worst margins of one
    scenario (condition I).

    Parameters
    ----------
    name : str
        Scenario.

    Returns
    -------
    ScenarioMetrics
        Cached per scenario.

    Raises
    ------
    ValueError
        As for :func:`design`.
    hddlib.datadriven.DesignError
        The design failed (as for :func:`design`).
    """
    return _scenario_metrics(_name(name))


@functools.lru_cache(maxsize=8)
def _scenario_metrics(name: str) -> ScenarioMetrics:
    d = design(name)
    v = verification(name)
    m = margins(name)
    ms, md = m.data
    mt = m.true
    h = {k: float(np.sqrt(x[-1])) for k, x in d.history.items()}
    return ScenarioMetrics(
        dual_e_rms=h["e_dual"], single_e_rms=h["e_single"], dual_uv_rms=h["uv_dual"],
        single_uv_rms=h["uv_single"], ym_rms=h["ym"],
        max_cl_pole_radius=max(v.max_pole_radius.values()),
        worst_gm_db=min(ms.worst.gm_db, md.worst.gm_db),
        worst_pm_deg=min(ms.worst.pm_deg, md.worst.pm_deg),
        s_peak_db=max(ms.worst.peak_db, md.worst.peak_db),
        true_worst_gm_db=min(mt[0].worst.gm_db, mt[1].worst.gm_db),
        true_worst_pm_deg=min(mt[0].worst.pm_deg, mt[1].worst.pm_deg),
        true_s_peak_db=max(mt[0].worst.peak_db, mt[1].worst.peak_db),
        iterations=iterations(name), converged=bool(d.params.get("converged")),
        worst_hinf_dense=v.worst_hinf, worst_hinf_label=v.worst_label, seconds=d.seconds)


# ---------------------------------------------------------------------------- order reduction
def _stable_parts(d):
    """``K_v`` without its integrator (q1/q_v) and ``K_m`` as discrete state space."""
    from ..datadriven.parameterizations import simo_polys_to_ss

    c = d.controller
    kv_den_noint = np.polydiv(c.kv_den[::-1], np.array([1.0, -1.0])[::-1])[0][::-1]
    return simo_polys_to_ss(c.kv_num, kv_den_noint, c.Ts), simo_polys_to_ss(c.km_num, c.km_den, c.Ts)


def _orders(order_kv, order_km) -> tuple[int, int]:
    return (check_int(order_kv, "order_kv", min_value=1), check_int(order_km, "order_km", min_value=1))


def reduction(name: str, order_kv: int = 16, order_km: int = 20, condition: str = "I") -> Reduction:
    """The Fig. 12 reduction of a design's compensators, by one stated rule.

    1. ``K_v`` without its integrator: DC-matched discrete balanced truncation to ``order_kv``
       states (:func:`hddlib.reduction.balanced_truncation`, ``method="matchdc"``, so that the
       integral gain survives); ``K_m``: balanced truncation to ``order_km`` states;
    2. every pole-zero pair of a reduced compensator that changes its response by at most
       :data:`hddlib.reduction.PAIR_REL_CHANGE` (1 %) anywhere on the unit circle is cancelled
       (:func:`hddlib.reduction.cancel_pole_zero_pairs`): such a pair is no state of the
       controller, and its pole stays a closed-loop pole wherever it sits.

    Parameters
    ----------
    name, condition : str
        As for :func:`design`.
    order_kv, order_km : int
        Truncation orders (``K_v`` without its integrator), >= 1.

    Returns
    -------
    Reduction
        Cached per argument set.

    Raises
    ------
    ValueError, TypeError
        Bad arguments (before any computation); a failed design.
    hddlib.datadriven.DesignError
        The design failed (as for :func:`design`).
    """
    order_kv, order_km = _orders(order_kv, order_km)
    return _reduction(_name(name), order_kv, order_km, _condition(condition))


@functools.lru_cache(maxsize=16)
def _reduction(name: str, order_kv: int, order_km: int, condition: str) -> Reduction:
    from ..reduction import balanced_truncation, cancel_pole_zero_pairs, hankel_singular_values

    d = design(name, condition)
    kvs, kms = _stable_parts(d)
    kvr, _ = balanced_truncation(kvs, order_kv, method="matchdc")  # keeps the low-frequency gain
    kmr, _ = balanced_truncation(kms, order_km)
    kvr, pv = cancel_pole_zero_pairs(kvr)
    kmr, pm = cancel_pole_zero_pairs(kmr)
    f = np.geomspace(10, 25000, 500)
    zi = np.exp(-2j * np.pi * f * d.controller.Ts)
    integ = 1 / (1 - zi)
    full_v, red_v = evaluate(kvs, f) * integ, evaluate(kvr, f) * integ
    full_m, red_m = evaluate(kms, f), evaluate(kmr, f)
    err_v = float(np.max(np.abs(red_v - full_v) / np.abs(full_v)))
    err_m = float(np.max(np.abs(red_m - full_m) / np.abs(full_m)))
    return Reduction(name, condition, order_kv, order_km, kvr, kmr, kvs, kms, tuple(pv), tuple(pm), kvr.nstates,
                     kmr.nstates, float(np.max(np.abs(np.linalg.eigvals(kvr.A)))), hankel_singular_values(kvs),
                     hankel_singular_values(kms), d.controller.Ts, f, full_v, red_v, full_m, red_m, err_v, err_m)


def _ss_to_polys(sys):
    """Numerator and denominator of a discrete SISO state space as polynomials in z^-1 (lowest
    power first; the form of :class:`DecouplingController`)."""
    import control

    tf = control.ss2tf(sys)
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    num = np.concatenate([np.zeros(den.size - num.size), num])  # proper: pad to the degree of den
    return num / den[0], den / den[0]


def _controller_of(r: Reduction):
    from ..datadriven.strategies import DecouplingController

    vn, vd = _ss_to_polys(r.kv)
    mn, md = _ss_to_polys(r.km)
    return DecouplingController(vn, np.convolve(vd, [1.0, -1.0]), mn, md, r.Ts)


def reduced_controller(name: str, order_kv: int = 16, order_km: int = 20, condition: str = "I"):
    """The Fig. 12 reduced compensators of a design as a controller.

    ``K_v`` = integrator times the DC-matched balanced truncation of its stable part to
    ``order_kv`` states, ``K_m`` balanced-truncated to ``order_km`` states, each with its
    near-cancelling pole-zero pairs removed (:func:`reduction` states the rule).

    Parameters
    ----------
    name, order_kv, order_km, condition
        As for :func:`reduction`.

    Returns
    -------
    DecouplingController
        A new object at every call (the reduction itself is cached).
    """
    return _controller_of(reduction(name, order_kv, order_km, condition))


def _true_plants(p, Ts):
    """Drive ``p``'s true single-stage (``G_v``) and dual-stage (``[G_v G_m]``) plants, VCM in
    the design unit."""
    import control

    vd = control.ss(p.vcm_d.A, p.vcm_d.B * VCM_UNIT, p.vcm_d.C, p.vcm_d.D * VCM_UNIT, Ts)
    pz = p.pzt_d
    nv, nm = vd.nstates, pz.nstates
    dual = control.ss(np.block([[vd.A, np.zeros((nv, nm))], [np.zeros((nm, nv)), pz.A]]),
                      np.block([[vd.B, np.zeros((nv, 1))], [np.zeros((nm, 1)), pz.B]]),
                      np.hstack([vd.C, pz.C]), np.hstack([vd.D, pz.D]), Ts)
    return vd, dual


def certify_controller(ctrl, plants=None) -> Certificate:
    """Certify a controller on the true models with :mod:`hddlib.lti`.

    For every drive and both loops (single stage ``u_v = K_v e``; dual stage, Fig. 3 blocks,
    nothing cancelled): the closed-loop pole radius from the eigenvalues of the closed-loop
    ``A`` (the frequency of the outermost pole), and the peak of ``|S|`` over the whole unit
    circle (:func:`hddlib.lti.peak_gain`, level sets: it cannot step over a resonance) with its
    frequency.

    Parameters
    ----------
    ctrl : DecouplingController
        The controller.
    plants : sequence, optional
        True drives (default: those of :func:`chapter_data`).

    Returns
    -------
    Certificate
        Worst over the drives (not cached: a controller is not hashable).
    """
    from .. import lti
    from ..datadriven.strategies import _closed_loop_poles, _true_maps

    plants = chapter_data().plants if plants is None else plants
    Ts = ctrl.Ts
    Kv, Kb = ctrl.kv_ss(), ctrl.kbar_ss()
    out = {"radius": 0.0, "radius_f_hz": float("nan")}
    for loop in ("single", "dual"):
        out[f"s_peak_{loop}_db"], out[f"s_peak_{loop}_f_hz"] = -np.inf, float("nan")
    for p in plants:
        vd, dual = _true_plants(p, Ts)
        for loop, P, K in (("single", vd, Kv), ("dual", dual, Kb)):
            ev = _closed_loop_poles(P, K)
            j = int(np.argmax(np.abs(ev)))
            if abs(ev[j]) > out["radius"]:
                out["radius"] = float(abs(ev[j]))
                out["radius_f_hz"] = float(abs(np.angle(ev[j])) / (2 * np.pi * Ts))
            pk = lti.peak_gain(_true_maps(P, K, loop)["S"], stable_only=False)
            v = float(20 * np.log10(pk.value))
            if v > out[f"s_peak_{loop}_db"]:
                out[f"s_peak_{loop}_db"], out[f"s_peak_{loop}_f_hz"] = v, float(pk.freq_hz)
    return Certificate(out["radius"], out["radius_f_hz"], out["s_peak_single_db"], out["s_peak_single_f_hz"],
                       out["s_peak_dual_db"], out["s_peak_dual_f_hz"], out["radius"] < 1.0)


def h2_values(ctrl, data=None) -> H2Values:
    """Averaged RMS values (Eqs. 50-55) of a controller on the design lines of the FRF data, with
    the design's quadrature (trapezoid over the 200 design lines, one-sided PSDs R, N).

    Parameters
    ----------
    ctrl : DecouplingController
        The controller.
    data : DualStageData, optional
        The data (default: :func:`chapter_data`'s).

    Returns
    -------
    H2Values
        Not cached (a controller is not hashable).
    """
    from ..datadriven import trapezoid_weights

    data = chapter_data().data if data is None else data
    f = data.freq_hz
    cl = closed_loops_frf(ctrl, f, data.Gv, data.Gm)
    w = trapezoid_weights(f)
    R, N = data.R, data.N

    def var(H, psd):
        return float(np.mean(np.sum(w * psd * np.abs(H) ** 2, axis=-1)))

    s, d = cl["single"], cl["dual"]
    v = {"e_dual": var(d["S"], R) + var(d["T"], N), "e_single": var(s["S"], R) + var(s["T"], N),
         "uv_dual": var(d["U_r_u0"], R + N), "uv_single": var(s["U_r_u0"], R + N),
         "ym": var(d["Y_r_y1"], R + N)}
    return H2Values(**{k: float(np.sqrt(x)) for k, x in v.items()})


def reduced_check(names=("SIMO1", "SIMO2", "SIMO3", "SIMO4"), order_kv: int = 16, order_km: int = 20) -> dict:
    """The Fig. 12 reduced controllers closed around the true models, beside the full order,
    certified with :mod:`hddlib.lti` (:func:`certify_controller`).

    Parameters
    ----------
    names : sequence of str
        Scenarios (condition I); failed designs are left out.
    order_kv, order_km : int
        Truncation orders (:func:`reduction`).

    Returns
    -------
    dict
        ``{name: ReducedCheck}``, each cached per ``(name, order_kv, order_km)``.

    Raises
    ------
    ValueError, TypeError
        An unknown scenario or a bad order, before any computation.
    """
    if isinstance(names, str):
        raise TypeError(f"names must be a sequence of scenario names, got the string {names!r}")
    names = [_name(n) for n in names]
    order_kv, order_km = _orders(order_kv, order_km)
    return {n: _reduced_check(n, order_kv, order_km) for n in names if _ok(n) is not None}


@functools.lru_cache(maxsize=16)
def _reduced_check(name: str, order_kv: int, order_km: int) -> ReducedCheck:
    from types import SimpleNamespace

    ch = chapter_data()
    d = design(name)
    r = reduction(name, order_kv, order_km)
    red = _controller_of(r)
    kvs = r.kv_full
    info = {"full": {"states_kv": kvs.nstates, "states_km": r.km_full.nstates,
                     "kv_pole_radius": float(np.max(np.abs(np.linalg.eigvals(kvs.A)))), "pairs_kv": (),
                     "pairs_km": ()},
            "reduced": {"states_kv": r.states_kv, "states_km": r.states_km, "kv_pole_radius": r.kv_pole_radius,
                        "pairs_kv": r.pairs_kv, "pairs_km": r.pairs_km}}
    row = {}
    for kind, c in (("full", d.controller), ("reduced", red)):
        v = verify_design(SimpleNamespace(controller=c), ch.plants, ch.f)
        cert = certify_controller(c, ch.plants)
        h = h2_values(c)
        row[kind] = ReducedLoop(max_pole_radius=cert.radius, radius=cert.radius, radius_f_hz=cert.radius_f_hz,
                                s_peak_single_db=cert.s_peak_single_db, s_peak_single_f_hz=cert.s_peak_single_f_hz,
                                s_peak_dual_db=cert.s_peak_dual_db, s_peak_dual_f_hz=cert.s_peak_dual_f_hz,
                                stable=cert.stable, worst_hinf=v.worst_hinf, worst_label=v.worst_label,
                                e_dual=h.e_dual, e_single=h.e_single, uv_dual=h.uv_dual, uv_single=h.uv_single,
                                ym=h.ym, **info[kind])
    return ReducedCheck(name, order_kv, order_km, row["full"], row["reduced"])


# ------------------------------------------------------------------------------------ Fig. 13
def fig13_experiment() -> Fig13Experiment:
    """Fig. 13 experiment: SIMO1 and SISO1 with the weights of :func:`fig13_weights`.

    Both designs with the stringent set; the smallest ``max_i |U_{wv->um}|`` that *any* ``K_m``
    can reach with SISO1's fixed ``K_v`` while meeting the other dual-stage bounds, and ``mu(f)``
    of :func:`~hddlib.datadriven.strategies.km_pointwise_floor` for the two ``K_v`` (above 1, no
    ``K_m`` value meets every dual-stage bound at that frequency); the worst ratios of the
    Table I designs against the less stringent set.

    Returns
    -------
    Fig13Experiment
        Cached.
    """
    return _fig13_experiment()


@functools.lru_cache(maxsize=1)
def _fig13_experiment() -> Fig13Experiment:
    ch = chapter_data()
    data = ch.data
    f = data.freq_hz
    loose_set, tight_set = fig13_weights(stringent=False), fig13_weights(stringent=True)
    loose = next(w for w in loose_set if w.label == "d: U wv→um")
    tight = next(w for w in tight_set if w.label == "d: U wv→um")
    o_simo = design_outcome("SIMO1", weight_set="fig13")
    o_seq = design_outcome("SISO1", weight_set="fig13")
    d_simo = o_simo.design
    base_seq, base_simo = _ok("SISO1"), _ok("SIMO1")
    # the Table I designs meet the less stringent Fig. 13 set: both strategies are feasible there
    vs_loose = {n: max(hinf_on_grid(d.controller, f, data.Gv, data.Gm, loose_set).values())
                for n, d in (("SIMO1", base_simo), ("SISO1", base_seq))}
    sel = f <= FIG13_F_MAX
    fs = f[sel]
    pw = {}
    for n, d in (("SISO1", base_seq), ("SIMO1 (stringent)", d_simo)):
        if d is None:
            continue
        c = d.controller
        r = km_pointwise_floor(c.kv(fs), fs, data.Gv[:, sel], data.Gm[:, sel], data.Ts, tight_set, extra=c.km(fs))
        # what K_v sets: the single-stage E_{wv->e} = G_v S_v (max over the drives, dB)
        ewv = db(np.max(np.abs(closed_loops_frf(c, fs, data.Gv[:, sel], data.Gm[:, sel])["single"]["E_w0_e"]),
                        axis=0))
        pw[n] = PointwiseFloor(r.freq_hz, r.mu, r.floor_db, r.k_best, ewv)
    curve = e_rms = radius = worst = label = None
    if o_simo.feasible:
        curve = closed_loops_frf(d_simo.controller, f, data.Gv, data.Gm)["dual"]["U_w0_u1"]
        e_rms = float(np.sqrt(d_simo.history["e_dual"][-1]))
        v = verification("SIMO1", weight_set="fig13")  # true models, 10x grid
        radius, worst, label = max(v.max_pole_radius.values()), v.worst_hinf, v.worst_label
    return Fig13Experiment(o_simo.feasible, o_seq.feasible, o_simo.status, o_seq.status, vs_loose, pw, f,
                           -db(loose.weight_on(f)), -db(tight.weight_on(f)), curve, e_rms, radius, worst, label)


# ----------------------------------------------------------------------- the stopping decision
def _objective(d) -> np.ndarray:
    r = d.results[0]
    return np.array([rec.h2[r.problem.objective.name] for rec in r.records], float)


def _shadow_design(key: tuple):
    name, condition, seed = key
    kw = design_kwargs(name, condition)
    data = chapter_data(seed).data
    try:
        with warnings.catch_warnings():  # as in _design_outcome
            warnings.simplefilter("ignore", DataSupportWarning)
            d = design_simo(data, weights=_weights("default"), tol=SHADOW_TOL, **kw)
    except DesignError as e:  # a result, as for the designs
        return key, ShadowDesign(name, condition, seed, False, None, False, e.status)
    return key, ShadowDesign(name, condition, seed, True, _objective(d), bool(d.params.get("converged")), "feasible")


#: Shadows computed in worker processes by :func:`shadow_designs`, keyed ``(name, condition, seed)``.
_GIVEN_SHADOWS: dict = {}
#: Keys :func:`_shadow` has computed in this process (so that :func:`shadow_designs` skips them).
_SHADOW_KEYS: set = set()


@functools.lru_cache(maxsize=16)
def _shadow(name: str, condition: str, seed: int) -> ShadowDesign:
    out = _shadow_design((name, condition, seed))[1]
    _SHADOW_KEYS.add((name, condition, seed))
    return out


def shadow_designs(names=("SIMO1", "SIMO2", "SIMO3", "SIMO4"), conditions=("I", "II"),
                   workers: int | None = None, seed: int = SEED) -> dict:
    """The SIMO designs of ``names`` x ``conditions`` solved again with the tighter solver
    tolerance :data:`SHADOW_TOL`.

    Parameters
    ----------
    names : sequence of str
        SIMO scenarios.
    conditions : sequence of str
        ``"I"`` and/or ``"II"``.
    workers : int, optional
        Processes for the shadows not computed yet (default: the number of cores; one shadow, or
        ``workers=1``, is computed here).
    seed : int
        Seed of the data.

    Returns
    -------
    dict
        ``{(name, condition): ShadowDesign}``; each shadow cached per ``(name, condition, seed)``.

    Raises
    ------
    ValueError
        A scenario that is not SIMO, a bad condition or ``workers < 1``, before any computation.
    """
    seed = _seed(seed)
    keys = [(str(n), str(c), seed) for n in names for c in conditions]
    for n, c, _ in keys:
        if SCENARIOS.get(n, ("",))[0] != "SIMO":
            simo = ", ".join(k for k, v in SCENARIOS.items() if v[0] == "SIMO")
            raise ValueError(f"names must be SIMO scenarios ({simo}), got {n!r}")
        _condition(c)
    if workers is not None and int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    todo = [k for k in dict.fromkeys(keys) if k not in _GIVEN_SHADOWS and k not in _SHADOW_KEYS]
    workers = min(int(workers or os.cpu_count() or 1), max(len(todo), 1))
    if todo and workers > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        from ..reproduce import one_blas_thread_env

        with one_blas_thread_env(), ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
            for k, s in ex.map(_shadow_design, todo):
                _GIVEN_SHADOWS[k] = s
    return {k[:2]: _GIVEN_SHADOWS[k] if k in _GIVEN_SHADOWS else _shadow(*k) for k in keys}


def stop_decision(name: str, condition: str = "I", seed: int = SEED) -> StopDecision:
    """How firmly the arithmetic fixes the iteration at which a SIMO design stops.

    The design stops at iteration ``k`` when the objective's last two relative changes are below
    :data:`~hddlib.datadriven.strategies.STOP_RTOL` (:func:`~hddlib.datadriven.strategies.stopping_rule`);
    the changes that decide it are the last three (the one that failed at ``k - 1`` and the two
    that pass). Rounding moves them: the *spread* is the largest difference, relative to the
    threshold, between the design's last four changes and those of its shadow
    (:func:`shadow_designs`, the same design with a 100 times tighter solver tolerance). The count
    is a **knife edge** when the shadow stops at another iteration, or when a deciding change lies
    within :data:`KNIFE_EDGE_SPREADS` spreads of the threshold; it is then printed as ``"≈"`` and
    the count rounded to the nearest 5 (it is determined only to about one iteration).

    Parameters
    ----------
    name : str
        A SIMO scenario.
    condition : str
        ``"I"`` or ``"II"``.
    seed : int
        Seed of the data.

    Returns
    -------
    StopDecision

    Raises
    ------
    ValueError
        Bad arguments; or the design or its shadow failed (nothing to compare).
    """
    key = _key(name, condition, "default", seed)
    sh = shadow_designs((key[0],), (key[1],), seed=key[3])[(key[0], key[1])]
    out = design_outcome(*key)
    if not out.feasible or not sh.feasible:
        raise ValueError(f"{name} condition {condition}: the design or its shadow failed; nothing to compare")
    d = out.design
    return stop_knife_edge(_objective(d), sh.objective, converged=bool(d.params.get("converged")))


def stop_knife_edge(objective, shadow_objective, converged: bool = True, rtol: float = STOP_RTOL) -> StopDecision:
    """The arithmetic of :func:`stop_decision` on two objective histories (the design's and its
    shadow's, one value per iteration).

    Parameters
    ----------
    objective, shadow_objective : array_like
        1-D histories of at least two iterations.
    converged : bool
        ``False`` (the run ended at its cap or on another condition, not by the stopping rule)
        always counts as a knife edge.
    rtol : float
        The stopping rule's threshold.

    Returns
    -------
    StopDecision

    Raises
    ------
    ValueError
        Histories that are not 1-D with at least two iterations.
    """
    ja, jb = (np.asarray(j, float) for j in (objective, shadow_objective))
    if ja.ndim != 1 or jb.ndim != 1 or ja.size < 2 or jb.size < 2:
        raise ValueError("objective and shadow_objective must be 1-D histories of at least two iterations")
    ra, rb = (np.abs(np.diff(j)) / np.abs(j[:-1]) / rtol for j in (ja, jb))
    m = min(ra.size, rb.size)
    spread = float(np.max(np.abs(ra[max(m - 4, 0):m] - rb[max(m - 4, 0):m])))
    margin = float(np.min(np.abs(ra[-3:] - 1.0)))
    k, ks = int(ja.size), int(jb.size)
    edge = bool(k != ks or not converged or margin <= KNIFE_EDGE_SPREADS * spread)
    label = f"≈{5 * round(k / 5)}" if edge else f"{k}"
    return StopDecision(k, ks, spread, margin, edge, label)


# ------------------------------------------------------------------------------------- metrics
def metrics(designs_seconds: float | None = None) -> dict:
    """The chapter's numbers as ``python -m hddlib reproduce bagherieh`` records them.

    Every number comes from the cached results above, except ``speedup_vs_lmi`` (timed here,
    :func:`hddlib.datadriven.benchmark.speedup_vs_lmi`).

    Parameters
    ----------
    designs_seconds : float, optional
        Wall time of :func:`precompute_designs` in the caller, s (recorded as ``designs_seconds``).

    Returns
    -------
    dict
        ``{name: hddlib.reproduce.Metric}``; each ``note`` says what the number is and whether it
        is exact (whole circle), on the lines or on a grid.
    """
    from ..datadriven.benchmark import speedup_vs_lmi
    from ..reproduce import Metric

    out = {}
    for n in SCENARIOS:
        if _ok(n) is None:
            continue
        m = scenario_metrics(n)
        p2, p3 = PAPER_TABLE2[n], PAPER_TABLE3[n]
        out[f"{n}.dual_e_rms"] = Metric(m.dual_e_rms, None, "nm", "design grid, FRF data")
        out[f"{n}.single_e_rms"] = Metric(m.single_e_rms, None, "nm", "design grid, FRF data")
        out[f"{n}.dual_uv_rms"] = Metric(m.dual_uv_rms, 2.0, "V", "paper: the bound eta_uv = 2^2")
        out[f"{n}.single_uv_rms"] = Metric(m.single_uv_rms, 2.0, "V", "paper: the bound")
        out[f"{n}.ym_rms"] = Metric(m.ym_rms, SCENARIOS[n][1], "nm", "paper: the bound sqrt(eta_ym)")
        out[f"{n}.max_cl_pole_radius"] = Metric(m.max_cl_pole_radius, None, "", "true models, both loops")
        out[f"{n}.worst_gm_db"] = Metric(m.worst_gm_db, min(p2[1], p3[1]), "dB",
                                         "min over both loops, all 263 measured lines to 25.19 kHz")
        out[f"{n}.worst_pm_deg"] = Metric(m.worst_pm_deg, min(p2[2], p3[2]), "deg",
                                          "min over both loops, all 263 measured lines")
        out[f"{n}.s_peak_db"] = Metric(m.s_peak_db, max(p2[0], p3[0]), "dB",
                                       "max |S| over both loops, all 263 measured lines")
        out[f"{n}.true_s_peak_db"] = Metric(m.true_s_peak_db, None, "dB", "true models, dense grid 1 Hz to Nyquist")
        out[f"{n}.true_worst_gm_db"] = Metric(m.true_worst_gm_db, None, "dB",
                                              "true models, dense grid 1 Hz to Nyquist")
        out[f"{n}.iterations"] = Metric(float(m.iterations), 10.0, "",
                                        f"stopping rule (rtol {STOP_RTOL:g}, max {N_ITER_MAX}); "
                                        f"converged: {m.converged}; paper: fixed 10")
        out[f"{n}.worst_hinf_dense"] = Metric(m.worst_hinf_dense, None, "", "max sigma(W H), 10x grid, true")
    ratios = []
    for n in ("SIMO1", "SIMO2", "SIMO3", "SIMO4"):
        d1, d2 = design_outcome(n, "I"), design_outcome(n, "II")
        if not (d1.feasible and d2.feasible):
            continue
        r = d2.design.history["e_dual"][-1] / d1.design.history["e_dual"][-1]
        ratios.append(r)
        out[f"{n}.condII_over_condI_cost"] = Metric(r, None, "",
                                                    "final dual error variance, condition II / I (paper: > 1)")
        out[f"{n}.condII_iterations"] = Metric(float(iterations(n, "II")), 10.0, "", "condition II, stopping rule")
    if ratios:
        out["condII_over_condI_cost"] = Metric(float(np.mean(ratios)), None, "",
                                               "mean over SIMO1-4 of the converged dual error variance, "
                                               "condition II / I (paper: > 1)")
    for n, r in reduced_check().items():
        out[f"{n}.reduced_max_cl_pole_radius"] = Metric(r.reduced.max_pole_radius, None, "",
                                                        f"Fig. 12 reduced K_v ({r.reduced.states_kv + 1}), "
                                                        f"K_m ({r.reduced.states_km}), true models")
        out[f"{n}.reduced_s_peak_dual_db"] = Metric(r.reduced.s_peak_dual_db, None, "dB",
                                                    "Fig. 12 reduced, dual-stage |S| peak over the circle")
    d13 = fig13_experiment()
    out["fig13.simo_feasible"] = Metric(float(d13.simo_ok), 1.0, "", "SIMO1 with the stringent Fig. 13 set")
    out["fig13.sequential_feasible"] = Metric(float(d13.seq_ok), 0.0, "", f"SISO1, same set: {d13.seq_status}")
    out["fig13.sequential_max_mu"] = Metric(float(d13.pointwise["SISO1"].mu.max()), None, "",
                                            "pointwise check with SISO1's K_v; > 1: no K_m meets the bounds")
    out["simo_design_seconds"] = Metric(DESIGN_SECONDS.get(("SIMO1", "I", "default")), None, "s",
                                        f"SIMO1 to its stopping rule ({iterations('SIMO1')} iterations), "
                                        "this machine, beside another design on the second core")
    out["designs_seconds"] = Metric(designs_seconds, None, "s",
                                    f"the {len(REPRODUCE_DESIGNS)} designs of the part, wall time, "
                                    f"{min(os.cpu_count() or 1, len(REPRODUCE_DESIGNS))} processes")
    sp = speedup_vs_lmi(chapter_data().data)
    out["speedup_vs_lmi"] = Metric(sp.speedup, None, "x", sp.note)
    return out


#: The cached computations of this module (bound once: :func:`clear_caches` empties these even
#: when a test has replaced a module attribute).
_CACHED = (_chapter_data, _noise_models, _true_frf, _weight_bounds, _design_outcome, _history, _loops,
           _compensators, _closed_loop_at, _verification, _margins, _scenario_metrics, _reduction, _reduced_check,
           _fig13_experiment, _shadow)
_REGISTRIES = (_GIVEN, _GIVEN_SHADOWS, _SHADOW_KEYS, DESIGN_SECONDS)


def clear_caches() -> None:
    """Empty every cache of this module and forget the registered designs (the next call
    recomputes, e.g. after changing a solver setting in the same process)."""
    for fn in _CACHED:
        fn.cache_clear()
    for reg in _REGISTRIES:
        reg.clear()
