"""The Kinney, de Callafon & de Oliveira (2007) chapter: data, over-bounds, controller and checks.

Everything the chapter computes, apart from its drawing (``hddlib.figures.kinney`` takes
these results and draws them):

* :func:`measured_population`, :func:`chapter_data`: the 36 units measured on the simulated rig,
  the nominal FRF (Eq. 9), the nominal model ``P_o`` and ``delta_m`` (Eq. 10) on the dense and
  design grids (:class:`ChapterData`, Fig. 2);
* :func:`solve`, :func:`lp_vs_sdp`: the LP and SDP over-bounds of ``delta_m`` (Eqs. 14-21,
  Theorem 1), checked on the dense grid (:class:`LpSdpComparison`, Fig. 3);
* :func:`refined`: beyond the paper, the SDP bound refined until it holds on every dense line;
* :func:`robust_controller`: the Fig. 4 controller and its loops on a fine grid, nominal and for
  the 36 true units (:class:`RobustController`);
* :func:`control_relevant`, :func:`loosest_member`: the control-relevant bound of Section VI-D
  and the two ends of its optimal family (:class:`ControlRelevantComparison`, Fig. 5);
* :func:`exact_checks`: whole-circle certificates of the Fig. 4 loop by :mod:`hddlib.lti`
  (:class:`ExactChecks`);
* :func:`metrics`: the numbers ``python -m hddlib reproduce kinney`` records.

Data: the paper's 36 measured FRFs (4 E-block arms x 9 suspensions) are not public. They are
replaced by 36 units of :func:`hddlib.hardware.population.suspension_population` measured with the
simulated rig :func:`hddlib.hardware.rig.measure_population` (multisine, averaged) on every DFT
line :data:`LINE_HZ` apart: that is the **dense grid**; the **design grid** is a log-spaced subset
of it.

Two kinds of verdict appear in the results: **exact** (certified: from the state-space models,
over the whole unit circle, :mod:`hddlib.lti`) and **on the measured lines** (or on a stated
grid): what happens between the lines is not seen. Each field says which it is.

Caching: every function that computes a result is cached per process and per argument set
(``functools.lru_cache``, arguments checked and normalised first, so that ``solve()`` and
``solve(8, 50, "sdp", "relative")`` share one entry); a call that raises is not cached.
:func:`clear_caches` empties them all. The results are frozen dataclasses, shared between callers:
do not modify their arrays in place.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np

from ..frequency import FRFData, check_Ts, db, evaluate
from ..overbound import (
    DenseCheck,
    OverboundResult,
    RefinementResult,
    RobustDesign,
    check_dense,
    closed_loop_stable,
    complementary_sensitivity,
    control_relevant_bounds,
    design_robust_lag,
    multiplicative_uncertainty,
    nominal_frf,
    overbound,
    refine_overbound,
    relative_error_bounds,
    select_nominal_order,
)
from ..validation import check_choice, check_int, check_positive, check_real

__all__ = [
    "SEED", "LINE_HZ", "F_MIN", "F_MAX", "N_DESIGN", "W_ORDER", "PO_ORDERS", "N_AVG", "NOISE_NM",
    "EXCITATION_V", "PO_DC_ZEROS", "CONTROLLER_POLES", "S_MAX_DB", "T_MAX_DB",
    "MeasuredPopulation", "ChapterData", "LpSdpComparison", "RobustController",
    "ControlRelevantComparison", "ExactChecks",
    "measured_population", "design_indices", "chapter_data", "solve", "lp_vs_sdp", "refined",
    "check_grid_fine", "modal_response", "robust_controller", "loosest_member", "control_relevant",
    "exact_checks", "band_peak", "metrics", "clear_caches",
]

#: Seed of the population and of the rig (explicit, reproducible).
SEED = 2007
#: Line spacing of the rig's multisine, Hz: the dense grid is every line in [F_MIN, F_MAX].
LINE_HZ = 20.0
#: Design band, Hz. The low end sits below the PD loop's 200 Hz bandwidth; the top below the
#: 50 kHz Nyquist frequency of the rig and below the 42-46.5 kHz modes, whose unit-to-unit spread
#: scatters the FRFs around the origin (no nominal then has a relative error below 1).
F_MIN, F_MAX = 100.0, 40_000.0
#: Design-grid points (the paper does not state its grid) and weight order (nor its order).
N_DESIGN = 50
W_ORDER = 8
#: Candidate orders of the nominal model.
PO_ORDERS = (4, 6, 8, 10, 12, 14, 16, 18, 20)
#: Zeros of ``P_o`` prescribed at z = 1: the rig's PD loop holds the VCM, so the PZT-to-slider
#: response has no DC gain (it rises as s^2 below the PD bandwidth). The data start at 100 Hz and
#: cannot show this; the physics does.
PO_DC_ZEROS = 2
#: Candidate pole sets of the Fig. 4 controller (Hz): a pole at 1 Hz (integral action across the
#: band, for a plant with no DC gain) and a roll-off pole near the crossover.
CONTROLLER_POLES = ((1.0, 3000.0), (1.0, 5000.0), (1.0, 8000.0))
#: Peaks a servo engineer accepts for the Fig. 4 loop, over 1 Hz to Nyquist (dB).
S_MAX_DB, T_MAX_DB = 6.0, 3.0
#: Rig settings: averaged periods and white sensor noise (nm, 1 sigma) on a 10 nm RMS response.
N_AVG = 3
NOISE_NM = 0.05
#: Multisine RMS amplitude, V, set once for the whole population as an operator sets the analyser
#: (about what gives a 10 nm RMS response on a typical unit; fixing it skips the rig's per-unit
#: amplitude search, which costs more than the experiment itself).
EXCITATION_V = 0.35

_METHODS = ("lp", "sdp")
_KINDS = ("relative", "control")
#: The most design lines a call may ask for (the dense grid has 1996 lines).
_MAX_N_DESIGN = 2000
#: The highest weight order a call may ask for.
_MAX_ORDER = 40


# ------------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class MeasuredPopulation:
    """The 36 simulated suspensions and their rig measurement (:func:`measured_population`).

    Attributes
    ----------
    frf : FRFData
        The measured lines: ``response`` of shape ``(36, n_dense)`` in nm/V (PZT voltage in,
        slider position out, the VCM held by the rig's PD loop), ``freq_hz`` every
        :data:`LINE_HZ` Hz from :data:`F_MIN` to :data:`F_MAX`, with the rig's coherence and its
        settings in ``meta`` (``n_avg``, ``period_samples``, ...).
    plants : tuple
        The 36 true continuous-time unit models, in the order of ``frf``'s rows: kept for
        verification only (the designs see the lines, never these).
    Ts : float
        The rig's sampling time, s.
    """

    frf: FRFData
    plants: tuple = field(repr=False)
    Ts: float


@dataclass(frozen=True)
class ChapterData:
    """Everything derived from the measured population, on the dense and design grids
    (:func:`chapter_data`).

    Attributes
    ----------
    Ts : float
        Sampling time, s.
    freq_dense : ndarray
        The dense grid, Hz, shape ``(n_dense,)``: every measured line.
    frf_dense : ndarray
        The 36 measured FRFs on it, complex, nm/V, shape ``(36, n_dense)``.
    idx : ndarray
        Indices of the design lines in ``freq_dense`` (log-spaced, snapped to the lines, so
        there can be fewer than ``n_design``).
    n_design : int
        The number of design lines asked for.
    F_nom : ndarray
        The nominal FRF of Eq. 9 on the design lines, complex, nm/V.
    delta_f : ndarray
        Its worst-case relative error over the units on the design lines (Eq. 9), dimensionless.
    P_o : TransferFunction
        The nominal model, discrete (``dt = Ts``), fitted on the default design grid with
        :data:`PO_DC_ZEROS` zeros at z = 1.
    po_order : int
        Its order, chosen by :func:`hddlib.overbound.nominal.select_nominal_order`.
    po_sweep : tuple
        The rows of that order sweep, ``(order, fit error, median delta_m, max delta_m, max pole
        radius, converged)``, one per candidate order of :data:`PO_ORDERS`.
    P_dense : ndarray
        ``P_o`` on the dense grid, complex, nm/V.
    dm_dense : ndarray
        ``delta_m`` (Eq. 10) on the dense grid: the largest ``|F_l/P_o - 1|`` over the units,
        dimensionless, on the measured lines.
    plants : tuple
        The 36 true continuous-time unit models (verification only).
    seconds_measure : float
        Wall time of the rig measurement in this process, s (0 when it came from the cache).
    """

    Ts: float
    freq_dense: np.ndarray = field(repr=False)
    frf_dense: np.ndarray = field(repr=False)
    idx: np.ndarray = field(repr=False)
    n_design: int
    F_nom: np.ndarray = field(repr=False)
    delta_f: np.ndarray = field(repr=False)
    P_o: object = field(repr=False)
    po_order: int
    po_sweep: tuple = field(repr=False)
    P_dense: np.ndarray = field(repr=False)
    dm_dense: np.ndarray = field(repr=False)
    plants: tuple = field(repr=False)
    seconds_measure: float

    @property
    def freq(self) -> np.ndarray:
        """The design lines, Hz."""
        return self.freq_dense[self.idx]

    @property
    def frf(self) -> np.ndarray:
        """The 36 FRFs on the design lines, complex, nm/V."""
        return self.frf_dense[:, self.idx]

    @property
    def dm(self) -> np.ndarray:
        """``delta_m`` (Eq. 10) on the design lines."""
        return self.dm_dense[self.idx]

    @property
    def all_inside(self) -> bool:
        """Every measured FRF lies in the set ``(1 + delta_m Delta) P_o`` on every dense line
        (true by the construction of Eq. 10; on the measured lines)."""
        return bool(np.all(np.abs(self.frf_dense / self.P_dense - 1) <= self.dm_dense + 1e-12))


@dataclass(frozen=True)
class LpSdpComparison:
    """The LP and SDP relative-error over-bounds of one order and design grid, checked on the
    dense grid (Fig. 3; :func:`lp_vs_sdp`).

    Attributes
    ----------
    order : int
        Order of the weight (degree of the trigonometric polynomials of Eq. 16).
    data : ChapterData
        The data the bounds were computed on (its ``n_design`` is the grid asked for).
    lp : OverboundResult
        The LP bound (Bayard & Chiang): bounds and positivity imposed on the design lines only.
    sdp : OverboundResult
        The SDP bound (Kinney et al.): positivity on the whole circle by the two LMIs of
        Theorem 1 (Eqs. 17-19).
    check_lp : DenseCheck
        The LP bound evaluated on every dense line: where its spectrum is negative (no filter has
        it) and where it falls below ``delta_m``; on the measured lines.
    check_sdp : DenseCheck
        The same for the SDP bound.
    """

    order: int
    data: ChapterData = field(repr=False)
    lp: OverboundResult = field(repr=False)
    sdp: OverboundResult = field(repr=False)
    check_lp: DenseCheck = field(repr=False)
    check_sdp: DenseCheck = field(repr=False)


@dataclass(frozen=True)
class RobustController:
    """The Fig. 4 controller and its loops on a fine grid (:func:`robust_controller`).

    Grids: the **dense** lines (the measured lines), and the **fine** grid, 20 000 log-spaced
    points from 1 Hz to just below Nyquist joined with the dense lines (:func:`check_grid_fine`).
    Every array on the fine grid is a sampled value, not a certificate; :func:`exact_checks`
    gives the whole-circle peaks.

    Attributes
    ----------
    design : RobustDesign
        The result of :func:`hddlib.overbound.robust.design_robust_lag`: the controller ``K``
        (``design.K``, discrete, ``dt = Ts``), its gain, poles (``corners_hz``), bandwidth and
        crossover (Hz) and its peaks on the design's grids.
    W : TransferFunction
        The weight ``W_hat``: the refined order-:data:`W_ORDER` relative-error SDP bound
        (:func:`refined`), stable and minimum phase.
    weight_lines : int
        The number of lines that weight was fitted on after refinement.
    data : ChapterData
        The data the design used (the default design grid).
    T_dense : ndarray
        Nominal complementary sensitivity ``T = P_o K / (1 + P_o K)`` on the dense lines, complex.
    WT_dense : ndarray
        ``W T`` on the dense lines, complex: robust stability on the measured lines is
        ``|W T| < 1`` there (Eq. 1 with ``W_2 = 0``).
    freq_fine : ndarray
        The fine grid, Hz.
    T_fine, S_fine : ndarray
        Nominal ``T`` and ``S = 1 - T`` on the fine grid, complex.
    W_fine : ndarray
        The weight on the fine grid, complex; outside the measured band an extrapolation.
    WT_fine : ndarray
        ``W T`` on the fine grid, complex.
    band_mask : ndarray
        Boolean mask of the fine grid: ``True`` from the first to the last measured line (where
        the weight is backed by data).
    true_pole_radii : ndarray
        Per true unit (ZOH model), the largest closed-loop pole modulus with ``K`` (eigenvalues:
        exact; ``< 1`` is stable), shape ``(36,)``.
    true_S_fine, true_T_fine : ndarray
        ``S`` and ``T`` of the 36 true loops on the fine grid, complex, shape ``(36, n_fine)``.
    true_rel_err_fine : ndarray
        The true relative error ``|P_l/P_o - 1|`` of each unit on the fine grid, shape
        ``(36, n_fine)``.
    true_outside_peak : float
        The largest ``|P_l/P_o - 1| |T|`` over the units on the fine grid outside the measured
        band (the small-gain test with the true deviation where the weight is an extrapolation;
        sampled, see :attr:`ExactChecks.unit_dev_T` for the whole circle).
    """

    design: RobustDesign = field(repr=False)
    W: object = field(repr=False)
    weight_lines: int
    data: ChapterData = field(repr=False)
    T_dense: np.ndarray = field(repr=False)
    WT_dense: np.ndarray = field(repr=False)
    freq_fine: np.ndarray = field(repr=False)
    T_fine: np.ndarray = field(repr=False)
    S_fine: np.ndarray = field(repr=False)
    W_fine: np.ndarray = field(repr=False)
    WT_fine: np.ndarray = field(repr=False)
    band_mask: np.ndarray = field(repr=False)
    true_pole_radii: np.ndarray = field(repr=False)
    true_S_fine: np.ndarray = field(repr=False)
    true_T_fine: np.ndarray = field(repr=False)
    true_rel_err_fine: np.ndarray = field(repr=False)
    true_outside_peak: float

    @property
    def peak_WT_dense(self) -> float:
        """``max |W T|`` on the dense lines (``< 1``: robustly stable on the measured lines)."""
        return float(np.max(np.abs(self.WT_dense)))

    @property
    def peak_WT_band(self) -> float:
        """``max |W T|`` on the fine grid inside the measured band (sampled)."""
        return float(np.max(np.abs(self.WT_fine[self.band_mask])))


@dataclass(frozen=True)
class ControlRelevantComparison:
    """Relative-error against control-relevant SDP over-bound (Fig. 5; :func:`control_relevant`).

    Attributes
    ----------
    order : int
        Order of both weights.
    refine : bool
        ``True``: both bounds refined on the dense grid (lower and upper bound enforced on every
        dense line, :func:`refined`); ``False``: the design-grid solutions (:func:`solve`).
    data : ChapterData
        The data the bounds were computed on.
    relative : OverboundResult
        The relative-error bound (Section VI-C: ``W_l = delta_m``, ``W_u^2 = (1 + gamma)
        delta_m^2``).
    control : OverboundResult
        The control-relevant bound (Section VI-D: ``W_l = delta_m``, ``W_u = gamma/|T|`` with
        the Fig. 4 loop's ``T``): the tightest member of its optimal family by the library's
        tie-break rule. ``gamma <= 1`` certifies ``|W T| <= gamma`` on the lines where the bounds
        are imposed, not between or beyond them.
    loosest : OverboundResult or None
        The loosest member of the same family at the same ``gamma`` (:func:`loosest_member`);
        only with ``refine`` on the default design grid, ``None`` otherwise.
    T_dense : ndarray
        The Fig. 4 loop's nominal ``T`` on the dense lines, complex: the upper bound of the
        control-relevant weight is ``gamma/|T|``.
    """

    order: int
    refine: bool
    data: ChapterData = field(repr=False)
    relative: OverboundResult = field(repr=False)
    control: OverboundResult = field(repr=False)
    loosest: OverboundResult | None = field(repr=False)
    T_dense: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class ExactChecks:
    """Whole-circle certificates of the Fig. 4 loop (:func:`exact_checks`).

    Every value is exact (from the state-space models by :mod:`hddlib.lti`, over the whole unit
    circle up to Nyquist, beyond the last measured line): no grid. Arrays are over the 36 true
    units (ZOH models), in the order of ``chapter_data().plants``.

    Attributes
    ----------
    nominal_stable : StabilityCertificate
        Stability of the nominal loop ``S = 1/(1 + P_o K)`` (:func:`hddlib.lti.is_stable`).
    S, T : PeakGain
        Peaks of the nominal ``|S|`` and ``|T|`` (:func:`hddlib.lti.peak_gain`: value and
        frequency in Hz).
    WT_rel : PeakGain
        Peak of ``|W T|`` with the relative-error weight of Fig. 4.
    WT_cr : PeakGain
        Peak of ``|W T|`` with the control-relevant weight of Fig. 5 (its tightest member).
    WT_loose : PeakGain
        Peak of ``|W T|`` with the loosest member of the same family (:func:`loosest_member`).
    S_sys, T_sys : StateSpace
        The nominal ``S`` and ``T`` as discrete state-space models.
    unit_radius : ndarray
        Per unit, the closed-loop spectral radius (``< 1``: stable).
    unit_knife_edge : ndarray
        Per unit, the radius is within ``1e-6`` of 1 (a verdict a tiny change could flip).
    unit_S, unit_T : ndarray
        Per unit, the peak of ``|S|`` and ``|T|`` (linear, not dB; ``inf`` if unstable).
    unit_S_hz, unit_T_hz : ndarray
        Their frequencies, Hz (``nan`` if unstable).
    unit_dev_T : ndarray
        Per unit, the peak of ``|P_l/P_o - 1| |T|`` written as the stable product
        ``(P_l - P_o) K S_o`` (the small-gain test with the unit's true relative error; ``< 1``
        passes).
    unit_dev_T_hz : ndarray
        Its frequency, Hz.
    """

    nominal_stable: object
    S: object
    T: object
    WT_rel: object
    WT_cr: object
    WT_loose: object
    S_sys: object = field(repr=False)
    T_sys: object = field(repr=False)
    unit_radius: np.ndarray = field(repr=False)
    unit_knife_edge: np.ndarray = field(repr=False)
    unit_S: np.ndarray = field(repr=False)
    unit_S_hz: np.ndarray = field(repr=False)
    unit_T: np.ndarray = field(repr=False)
    unit_T_hz: np.ndarray = field(repr=False)
    unit_dev_T: np.ndarray = field(repr=False)
    unit_dev_T_hz: np.ndarray = field(repr=False)


# ------------------------------------------------------------------------------ argument checks
def _n_design(n_design) -> int:
    return check_int(n_design, "n_design (the number of design lines)", min_value=2, max_value=_MAX_N_DESIGN)


def _order(order) -> int:
    return check_int(order, "order (the weight order)", min_value=1, max_value=_MAX_ORDER)


def _bound_args(order, n_design, method, kind) -> tuple[int, int, str, str]:
    return (_order(order), _n_design(n_design), check_choice(method, "method", _METHODS),
            check_choice(kind, "kind", _KINDS))


# ---------------------------------------------------------------------------------- the data
def measured_population(seed: int = SEED) -> MeasuredPopulation:
    """The 36 simulated suspensions and their rig measurement on every line in the design band.

    The population is :func:`hddlib.hardware.population.suspension_population` (4 arms x 9
    suspensions, the paper's E-block); each unit is measured open loop for the PZT (the VCM held
    by the rig's PD loop) by :func:`hddlib.hardware.rig.measure_population` with a multisine of
    :data:`EXCITATION_V` V RMS, :data:`N_AVG` averaged periods and :data:`NOISE_NM` nm of sensor
    noise, on every line :data:`LINE_HZ` Hz apart in [:data:`F_MIN`, :data:`F_MAX`].

    Parameters
    ----------
    seed : int
        Seed of the population and of the rig.

    Returns
    -------
    MeasuredPopulation
        The lines, the true models (verification only) and ``Ts``; cached per seed.

    Raises
    ------
    TypeError, ValueError
        ``seed`` not an integer >= 0.
    """
    return _measured_population(check_int(seed, "seed", min_value=0))


@functools.lru_cache(maxsize=2)
def _measured_population(seed: int) -> MeasuredPopulation:
    from ..hardware.models import SUSPENSION_RIG_TS
    from ..hardware.population import suspension_population
    from ..hardware.rig import measure_population

    plants = suspension_population(n_arms=4, n_per_arm=9, seed=seed)
    k0 = int(np.ceil(F_MIN / LINE_HZ))
    k1 = int(np.floor(F_MAX / LINE_HZ))
    freq = LINE_HZ * np.arange(k0, k1 + 1)
    frf = measure_population(plants, freq, SUSPENSION_RIG_TS, seed=seed, n_avg=N_AVG,
                             noise=NOISE_NM, controller="open", amplitude=EXCITATION_V)
    return MeasuredPopulation(frf, tuple(plants), SUSPENSION_RIG_TS)


def design_indices(freq_dense, n_points: int, f_min: float = F_MIN, f_max: float = F_MAX) -> np.ndarray:
    """Indices of ``n_points`` log-spaced frequencies in ``[f_min, f_max]``, snapped to the dense
    grid (duplicates at the low end removed, so the count can be slightly smaller).

    Parameters
    ----------
    freq_dense : array_like
        The dense grid, Hz, increasing.
    n_points : int
        The number of log-spaced frequencies asked for (>= 2).
    f_min, f_max : float
        The band, Hz (clipped to the grid).

    Returns
    -------
    ndarray
        Increasing, unique indices into ``freq_dense``.

    Raises
    ------
    ValueError
        ``n_points`` not an integer >= 2.
    """
    if int(n_points) != n_points or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, got {n_points!r}")
    f = np.asarray(freq_dense)
    target = np.geomspace(max(f_min, f[0]), min(f_max, f[-1]), int(n_points))
    idx = np.unique(np.clip(np.searchsorted(f, target), 0, f.size - 1))
    return idx


def chapter_data(n_design: int = N_DESIGN, seed: int = SEED) -> ChapterData:
    """The chapter's data: measure (cached), pick the design grid, compute ``F_nom`` (Eq. 9), fit
    ``P_o`` and ``delta_m`` (Eq. 10) on the dense grid.

    ``P_o`` has :data:`PO_DC_ZEROS` zeros at z = 1 and the order chosen by
    :func:`hddlib.overbound.nominal.select_nominal_order` among :data:`PO_ORDERS`. It is always fitted on
    the default grid of :data:`N_DESIGN` lines, so that ``delta_m`` (which every bound is
    compared with) does not change with ``n_design``; ``F_nom`` and ``delta_f`` are on the grid
    asked for.

    Parameters
    ----------
    n_design : int
        Number of log-spaced design lines asked for (>= 2; snapped to the dense lines, so
        ``idx.size`` can be smaller).
    seed : int
        Seed of the population and of the rig.

    Returns
    -------
    ChapterData
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        ``n_design`` not an integer in ``[2, 2000]``, ``seed`` not an integer >= 0.
    """
    return _chapter_data(_n_design(n_design), check_int(seed, "seed", min_value=0))


@functools.lru_cache(maxsize=8)
def _chapter_data(n_design: int, seed: int) -> ChapterData:
    t0 = time.perf_counter()
    pop = _measured_population(seed)
    t_meas = time.perf_counter() - t0
    frf, plants, Ts = pop.frf, pop.plants, pop.Ts
    fd, Fd = frf.freq_hz, frf.response
    idx = design_indices(fd, n_design)
    # the nominal model is always fitted on the default design grid, so that delta_m (the data
    # every bound is compared with) does not change with the widget's grid size
    idx_fit = design_indices(fd, N_DESIGN)
    F_nom, delta_f = nominal_frf(fd[idx_fit], Fd[:, idx_fit])
    order, P_o, rows = select_nominal_order(fd[idx_fit], F_nom, Ts, fd, Fd, PO_ORDERS,
                                            dc_zeros=PO_DC_ZEROS)
    P_dense = evaluate(P_o, fd)
    dm_dense = multiplicative_uncertainty(Fd, P_dense)
    if n_design != N_DESIGN:
        F_nom, delta_f = nominal_frf(fd[idx], Fd[:, idx])
    return ChapterData(Ts, fd, Fd, idx, n_design, F_nom, delta_f, P_o, order, tuple(rows), P_dense,
                       dm_dense, plants, t_meas)


# ------------------------------------------------------------------------------- the bounds
def _bounds(cd: ChapterData, kind: str, grid: str = "design"):
    """``(W_l, U_0, U_1)`` of the relative-error (Section VI-C) or control-relevant (Section
    VI-D, ``T`` of the Fig. 4 loop) problem, on the dense lines or the design lines."""
    if kind == "relative":
        b = relative_error_bounds(cd.dm_dense)
    else:
        b = control_relevant_bounds(cd.dm_dense, robust_controller().T_dense)
    return b if grid == "dense" else tuple(x[cd.idx] for x in b)


def solve(order: int = W_ORDER, n_design: int = N_DESIGN, method: str = "sdp",
          kind: str = "relative") -> OverboundResult:
    """Over-bound of ``delta_m`` on the design grid: :func:`hddlib.overbound.bounds.overbound`.

    The weight's spectrum ``beta/alpha`` (Eq. 16) with ``W_l^2 alpha <= beta <= W_u^2 alpha`` on
    the design lines (Eq. 20), ``A_0 = 1`` (Eq. 21), ``gamma`` minimised by bisection; positivity
    on the design lines only (``method="lp"``, Bayard & Chiang) or on the whole circle by the
    LMIs of Theorem 1 (``"sdp"``, Eqs. 17-19).

    Parameters
    ----------
    order : int
        Weight order, 1 to 40.
    n_design : int
        Design lines asked for (see :func:`chapter_data`).
    method : str
        ``"lp"`` or ``"sdp"``.
    kind : str
        ``"relative"`` (Section VI-C) or ``"control"`` (Section VI-D, ``T`` of
        :func:`robust_controller`).

    Returns
    -------
    OverboundResult
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _solve(*_bound_args(order, n_design, method, kind))


@functools.lru_cache(maxsize=128)
def _solve(order: int, n_design: int, method: str, kind: str) -> OverboundResult:
    cd = _chapter_data(n_design, SEED)
    return overbound(cd.freq, cd.Ts, *_bounds(cd, kind), order, method=method, kind=kind)


def refined(order: int = W_ORDER, n_design: int = N_DESIGN, method: str = "sdp",
            kind: str = "relative") -> RefinementResult:
    """Beyond the paper: the over-bound of :func:`solve` refined on the dense grid.

    :func:`hddlib.overbound.bounds.refine_overbound` from the design lines: evaluate on every dense line,
    add the worst line of each band where the bound falls below ``delta_m`` or overshoots its
    upper bound, re-solve; at most 12 rounds.

    Parameters
    ----------
    order, n_design, method, kind
        As in :func:`solve`.

    Returns
    -------
    RefinementResult
        Every round and its dense check; ``result`` is the final bound. Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values of :func:`solve`.
    """
    return _refined(*_bound_args(order, n_design, method, kind))


@functools.lru_cache(maxsize=32)
def _refined(order: int, n_design: int, method: str, kind: str) -> RefinementResult:
    cd = _chapter_data(n_design, SEED)
    return refine_overbound(cd.freq_dense, cd.Ts, *_bounds(cd, kind, "dense"), cd.idx, order,
                            method=method, kind=kind, max_rounds=12, refine_upper=True)


def lp_vs_sdp(order: int = W_ORDER, n_design: int = N_DESIGN) -> LpSdpComparison:
    """Fig. 3: the LP and SDP relative-error bounds of :func:`solve` and their checks on every
    dense line (:func:`hddlib.overbound.bounds.check_dense`).

    Parameters
    ----------
    order : int
        Weight order, 1 to 40.
    n_design : int
        Design lines asked for (see :func:`chapter_data`).

    Returns
    -------
    LpSdpComparison
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        ``order`` or ``n_design`` outside the values above.
    """
    return _lp_vs_sdp(_order(order), _n_design(n_design))


@functools.lru_cache(maxsize=32)
def _lp_vs_sdp(order: int, n_design: int) -> LpSdpComparison:
    cd = _chapter_data(n_design, SEED)
    lp, sdp = _solve(order, n_design, "lp", "relative"), _solve(order, n_design, "sdp", "relative")
    c_lp = check_dense(lp, cd.freq_dense, cd.dm_dense)
    c_sdp = check_dense(sdp, cd.freq_dense, cd.dm_dense)
    return LpSdpComparison(order, cd, lp, sdp, c_lp, c_sdp)


# --------------------------------------------------------------------------- the controller
def check_grid_fine(Ts: float) -> np.ndarray:
    """Fine model-evaluation grid from 1 Hz to just below Nyquist (20 000 log-spaced points).

    Parameters
    ----------
    Ts : float
        Sampling time, s.

    Returns
    -------
    ndarray
        The grid, Hz, from 1 Hz to ``0.4999 / Ts``.

    Raises
    ------
    TypeError, ValueError
        ``Ts`` not a positive number.
    """
    return np.geomspace(1.0, 0.4999 / check_Ts(Ts), 20_000)


def modal_response(sys, freq_hz) -> np.ndarray:
    """Frequency response of a SISO discrete model on a dense grid (the 36 true units on a 1 Hz ..
    Nyquist grid).

    :func:`hddlib.lti.freqresp` (balanced Schur evaluator, ``O(n^2)`` per frequency, vectorised
    over the grid; a frequency at a pole is an error) of ``sys`` in state space (a transfer
    function is converted first: its coefficients do not determine lightly damped modes to
    working accuracy).

    Parameters
    ----------
    sys : LTI
        A discrete SISO model.
    freq_hz : array_like
        The frequencies, Hz.

    Returns
    -------
    ndarray
        The complex response on ``freq_hz``.
    """
    import control

    from .. import lti

    return lti.freqresp(control.ss(sys), np.asarray(freq_hz, dtype=float))


def _data_band_grid(cd: ChapterData) -> np.ndarray:
    """The dense lines plus the fine grid inside the measured band: where the weight is backed by
    data."""
    fine = check_grid_fine(cd.Ts)
    inside = fine[(fine >= cd.freq_dense[0]) & (fine <= cd.freq_dense[-1])]
    return np.union1d(inside, cd.freq_dense)


def robust_controller() -> RobustController:
    """The Fig. 4 controller, its nominal loop and its 36 true loops.

    :func:`hddlib.overbound.robust.design_robust_lag` on ``P_o`` with the refined relative-error SDP
    weight (:func:`refined`: it bounds ``delta_m`` on every dense line), the poles
    :data:`CONTROLLER_POLES`, ``|W T| <= 0.8`` where the weight is backed by data (the
    small-gain test of Eq. 1 with ``W_2 = 0``), and ``|S|``, ``|T|`` peaks within
    :data:`S_MAX_DB` / :data:`T_MAX_DB` from 1 Hz to Nyquist (the nominal loop) and on every
    measured line of every unit (the 36 measured loops).

    Verified on the 36 true units (ZOH models): closed-loop poles (exact), ``|S|`` / ``|T|`` on the
    fine grid, and, outside the measured band, the true relative error times ``|T|`` (the
    small-gain test with the real deviation where the weight is an extrapolation).

    Returns
    -------
    RobustController
        Cached.
    """
    return _robust_controller()


@functools.lru_cache(maxsize=2)
def _true_units(seed: int) -> tuple:
    """The 36 true units of the population, ZOH-discretised at the rig's sample time: the plants
    on which the Fig. 4 loop is verified (by :func:`robust_controller` on grids, by
    :func:`exact_checks` exactly)."""
    from ..hardware.models import c2d_zoh

    pop = _measured_population(seed)
    return tuple(c2d_zoh(p, pop.Ts) for p in pop.plants)


@functools.lru_cache(maxsize=1)
def _robust_controller() -> RobustController:
    cd = _chapter_data(N_DESIGN, SEED)
    ref = _refined(W_ORDER, N_DESIGN, "sdp", "relative")
    W = ref.result.weight()
    band = _data_band_grid(cd)
    full = np.union1d(check_grid_fine(cd.Ts), cd.freq_dense)
    des = design_robust_lag(cd.P_o, W, band, corners_hz=CONTROLLER_POLES, freq_perf=full,
                            s_max_db=S_MAX_DB, t_max_db=T_MAX_DB,
                            frf_perf=(cd.freq_dense, cd.frf_dense))
    T = complementary_sensitivity(cd.P_o, des.K, cd.freq_dense)
    T_full = complementary_sensitivity(cd.P_o, des.K, full)
    W_full = evaluate(W, full)
    true_d = _true_units(SEED)
    radii = [closed_loop_stable(p, des.K)[1] for p in true_d]
    Kf = evaluate(des.K, full)
    Pt = np.array([modal_response(p, full) for p in true_d])
    Lt = Pt * Kf[None, :]
    P_full = evaluate(cd.P_o, full)
    outside = (full < cd.freq_dense[0]) | (full > cd.freq_dense[-1])
    rel_true = np.abs(Pt / P_full[None, :] - 1.0)
    return RobustController(
        design=des, W=W, weight_lines=int(ref.result.freq_hz.size), data=cd, T_dense=T,
        WT_dense=evaluate(W, cd.freq_dense) * T, freq_fine=full, T_fine=T_full, S_fine=1.0 - T_full,
        W_fine=W_full, WT_fine=W_full * T_full, band_mask=~outside, true_pole_radii=np.array(radii),
        true_S_fine=1.0 / (1.0 + Lt), true_T_fine=Lt / (1.0 + Lt), true_rel_err_fine=rel_true,
        true_outside_peak=float(np.max(rel_true[:, outside] * np.abs(T_full[outside]))))


# ------------------------------------------------------------------ the control-relevant bound
def loosest_member(kind: str = "control", order: int = W_ORDER, n_circle: int = 4097,
                   eps: float = 1e-3) -> OverboundResult:
    """The optimal weight *farthest* from ``delta_m`` (beyond the paper): the other end of the
    family whose tightest member :func:`refined` returns.

    Among the order-``order`` spectra ``beta/alpha`` (Eq. 16) that meet
    ``W_l^2 alpha <= beta <= W_u^2 alpha`` (Eq. 20) on **every** dense line at the refined
    weight's own ``gamma`` (``refined(kind=kind).result.g``), with ``A_0 = 1`` (Eq. 21) and
    ``alpha >= eps``, ``beta >= eps s`` (``s`` the median of ``W_l^2``) on ``n_circle`` points of
    ``[0, pi]``, the one with the **largest** mean excess ``mean_k(beta_k/W_l^2 - alpha_k)`` over
    the dense lines: the library's tie-break rule (``overbound(..., tie_break=True)``) with
    the sign of its objective reversed, one linear program (HiGHS). Its spectra are then
    certified strictly positive on the whole circle
    (:func:`hddlib.overbound.spectral.spectral_factor_roots`), so ``weight()`` is a stable,
    minimum-phase filter. ``eps`` is ten times the design's margin so that the LP's vertex stays
    positive between its circle points.

    Parameters
    ----------
    kind : str
        ``"control"`` (Fig. 5) or ``"relative"``.
    order : int
        Weight order, 1 to 40.
    n_circle : int
        Points of ``[0, pi]`` where the positivity margins are imposed (>= 16).
    eps : float
        The positivity margin (> 0).

    Returns
    -------
    OverboundResult
        The refined result with the loosest ``A``, ``B``, on the dense lines. Cached per argument
        set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    hddlib.overbound.nominal.OverboundError
        The LP fails or the answer is not positive on the circle (not cached).
    """
    return _loosest_member(check_choice(kind, "kind", _KINDS), _order(order),
                           check_int(n_circle, "n_circle", min_value=16),
                           float(check_positive(eps, "eps (the positivity margin)")))


@functools.lru_cache(maxsize=4)
def _loosest_member(kind: str, order: int, n_circle: int, eps: float) -> OverboundResult:
    import dataclasses

    from scipy.optimize import linprog

    from ..overbound import OverboundError, SpectralFactorError, spectral_factor_roots, trig_matrix

    cd = _chapter_data(N_DESIGN, SEED)
    res0 = _refined(order, N_DESIGN, "sdp", kind).result
    wl, u0, u1 = _bounds(cd, kind, "dense")
    wl2, wu2 = wl**2, u0 + res0.g * u1
    s = float(np.median(wl2))
    n1 = order + 1
    C = trig_matrix(2 * np.pi * cd.freq_dense * cd.Ts, order)
    Cc = trig_matrix(np.linspace(0.0, np.pi, n_circle), order)
    e0 = np.zeros((1, n1))
    e0[0, 0] = 1.0
    Z = np.zeros_like(Cc)
    A_ub = np.vstack([
        np.hstack([C, -C / wl2[:, None]]),                         # W_l^2 alpha <= beta
        np.hstack([-C * (wu2 / wl2)[:, None], C / wl2[:, None]]),  # beta <= W_u^2 alpha
        np.hstack([-Cc, Z]), np.hstack([Z, -Cc]),                  # positivity margins
    ])
    b_ub = np.concatenate([np.zeros(2 * C.shape[0]), -eps * np.ones(n_circle),
                           -eps * s * np.ones(n_circle)])
    cost = np.concatenate([C.sum(axis=0), -(C / wl2[:, None]).sum(axis=0)]) / C.shape[0]
    A_eq = np.hstack([e0, np.zeros((1, n1))])
    tight = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
    res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0],
                  bounds=[(None, None)] * (2 * n1), method="highs-ds", options=tight)
    if res.status == 4:  # numerical difficulties at the tight tolerances: HiGHS's defaults
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0],
                      bounds=[(None, None)] * (2 * n1), method="highs")
    if res.status != 0:
        raise OverboundError(f"loosest member: HiGHS status {res.status} ({res.message})",
                             f"highs_{res.status}")
    A, B = res.x[:n1].copy(), res.x[n1:].copy()
    try:
        spectral_factor_roots(A)
        spectral_factor_roots(B)
    except SpectralFactorError as exc:
        raise OverboundError(f"loosest member not positive on the circle: {exc}",
                             "not_positive") from exc
    return dataclasses.replace(res0, A=A, B=B, freq_hz=cd.freq_dense.copy(),
                               events=["loosest member: max mean excess, HiGHS"])


def control_relevant(order: int = W_ORDER, n_design: int = N_DESIGN,
                     refine: bool = True) -> ControlRelevantComparison:
    """Fig. 5: the relative-error and control-relevant SDP bounds (``T`` of the Fig. 4 loop).

    With ``refine`` (default) both bounds are the dense-grid-refined ones (:func:`refined`: lower
    and upper bound enforced on every dense line); otherwise the design-grid solutions
    (:func:`solve`). With ``refine`` on the default design grid, the loosest member of the
    control-relevant family at the same ``gamma`` (:func:`loosest_member`) is included.

    Parameters
    ----------
    order : int
        Weight order, 1 to 40.
    n_design : int
        Design lines asked for (see :func:`chapter_data`).
    refine : bool
        Refine both bounds on the dense grid.

    Returns
    -------
    ControlRelevantComparison
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    if not isinstance(refine, (bool, np.bool_)):
        raise TypeError(f"refine must be True or False, got {refine!r}")
    return _control_relevant(_order(order), _n_design(n_design), bool(refine))


@functools.lru_cache(maxsize=16)
def _control_relevant(order: int, n_design: int, refine: bool) -> ControlRelevantComparison:
    cd = _chapter_data(n_design, SEED)
    if refine:
        rel = _refined(order, n_design, "sdp", "relative").result
        cr = _refined(order, n_design, "sdp", "control").result
    else:
        rel, cr = _solve(order, n_design, "sdp", "relative"), _solve(order, n_design, "sdp", "control")
    loose = _loosest_member("control", order, 4097, 1e-3) if refine and n_design == N_DESIGN else None
    return ControlRelevantComparison(order, refine, cd, rel, cr, loose, _robust_controller().T_dense)


# ----------------------------------------------------------------------- exact checks (hddlib.lti)
def exact_checks() -> ExactChecks:
    """Whole-circle certificates of the Fig. 4 loop by :mod:`hddlib.lti` (no grid).

    For the nominal loop ``L = P_o K``: stability (:func:`hddlib.lti.is_stable` of ``S``) and the
    exact peaks of ``|S|``, ``|T|``, ``|W T|`` for the relative-error (Fig. 4) and the
    control-relevant (Fig. 5) weight and its loosest optimal twin (:func:`loosest_member`),
    each a :class:`hddlib.lti.PeakGain` over the whole unit circle (up to Nyquist, beyond the
    last measured line). For each of the 36 true units (ZOH models): closed-loop stability,
    exact peaks of ``|S|`` and ``|T|``, and the exact peak of ``|(P_l/P_o - 1) T|`` written as
    the stable product ``(P_l - P_o) K S_o`` (the small-gain test of Eq. 1 with the unit's true
    relative error).

    Returns
    -------
    ExactChecks
        Cached.
    """
    return _exact_checks()


@functools.lru_cache(maxsize=1)
def _exact_checks() -> ExactChecks:
    import control

    from .. import lti

    cd = _chapter_data(N_DESIGN, SEED)
    rc = _robust_controller()
    Kc = control.ss(rc.design.K)
    Po = control.ss(cd.P_o)
    L = Po * Kc
    S = lti.closed_loop(L)
    T = control.feedback(L, 1)
    W_rel = control.ss(_refined(W_ORDER, N_DESIGN, "sdp", "relative").result.weight())
    W_cr = control.ss(_refined(W_ORDER, N_DESIGN, "sdp", "control").result.weight())
    W_lo = control.ss(_loosest_member("control", W_ORDER, 4097, 1e-3).weight())
    nominal = {"nominal_stable": lti.is_stable(S), "S": lti.peak_gain(S), "T": lti.peak_gain(T),
               "WT_rel": lti.peak_gain(W_rel * T), "WT_cr": lti.peak_gain(W_cr * T),
               "WT_loose": lti.peak_gain(W_lo * T), "S_sys": S, "T_sys": T}
    rows = []
    for p in _true_units(SEED):
        Pl = control.ss(p)
        Ll = Pl * Kc
        Sl = lti.closed_loop(Ll)
        cert = lti.is_stable(Sl)
        pS = lti.peak_gain(Sl) if cert.stable else None
        pT = lti.peak_gain(control.feedback(Ll, 1)) if cert.stable else None
        pD = lti.peak_gain((Pl - Po) * Kc * S)
        rows.append((cert.radius, cert.knife_edge, pS.value if pS else np.inf,
                     pS.freq_hz if pS else np.nan, pT.value if pT else np.inf,
                     pT.freq_hz if pT else np.nan, pD.value, pD.freq_hz))
    r = np.array(rows, dtype=float)
    return ExactChecks(**nominal, unit_radius=r[:, 0], unit_knife_edge=r[:, 1].astype(bool),
                       unit_S=r[:, 2], unit_S_hz=r[:, 3], unit_T=r[:, 4], unit_T_hz=r[:, 5],
                       unit_dev_T=r[:, 6], unit_dev_T_hz=r[:, 7])


def band_peak(sys, f_lo: float, f_hi: float, n_grid: int = 20_000) -> tuple[float, float]:
    """Largest ``|H|`` of a SISO discrete model over the band ``[f_lo, f_hi]`` Hz, and where.

    :func:`hddlib.lti.freqresp` on ``n_grid`` log-spaced points (and both ends), then each of
    the five largest local maxima refined by a bounded scalar search between its neighbours.
    For a band that holds the whole-circle peak, :func:`hddlib.lti.peak_gain` is the exact
    answer; this is for the part of the circle outside the measured lines (a sampled value with
    local refinement, not a certificate).

    Parameters
    ----------
    sys : LTI
        A discrete SISO model.
    f_lo, f_hi : float
        The band, Hz, ``0 < f_lo < f_hi``.
    n_grid : int
        Points of the log-spaced grid (>= 3).

    Returns
    -------
    (peak, freq_hz) : tuple of float
        The largest ``|H|`` found (linear) and its frequency, Hz.

    Raises
    ------
    TypeError, ValueError
        A band that is not ``0 < f_lo < f_hi``, or ``n_grid`` below 3.
    """
    from scipy.optimize import minimize_scalar

    from .. import lti

    f_lo = check_positive(f_lo, "f_lo", "Hz")
    f_hi = check_real(f_hi, "f_hi", lo=f_lo, lo_open=True, unit="Hz")
    n_grid = check_int(n_grid, "n_grid", min_value=3)
    f = np.geomspace(f_lo, f_hi, n_grid)
    h = np.abs(lti.freqresp(sys, f)).ravel()
    best_v, best_f = float(np.max(h)), float(f[int(np.argmax(h))])
    interior = np.flatnonzero((h[1:-1] >= h[:-2]) & (h[1:-1] >= h[2:])) + 1
    for k in interior[np.argsort(-h[interior])][:5]:
        r = minimize_scalar(lambda x: -float(np.abs(lti.freqresp(sys, np.array([x])).ravel()[0])),
                            bounds=(f[k - 1], f[k + 1]), method="bounded",
                            options={"xatol": 1e-9 * f[k]})
        if -r.fun > best_v:
            best_v, best_f = float(-r.fun), float(r.x)
    return best_v, best_f


# ------------------------------------------------------------------------------------- metrics
def metrics() -> dict:
    """The chapter's numbers as ``python -m hddlib reproduce kinney`` records them.

    Every number comes from the cached results above, except ``sdp_bisection_seconds``: one SDP
    bisection of :func:`hddlib.overbound.bounds.overbound` timed from scratch (problem build included,
    not cached), order :data:`W_ORDER` on the default design grid.

    Returns
    -------
    dict
        ``{name: hddlib.reproduce.Metric}``; each ``note`` says what the number is and whether it
        is exact (whole circle) or on the lines or a grid.
    """
    from ..reproduce import Metric

    cd = _chapter_data(N_DESIGN, SEED)
    f3 = _lp_vs_sdp(W_ORDER, N_DESIGN)
    lp, sdp = f3.lp, f3.sdp
    ref = _refined(W_ORDER, N_DESIGN, "sdp", "relative")
    W = ref.result.weight()
    rc = _robust_controller()
    cr = _control_relevant(W_ORDER, N_DESIGN, True).control
    ex = _exact_checks()
    # time one SDP bisection from scratch (build + bisection), not cached
    t0 = time.perf_counter()
    overbound(cd.freq, cd.Ts, *relative_error_bounds(cd.dm), W_ORDER, method="sdp")
    t_sdp = time.perf_counter() - t0
    grid = f"order {W_ORDER}, {cd.idx.size} design points, dense grid {cd.freq_dense.size} lines"
    return {
        "lp_gamma": Metric(lp.gamma, note=f"relative-error LP, {grid}"),
        "sdp_gamma": Metric(sdp.gamma, note=f"relative-error SDP, {grid}"),
        "lp_min_spectrum_dense": Metric(f3.check_lp.min_spectrum,
                                        note="min of alpha/A0, beta/B0 on the dense grid (negative: not factorable)"),
        "sdp_min_spectrum_dense": Metric(f3.check_sdp.min_spectrum, note="same for the SDP (positive)"),
        "worst_lower_bound_violation_db_before": Metric(ref.rounds[0][1].worst_violation_db, unit="dB",
                                                        note="SDP bound below delta_m between design points"),
        "worst_lower_bound_violation_db_after": Metric(ref.check.worst_violation_db, unit="dB",
                                                       note=f"after refinement to {len(ref.design_idx)} points"),
        "lp_worst_lower_bound_violation_db": Metric(f3.check_lp.worst_violation_db, unit="dB",
                                                    note="inf where the LP spectrum is negative"),
        "w_order": Metric(W_ORDER),
        "w_max_pole_radius": Metric(float(np.max(np.abs(W.poles())))),
        "w_max_zero_radius": Metric(float(np.max(np.abs(W.zeros())))),
        "sdp_bisection_seconds": Metric(t_sdp, unit="s", note=f"build + bisection to rtol 1e-4, {grid}"),
        "control_relevant_gamma": Metric(cr.gamma, paper=None,
                                         note="gamma <= 1: |W T| <= 1 on the lines where the bound is imposed"),
        "peak_WT_cr_whole_circle": Metric(ex.WT_cr.value,
                                          note="exact max |W_cr T| over the whole circle (hddlib.lti)"),
        "peak_WT_loosest_whole_circle": Metric(
            ex.WT_loose.value,
            note="exact max |W T| of the loosest weight with the same gamma (beyond the lines)"),
        "peak_WT_dense": Metric(rc.peak_WT_dense, note="max |W T| on the dense grid (< 1: robustly stable)"),
        "peak_WT_fine": Metric(rc.peak_WT_band, note="max |W T| on a fine grid over the measured band"),
        "controller_bandwidth_hz": Metric(rc.design.bandwidth_hz, unit="Hz",
                                          note="highest frequency with |T| >= -3 dB"),
        "true_units_max_cl_pole_radius": Metric(float(np.max(rc.true_pole_radii)),
                                                note="Fig. 4 controller on the 36 true ZOH units (< 1: stable)"),
        "s_peak_db_full_range": Metric(float(db(np.max(np.abs(rc.S_fine)))), unit="dB",
                                       note=f"max |S| of the nominal Fig. 4 loop, 1 Hz .. Nyquist (limit {S_MAX_DB:g} dB)"),
        "t_peak_db_full_range": Metric(float(db(np.max(np.abs(rc.T_fine)))), unit="dB",
                                       note=f"max |T| of the nominal Fig. 4 loop, 1 Hz .. Nyquist (limit {T_MAX_DB:g} dB)"),
        "measured_units_s_peak_db": Metric(rc.design.peak_S_db, unit="dB",
                                           note="max |S| over P_o (1 Hz .. Nyquist) and the 36 measured loops (every line)"),
        "true_units_s_peak_db_full_range": Metric(
            float(db(np.max(ex.unit_S))), unit="dB",
            note="exact max |S| over the 36 true units, whole circle (hddlib.lti.peak_gain)"),
        "true_units_t_peak_db_full_range": Metric(
            float(db(np.max(ex.unit_T))), unit="dB",
            note="exact max |T| over the 36 true units, whole circle (hddlib.lti.peak_gain)"),
        "true_rel_err_times_T_outside_band": Metric(
            rc.true_outside_peak,
            note="max over units of |P_l/P_o - 1| |T| below the first and above the last line, fine grid"),
        "true_rel_err_times_T_whole_circle": Metric(
            float(np.max(ex.unit_dev_T)),
            note="exact max over units of |(P_l - P_o) K S_o| over the whole circle (< 1: small gain)"),
        "po_order": Metric(cd.po_order, note="nominal model order (smallest with dense-grid median delta_m within 5 % of the best)"),
        "max_delta_f": Metric(float(np.max(cd.delta_f)), note="worst-case relative error of F_nom (Eq. 9)"),
        "max_delta_m": Metric(float(np.max(cd.dm_dense)), note="worst-case relative error of P_o (Eq. 10)"),
        "all_frfs_inside_set": Metric(float(cd.all_inside), note="1: every FRF in (1 + delta_m Delta) P_o"),
    }


#: The cached computations of this module (bound once: :func:`clear_caches` empties these even
#: when a test has replaced a module attribute).
_CACHED = (_measured_population, _true_units, _chapter_data, _solve, _refined, _lp_vs_sdp, _robust_controller,
           _loosest_member, _control_relevant, _exact_checks)


def clear_caches() -> None:
    """Empty every cache of this module (the next call recomputes, e.g. after changing a solver
    setting in the same process)."""
    for fn in _CACHED:
        fn.cache_clear()
