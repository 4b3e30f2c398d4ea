"""Capstone: from a production lot's FRFs to a shipped dual-stage controller, with its yield.

One drive family (the IEEJ benchmark's dual-stage drive with unit-to-unit spread, the hardware
chapter's levels) goes through the three papers on the public API, and the result is checked the
way a factory would, on a fresh lot of drives (:mod:`hddlib.production`):

1. :func:`design_lot` — :data:`N_DRIVES` design drives measured by the simulated rig
   (:func:`hddlib.hardware.rig.measure_population`), VCM and milli-actuator (PZT) FRFs on lines
   dense at every resonance and up to Nyquist, with the H2 spectra of :func:`design_spectra` at the
   drive's levels (:mod:`hddlib.hardware.levels`) (:class:`DesignLot`);
2. :func:`uncertainty` — Kinney et al.: the nominal FRF (Eq. 9), ``delta_m`` (Eq. 10) and a refined
   low-order over-bound ``W`` per actuator (:func:`hddlib.overbound.refine_overbound`), the order
   picked by a sweep (:func:`weight_sweep`) (:class:`Uncertainty`, :class:`WeightSweep`);
3. :func:`data_driven_design` — Bagherieh & Horowitz's SIMO design on every measured drive, and
   :func:`nominal_w_design` — the same design on the nominal FRF alone with ``|W T| < 1`` as an extra
   H-infinity constraint (``W`` the larger of the two actuators' weights);
4. :func:`addon` — Chen & Tomizuka's Youla add-on (band ``Q`` at the audio peaks and the first RRO
   harmonics, one width per band, :func:`band_q_widths`, :func:`addon_widths`) on a design, with
   the index of their Theorem 3 computed with Kinney's weights (:func:`theorem3`,
   :func:`theorem3_exact`) (:class:`AddOn`, :class:`Theorem3Lines`);
5. :func:`lot_yield` — a lot of drives drawn from the population model (not the design drives),
   several controllers evaluated on the same drives in one Dask run
   (:func:`hddlib.production.run_lot`, :class:`LotYields`); :func:`chapter_yields` is the
   chapter's run, :func:`yield_rows` and :func:`paired_rows` its tables (:class:`YieldRow`,
   :class:`PairedRow`), :func:`spec_sensitivity` the yields under other specs;
6. :func:`tight_sweep`, :func:`ship_choice`, :func:`ship_check` — Section 7: the tightened designs,
   the bound chosen on the chapter's lot and the chosen controller on a lot never used to design
   or choose it; :func:`metrics` — the numbers ``python -m hddlib reproduce capstone`` records.

The drawing is in ``hddlib.figures.capstone``, which takes these results.

Two kinds of verdict appear in the results: **exact** (from the models: the yield engine's
margins, ``|S|`` peaks and closed-loop radii of every drawn drive, Theorem 3 over the whole circle
by :func:`theorem3_exact`) and **on the measured lines** (:func:`theorem3`,
:func:`theorem3_delta_m`, :attr:`Uncertainty.covered`): what happens between the lines is not seen.
A yield is a count of the lot's drives; its Wilson 95 % interval is the statement about the
population. Each field says which it is.

Caching: every heavy step is cached per process and per argument set (``functools.lru_cache``,
arguments checked and normalised first, so that ``design_lot()`` and ``design_lot(24, 2031, 8)``
share one entry); a call that raises is not cached, and an infeasible design is cached as a
:class:`DesignFailure` value, not as the exception. :func:`clear_caches` empties the caches. The
results are frozen dataclasses, shared between callers: do not modify their arrays in place.

Units: positions in nm; the design's VCM input in :data:`hddlib.datadriven.VCM_UNIT` benchmark
units (the controllers handed to the yield engine are rescaled to benchmark units).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import control
import numpy as np

from .. import datadriven, production, youla
from ..datadriven import DesignError, DualStageData, HinfSpec, default_weights, dense_lines, nyquist_lines
from ..datadriven import strategies as _strategies
from ..frequency import evaluate, linear_grid
from ..hardware import disturbances as _disturbances
from ..hardware import levels as lv
from ..hardware import models as _models
from ..hardware import rig
from ..hardware.population import dual_stage_sets
from ..overbound import multiplicative_uncertainty, nominal_frf, refine_overbound, relative_error_bounds
from ..validation import check_choice, check_int, check_real

if TYPE_CHECKING:
    from ..frequency import FRFData
    from ..overbound import RefinementResult

__all__ = [
    "DESIGN_SEED", "N_LOT", "N_DRIVES", "N_LINES", "N_ITER", "LOT_SEED", "W_ORDERS", "RRO_HARMONICS",
    "AUDIO_PEAKS_HZ", "AUDIO_WIDTHS_HZ", "RRO_WIDTH_HZ", "S_BOUND_DB", "WIDTH_SCALES", "N_LOW", "LOW_TOP_HZ",
    "SPEC_PARAMS", "SPEC_RANGES", "PZT_NOTCH", "TIGHT_S_BOUNDS_DB", "SHIP_YIELD_PCT", "SHIP_LO_PCT",
    "SHIP_S_BOUND_DB", "N_CHECK", "CHECK_SEED", "CONTROLLERS",
    "DesignLot", "Uncertainty", "WeightOrder", "WeightSweep", "DesignLimits", "DesignFailure",
    "DesignStatus", "ShippedController", "NominalCheck", "AddOn", "Theorem3Lines", "LotYields",
    "YieldRow", "PairedRow", "SpecSensitivity", "TightSweep",
    "design_lot", "uncertainty", "weight_sweep", "weight_order", "data_driven_design", "nominal_w_design",
    "design_status", "shipped", "addon", "theorem3", "theorem3_exact", "theorem3_delta_m", "lot_yield",
    "design_spectra", "design_limits", "design_weights", "band_q_widths", "addon_bands", "addon_widths",
    "nominal_check", "chapter_yields", "fresh_lot_yields", "yield_rows", "paired_rows", "audio_pes",
    "audio_loss_level", "spec_curve", "spec_sensitivity", "pes_decides", "pzt_notch", "with_pzt_filter",
    "notched", "tight_notched", "ships", "tight_sweep", "ship_choice", "ship_check", "metrics",
    "clear_caches",
]

#: Seed of the design drives (``dual_stage_sets``); the yield lot uses :data:`LOT_SEED`.
DESIGN_SEED = 2031
#: Design drives, linear lines in the H2 band (10 Hz - 19 kHz) and SIMO iterations (at most).
N_DRIVES, N_LINES, N_ITER = 24, 60, 8
#: Lines per resonance band (each nominal mode frequency +-10 %, the population's 3 sigma spread).
N_MODE_LINES = 8
#: Lines per folded band of a mode above Nyquist (up to ALIAS_TOP of the sampling rate; the PZT's
#: 100 kHz quasi-static mode is not resonant in the band).
N_ALIAS_LINES = 12
ALIAS_TOP = 0.95
#: Stability-only lines from 19 kHz to :data:`NYQUIST_TOP` of the Nyquist frequency.
N_EXTRA = 30
#: Log-spaced lines from 10 Hz to :data:`LOW_TOP_HZ`: below a few hundred Hz the phase of
#: ``1 + L`` turns fast (integrator and rigid body), and the Nyquist certificate of the design's
#: iterates (:func:`hddlib.datadriven.nyquist_on_lines`) needs it resolved between the lines.
N_LOW, LOW_TOP_HZ = 16, 400.0
NYQUIST_TOP = 0.9995
#: Drives of the chapter's production lot.
N_LOT = 2000
#: Seed of the production lot (:func:`hddlib.production.run_yield`'s default).
LOT_SEED = 2027
#: Candidate orders of the over-bound ``W``.
W_ORDERS = (2, 4, 6)
#: Accept the lowest order whose over-bound is within this many dB of the highest order's.
W_ORDER_TOL_DB = 1.0
#: Add-on bands: the audio peaks (Chen & Tomizuka Sec. V) and the first RRO harmonics (120 Hz spin).
AUDIO_PEAKS_HZ = (1000.0, 2300.0)
RRO_HARMONICS = (120.0, 240.0, 360.0)
#: Notch width (Hz, -3 dB) of ``1 - z^-1 Q`` per band: the audio peaks' half-power widths
#: ``2 zeta f`` (zeta = 0.08 in :func:`~hddlib.hardware.disturbances.audio_vibration`), and a
#: narrow 10 Hz at the run-out harmonics (lines). The pole radius is ``alpha = 1 - pi w Ts``.
AUDIO_WIDTHS_HZ = (160.0, 368.0)
RRO_WIDTH_HZ = 10.0
#: Dual-stage sensitivity bound of the design, dB: ``|S| <= 5 dB`` gives PM >= 2 asin(10^(-5/20)/2)
#: = 32.6 deg and GM >= 7.2 dB on every design line, the shipping spec (30 deg, 4 dB) with room.
S_BOUND_DB = 5.0
#: Pole contraction of the loop before its balanced truncation (see :func:`addon`).
LEAK = 0.9995

_DESIGNS = ("data-driven", "nominal-W")


# ------------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class DesignLot:
    """The design drives and their rig measurement (:func:`design_lot`).

    Attributes
    ----------
    plants : tuple
        The true :class:`~hddlib.hardware.models.DualStagePlant` of every design drive
        (:func:`hddlib.hardware.population.dual_stage_sets`): for verification only, the designs
        see the lines, never these.
    vcm, pzt : FRFData
        The rig's measured FRFs of the VCM (nm per benchmark unit) and of the milli-actuator
        (nm/V), shape ``(n_drives, n_lines)``, on every line (the H2 band and the stability-only
        lines up to Nyquist).
    data : DualStageData
        The design's data: the FRFs on the H2 lines (10 Hz - 19 kHz; VCM in
        :data:`hddlib.datadriven.VCM_UNIT`), the H2 spectra ``R`` (nm^2/Hz at the head) and ``N``
        (sensor noise) of :func:`design_spectra`, and the stability-only lines above 19 kHz.
    Ts : float
        Sampling time, s.
    seconds : float
        Wall time of the measurement, s.
    """

    plants: tuple = field(repr=False)
    vcm: FRFData = field(repr=False)
    pzt: FRFData = field(repr=False)
    data: DualStageData = field(repr=False)
    Ts: float
    seconds: float


@dataclass(frozen=True)
class Uncertainty:
    """One actuator's lot description (:func:`uncertainty`): Kinney et al.'s relative-error
    over-bound on the measured lines.

    Attributes
    ----------
    actuator : str
        ``"vcm"`` or ``"pzt"``.
    f : ndarray
        The measured lines, Hz.
    F_nom : ndarray
        The nominal FRF (Eq. 9) on ``f``, complex (nm per benchmark unit for the VCM, nm/V for the
        PZT).
    delta_m : ndarray
        The worst relative error of the design drives about ``F_nom`` (Eq. 10), dimensionless,
        on the measured lines.
    order : int
        Order of the weight.
    refinement : RefinementResult
        The refined over-bound (:func:`hddlib.overbound.refine_overbound`): designed on every
        second line, refined on all of them.
    W : TransferFunction
        The weight, stable and minimum phase, ``dt = Ts``.
    W_f : ndarray
        ``|W|`` on ``f``, dimensionless.
    covered : bool
        ``|W| >= delta_m`` on every measured line (to a relative 1e-6): on the measured lines,
        not between them.
    gamma : float
        The over-bound's optimal ``gamma`` (Kinney Eq. 20, after refinement).
    design_points : int
        Lines the refined over-bound was solved on.
    """

    actuator: str
    f: np.ndarray = field(repr=False)
    F_nom: np.ndarray = field(repr=False)
    delta_m: np.ndarray = field(repr=False)
    order: int
    refinement: RefinementResult = field(repr=False)
    W: control.TransferFunction = field(repr=False)
    W_f: np.ndarray = field(repr=False)
    covered: bool
    gamma: float
    design_points: int


@dataclass(frozen=True)
class WeightOrder:
    """One order of :func:`weight_sweep`.

    Attributes
    ----------
    order : int
        Order of the over-bound.
    excess_db : float
        Mean over the measured lines of ``20 log10(|W| / delta_m)``, dB: how loose the bound is.
    covered : bool
        :attr:`Uncertainty.covered` of that bound (on the measured lines).
    """

    order: int
    excess_db: float
    covered: bool


@dataclass(frozen=True)
class WeightSweep:
    """The over-bounds of every candidate order of one actuator (:func:`weight_sweep`).

    Attributes
    ----------
    rows : tuple of WeightOrder
        One per order, in the order asked for.
    order : int
        The lowest order within ``tol_db`` of the tightest mean excess.
    """

    rows: tuple
    order: int


@dataclass(frozen=True)
class DesignLimits:
    """The H2 limits of the design (Bagherieh & Horowitz Eqs. 53-55; :func:`design_limits`),
    the keyword arguments of :func:`hddlib.datadriven.strategies.design_simo` (:meth:`kwargs`).

    Attributes
    ----------
    eta_ym : float
        Bound on the PZT stroke's variance, nm^2: 1σ at most a third of
        :data:`~hddlib.hardware.levels.PZT_STROKE_NM` (so 3σ within it).
    eta_uv : float
        Bound on the variance of the VCM drive, in the design's VCM unit squared: the paper's 2 V
        (1σ) (:data:`~hddlib.hardware.levels.VCM_VOLT` benchmark units per volt).
    eta_uv_s : float
        The same bound for the VCM drive of the single-stage loop.
    """

    eta_ym: float
    eta_uv: float
    eta_uv_s: float

    def kwargs(self) -> dict:
        """The limits as keyword arguments of ``design_simo``."""
        return {"eta_ym": self.eta_ym, "eta_uv": self.eta_uv, "eta_uv_s": self.eta_uv_s}


@dataclass(frozen=True)
class DesignFailure:
    """A design whose problem has no solution (:func:`nominal_w_design`): a result, not an error.

    It has no ``controller`` attribute, so ``hasattr(d, "controller")`` tells a design from a
    failure; ``str()`` gives the solver's message.

    Attributes
    ----------
    kind : str
        The class name of the exception the design raised
        (:class:`~hddlib.datadriven.DesignError`).
    message : str
        Its message.
    """

    kind: str
    message: str

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True)
class DesignStatus:
    """How the iteration of a design ended (:func:`design_status`).

    Attributes
    ----------
    iterations : int
        Iterations run.
    cap : int or None
        The iteration cap asked for (``n_iter``).
    converged : bool
        The stopping rule held.
    stopped : str or None
        The reason of an early stop, or ``None``.
    """

    iterations: int
    cap: int | None
    converged: bool
    stopped: str | None


@dataclass(frozen=True)
class ShippedController:
    """A controller in the form :mod:`hddlib.production` reads (:func:`shipped`).

    Attributes
    ----------
    Kv : StateSpace
        VCM path ``u_v = Kv e``, benchmark input units, discrete (``dt = Ts``); the
        sensitivity-decoupling path is inside it.
    Km : StateSpace
        Milli-actuator path ``u_m = Km e``, V.
    pzt_model : StateSpace
        ``0``: the decoupling model is inside ``Kv``.
    design : dict
        Facts of the design (``"name"``), written into a controller file.
    kbar : StateSpace or None
        The same controller as one realisation ``e -> [u_v, u_m]`` (the implementation of
        Bagherieh & Horowitz Fig. 3, preceded by the add-on if there is one), which the yield
        engine uses when it is given; single-rate ZOH.
    """

    Kv: control.StateSpace
    Km: control.StateSpace
    pzt_model: control.StateSpace
    design: dict = field(default_factory=dict)
    kbar: control.StateSpace | None = None


@dataclass(frozen=True)
class NominalCheck:
    """A controller on the benchmark's nominal drive, with the yield engine's grids
    (:func:`nominal_check`). Exact from the models (margins and peaks refined on the closed-form
    response, the radius from the eigenvalues); the PES predicted from the spectra.

    Attributes
    ----------
    stable : bool
        The closed loop is stable.
    pole_radius : float
        Largest closed-loop pole modulus.
    gm_db, pm_deg : float
        Gain margin (dB) and phase margin (deg) of the dual-stage loop (``nan`` if unstable).
    s_peak_db : float
        Peak of ``|S|``, dB.
    pes_3sigma_nm : float
        PES 3σ under the operating set, nm.
    pes_audio_3sigma_nm : float
        PES 3σ with the audio vibration added, nm.
    """

    stable: bool
    pole_radius: float
    gm_db: float
    pm_deg: float
    s_peak_db: float
    pes_3sigma_nm: float
    pes_audio_3sigma_nm: float


@dataclass(frozen=True)
class AddOn:
    """Chen & Tomizuka's add-on on a design (:func:`addon`).

    Attributes
    ----------
    fac : object
        The inverse-based factorisation (Eqs. 12-13, :func:`hddlib.youla.inverse_factorization`) of
        the reduced loop ``L̂``.
    order : int
        Order of ``L̂`` (of :data:`LHAT_ORDERS`).
    band_loop_factor : float
        The largest ``|S0 (1 - L/L̂)|`` over the bands (centre +- width, 9 lines each): the
        mismatch factor of the add-on loop, sampled.
    Q : StateSpace
        The band filter of :func:`band_q_widths`.
    alphas : ndarray
        Its pole radius per band, ``1 - pi w Ts``.
    Ctilde : StateSpace
        The add-on ``C~`` (:func:`hddlib.youla.youla_controller`).
    theorem2_radius : float
        Largest pole modulus of the nominal closed loop of Fig. 3 with the add-on (Theorem 2;
        exact, from the models).
    controller : ShippedController
        The design with the add-on, for the yield engine.
    """

    fac: youla.InverseFactorization = field(repr=False)
    order: int
    band_loop_factor: float
    Q: control.StateSpace = field(repr=False)
    alphas: np.ndarray
    Ctilde: control.StateSpace = field(repr=False)
    theorem2_radius: float
    controller: ShippedController = field(repr=False)


@dataclass(frozen=True)
class Theorem3Lines:
    """The index of Chen & Tomizuka's Theorem 3 (Eq. 18) on the measured lines (:func:`theorem3`,
    :func:`theorem3_delta_m`): on the measured lines, not a certificate between them (see
    :func:`theorem3_exact`).

    Attributes
    ----------
    index : float
        The largest value; < 1 with nominal stability means robust stability for every drive in
        the weight's set, on these lines.
    f_index : float
        Where, Hz.
    f : ndarray
        The measured lines, Hz.
    value : ndarray
        The index on every line, dimensionless.
    """

    index: float
    f_index: float
    f: np.ndarray = field(repr=False)
    value: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class LotYields(Mapping):
    """Several controllers on one lot (:func:`lot_yield`): a read-only mapping name ->
    :class:`~hddlib.production.YieldResult`, in the order the controllers were given.

    Every verdict is exact for the drawn drives (margins, ``|S|`` peaks and closed-loop radii
    from each drive's models; PES predicted from the spectra); a yield is a count of the lot.

    Attributes
    ----------
    results : dict
        Name -> :class:`~hddlib.production.YieldResult` (per-drive data; ``pes_audio_3sigma_nm``
        when the audio condition was evaluated).
    seconds : float
        Wall-clock time of the whole run, s (Dask cluster start included).
    """

    results: dict = field(repr=False)
    seconds: float

    def __getitem__(self, name):
        return self.results[name]

    def __iter__(self):
        return iter(self.results)

    def __len__(self) -> int:
        return len(self.results)


@dataclass(frozen=True)
class YieldRow:
    """One controller of a lot (:func:`yield_rows`). Counts are of the lot's drives (exact for
    the drawn drives); the intervals are Wilson 95 % (:func:`hddlib.production.wilson_interval`),
    the statement about the population.

    Attributes
    ----------
    name : str
        The controller's name in the lot.
    yield_pct : float
        Drives that meet the spec under the operating set, %.
    ci95_pct : tuple of float
        Its Wilson 95 % interval ``(lo, hi)``, %.
    audio_yield_pct : float
        The same with the audio vibration added (the audio condition), %; ``nan`` if it was not
        evaluated.
    audio_ci95_pct : tuple of float
        Its Wilson 95 % interval, % (``(nan, nan)`` if not evaluated).
    unstable, gm, pm, s_max, pes : int
        Drives failing each criterion (a stable drive can fail several; an unstable one fails
        ``unstable`` alone).
    knife_edge : dict
        Criterion -> drive indices within :data:`~hddlib.production.KNIFE_EDGE` (relative) of
        its limit (:meth:`~hddlib.production.YieldResult.knife_edge`): verdicts another machine
        could flip; only the criteria with such drives.
    gm_min, pm_min : float
        Smallest gain margin (dB) and phase margin (deg) over the stable drives (``nan`` if none).
    pes_median, pes_p99 : float
        Median and 99th percentile of the stable drives' PES 3σ, operating set, nm.
    audio_median : float
        Median PES 3σ under the audio condition, nm (``nan`` if not evaluated).
    worst : tuple
        The drive farthest from the spec (the largest pole radius if a drive is unstable, else the
        largest PES 3σ) as ``(index, pole_radius, pes_3sigma_nm)``.
    """

    name: str
    yield_pct: float
    ci95_pct: tuple
    audio_yield_pct: float
    audio_ci95_pct: tuple
    unstable: int
    gm: int
    pm: int
    s_max: int
    pes: int
    knife_edge: dict
    gm_min: float
    pm_min: float
    pes_median: float
    pes_p99: float
    audio_median: float
    worst: tuple


@dataclass(frozen=True)
class PairedRow:
    """McNemar's exact test of two controllers on the same drives (:func:`paired_rows`,
    :func:`hddlib.production.paired_comparison`).

    Attributes
    ----------
    a, b : str
        The two controllers' names.
    n_drives : int
        Drives of the lot.
    a_only, b_only : int
        Drives that pass with ``a`` and fail with ``b``, and the reverse (the discordant drives,
        the only ones that tell which is better).
    both, neither : int
        Drives that pass with both, with neither.
    p_value : float
        McNemar's exact two-sided p (operating set).
    yield_a_pct, yield_b_pct : float
        The two yields, %.
    difference_pct : float
        ``a - b``, % of the lot.
    p_value_audio : float or None
        The same test under the audio condition (``None`` if it was not evaluated).
    a_only_audio, b_only_audio : int or None
        The discordant drives under the audio condition (``None`` if not evaluated).
    """

    a: str
    b: str
    n_drives: int
    a_only: int
    b_only: int
    both: int
    neither: int
    p_value: float
    yield_a_pct: float
    yield_b_pct: float
    difference_pct: float
    p_value_audio: float | None
    a_only_audio: int | None
    b_only_audio: int | None


@dataclass(frozen=True)
class SpecSensitivity:
    """The yields of a lot under other specs, one parameter at a time (:func:`spec_sensitivity`).

    The verdicts are recomputed from every drive's stored GM, PM, ``|S|`` peak and PES
    (:func:`spec_curve`), so they are as exact as the lot's.

    Attributes
    ----------
    names : tuple of str
        The controllers.
    values : dict
        Parameter of :data:`SPEC_RANGES` -> the limits tried, in the parameter's own unit (dB,
        deg, dB, fraction of the track pitch, the audio level as a factor on the chapter's).
    x : dict
        Parameter -> the same limits as drawn: the PES limit in nm
        (:data:`~hddlib.hardware.levels.TRACK_PITCH_NM` times the fraction), the others as tried.
    labels : dict
        Parameter -> the axis label of ``x``.
    current : dict
        Parameter -> the run's spec value in the unit of ``x`` (the audio level: 1).
    yields : dict
        Parameter -> name -> yield (%) at each limit of ``values``; for ``"audio"`` the yield with
        the audio condition.
    """

    names: tuple
    values: dict = field(repr=False)
    x: dict = field(repr=False)
    labels: dict = field(repr=False)
    current: dict
    yields: dict = field(repr=False)


@dataclass(frozen=True)
class TightSweep:
    """The tightened designs of Section 7 on one lot (:func:`tight_sweep`).

    Attributes
    ----------
    bounds : tuple of float
        The designs' dual-stage ``|S|`` bounds, dB.
    names : dict
        Bound -> the controller's name (``"|S| <= s dB + notch"``).
    results : dict
        Name -> :class:`~hddlib.production.YieldResult` (per-drive data, audio included).
    rows : tuple of YieldRow
        :func:`yield_rows` of the results, one per bound in the order of ``bounds``.
    seconds : float
        Wall-clock time of the designs and the lot, s.
    """

    bounds: tuple
    names: dict
    results: dict = field(repr=False)
    rows: tuple = field(repr=False)
    seconds: float

    def result(self, bound: float):
        """The :class:`~hddlib.production.YieldResult` of the design at ``bound`` dB."""
        return self.results[self.names[float(bound)]]


# ------------------------------------------------------------------------------ argument checks
def _s_bound(s_bound_db) -> float:
    """The dual-stage ``|S|`` bound, dB (``None``: :data:`S_BOUND_DB`)."""
    s_db = S_BOUND_DB if s_bound_db is None else s_bound_db
    if isinstance(s_db, bool) or not isinstance(s_db, (int, float)) or not (0 < s_db < np.inf):
        raise ValueError(f"s_bound_db must be a positive number of dB (|S| <= 10^(s/20)), got {s_bound_db!r}")
    return float(s_db)


def _which(which) -> str:
    return check_choice(which, "which (the design)", _DESIGNS)


def _flag(x, name: str) -> bool:
    if not isinstance(x, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {x!r}")
    return bool(x)


def _widths(widths) -> tuple | None:
    if widths is None:
        return None
    w = tuple(check_real(x, "widths (Hz)", lo=0.0, lo_open=True) for x in np.atleast_1d(widths).tolist())
    if len(w) != len(addon_bands()[0]):
        raise ValueError(f"widths must give one width per band of addon_bands() ({len(addon_bands()[0])}), "
                         f"got {len(w)}")
    return w


def _lot_args(n_drives, workers) -> tuple[int, int]:
    return check_int(n_drives, "n_drives", min_value=1), check_int(workers, "workers", min_value=0)


def _design(which: str):
    return _data_driven_design(N_ITER, S_BOUND_DB) if which == "data-driven" else nominal_w_design()


# ---------------------------------------------------------------------------------------------
# the lines and the spectra
# ---------------------------------------------------------------------------------------------
def _ts() -> float:
    return float(_models.TS_IEEJ)


def _lines(Ts: float) -> np.ndarray:
    """The rig's lines: :data:`N_LINES` linear lines 10 Hz - 19 kHz; five lines across each fan-
    vibration peak (the H2 spectrum is sharp there); :data:`N_MODE_LINES` across +-10 % of every
    nominal VCM and PZT mode below Nyquist (each drive's resonance lies in that band, and a pole pair
    between lines is invisible to the design); :data:`N_ALIAS_LINES` across the folded band of
    every mode between Nyquist and :data:`ALIAS_TOP` of the sampling rate (with them, the lot's
    unstable drives of the data-driven design went from 67 to 39 of 2000); :data:`N_EXTRA` lines from 19 kHz to
    :data:`NYQUIST_TOP` of Nyquist (a real pole near ``z = -1`` shows only there); :data:`N_LOW`
    log-spaced lines from 10 Hz to :data:`LOW_TOP_HZ` (the Nyquist certificate on the lines)."""
    fn = 0.5 / Ts
    fan = np.concatenate([f0 * (1 + np.arange(-2, 3) * max(z, 0.004))
                          for _, f0, z in _disturbances.IEEJ_FAN_MODES])
    modes = np.r_[_models.IEEJ_VCM_FREQ_HZ[1:], _models.IEEJ_PZT_FREQ_HZ]
    bands = [(0.9 * f, min(1.1 * f, 0.999 * fn)) for f in modes if f < 0.97 * fn]
    res = dense_lines(bands, n=N_MODE_LINES)
    # a mode between Nyquist and the sampling rate shows, sampled, as a resonance at fs - f: its
    # +-10 % band folds onto (fs - 1.1 f, fs - 0.9 f), as wide in Hz as the mode's own spread
    fs = 1.0 / Ts
    alias = [(max(fs - 1.1 * f, 10.0), min(fs - 0.9 * f, 0.999 * fn)) for f in modes if fn < f < ALIAS_TOP * fs]
    res = np.concatenate([res, dense_lines(alias, n=N_ALIAS_LINES)])
    ny = nyquist_lines(19000.0, Ts, top=NYQUIST_TOP, n=N_EXTRA)
    low = np.geomspace(10.0, LOW_TOP_HZ, N_LOW)
    fr = np.unique(np.round(np.concatenate([linear_grid(10.0, 19000.0, N_LINES), low, fan, res, ny]), 1))
    return fr[np.r_[True, np.diff(fr) > 2.0]]


def design_spectra(f, Gv_nm_per_unit) -> tuple[np.ndarray, np.ndarray]:
    """The H2 spectra of the design on the lines ``f``, at the drive's levels
    (:func:`hddlib.hardware.levels.drive_disturbances`, the hardware chapter's set).

    ``R`` (at the head, nm^2/Hz): fan-induced vibration + RRO (its lines spread over the grid,
    :meth:`~hddlib.hardware.disturbances.RepeatableRunout.psd`) + the rotational vibration seen at the
    head through the lot's mean ``|G_v|^2`` (``Gv_nm_per_unit``: ``(l, F)`` VCM FRFs in nm per
    benchmark unit; the design's run-out channel is at the output, Bagherieh & Horowitz's
    ``W_v = 0``); ``N``: the sensor noise. The audio vibration is left to the add-on."""
    d = lv.drive_disturbances()
    fan, rro = d["runout"]
    gv2 = np.mean(np.abs(np.atleast_2d(Gv_nm_per_unit)) ** 2, axis=0)
    R = fan.psd(f) + rro.psd(f) + gv2 * d["vcm_input"].psd(f)
    return R, d["noise"].psd(f)


def design_limits() -> DesignLimits:
    """The H2 limits of the design (Bagherieh & Horowitz Eqs. 53-55) at this drive's levels:
    ``eta_ym``: PZT stroke 1σ at most a third of the IEEJ stroke limit
    (:data:`~hddlib.hardware.levels.PZT_STROKE_NM`, so 3σ within it); ``eta_uv``, ``eta_uv_s``:
    the paper's 2 V (1σ) of VCM drive in the design's VCM unit
    (:data:`~hddlib.hardware.levels.VCM_VOLT` benchmark units per volt)."""
    uv = (lv.BAGHERIEH_ETA_UV_V * lv.VCM_VOLT / datadriven.VCM_UNIT) ** 2
    return DesignLimits((lv.PZT_STROKE_NM / 3.0) ** 2, uv, uv)


def design_weights(extra=(), s_bound_db: float | None = None) -> list:
    """:func:`hddlib.datadriven.default_weights` with the dual-stage ``|S|`` bound at
    ``s_bound_db`` dB (default :data:`S_BOUND_DB`, from the shipping spec), plus ``extra``
    constraints. Raises ``ValueError`` for a bound that is not a positive finite number of dB."""
    s_db = _s_bound(s_bound_db)
    lvl = 10 ** (-s_db / 20)
    W = [HinfSpec(w.loop, w.tf, (lambda f, v=lvl: np.full(np.shape(f), v)), f"d: E r→e ({s_db:g} dB)")
         if (w.loop, w.tf) == ("dual", "S") else w for w in default_weights()]
    return W + list(extra)


# ---------------------------------------------------------------------------------------------
# 1. the design lot
# ---------------------------------------------------------------------------------------------
def design_lot(n_drives: int = N_DRIVES, seed: int = DESIGN_SEED, n_avg: int = 8) -> DesignLot:
    """Measure ``n_drives`` drives of :func:`hddlib.hardware.population.dual_stage_sets` with the rig.

    The rig excites each actuator with a multisine on the lines of ``_lines`` (below) under the drive's
    fan vibration and sensor noise (IEEJ levels), ``n_avg`` periods; the VCM input in benchmark
    units, the design's data in :data:`~hddlib.datadriven.VCM_UNIT` with the H2 spectra of
    :func:`design_spectra` at the drive's levels. Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        ``n_drives`` not an integer >= 2 (a lot), ``seed`` not an integer >= 0, ``n_avg`` not an
        integer >= 1.
    """
    return _design_lot(check_int(n_drives, "n_drives (a lot)", min_value=2), check_int(seed, "seed", min_value=0),
                       check_int(n_avg, "n_avg", min_value=1))


@functools.lru_cache(maxsize=4)
def _design_lot(n_drives: int, seed: int, n_avg: int) -> DesignLot:
    t0 = time.perf_counter()
    plants = dual_stage_sets(n_drives, seed=seed)
    Ts = plants[0].Ts
    fr = _lines(Ts)
    kw = dict(noise=[_disturbances.ieej_fan_vibration(), _disturbances.ieej_sensor_noise()], n_avg=n_avg,
              target_rms_nm=50.0)
    vcm = rig.measure_population([p.vcm for p in plants], fr, Ts, seed=seed + 1,
                                 line_weights=rig.double_integrator_weights(fr), **kw)
    pzt = rig.measure_population([p.pzt for p in plants], fr, Ts, seed=seed + 2, **kw)
    f = vcm.freq_hz
    n = int(np.sum(f <= 19000.0 + 1e-9))
    R, N = design_spectra(f[:n], vcm.response[:, :n])
    unit = datadriven.VCM_UNIT
    data = DualStageData(f[:n], Ts, vcm.response[:, :n] * unit, pzt.response[:, :n], R, N,
                         f[n:], vcm.response[:, n:] * unit, pzt.response[:, n:])
    return DesignLot(tuple(plants), vcm, pzt, data, Ts, time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------------
# 2. Kinney: delta_m and a refined low-order W
# ---------------------------------------------------------------------------------------------
def uncertainty(actuator: str, order: int, n_drives: int = N_DRIVES, seed: int = DESIGN_SEED) -> Uncertainty:
    """Kinney et al.'s relative-error over-bound of ``delta_m`` for ``actuator`` (``"vcm"`` or
    ``"pzt"``) of order ``order``: designed on every second measured line, refined on all of them
    (:func:`hddlib.overbound.refine_overbound`). Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An unknown actuator, an order that is not an integer >= 1, or a bad ``n_drives`` or
        ``seed`` (see :func:`design_lot`).
    """
    return _uncertainty(check_choice(actuator, "actuator", ("vcm", "pzt")),
                        check_int(order, "order", min_value=1),
                        check_int(n_drives, "n_drives (a lot)", min_value=2), check_int(seed, "seed", min_value=0))


@functools.lru_cache(maxsize=16)
def _uncertainty(actuator: str, order: int, n_drives: int, seed: int) -> Uncertainty:
    lot = _design_lot(n_drives, seed, 8)
    frf = getattr(lot, actuator)
    f, G = frf.freq_hz, frf.response
    F_nom, _ = nominal_frf(f, G)
    dm = multiplicative_uncertainty(G, F_nom)
    idx = np.arange(0, f.size, 2)
    # The capstone keeps the bisection's own weight (tie_break=False): its designs and spec were set
    # up with it. The tie-break weight of hddlib.overbound (the tightest in mean excess) makes the
    # nominal |W T| < 1 design iterate 8 times and end unstable on every drive of the lot.
    ref = refine_overbound(f, lot.Ts, *relative_error_bounds(dm), idx, order, method="sdp",
                           kind="relative", max_rounds=8, tie_break=False)
    W = ref.result.weight()
    Wf = np.abs(np.asarray(evaluate(W, f))).ravel()
    return Uncertainty(actuator, f, F_nom, dm, order, ref, W, Wf, bool(np.all(Wf >= dm * (1 - 1e-6))),
                       float(ref.result.gamma), len(ref.design_idx))


def weight_sweep(actuator: str, orders=W_ORDERS, tol_db: float = W_ORDER_TOL_DB) -> WeightSweep:
    """Over-bounds of every order in ``orders`` (:func:`uncertainty`, cached): the mean excess of
    each over ``delta_m`` and the lowest order within ``tol_db`` of the tightest.

    Raises
    ------
    TypeError, ValueError
        An unknown actuator, an empty ``orders`` or one that is not an integer >= 1, a
        negative ``tol_db``.
    """
    actuator = check_choice(actuator, "actuator", ("vcm", "pzt"))
    orders = tuple(check_int(k, "orders (weight orders)", min_value=1) for k in np.atleast_1d(orders).tolist())
    if not orders:
        raise ValueError("orders must name at least one weight order")
    tol_db = check_real(tol_db, "tol_db", lo=0.0, unit="dB")
    rows = []
    for k in orders:
        u = _uncertainty(actuator, k, N_DRIVES, DESIGN_SEED)
        rows.append(WeightOrder(k, float(np.mean(20 * np.log10(u.W_f / u.delta_m))), u.covered))
    best = min(r.excess_db for r in rows)
    pick = next(r.order for r in rows if r.excess_db <= best + tol_db)
    return WeightSweep(tuple(rows), pick)


def weight_order() -> int:
    """The order used for both actuators: the larger of the two sweep picks."""
    return max(weight_sweep("vcm").order, weight_sweep("pzt").order)


# ---------------------------------------------------------------------------------------------
# 3. two designs
# ---------------------------------------------------------------------------------------------
def data_driven_design(n_iter: int = N_ITER, s_bound_db: float | None = None):
    """Bagherieh & Horowitz's SIMO design (Eq. 59) on every measured drive of :func:`design_lot`,
    weights :func:`design_weights` (dual-stage ``|S|`` bound ``s_bound_db``, default
    :data:`S_BOUND_DB`), limits :func:`design_limits`, at most ``n_iter`` iterations with the
    Bagherieh chapter's stopping rule. Cached per ``(n_iter, bound)``: the default and an explicit
    :data:`S_BOUND_DB` are one design. Returns the ``DecouplingDesign``.

    Raises
    ------
    TypeError, ValueError
        ``n_iter`` not an integer >= 1, ``s_bound_db`` not a positive number of dB.
    """
    return _data_driven_design(check_int(n_iter, "n_iter", min_value=1), _s_bound(s_bound_db))


@functools.lru_cache(maxsize=8)
def _data_driven_design(n_iter: int, s_bound_db: float):
    return _strategies.design_simo(_design_lot(N_DRIVES, DESIGN_SEED, 8).data,
                                   weights=design_weights(s_bound_db=s_bound_db), n_iter=n_iter,
                                   stop_rtol=_strategies.STOP_RTOL, require_data_support=False,
                                   **design_limits().kwargs())


def _wt_weight(order: int):
    uv, up = _uncertainty("vcm", order, N_DRIVES, DESIGN_SEED), _uncertainty("pzt", order, N_DRIVES, DESIGN_SEED)

    def w(f):
        f = np.asarray(f, float)
        return np.maximum(np.abs(np.asarray(evaluate(uv.W, f))).ravel(),
                          np.abs(np.asarray(evaluate(up.W, f))).ravel())
    return w


def nominal_w_design(n_iter: int = N_ITER, order: int | None = None):
    """The same SIMO design on the nominal FRFs alone (one "drive"), with ``|W T| < 1`` added to the
    H-infinity constraints of :func:`design_weights`, ``W = max(|W_vcm|, |W_pzt|)`` of order
    ``order`` (default :func:`weight_order`; a sufficient robustness test only for a common
    multiplicative error of both actuators). Returns the design, or a :class:`DesignFailure` if the
    problem has no solution (an infeasible problem is a result here). Cached per
    ``(n_iter, order)``.

    Raises
    ------
    TypeError, ValueError
        ``n_iter`` or ``order`` not an integer >= 1.
    """
    n_iter = check_int(n_iter, "n_iter", min_value=1)
    order = weight_order() if order is None else check_int(order, "order", min_value=1)
    return _nominal_w_design(n_iter, order)


@functools.lru_cache(maxsize=4)
def _nominal_w_design(n_iter: int, order: int):
    d = _design_lot(N_DRIVES, DESIGN_SEED, 8).data
    uv, up = _uncertainty("vcm", order, N_DRIVES, DESIGN_SEED), _uncertainty("pzt", order, N_DRIVES, DESIGN_SEED)
    unit = datadriven.VCM_UNIT
    n = d.freq_hz.size
    nom = DualStageData(d.freq_hz, d.Ts, uv.F_nom[None, :n] * unit, up.F_nom[None, :n], d.R, d.N,
                        d.stab_freq_hz, uv.F_nom[None, n:] * unit, up.F_nom[None, n:])
    W = design_weights([HinfSpec("dual", "T", _wt_weight(order), "d: W T")])
    try:
        return _strategies.design_simo(nom, weights=W, n_iter=n_iter, stop_rtol=_strategies.STOP_RTOL,
                                       require_data_support=False, **design_limits().kwargs())
    except DesignError as e:
        return DesignFailure(type(e).__name__, str(e))


def design_status(design) -> DesignStatus:
    """How the iteration of ``design`` (a ``DecouplingDesign``) ended."""
    p = getattr(design, "params", {}) or {}
    return DesignStatus(len(design.results[0].records), p.get("n_iter_max"), bool(p.get("converged")),
                        p.get("stopped"))


# ---------------------------------------------------------------------------------------------
# 4. controllers for the yield engine, the add-on, Theorem 3
# ---------------------------------------------------------------------------------------------
def _composite(ctrl) -> tuple:
    """``C1 = Kv (1 + z^-1 Km)`` (design units) and ``C2 = Km`` as state space."""
    Ts = ctrl.Ts
    zi = control.ss(control.tf([1.0], [1.0, 0.0], Ts))
    kv, km = ctrl.kv_ss(), ctrl.km_ss()
    C1 = control.series(control.parallel(control.ss([], [], [], [[1.0]], dt=Ts), control.series(km, zi)), kv)
    return C1, km


def shipped(design, addon_block: control.LTI | None = None, name: str = "") -> ShippedController:
    """The controller of ``design`` (a ``DecouplingDesign``) for the yield engine, optionally
    preceded by the add-on ``C~`` (``addon_block``, :func:`hddlib.youla.youla_controller`).
    Raises ``TypeError`` for a design that did not finish."""
    if not hasattr(design, "controller"):
        raise TypeError(f"design must be a finished DecouplingDesign, got {type(design).__name__}")
    unit = datadriven.VCM_UNIT
    C1, C2 = _composite(design.controller)
    Ts = design.controller.Ts
    Kb = design.controller.kbar_ss()
    scale = np.diag([unit, 1.0])
    Kb = control.ss(Kb.A, Kb.B, scale @ np.asarray(Kb.C), scale @ np.asarray(Kb.D), Ts)
    if addon_block is not None:
        C1, C2 = control.series(addon_block, C1), control.series(addon_block, C2)
        Kb = control.series(control.ss(addon_block), Kb)
    zero = control.ss([], [], [], [[0.0]], dt=Ts)
    return ShippedController(unit * C1, C2, zero, {"name": name}, Kb)


def _nominal_plant():
    return _models.ieej_dual_stage("nominal")


def band_q_widths(centres_hz, widths_hz, Ts: float):
    """The band filter ``Q`` of Chen & Tomizuka Eq. 21 with one pole radius per band.

    ``1 - z^-1 Q = prod_i A_i(z^-1) / prod_i A_i(alpha_i z^-1)``, ``A_i = 1 - 2 cos(2 pi Omega_i Ts)
    z^-1 + z^-2``: zeros of the sensitivity on the unit circle at every centre, as in Eq. 21, and
    poles at ``alpha_i = 1 - pi w_i Ts`` so that the notch of band ``i`` is about ``w_i`` Hz wide
    at -3 dB (Eq. 21 uses one ``alpha`` for every band; here a wide audio peak and a run-out line
    each get their own width). ``Q`` is :func:`hddlib.youla.band_q_sections` (a cascade of
    second-order sections). Returns ``(Q, alphas)``, ``Q`` a StateSpace; raises
    ``ValueError`` for a centre outside ``(0, Nyquist)`` or a width that is not positive or
    gives ``alpha <= 0``."""
    c = np.atleast_1d(np.asarray(centres_hz, float))
    w = np.atleast_1d(np.asarray(widths_hz, float))
    if c.shape != w.shape or c.ndim != 1 or c.size == 0:
        raise ValueError("centres_hz and widths_hz must be non-empty 1-D lists of the same length")
    al = 1.0 - np.pi * w * Ts
    if np.any(~np.isfinite(w)) or np.any(w <= 0) or np.any(al <= 0):
        raise ValueError(f"widths_hz must be positive and below 1/(pi Ts) = {1 / (np.pi * Ts):.6g} Hz, "
                         f"got {w.tolist()}")
    return youla.band_q_sections(c, al, Ts), al  # checks the centres


#: Factors tried on the audio bands' widths by :func:`addon_widths`, widest first.
WIDTH_SCALES = (1.0, 0.5, 0.25, 0.125, 0.0625)


def nominal_check(controller) -> NominalCheck:
    """``controller`` on the benchmark's nominal drive (the model the add-on is designed on), with
    the yield engine's grids (:func:`hddlib.production.evaluate_plants`), under the operating set
    and with the audio vibration."""
    cd = production.prepare_controller(controller)
    cd.psd["audio"] = _audio_psd(cd)
    r = production.evaluate_plants([_nominal_plant()], cd)
    return NominalCheck(bool(r["stable"][0]), float(r["pole_radius"][0]), float(r["gm_db"][0]),
                        float(r["pm_deg"][0]), float(r["s_peak_db"][0]), float(r["pes_3sigma_nm"][0]),
                        float(r["pes_audio_3sigma_nm"][0]))


def addon_widths(which: str = "data-driven") -> tuple:
    """The add-on's band widths (Hz, in the order of :func:`addon_bands`): the audio bands as wide
    as the audio peaks' half-power widths, narrowed by the first factor of :data:`WIDTH_SCALES` with
    which the nominal loop with the add-on is stable and keeps ``|S| <= S_BOUND_DB`` (the design's
    bound, which carries the shipping margins), or the design's own nominal peak if that is higher;
    the run-out notches stay :data:`RRO_WIDTH_HZ` wide. If no factor qualifies, the narrowest is
    returned. Cached per design; raises ``ValueError`` for an unknown design."""
    return _addon_widths(_which(which))


@functools.lru_cache(maxsize=4)
def _addon_widths(which: str) -> tuple:
    c, w = addon_bands()
    n = len(RRO_HARMONICS)
    d = _design(which)
    limit = max(S_BOUND_DB, nominal_check(shipped(d)).s_peak_db)
    for k in WIDTH_SCALES:
        wk = tuple(w[:n]) + tuple(float(x) * k for x in w[n:])
        r = nominal_check(_addon(which, wk).controller)
        if r.stable and r.s_peak_db <= limit:
            return wk
    return wk


def addon_bands() -> tuple[tuple, tuple]:
    """Centres and widths (Hz) of the add-on's bands: run-out harmonics, then the audio peaks."""
    return (RRO_HARMONICS + AUDIO_PEAKS_HZ,
            (RRO_WIDTH_HZ,) * len(RRO_HARMONICS) + AUDIO_WIDTHS_HZ)


#: Orders tried for the reduced loop ``L̂`` of the factorisation (Chen & Tomizuka use 4).
LHAT_ORDERS = (4, 5, 6, 7, 8)


def _factorization(L, Lr, centres, widths) -> tuple:
    """The inverse-based factorisation whose reduction fits ``L`` best where ``Q`` acts.

    With a mismatch between ``L`` and ``L̂ = N/D`` the add-on loop's sensitivity is
    ``S0 (1 - N Q) / (1 - Q (N - L D) S0)`` and, in a band, ``z^-1 Q`` is close to 1: the loop
    factor ``|S0 (1 - L/L̂)|`` there must stay well below 1. Of the orders :data:`LHAT_ORDERS`
    whose ``L̂`` is stable and minimum phase, the one with the smallest largest factor over each
    band (centre +- width) is taken. Returns ``(fac, order, factor)``."""
    fb = np.unique(np.concatenate([np.linspace(max(c - w, 1.0), c + w, 9) for c, w in zip(centres, widths)]))
    Lf = np.asarray(evaluate(L, fb)).ravel()
    best = None
    for k in LHAT_ORDERS:
        try:
            fac = youla.inverse_factorization(Lr, k)
        except ValueError:
            continue  # L̂ not minimum phase at this order
        Lh = np.asarray(evaluate(fac.Lhat, fb)).ravel()
        v = float(np.max(np.abs((1 - Lf / Lh) / (1 + Lf))))
        if best is None or v < best[2]:
            best = (fac, k, v)
    if best is None:
        raise ValueError(f"no order in {LHAT_ORDERS} gives a stable, minimum-phase reduced loop")
    return best


def addon(which: str = "data-driven", widths: tuple | None = None) -> AddOn:
    """Chen & Tomizuka's add-on on design ``which`` (``"data-driven"`` or ``"nominal-W"``).

    ``L = P1 C1 + P2 C2`` (Eq. 6) with the benchmark's nominal models, ``L̂`` a balanced
    truncation of it (order chosen by ``_factorization``) and the inverse-based factorisation
    (Eqs. 12-13); ``Q``: :func:`band_q_widths` at the bands of :func:`addon_bands` (``widths``, one
    per band in Hz, replaces the widths of :func:`addon_widths`). Cached per design and widths (the
    default and the explicit :func:`addon_widths` are one add-on).

    Raises
    ------
    TypeError, ValueError
        An unknown design or bad widths; ``ValueError`` also when the design failed or no
        reduced loop is stable and minimum phase.
    """
    which = _which(which)
    w = _widths(widths)
    return _addon(which, _addon_widths(which) if w is None else w)


@functools.lru_cache(maxsize=8)
def _addon(which: str, widths: tuple) -> AddOn:
    d = _design(which)
    if not hasattr(d, "controller"):
        raise ValueError(f"design {which!r} failed ({d}); no add-on")
    centres, w0 = addon_bands()
    p = _nominal_plant()
    C1, C2 = _composite(d.controller)
    L = youla.loop_transfer(datadriven.VCM_UNIT * control.ss(p.vcm_d), control.ss(p.pzt_d), C1, C2)
    # L has poles at z = 1 (the VCM's rigid body, the integrator of K_v); balanced truncation needs
    # a stable system, so reduce L_r(z) = C (z - r A)^-1 B + D, every pole pulled in by r = LEAK
    # (a change below about (1 - r)/(2 pi Ts) = 4 Hz only, far below the bands of Q)
    Lr = control.ss(LEAK * np.asarray(L.A), L.B, L.C, L.D, L.dt)
    Q, al = band_q_widths(centres, widths, d.controller.Ts)
    fac, order, loop_factor = _factorization(L, Lr, centres, widths)
    Ct = youla.youla_controller(fac.N, fac.D, Q)
    cl = youla.addon_closed_loop(L, fac.N, fac.D, Q)
    rad = float(np.max(np.abs(control.poles(cl))))
    return AddOn(fac, order, loop_factor, Q, al, Ct, rad, shipped(d, Ct, f"{which} + add-on"))


def theorem3(which: str = "data-driven", with_addon: bool = True, order: int | None = None,
             widths: tuple | None = None) -> Theorem3Lines:
    """Index of Chen & Tomizuka's Theorem 3 (Eq. 18) on the measured lines with the measured
    nominal FRFs as ``P1, P2`` and Kinney's over-bounds of order ``order`` (default
    :func:`weight_order`) as ``W1, W2``; ``widths``: the add-on's band widths (:func:`addon`).
    On the measured lines only. Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An unknown design, a ``with_addon`` that is not a bool, a bad order or widths;
        ``ValueError`` also when the design failed.
    """
    which, a = _which(which), _flag(with_addon, "with_addon")
    order = weight_order() if order is None else check_int(order, "order", min_value=1)
    w = _widths(widths)
    if a and w is None:
        w = _addon_widths(which)
    return _theorem3(which, a, order, w if a else None)


@functools.lru_cache(maxsize=16)
def _theorem3(which: str, with_addon: bool, order: int, widths) -> Theorem3Lines:
    uv, up = _uncertainty("vcm", order, N_DRIVES, DESIGN_SEED), _uncertainty("pzt", order, N_DRIVES, DESIGN_SEED)
    d = _design(which)
    if not hasattr(d, "controller"):
        raise ValueError(f"design {which!r} failed ({d})")
    f = uv.f
    C1, C2 = _composite(d.controller)
    c1, c2 = (np.asarray(evaluate(c, f)).ravel() for c in (C1, C2))
    ct = (np.asarray(evaluate(_addon(which, widths).Ctilde, f)).ravel() if with_addon
          else np.ones(f.size))
    v = youla.theorem3_index(uv.F_nom * datadriven.VCM_UNIT, up.F_nom, ct * c1, ct * c2, uv.W_f, up.W_f)
    k = int(np.argmax(v))
    return Theorem3Lines(float(v[k]), float(f[k]), f, v)


# ---------------------------------------------------------------------------------------------
# 5. yield of several controllers on one Dask client
# ---------------------------------------------------------------------------------------------
def _audio_psd(cd) -> np.ndarray:
    a, b = cd.n_margin, cd.n_margin + cd.n_pes
    return _disturbances.audio_vibration(lv.AUDIO_PEAKS_HZ, lv.AUDIO_SIGMAS_NM).psd(cd.f[a:b])


def lot_yield(controllers: dict, n_drives: int = N_LOT, seed: int = LOT_SEED, workers: int = 2,
              chunk: int = 100, audio: bool = True, spec: production.YieldSpec | None = None,
              scheduler: str | None = None, progress: bool = False) -> LotYields:
    """Evaluate every controller of ``controllers`` (name -> controller, ``None`` for the hardware
    baseline) on the same lot with :func:`hddlib.production.run_lot`: each Dask task draws a chunk
    of drives once and evaluates every controller on it, on a local cluster of ``workers``
    processes (``0``: in this process) or the cluster at ``scheduler``. ``audio``: also evaluate
    the audio condition, the operating set plus the audio vibration of
    :data:`hddlib.hardware.levels.AUDIO_SIGMAS_NM` (``pes_audio_3sigma_nm`` per drive). Results do
    not depend on ``workers``, ``chunk`` or ``scheduler``; ``progress``: Dask's progress bar. Not
    cached (the chapter's runs are: :func:`chapter_yields`, ...).

    Raises
    ------
    ValueError, TypeError
        An empty ``controllers``, or the arguments :func:`hddlib.production.run_lot` refuses.
    """
    if not isinstance(controllers, dict) or not controllers:
        raise ValueError("controllers must be a non-empty dict name -> controller")
    spec = production.DEFAULT_SPEC if spec is None else spec
    cds = {}
    for k, c in controllers.items():
        cd = production.prepare_controller(c)
        if audio:
            cd.psd["audio"] = _audio_psd(cd)
            cd.meta["audio"] = True
        cds[k] = cd
    out = production.run_lot(controllers, n_drives, seed, chunk, workers, scheduler, spec, progress=progress,
                             prepared=cds)
    return LotYields(out, sum(r.seconds for r in out.values()))


#: The PZT-path notch of :func:`notched` (centre Hz, width Hz, depth dB): the milli-actuator's
#: 40.2 kHz mode lies between Nyquist and the sampling rate and shows, sampled, at
#: ``fs - f`` (10.2 kHz nominal); the lot's unstable drives of the data-driven design are those
#: whose mode sits high and lightly damped, whose image falls towards crossover (the
#: ``cap-ex-unstable`` exercise). The notch covers the images of the upper part of the mode's
#: spread (40.2 kHz x 1.05-1.1 shows at 8.2-6.2 kHz). Chosen as the best yield of seven candidates
#: on the chapter's lot (centres 7.5, 9 and 10.2 kHz, widths 2.5 and 5 kHz, 20 dB; and 9 kHz,
#: 5 kHz, 10 dB), so it is checked on a second lot (:func:`fresh_lot_yields`).
PZT_NOTCH = (7500.0, 5000.0, 20.0)


def notched(which: str = "data-driven") -> ShippedController:
    """The shipped controller of ``which`` (``"data-driven"`` or ``"data-driven + add-on"``) with
    the notch :data:`PZT_NOTCH` (:func:`pzt_notch`) on the milli-actuator command
    (:func:`with_pzt_filter`). Raises ``ValueError`` for another name."""
    which = check_choice(which, "which", ("data-driven", "data-driven + add-on"))
    base = (shipped(data_driven_design(), name="data-driven") if which == "data-driven"
            else addon().controller)
    return with_pzt_filter(base, pzt_notch(*PZT_NOTCH), f"{which} + PZT notch")


#: The chapter's controllers, in the order of its table.
CONTROLLERS = ("baseline", "data-driven", "data-driven + add-on", "nominal + |WT|<1", "full-width add-on",
               "data-driven + PZT notch")


def chapter_yields(n_drives: int = N_LOT, workers: int = 2) -> LotYields:
    """The chapter's yield run: the hardware baseline, the data-driven design, the design with the
    add-on, the nominal design with ``|W T| < 1`` (if it exists), the add-on with its audio bands
    at their full half-power widths and the data-driven design with the PZT notch
    (:func:`notched`) on one lot of ``n_drives`` (:data:`LOT_SEED`, audio vibration included),
    :func:`lot_yield` on ``workers`` local Dask workers. Cached: the chapter and
    ``hddlib.figures.capstone.reproduce`` read one run.

    Raises
    ------
    TypeError, ValueError
        ``n_drives`` not an integer >= 1, ``workers`` not an integer >= 0.
    """
    return _chapter_yields(*_lot_args(n_drives, workers))


@functools.lru_cache(maxsize=2)
def _chapter_yields(n_drives: int, workers: int) -> LotYields:
    dd, nw = data_driven_design(), nominal_w_design()
    ctrls = {"baseline": None, "data-driven": shipped(dd, name="data-driven"),
             "data-driven + add-on": addon().controller}
    if hasattr(nw, "controller"):
        ctrls["nominal + |WT|<1"] = shipped(nw, name="nominal + |WT|<1")
    ctrls["full-width add-on"] = addon("data-driven", addon_bands()[1]).controller
    ctrls["data-driven + PZT notch"] = notched()
    return lot_yield(ctrls, n_drives, workers=workers)


def fresh_lot_yields(n_drives: int = N_LOT, workers: int = 2) -> LotYields:
    """The data-driven design with and without the PZT notch on a second lot (seed
    ``LOT_SEED + 1``), never used to choose the notch: the check that the notch's gain is not a
    property of the lot it was chosen on. Cached; raises as :func:`chapter_yields`."""
    return _fresh_lot_yields(*_lot_args(n_drives, workers))


@functools.lru_cache(maxsize=2)
def _fresh_lot_yields(n_drives: int, workers: int) -> LotYields:
    ctrls = {"data-driven": shipped(data_driven_design(), name="data-driven"),
             "data-driven + PZT notch": notched()}
    return lot_yield(ctrls, n_drives, seed=LOT_SEED + 1, workers=workers)


def yield_rows(res: Mapping) -> tuple:
    """One :class:`YieldRow` per controller of a :func:`lot_yield` result (or any mapping name ->
    :class:`~hddlib.production.YieldResult` with per-drive data; names starting with ``_`` are
    skipped), in its order."""
    rows = []
    nan = float("nan")
    for k, r in res.items():
        if k.startswith("_"):
            continue
        s, d = r.summary(), r.data
        if np.any(~d["stable"]):
            j = int(np.argmax(d["pole_radius"]))
        else:
            j = int(np.nanargmax(d["pes_3sigma_nm"]))
        a = r.audio_summary()
        fails = s["failures"]
        rows.append(YieldRow(
            name=k, yield_pct=s["yield_pct"], ci95_pct=tuple(s["ci95_pct"]),
            audio_yield_pct=nan if a is None else a["yield_pct"],
            audio_ci95_pct=(nan, nan) if a is None else tuple(a["ci95_pct"]),
            unstable=fails["unstable"], gm=fails["gm"], pm=fails["pm"], s_max=fails["s_max"], pes=fails["pes"],
            knife_edge={c: v.tolist() for c, v in r.knife_edge().items() if v.size},
            gm_min=nan if s["gm_db_min"] is None else s["gm_db_min"],
            pm_min=nan if s["pm_deg_min"] is None else s["pm_deg_min"],
            pes_median=nan if s["pes_3sigma_nm"]["median"] is None else s["pes_3sigma_nm"]["median"],
            pes_p99=nan if s["pes_3sigma_nm"]["p99"] is None else s["pes_3sigma_nm"]["p99"],
            audio_median=(nan if a is None or a["pes_3sigma_nm"]["median"] is None
                          else a["pes_3sigma_nm"]["median"]),
            worst=(int(d["index"][j]), float(d["pole_radius"][j]), float(d["pes_3sigma_nm"][j]))))
    return tuple(rows)


# ---------------------------------------------------------------------------------------------
# 6. the lot as statistics: intervals, paired tests, spec sensitivity
# ---------------------------------------------------------------------------------------------
def paired_rows(res: Mapping, pairs) -> tuple:
    """McNemar's exact test (:func:`hddlib.production.paired_comparison`) for every ``(a, b)`` of
    ``pairs`` (names of ``res``, a :func:`lot_yield` result: the same drives), operating set and,
    when both were evaluated with it, the audio condition: one :class:`PairedRow` per pair."""
    rows = []
    for a, b in pairs:
        c = production.paired_comparison(res[a], res[b])
        audio = {"p_value_audio": None, "a_only_audio": None, "b_only_audio": None}
        if res[a].passed_audio() is not None and res[b].passed_audio() is not None:
            ca = production.paired_comparison(res[a], res[b], audio=True)
            audio = {"p_value_audio": ca.p_value, "a_only_audio": ca.a_only, "b_only_audio": ca.b_only}
        rows.append(PairedRow(a=a, b=b, **dataclasses.asdict(c), **audio))
    return tuple(rows)


def audio_pes(r, scale: float) -> np.ndarray:
    """PES 3σ (nm) of every drive of ``r`` (a :class:`~hddlib.production.YieldResult` evaluated
    with the audio condition) with the audio vibration's level multiplied by ``scale``.

    Exact from the stored per-drive parts: the engine's variances add,
    ``pes_audio^2 = pes^2 + 9 var_audio`` (``var_audio`` the audio vibration through ``|S|^2``),
    and ``var_audio`` scales with the square of the level, so
    ``pes_audio(scale)^2 = pes^2 + scale^2 (pes_audio^2 - pes^2)``. ``nan`` for unstable drives.
    Raises ``ValueError`` for a result without the audio condition."""
    d = r.data
    if d is None or "pes_audio_3sigma_nm" not in d:
        raise ValueError("audio_pes needs per-drive results with the audio condition (lot_yield(audio=True))")
    p0, p1 = d["pes_3sigma_nm"], d["pes_audio_3sigma_nm"]
    return np.sqrt(p0 ** 2 + float(scale) ** 2 * np.maximum(p1 ** 2 - p0 ** 2, 0.0))


#: The spec parameters :func:`spec_curve` varies: the field of
#: :class:`~hddlib.production.YieldSpec`, or ``"audio"`` (the audio level, a factor on
#: :data:`hddlib.hardware.levels.AUDIO_SIGMAS_NM`, the PES limit that of the spec).
SPEC_PARAMS = ("gm_db", "pm_deg", "max_s_db", "pes_fraction", "audio")

#: The limits :func:`spec_sensitivity` tries: spec parameter -> (values, axis label, scale of the
#: shown value; ``None``: the PES limit, a fraction of the track pitch, shown in nm).
SPEC_RANGES = {
    "gm_db": (np.linspace(0.0, 10.0, 101), "GM limit [dB]", 1.0),
    "pm_deg": (np.linspace(0.0, 60.0, 121), "PM limit [deg]", 1.0),
    "max_s_db": (np.linspace(3.0, 15.0, 121), "|S| peak limit [dB]", 1.0),
    "pes_fraction": (np.linspace(0.10, 0.40, 121), "PES 3σ limit [nm]", None),
    "audio": (np.linspace(0.0, 1.2, 121), "audio level [× the chapter's]", 1.0),
}


def audio_loss_level(r, loss_pct: float = 1.0) -> float:
    """The largest audio level (x the chapter's, on a grid of 0.001 up to 1) at which the audio
    condition's yield of ``r`` is within ``loss_pct`` points of its yield without audio vibration
    (:func:`spec_curve`, ``"audio"``)."""
    lev = np.linspace(0.0, 1.0, 1001)
    y = spec_curve(r, "audio", lev)
    return float(lev[np.flatnonzero(y >= y[0] - loss_pct)[-1]])


def spec_curve(r, param: str, values) -> np.ndarray:
    """Yield (%) of ``r`` (a :class:`~hddlib.production.YieldResult` with per-drive data) for each
    value of one spec parameter (:data:`SPEC_PARAMS`), the others at ``r.spec``: the pass/fail of
    every drive recomputed from its stored GM, PM, ``|S|`` peak and PES (:func:`audio_pes` for
    the audio level). Raises ``ValueError`` for an unknown parameter."""
    if param not in SPEC_PARAMS:
        raise ValueError(f"param must be one of {SPEC_PARAMS}, got {param!r}")
    out = []
    for v in np.atleast_1d(np.asarray(values, float)):
        if param == "audio":
            ok = r.passed() & (audio_pes(r, v) <= r.spec.max_pes_nm)
        else:
            s = dataclasses.replace(r.spec, **{param: float(v)})
            ok = production.YieldResult(r.data, s, r.seed, r.seconds, r.workers, r.chunk).passed()
        out.append(100.0 * float(np.mean(ok)))
    return np.array(out)


def spec_sensitivity(res: Mapping, names=None) -> SpecSensitivity:
    """The yield of each controller ``names`` of ``res`` (default: all; a :func:`lot_yield` result
    with per-drive data) against each spec parameter of :data:`SPEC_RANGES`, the others at the
    run's spec (:func:`spec_curve`): GM, PM and ``|S|``-peak limits, the PES limit and the audio
    vibration's level (the yield with the audio condition). Raises ``KeyError`` for a name not in
    ``res``."""
    names = tuple(k for k in res if not k.startswith("_")) if names is None else tuple(names)
    missing = [k for k in names if k not in res]
    if missing or not names:
        raise KeyError(f"names must be controllers of res ({', '.join(k for k in res if not k.startswith('_'))}); "
                       f"got {missing or 'none'}")
    spec = res[names[0]].spec
    now = {"gm_db": spec.gm_db, "pm_deg": spec.pm_deg, "max_s_db": spec.max_s_db,
           "pes_fraction": spec.max_pes_nm, "audio": 1.0}
    values, x, labels, yields = {}, {}, {}, {}
    for p, (vals, lab, sc) in SPEC_RANGES.items():
        values[p], labels[p] = vals, lab
        x[p] = vals * (lv.TRACK_PITCH_NM if sc is None else sc)
        yields[p] = {k: spec_curve(res[k], p, vals) for k in names}
    return SpecSensitivity(names, values, x, labels, now, yields)


def pes_decides(r) -> int:
    """Drives of ``r`` that fail the PES limit and nothing else (operating set)."""
    fl = r.failing()
    other = np.any(np.stack([fl[k] for k in fl if k != "pes"]), axis=0)
    return int(np.sum(fl["pes"] & ~other))


# ---------------------------------------------------------------------------------------------
# 7. Theorem 3 over the whole circle, and the bound of every covering weight
# ---------------------------------------------------------------------------------------------
def theorem3_exact(which: str = "data-driven", with_addon: bool = True, tol: float = 1e-3):
    """Theorem 3 (Eq. 18) over the whole unit circle (:func:`hddlib.youla.theorem3_index_exact`):
    ``P1, P2`` the benchmark's nominal models (the models the add-on is designed on; the measured
    nominal FRF of Section 2 exists only on the lines), ``W1, W2`` Kinney's refined weights of
    order :func:`weight_order`, ``C~`` the add-on of :func:`addon` (or ``1``). Returns the
    :class:`~hddlib.youla.Theorem3Index` (``value`` attained, ``upper`` certified: exact). Cached
    per argument set.

    Raises
    ------
    TypeError, ValueError
        An unknown design, a ``with_addon`` that is not a bool, a ``tol`` that is not a positive
        number; ``ValueError`` also when the design failed.
    """
    return _theorem3_exact(_which(which), _flag(with_addon, "with_addon"),
                           check_real(tol, "tol", lo=0.0, lo_open=True))


@functools.lru_cache(maxsize=8)
def _theorem3_exact(which: str, with_addon: bool, tol: float):
    order = weight_order()
    uv, up = _uncertainty("vcm", order, N_DRIVES, DESIGN_SEED), _uncertainty("pzt", order, N_DRIVES, DESIGN_SEED)
    d = _design(which)
    if not hasattr(d, "controller"):
        raise ValueError(f"design {which!r} failed ({d})")
    p = _nominal_plant()
    C1, C2 = _composite(d.controller)
    Ct = addon(which).Ctilde if with_addon else None
    return youla.theorem3_index_exact(datadriven.VCM_UNIT * control.ss(p.vcm_d), control.ss(p.pzt_d), C1, C2,
                                      uv.W, up.W, Ct, tol=tol)


def theorem3_delta_m(which: str = "data-driven", with_addon: bool = True) -> Theorem3Lines:
    """Eq. 18 on the measured lines with ``W_i = delta_m`` itself (Eq. 10), the smallest weight
    that covers the lot there. The index grows with ``|W_i|``, so every weight that covers the
    lot (``|W_i| >= delta_m`` on the lines) has an index at least this large: above 1, no
    multiplicative-disk weight of any order certifies the lot with Theorem 3. On the measured
    lines; cached per argument set; raises as :func:`theorem3`."""
    return _theorem3_delta_m(_which(which), _flag(with_addon, "with_addon"))


@functools.lru_cache(maxsize=4)
def _theorem3_delta_m(which: str, with_addon: bool) -> Theorem3Lines:
    order = weight_order()
    uv, up = _uncertainty("vcm", order, N_DRIVES, DESIGN_SEED), _uncertainty("pzt", order, N_DRIVES, DESIGN_SEED)
    d = _design(which)
    if not hasattr(d, "controller"):
        raise ValueError(f"design {which!r} failed ({d})")
    f = uv.f
    C1, C2 = _composite(d.controller)
    c1, c2 = (np.asarray(evaluate(c, f)).ravel() for c in (C1, C2))
    ct = np.asarray(evaluate(addon(which).Ctilde, f)).ravel() if with_addon else np.ones(f.size)
    v = youla.theorem3_index(uv.F_nom * datadriven.VCM_UNIT, up.F_nom, ct * c1, ct * c2, uv.delta_m, up.delta_m)
    k = int(np.argmax(v))
    return Theorem3Lines(float(v[k]), float(f[k]), f, v)


# ---------------------------------------------------------------------------------------------
# 8. acting on the lot's finding: a notch in the PZT path
# ---------------------------------------------------------------------------------------------
def pzt_notch(f_hz: float, width_hz: float, depth_db: float, Ts: float | None = None):
    """A second-order notch ``A(r_z z^-1) / A(r_p z^-1)``, ``A(x) = 1 - 2 cos(2 pi f Ts) x + x^2``,
    at ``f_hz`` (below Nyquist), about ``width_hz`` wide (``r_p = 1 - pi w Ts``), ``depth_db``
    deep at its centre (``r_z`` chosen for it), unit gain at DC. Raises ``ValueError`` for a
    centre outside ``(0, Nyquist)``, a width or depth that is not positive."""
    Ts = _ts() if Ts is None else float(Ts)
    if not 0 < f_hz < 0.5 / Ts or not width_hz > 0 or not depth_db > 0:
        raise ValueError(f"need 0 < f_hz < Nyquist, width_hz > 0, depth_db > 0; got {f_hz}, {width_hz}, {depth_db}")
    c = np.cos(2 * np.pi * f_hz * Ts)
    rp = 1.0 - np.pi * width_hz * Ts
    z0 = np.exp(2j * np.pi * f_hz * Ts)

    def A(r):
        return np.array([1.0, -2 * c * r, r * r])

    def gain(r):  # at the centre, with the unit DC gain
        return (abs(np.polyval(A(r)[::-1], 1 / z0)) / abs(np.polyval(A(rp)[::-1], 1 / z0))
                * np.sum(A(rp)) / np.sum(A(r)))

    lo, hi = rp, 1.0  # |N| at the centre falls from 1 (r_z = r_p) to 0 (r_z = 1): bisect
    target = 10 ** (-depth_db / 20)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gain(mid) > target else (lo, mid)
    rz = 0.5 * (lo + hi)
    num, den = A(rz), A(rp)
    num = num * (np.sum(den) / np.sum(num))
    return control.ss(control.tf(num, den, Ts))


def with_pzt_filter(ctrl: ShippedController, F, name: str = "") -> ShippedController:
    """``ctrl`` with the filter ``F`` on the milli-actuator command: ``u_m = F K_m e`` (the VCM
    path, with its sensitivity-decoupling model, unchanged)."""
    Ts = float(ctrl.kbar.dt)
    one = control.ss([], [], [], [[1.0]], dt=Ts)
    M = control.append(one, control.ss(F))
    Kb = control.series(control.ss(ctrl.kbar), M)
    return ShippedController(ctrl.Kv, control.series(ctrl.Km, control.ss(F)), ctrl.pzt_model,
                             {**ctrl.design, "name": name or ctrl.design.get("name", "")}, Kb)


#: Dual-stage ``|S|`` bounds (dB) of the tightened designs of Section 7 (:func:`tight_sweep`), from
#: the chapter's :data:`S_BOUND_DB`: the chapter's lot fails the notched design mostly on ``|S|``
#: a little above the spec on drives the design never saw, so the design keeps room on its own
#: drives' lines.
TIGHT_S_BOUNDS_DB = (5.0, 4.0, 3.0, 2.5, 2.0)
#: The shipping rule: yield at least this (%) with the lower end of its Wilson 95 % interval above
#: :data:`SHIP_LO_PCT`, on drives the controller was neither designed nor chosen on.
SHIP_YIELD_PCT, SHIP_LO_PCT = 99.0, 98.0
#: The bound :func:`ship_choice` takes from :func:`tight_sweep` on the chapter's lot (the chapter
#: checks that it still does), for the command line's ``data-driven-tight+notch`` without the sweep.
SHIP_S_BOUND_DB = 2.5
#: Drives and seed of the lot that checks the chosen controller (never used to choose it).
N_CHECK, CHECK_SEED = 20000, LOT_SEED + 2


def tight_notched(s_bound_db: float) -> ShippedController:
    """The shipped :func:`data_driven_design` at ``s_bound_db`` with the PZT notch :data:`PZT_NOTCH`
    (:func:`with_pzt_filter`), named ``"|S| <= s dB + notch"``. Raises ``ValueError`` for a bound
    that is not a positive number of dB, ``RuntimeError`` with the design's status if the design
    did not finish."""
    s_bound_db = _s_bound(s_bound_db)
    d = data_driven_design(s_bound_db=s_bound_db)
    if not hasattr(d, "controller"):
        raise RuntimeError(f"the design with |S| <= {s_bound_db:g} dB did not finish: {d}")
    name = f"|S| <= {s_bound_db:g} dB + notch"
    return with_pzt_filter(shipped(d, name=name), pzt_notch(*PZT_NOTCH), name)


def ships(yield_pct: float, ci95_pct) -> bool:
    """The shipping rule (:data:`SHIP_YIELD_PCT`, :data:`SHIP_LO_PCT`) on a yield and its interval."""
    return bool(yield_pct >= SHIP_YIELD_PCT and ci95_pct[0] > SHIP_LO_PCT)


def tight_sweep(bounds: tuple = TIGHT_S_BOUNDS_DB, n_drives: int = N_LOT, workers: int = 2) -> TightSweep:
    """:func:`tight_notched` at each of ``bounds`` (dB) on the chapter's lot (:func:`lot_yield`,
    seed :data:`LOT_SEED`, audio included), as a :class:`TightSweep`. Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An empty ``bounds`` or one that is not a positive number of dB, a bad ``n_drives`` or
        ``workers`` (see :func:`chapter_yields`).
    """
    b = tuple(_s_bound(x) for x in (bounds if isinstance(bounds, (tuple, list)) else [bounds]))
    if not b:
        raise ValueError("bounds must name at least one |S| bound (dB)")
    return _tight_sweep(b, *_lot_args(n_drives, workers))


@functools.lru_cache(maxsize=2)
def _tight_sweep(bounds: tuple, n_drives: int, workers: int) -> TightSweep:
    t0 = time.perf_counter()
    names = {b: f"|S| <= {b:g} dB + notch" for b in bounds}
    ctrls = {names[b]: tight_notched(b) for b in bounds}
    res = lot_yield(ctrls, n_drives, workers=workers)
    results = {k: res[k] for k in ctrls}
    seconds = time.perf_counter() - t0
    by_name = {r.name: r for r in yield_rows(results)}
    return TightSweep(bounds, names, results, tuple(by_name[names[b]] for b in bounds), seconds)


def ship_choice(sweep: TightSweep) -> float:
    """The bound of :func:`tight_sweep` whose controller passes the most drives of the lot; of
    equal counts, the loosest (the least sensitivity given up for it)."""
    best = max(sweep.bounds, key=lambda b: (int(np.sum(sweep.result(b).passed())), b))
    return float(best)


def ship_check(s_bound_db: float = SHIP_S_BOUND_DB, n_drives: int = N_CHECK, seed: int = CHECK_SEED,
               workers: int = 2) -> LotYields:
    """The chosen tightened controller and the chapter's notched design on a lot never used to
    design or choose either (``n_drives`` drives, seed ``seed``, audio included; streamed results
    are not used: the per-drive data feed the paired test). Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        A bound that is not a positive number of dB, a bad ``n_drives``, ``seed`` or ``workers``.
    """
    n, w = _lot_args(n_drives, workers)
    return _ship_check(_s_bound(s_bound_db), n, check_int(seed, "seed", min_value=0), w)


@functools.lru_cache(maxsize=2)
def _ship_check(s_bound_db: float, n_drives: int, seed: int, workers: int) -> LotYields:
    ctrls = {f"|S| <= {s_bound_db:g} dB + notch": tight_notched(s_bound_db),
             "data-driven + PZT notch": notched()}
    return lot_yield(ctrls, n_drives, seed=seed, workers=workers)


# ---------------------------------------------------------------------------------------------
# 9. the numbers of `python -m hddlib reproduce capstone`
# ---------------------------------------------------------------------------------------------
#: Short keys of the chapter's controllers in the metric names.
_METRIC_KEYS = {"baseline": "baseline", "data-driven": "design", "data-driven + add-on": "design_addon",
                "nominal + |WT|<1": "nominal_w", "full-width add-on": "full_addon",
                "data-driven + PZT notch": "design_notch"}
#: The paired comparisons the metrics record.
_METRIC_PAIRS = (("data-driven", "baseline"), ("data-driven + add-on", "data-driven"),
                 ("nominal + |WT|<1", "data-driven"), ("full-width add-on", "data-driven"),
                 ("data-driven + PZT notch", "data-driven"))


def _ship_metrics() -> dict:
    """Section 7's metrics: the |S| bound chosen on the lot, the chosen controller's yield on the
    check lot with its interval, and the paired test against the notched design there."""
    from ..reproduce import Metric

    sweep = tight_sweep()
    b = ship_choice(sweep)
    check = ship_check(b)
    t, nt = check[sweep.names[b]], check["data-driven + PZT notch"]
    st = t.summary()
    c = production.paired_comparison(t, nt)
    lot = f"{t.n} drives, seed {CHECK_SEED}, never used to design or choose"
    return {
        "ship_s_bound_db": Metric(b, unit="dB",
                                  note="the tightened design's |S| bound with the most drives passing "
                                       f"the chapter's lot, of {', '.join(f'{x:g}' for x in sweep.bounds)}"),
        "yield_ship_check_pct": Metric(st["yield_pct"], unit="%",
                                       note=f"{lot}; Wilson 95 % CI {st['ci95_pct'][0]:.2f}-{st['ci95_pct'][1]:.2f} %; "
                                            f"ships: {ships(st['yield_pct'], st['ci95_pct'])}"),
        "yield_ship_check_ci95_lo_pct": Metric(st["ci95_pct"][0], unit="%", note="Wilson 95 %"),
        "yield_ship_check_ci95_hi_pct": Metric(st["ci95_pct"][1], unit="%", note="Wilson 95 %"),
        "paired_p_ship_vs_design_notch": Metric(
            c.p_value, note=f"McNemar exact on the check lot: {c.a_only} pass only with the tightened design, "
                            f"{c.b_only} only with the notched design"),
    }


def metrics() -> dict:
    """The chapter's numbers as ``python -m hddlib reproduce capstone`` records them, from the
    cached results above (the chapter's designs and lots).

    Returns
    -------
    dict
        ``{name: hddlib.reproduce.Metric}``: the weight order, the smallest GM of the lot per
        design, Theorem 3 (exact over the whole circle, and with ``W = delta_m`` on the lines),
        every controller's yield with its Wilson 95 % interval, the paired tests, Section 7's
        choice and check, and the lot's evaluation rate.
    """
    from ..reproduce import Metric

    res = chapter_yields()
    rows = {r.name: r for r in yield_rows(res)}
    names = [k for k in res if not k.startswith("_")]
    n = res["baseline"].n
    sec = res.seconds
    spec = res["baseline"].spec
    lot = (f"{n} drives, seed {LOT_SEED}, audio vibration included; spec stable, GM>={spec.gm_db:g} dB, "
           f"PM>={spec.pm_deg:g} deg, |S|<={spec.max_s_db:g} dB, "
           f"PES 3s<={100 * spec.pes_fraction:g}% of the track pitch")
    nw = rows.get("nominal + |WT|<1")
    keys = _METRIC_KEYS
    paired = paired_rows(res, [(a, b) for a, b in _METRIC_PAIRS if a in rows and b in rows])
    return {
        "weight_order": Metric(weight_order(), note="lowest order within 1 dB of order 6 (both actuators)"),
        "ddesign_worst_gm_db": Metric(rows["data-driven"].gm_min, unit="dB",
                                      note=f"smallest GM over the stable drives of the lot ({lot})"),
        "nominal_w_design_worst_gm_db": Metric(np.nan if nw is None else nw.gm_min, unit="dB",
                                               note="same for the nominal design with |W T| < 1 (nan: no design)"),
        "addon_thm3_index": Metric(theorem3_exact("data-driven", True).value,
                                   note="Eq. 18 with Kinney's W over the whole circle (theorem3_exact; "
                                        "< 1 with nominal stability: robust)"),
        "addon_thm3_index_delta_m": Metric(theorem3_delta_m("data-driven", True).index,
                                           note="Eq. 18 with W = delta_m on the lines: a lower bound for "
                                                "every weight that covers the lot"),
        **{f"yield_{key}_pct": Metric(rows[k].yield_pct, unit="%",
                                       note=f"{lot}; Wilson 95 % CI {rows[k].ci95_pct[0]:.2f}-"
                                            f"{rows[k].ci95_pct[1]:.2f} %")
           for k, key in keys.items() if k in rows},
        **{f"yield_{key}_ci95_lo_pct": Metric(rows[k].ci95_pct[0], unit="%", note="Wilson 95 %")
           for k, key in keys.items() if k in rows},
        **{f"yield_{key}_ci95_hi_pct": Metric(rows[k].ci95_pct[1], unit="%", note="Wilson 95 %")
           for k, key in keys.items() if k in rows},
        **{f"paired_p_{keys[r.a]}_vs_{keys[r.b]}": Metric(
            r.p_value, note=f"McNemar exact, same drives: {r.a_only} pass only with {r.a}, "
                            f"{r.b_only} only with {r.b}")
           for r in paired},
        **_ship_metrics(),
        "yield_drives": Metric(n),
        "yield_drives_per_second": Metric(n / sec, unit="1/s",
                                          note=f"drives of the lot per second, each with {len(names)} controllers, "
                                               "2 local Dask workers, cluster start-up included"),
    }


#: Every cache of this module (bound here, so that a test's stand-in for one is not cleared).
_CACHED = (_design_lot, _uncertainty, _data_driven_design, _nominal_w_design, _addon_widths, _addon, _theorem3,
           _theorem3_delta_m, _theorem3_exact, _chapter_yields, _fresh_lot_yields, _tight_sweep, _ship_check)


def clear_caches() -> None:
    """Empty every cache of this module (the next call computes again)."""
    for fn in _CACHED:
        fn.cache_clear()
