"""Figures of Kinney, de Callafon & de Oliveira (2007): spectral over-bounding of FRF data.

One function per paper figure, each returning ``(fig, data)``:

* :func:`fig2` — the 36 FRFs; nominal model ``P_o``, ``delta_m`` and the uncertainty set;
* :func:`fig3` — ``delta_m``, the LP over-bound (breaks where its spectrum is negative, drawn on
  the dense grid) and the SDP over-bound;
* :func:`fig4` — ``|T|``, ``|S|`` and ``|W T|`` for the robustly stabilising controller designed
  from the relative-error bound, 1 Hz to Nyquist, with the 36 true loops;
* :func:`fig5` — relative-error against control-relevant over-bound, with the loosest weight of
  the same optimal family (:func:`loosest_member`) beside the drawn tightest one;
* :func:`fig_refine` — beyond the paper: the SDP bound before and after grid refinement;
* :func:`fig_po_order` — the nominal-model order sweep used to choose ``P_o``'s order.

:func:`reproduce` draws and saves them all and returns the metrics. :func:`exact_checks` certifies
the Fig. 4 loop on the whole unit circle with :mod:`hddlib.lti` (stability, exact peaks of
``|S|``, ``|T|``, ``|W T|``, nominal and for the 36 true units).

Data: the paper's 36 measured FRFs (4 E-block arms x 9 suspensions) are not public. They are
replaced by 36 units of :func:`hddlib.hardware.population.suspension_population` measured with the
simulated rig :func:`hddlib.hardware.rig.measure_population` (multisine, averaged) on every DFT
line :data:`LINE_HZ` apart: that is the **dense grid**; the **design grid** is a log-spaced subset
of it. Expensive steps are cached per process (``functools.lru_cache``).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..frequency import db, evaluate
from ..overbound import (
    OverboundResult,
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
from ..plotting import COLORS, ROLE, finish_freq_axis, mag_axes, plot_mag, use_style

__all__ = [
    "SEED", "LINE_HZ", "F_MIN", "F_MAX", "N_DESIGN", "W_ORDER", "PO_ORDERS", "N_AVG", "NOISE_NM",
    "EXCITATION_V",
    "PO_DC_ZEROS", "CONTROLLER_POLES", "S_MAX_DB", "T_MAX_DB",
    "ChapterData", "measured_population", "design_indices", "chapter_data",
    "solve", "refined", "check_grid_fine", "robust_controller", "shade_no_data", "modal_response", "fig2", "fig3", "fig4", "fig5", "fig_refine",
    "fig_po_order", "reproduce", "exact_checks", "loosest_member", "band_peak",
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


@functools.lru_cache(maxsize=2)
def measured_population(seed: int = SEED):
    """The 36 simulated suspensions and their rig measurement on every line in the design band.

    Returns ``(frf, plants, Ts)``: ``FRFData`` with response ``(36, n_dense)``, the true
    continuous models (kept for verification only) and the rig sampling time in s.
    """
    from ..hardware.models import SUSPENSION_RIG_TS
    from ..hardware.population import suspension_population
    from ..hardware.rig import measure_population

    plants = suspension_population(n_arms=4, n_per_arm=9, seed=seed)
    k0 = int(np.ceil(F_MIN / LINE_HZ))
    k1 = int(np.floor(F_MAX / LINE_HZ))
    freq = LINE_HZ * np.arange(k0, k1 + 1)
    frf = measure_population(plants, freq, SUSPENSION_RIG_TS, seed=seed, n_avg=N_AVG,
                             noise=NOISE_NM, controller="open", amplitude=EXCITATION_V)
    return frf, plants, SUSPENSION_RIG_TS


def design_indices(freq_dense, n_points: int, f_min: float = F_MIN, f_max: float = F_MAX) -> np.ndarray:
    """Indices of ``n_points`` log-spaced frequencies in ``[f_min, f_max]``, snapped to the dense
    grid (duplicates at the low end removed, so the count can be slightly smaller)."""
    if int(n_points) != n_points or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, got {n_points!r}")
    f = np.asarray(freq_dense)
    target = np.geomspace(max(f_min, f[0]), min(f_max, f[-1]), int(n_points))
    idx = np.unique(np.clip(np.searchsorted(f, target), 0, f.size - 1))
    return idx


@dataclass
class ChapterData:
    """Everything derived from the measured population, on the dense and design grids."""

    Ts: float
    freq_dense: np.ndarray
    frf_dense: np.ndarray
    idx: np.ndarray
    F_nom: np.ndarray
    delta_f: np.ndarray
    P_o: object
    po_order: int
    po_sweep: list
    P_dense: np.ndarray
    dm_dense: np.ndarray
    plants: list
    seconds_measure: float

    @property
    def freq(self) -> np.ndarray:
        return self.freq_dense[self.idx]

    @property
    def frf(self) -> np.ndarray:
        return self.frf_dense[:, self.idx]

    @property
    def dm(self) -> np.ndarray:
        return self.dm_dense[self.idx]


@functools.lru_cache(maxsize=8)
def chapter_data(n_design: int = N_DESIGN, seed: int = SEED) -> ChapterData:
    """Measure (cached), pick the design grid, compute ``F_nom`` (Eq. 9), fit ``P_o`` with
    ``PO_DC_ZEROS`` zeros at z = 1 (order by :func:`hddlib.overbound.select_nominal_order`), and
    ``delta_m`` (Eq. 10) on the dense grid."""
    t0 = time.perf_counter()
    frf, plants, Ts = measured_population(seed)
    t_meas = time.perf_counter() - t0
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
    return ChapterData(Ts, fd, Fd, idx, F_nom, delta_f, P_o, order, rows, P_dense, dm_dense,
                       plants, t_meas)


def _bounds(cd: ChapterData, kind: str, grid: str = "design"):
    if kind == "relative":
        b = relative_error_bounds(cd.dm_dense)
    elif kind == "control":
        b = control_relevant_bounds(cd.dm_dense, robust_controller()["T_dense"])
    else:
        raise ValueError(f"kind must be 'relative' or 'control', got {kind!r}")
    return b if grid == "dense" else tuple(x[cd.idx] for x in b)


@functools.lru_cache(maxsize=128)
def solve(order: int = W_ORDER, n_design: int = N_DESIGN, method: str = "sdp",
          kind: str = "relative") -> OverboundResult:
    """Over-bound of ``delta_m`` on the design grid (cached per argument set)."""
    cd = chapter_data(n_design)
    return overbound(cd.freq, cd.Ts, *_bounds(cd, kind), order, method=method, kind=kind)


@functools.lru_cache(maxsize=32)
def refined(order: int = W_ORDER, n_design: int = N_DESIGN, method: str = "sdp",
            kind: str = "relative"):
    """:func:`hddlib.overbound.refine_overbound` from the design grid on the dense grid (cached)."""
    cd = chapter_data(n_design)
    return refine_overbound(cd.freq_dense, cd.Ts, *_bounds(cd, kind, "dense"), cd.idx, order,
                            method=method, kind=kind, max_rounds=12, refine_upper=True)


def check_grid_fine(Ts: float) -> np.ndarray:
    """Fine model-evaluation grid from 1 Hz to just below Nyquist (20 000 log-spaced points)."""
    return np.geomspace(1.0, 0.4999 / Ts, 20_000)


def modal_response(sys, freq_hz) -> np.ndarray:
    """Frequency response of a SISO discrete model on a dense grid (the 36 true units on a 1 Hz ..
    Nyquist grid): :func:`hddlib.lti.freqresp` (balanced Schur evaluator, ``O(n^2)`` per
    frequency, vectorised over the grid; a frequency at a pole is an error) of ``sys`` in state
    space (a transfer function is converted first: its coefficients do not determine lightly
    damped modes to working accuracy)."""
    import control

    from .. import lti

    return lti.freqresp(control.ss(sys), np.asarray(freq_hz, dtype=float))


def _data_band_grid(cd: ChapterData) -> np.ndarray:
    """The dense lines plus the fine grid inside the measured band: where the weight is backed by
    data."""
    fine = check_grid_fine(cd.Ts)
    inside = fine[(fine >= cd.freq_dense[0]) & (fine <= cd.freq_dense[-1])]
    return np.union1d(inside, cd.freq_dense)


@functools.lru_cache(maxsize=1)
def robust_controller() -> dict:
    """The Fig. 4 controller: :func:`hddlib.overbound.design_robust_lag` on ``P_o`` with the
    refined relative-error SDP weight (it bounds ``delta_m`` on every dense line), the poles
    ``CONTROLLER_POLES``, ``|W T| <= 0.8`` where the weight is backed by data, and ``|S|``,
    ``|T|`` peaks within ``S_MAX_DB``/``T_MAX_DB`` from 1 Hz to Nyquist (the nominal loop) and
    on every measured line of every unit (the 36 measured loops).

    Verified on the 36 true units (ZOH models): closed-loop poles, ``|S|``/``|T|`` peaks, and,
    outside the measured band, the true relative error times ``|T|`` (the small-gain test with
    the real deviation where the weight is an extrapolation).
    """
    from ..hardware.models import c2d_zoh

    cd = chapter_data(N_DESIGN)
    W = refined().result.weight()
    band = _data_band_grid(cd)
    full = np.union1d(check_grid_fine(cd.Ts), cd.freq_dense)
    des = design_robust_lag(cd.P_o, W, band, corners_hz=CONTROLLER_POLES, freq_perf=full,
                            s_max_db=S_MAX_DB, t_max_db=T_MAX_DB,
                            frf_perf=(cd.freq_dense, cd.frf_dense))
    T = complementary_sensitivity(cd.P_o, des.K, cd.freq_dense)
    T_full = complementary_sensitivity(cd.P_o, des.K, full)
    W_full = evaluate(W, full)
    true_d = [c2d_zoh(p, cd.Ts) for p in cd.plants]
    radii = [closed_loop_stable(p, des.K)[1] for p in true_d]
    Kf = evaluate(des.K, full)
    Pt = np.array([modal_response(p, full) for p in true_d])
    Lt = Pt * Kf[None, :]
    P_full = evaluate(cd.P_o, full)
    outside = (full < cd.freq_dense[0]) | (full > cd.freq_dense[-1])
    rel_true = np.abs(Pt / P_full[None, :] - 1.0)
    return {"design": des, "W": W, "T_dense": T, "WT_dense": evaluate(W, cd.freq_dense) * T,
            "freq_fine": full, "T_fine": T_full, "S_fine": 1.0 - T_full, "W_fine": W_full,
            "WT_fine": W_full * T_full, "band_mask": ~outside,
            "true_pole_radii": np.array(radii),
            "true_S_fine": 1.0 / (1.0 + Lt), "true_T_fine": Lt / (1.0 + Lt),
            "true_rel_err_fine": rel_true,
            "true_outside_peak": float(np.max(rel_true[:, outside] * np.abs(T_full[outside])))}


def shade_no_data(ax, cd: ChapterData, label: bool = True):
    """Grey bands over the frequencies outside the measured lines (1 Hz .. first line, last line
    .. Nyquist) and the axis limits 1 Hz to Nyquist."""
    nyq = 0.5 / cd.Ts
    kw = dict(color=COLORS["grey"], alpha=0.15, lw=0)
    ax.axvspan(1.0, cd.freq_dense[0], **kw, label="no measured lines" if label else None)
    ax.axvspan(cd.freq_dense[-1], nyq, **kw)
    finish_freq_axis(ax, 1.0, nyq)


# ------------------------------------------------------------------------------------------ figures
def _full_grid(cd: ChapterData) -> np.ndarray:
    return np.union1d(check_grid_fine(cd.Ts), cd.freq_dense)


def fig2(n_design: int = N_DESIGN):
    """Fig. 2: top, the 36 FRFs; bottom, ``P_o`` (1 Hz to Nyquist), ``delta_m`` and the set
    ``|P_o| (1 +- delta_m)`` on the measured lines."""
    import matplotlib.pyplot as plt

    cd = chapter_data(n_design)
    use_style()
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(6.8, 6.4))
    fd = cd.freq_dense
    plot_mag(a1, fd, cd.frf_dense, role="population")
    a1.plot([], [], **ROLE["population"], label="36 simulated FRFs (rig)")
    a1.set_ylabel("Magnitude [dB]")
    a1.set_title("Fig. 2 (top): PZT-suspension FRFs, 4 arms x 9 suspensions")
    shade_no_data(a1, cd)
    a1.legend(loc="lower right", fontsize=8)
    a1.tick_params(labelbottom=True)  # shared axis: the top panel keeps its frequency labels
    Pm = np.abs(cd.P_dense)
    ff = _full_grid(cd)
    plot_mag(a2, ff, evaluate(cd.P_o, ff), role="nominal",
             label=f"nominal model $P_o$ (order {cd.po_order})")
    plot_mag(a2, fd, cd.dm_dense, role="weight", label=r"$\delta_m$ (Eq. 10)")
    up = Pm * (1 + cd.dm_dense)
    lo = Pm * np.clip(1 - cd.dm_dense, 1e-6, None)
    a2.plot(fd, db(up), color=COLORS["green"], ls="--", lw=1.0, label=r"$|P_o|(1\pm\delta_m)$")
    a2.plot(fd, db(lo), color=COLORS["green"], ls="--", lw=1.0)
    a2.set_ylim(-60, 60)
    a2.set_ylabel("Magnitude [dB]")
    a2.set_title(f"Fig. 2 (bottom): nominal model, uncertainty ({fd.size} dense lines)")
    shade_no_data(a2, cd, label=False)
    a2.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    inside = np.all(np.abs(cd.frf_dense / cd.P_dense - 1) <= cd.dm_dense + 1e-12)
    return fig, {"freq_dense": fd, "P_o": cd.P_dense, "delta_m": cd.dm_dense, "all_inside": bool(inside),
                 "po_order": cd.po_order}


def fig3(order: int = W_ORDER, n_design: int = N_DESIGN):
    """Fig. 3: ``delta_m`` (dense and design lines), LP and SDP relative-error over-bounds drawn
    from 1 Hz to Nyquist (breaks where the LP spectrum is negative)."""
    cd = chapter_data(n_design)
    lp, sdp = solve(order, n_design, "lp"), solve(order, n_design, "sdp")
    c_lp = check_dense(lp, cd.freq_dense, cd.dm_dense)
    c_sdp = check_dense(sdp, cd.freq_dense, cd.dm_dense)
    # log-spaced requests snap to the dense grid's lines, where neighbours can coincide
    got = f"{cd.idx.size} design lines" + (f" ({n_design} requested)" if cd.idx.size != n_design else "")
    fig, ax = mag_axes(f"Fig. 3: relative-error over-bounds, order {order}, {got}")
    fd, ff = cd.freq_dense, _full_grid(cd)
    ax.plot(fd, db(cd.dm_dense), color=COLORS["grey"], lw=0.6, label=r"$\delta_m$ on the dense grid")
    ax.plot(cd.freq, db(cd.dm), **ROLE["data"], label=r"$\delta_m$ at the design points")
    ax.plot(ff, db(lp.magnitude(ff)), color=COLORS["orange"], lw=1.5,
            label=f"LP (grid positivity), $\\gamma$ = {lp.gamma:.3g}")
    ax.plot(ff, db(sdp.magnitude(ff)), color=COLORS["green"], lw=1.5,
            label=f"SDP (Theorem 1), $\\gamma$ = {sdp.gamma:.3g}")
    neg = np.isnan(lp.magnitude(ff))
    if np.any(neg):
        ax.plot(ff[neg], np.full(neg.sum(), ax.get_ylim()[0] + 2), "|", color=COLORS["red"], ms=8,
                label="LP spectrum negative")
    shade_no_data(ax, cd)
    ax.legend(loc="upper left", fontsize=8)
    return fig, {"lp": lp, "sdp": sdp, "check_lp": c_lp, "check_sdp": c_sdp}


def fig4():
    """Fig. 4: ``|T|``, ``|S|`` and ``|W T|`` of the controller designed from the relative-error
    bound, 1 Hz to Nyquist; the 36 true loops' ``|T|`` and ``|S|`` in thin lines."""
    import matplotlib.pyplot as plt

    rc = robust_controller()
    cd = chapter_data(N_DESIGN)
    des = rc["design"]
    npts = refined().result.freq_hz.size
    use_style()
    fig, ax = plt.subplots(figsize=(6.8, 4.2))
    ff = rc["freq_fine"]
    for i, (St, Tt) in enumerate(zip(rc["true_S_fine"], rc["true_T_fine"])):
        ax.plot(ff, db(Tt), color=COLORS["blue"], lw=0.3, alpha=0.4,
                label="36 true units" if i == 0 else None)
        ax.plot(ff, db(St), color=COLORS["orange"], lw=0.3, alpha=0.4)
    plot_mag(ax, ff, rc["T_fine"], role="design", label="$|T|$ (nominal)")
    ax.plot(ff, db(rc["S_fine"]), color=COLORS["orange"], lw=1.4, label="$|S|$ (nominal)")
    band = rc["band_mask"]
    WT = np.where(band, np.abs(rc["WT_fine"]), np.nan)
    ax.plot(ff, db(WT), color=COLORS["red"], lw=1.4, label=r"$|\hat W T|$ (measured band)")
    ax.plot(ff, db(np.where(band, np.nan, np.abs(rc["WT_fine"]))), color=COLORS["red"], lw=1.0,
            ls="--", label=r"$|\hat W T|$, $\hat W$ extrapolated")
    ax.axhline(0, color=COLORS["grey"], lw=0.8, ls=":")
    ax.axhline(S_MAX_DB, color=COLORS["orange"], lw=0.8, ls=":",
               label=f"limits: $|S|$ {S_MAX_DB:g} dB, $|T|$ {T_MAX_DB:g} dB")
    ax.axhline(T_MAX_DB, color=COLORS["blue"], lw=0.8, ls=":")
    ax.set_ylim(-60, 12)
    ax.set_ylabel("Magnitude [dB]")
    ax.set_title(f"Fig. 4: robust stability, order-{W_ORDER} SDP weight refined to {npts} points")
    shade_no_data(ax, cd)
    ax.legend(loc="lower center", fontsize=8, ncol=2)
    fig.tight_layout()
    return fig, {"design": des, "peak_WT": float(np.max(np.abs(rc["WT_dense"]))),
                 "peak_WT_fine": float(np.max(np.abs(rc["WT_fine"][band]))),
                 "true_pole_radii": rc["true_pole_radii"]}


def fig5(order: int = W_ORDER, n_design: int = N_DESIGN, refine: bool = True):
    """Fig. 5: relative-error vs control-relevant SDP over-bounds (``T`` of Fig. 4), drawn from
    1 Hz to Nyquist.

    With ``refine`` (default) both bounds are the dense-grid-refined ones (lower and upper bounds
    enforced on every dense line, see :func:`refined`); otherwise the design-grid solutions. With
    the refined default grid the loosest member of the control-relevant family at the same
    ``gamma`` (:func:`loosest_member`) is drawn dashed.
    """
    cd = chapter_data(n_design)
    if refine:
        rr, rc = refined(order, n_design, "sdp", "relative"), refined(order, n_design, "sdp", "control")
        rel, cr = rr.result, rc.result
        npts = f"{cd.idx.size} + refinement ({rel.freq_hz.size} / {cr.freq_hz.size}) points"
    else:
        rel, cr = solve(order, n_design, "sdp", "relative"), solve(order, n_design, "sdp", "control")
        npts = f"{cd.idx.size} points"
    fig, ax = mag_axes(f"Fig. 5: relative-error vs control-relevant bound, order {order}")
    fd, ff = cd.freq_dense, _full_grid(cd)
    ax.plot(fd, db(cd.dm_dense), color=COLORS["grey"], lw=0.6, label=r"$\delta_m$ (dense grid)")
    ax.plot(cd.freq, db(cd.dm), **ROLE["data"], label=r"$\delta_m$ (design points)")
    ax.plot(ff, db(rel.magnitude(ff)), color=COLORS["green"], lw=1.5,
            label=f"relative error, $\\gamma$ = {rel.gamma:.3g}")
    ax.plot(ff, db(cr.magnitude(ff)), color=COLORS["blue"], lw=1.5,
            label=f"control relevant, $\\gamma$ = {cr.gamma:.3g} (tightest)")
    loose = loosest_member("control", order) if refine and n_design == N_DESIGN else None
    if loose is not None:
        ax.plot(ff, db(loose.magnitude(ff)), color=COLORS["red"], lw=1.1, ls="--",
                label=r"control relevant, same $\gamma$, loosest")
    T = robust_controller()["T_dense"]
    ax.plot(fd, db(cr.gamma / np.abs(T)), color=COLORS["blue"], lw=0.8, ls=":",
            label=r"its upper bound $\gamma/|T|$")
    ax.set_ylim(-40, 30)
    shade_no_data(ax, cd)
    ax.legend(loc="upper left", fontsize=8)
    ax.text(0.99, 0.02, npts, transform=ax.transAxes, ha="right", va="bottom", fontsize=8)
    return fig, {"relative": rel, "control": cr, "loosest": loose}


def fig_refine(order: int = W_ORDER, n_design: int = N_DESIGN):
    """Beyond the paper: SDP relative-error bound before and after dense-grid refinement."""
    cd = chapter_data(n_design)
    ref = refined(order, n_design)
    (r0, c0), (r1, c1) = ref.rounds[0], ref.rounds[-1]
    fig, ax = mag_axes(f"Refinement: order {order}, {cd.idx.size} -> {r1.freq_hz.size} points "
                       f"({len(ref.rounds)} rounds)")
    fd, ff = cd.freq_dense, _full_grid(cd)
    ax.plot(fd, db(cd.dm_dense), color=COLORS["grey"], lw=0.6, label=r"$\delta_m$ (dense grid)")
    ax.plot(ff, db(r0.magnitude(ff)), color=COLORS["green"], lw=1.2, ls="--",
            label=f"SDP on the design grid, worst violation {c0.worst_violation_db:.2g} dB")
    ax.plot(ff, db(r1.magnitude(ff)), color=COLORS["blue"], lw=1.4,
            label=f"after refinement, worst violation {c1.worst_violation_db:.2g} dB")
    v = c0.violating
    ax.plot(fd[v], db(cd.dm_dense[v]), ".", color=COLORS["red"], ms=3, label="violations before")
    added = np.setdiff1d(ref.design_idx, cd.idx)
    ax.plot(fd[added], db(cd.dm_dense[added]), "x", color=COLORS["purple"], ms=5, label="added points")
    shade_no_data(ax, cd)
    ax.legend(loc="upper left", fontsize=8)
    return fig, {"refinement": ref}


def fig_po_order(n_design: int = N_DESIGN):
    """Nominal-model order sweep: median and max ``delta_m`` against the order of ``P_o``."""
    import matplotlib.pyplot as plt

    cd = chapter_data(n_design)
    rows = np.array([r[:5] for r in cd.po_sweep], float)
    ok = np.array([r[5] for r in cd.po_sweep], bool)
    use_style()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.semilogy(rows[ok, 0], rows[ok, 2], "o-", color=COLORS["blue"], label=r"median $\delta_m$")
    ax.semilogy(rows[ok, 0], rows[ok, 3], "s--", color=COLORS["red"], label=r"max $\delta_m$")
    if not ok.all():  # fits that did not converge are not determined by the data: no values drawn
        for n in rows[~ok, 0]:
            ax.axvspan(n - 0.4, n + 0.4, color=COLORS["grey"], alpha=0.25, lw=0)
        ax.plot([], [], "s", color=COLORS["grey"], alpha=0.4, label="fit did not converge")
    ax.axhline(float(np.median(cd.delta_f)), color=COLORS["grey"], ls=":",
               label=r"median $\delta_f$ of $F_{nom}$ (Eq. 9, design grid)")
    ax.axvline(cd.po_order, color=COLORS["green"], lw=0.8)
    ax.set_xlabel("Order of $P_o$")
    ax.set_ylabel(r"Relative error ($\delta_m$ on the dense grid)")
    ax.set_title("Choice of the nominal-model order")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig, {"rows": cd.po_sweep, "order": cd.po_order}


# -------------------------------------------------------------------------------------- reproduce
def reproduce(out_dir: Path):
    """Draw and save every figure of the part; return the metrics (``hddlib.reproduce.PartResult``)."""
    from ..reproduce import Metric, PartResult, save_figure

    out_dir = Path(out_dir)
    ids = []
    from ..diagrams import kinney_fig01

    fig, _ = kinney_fig01()
    ids.append(save_figure(fig, out_dir, "fig01"))
    fig, d2 = fig2()
    ids.append(save_figure(fig, out_dir, "fig02"))
    fig, d3 = fig3()
    ids.append(save_figure(fig, out_dir, "fig03"))
    fig, d4 = fig4()
    ids.append(save_figure(fig, out_dir, "fig04"))
    fig, d5 = fig5()
    ids.append(save_figure(fig, out_dir, "fig05"))
    fig, dr = fig_refine()
    ids.append(save_figure(fig, out_dir, "refinement"))
    fig, _ = fig_po_order()
    ids.append(save_figure(fig, out_dir, "po_order"))
    lp, sdp = d3["lp"], d3["sdp"]
    ref = dr["refinement"]
    W = ref.result.weight()
    cd = chapter_data()
    # time one SDP bisection from scratch (build + bisection), not cached
    t0 = time.perf_counter()
    overbound(cd.freq, cd.Ts, *relative_error_bounds(cd.dm), W_ORDER, method="sdp")
    t_sdp = time.perf_counter() - t0
    grid = f"order {W_ORDER}, {cd.idx.size} design points, dense grid {cd.freq_dense.size} lines"
    m = {
        "lp_gamma": Metric(lp.gamma, note=f"relative-error LP, {grid}"),
        "sdp_gamma": Metric(sdp.gamma, note=f"relative-error SDP, {grid}"),
        "lp_min_spectrum_dense": Metric(d3["check_lp"].min_spectrum,
                                        note="min of alpha/A0, beta/B0 on the dense grid (negative: not factorable)"),
        "sdp_min_spectrum_dense": Metric(d3["check_sdp"].min_spectrum, note="same for the SDP (positive)"),
        "worst_lower_bound_violation_db_before": Metric(ref.rounds[0][1].worst_violation_db, unit="dB",
                                                        note="SDP bound below delta_m between design points"),
        "worst_lower_bound_violation_db_after": Metric(ref.check.worst_violation_db, unit="dB",
                                                       note=f"after refinement to {len(ref.design_idx)} points"),
        "lp_worst_lower_bound_violation_db": Metric(d3["check_lp"].worst_violation_db, unit="dB",
                                                    note="inf where the LP spectrum is negative"),
        "w_order": Metric(W_ORDER),
        "w_max_pole_radius": Metric(float(np.max(np.abs(W.poles())))),
        "w_max_zero_radius": Metric(float(np.max(np.abs(W.zeros())))),
        "sdp_bisection_seconds": Metric(t_sdp, unit="s", note=f"build + bisection to rtol 1e-4, {grid}"),
        "control_relevant_gamma": Metric(d5["control"].gamma, paper=None,
                                         note="gamma <= 1: |W T| <= 1 on the lines where the bound is imposed"),
        "peak_WT_cr_whole_circle": Metric(exact_checks()["WT_cr"].value,
                                          note="exact max |W_cr T| over the whole circle (hddlib.lti)"),
        "peak_WT_loosest_whole_circle": Metric(
            exact_checks()["WT_loose"].value,
            note="exact max |W T| of the loosest weight with the same gamma (beyond the lines)"),
        "peak_WT_dense": Metric(d4["peak_WT"], note="max |W T| on the dense grid (< 1: robustly stable)"),
        "peak_WT_fine": Metric(d4["peak_WT_fine"], note="max |W T| on a fine grid over the measured band"),
        "controller_bandwidth_hz": Metric(d4["design"].bandwidth_hz, unit="Hz",
                                          note="highest frequency with |T| >= -3 dB"),
        "true_units_max_cl_pole_radius": Metric(float(np.max(d4["true_pole_radii"])),
                                                note="Fig. 4 controller on the 36 true ZOH units (< 1: stable)"),
        "s_peak_db_full_range": Metric(float(db(np.max(np.abs(robust_controller()["S_fine"])))), unit="dB",
                                       note=f"max |S| of the nominal Fig. 4 loop, 1 Hz .. Nyquist (limit {S_MAX_DB:g} dB)"),
        "t_peak_db_full_range": Metric(float(db(np.max(np.abs(robust_controller()["T_fine"])))), unit="dB",
                                       note=f"max |T| of the nominal Fig. 4 loop, 1 Hz .. Nyquist (limit {T_MAX_DB:g} dB)"),
        "measured_units_s_peak_db": Metric(d4["design"].peak_S_db, unit="dB",
                                           note="max |S| over P_o (1 Hz .. Nyquist) and the 36 measured loops (every line)"),
        "true_units_s_peak_db_full_range": Metric(
            float(db(np.max(exact_checks()["unit_S"]))), unit="dB",
            note="exact max |S| over the 36 true units, whole circle (hddlib.lti.peak_gain)"),
        "true_units_t_peak_db_full_range": Metric(
            float(db(np.max(exact_checks()["unit_T"]))), unit="dB",
            note="exact max |T| over the 36 true units, whole circle (hddlib.lti.peak_gain)"),
        "true_rel_err_times_T_outside_band": Metric(
            robust_controller()["true_outside_peak"],
            note="max over units of |P_l/P_o - 1| |T| below the first and above the last line, fine grid"),
        "true_rel_err_times_T_whole_circle": Metric(
            float(np.max(exact_checks()["unit_dev_T"])),
            note="exact max over units of |(P_l - P_o) K S_o| over the whole circle (< 1: small gain)"),
        "po_order": Metric(cd.po_order, note="nominal model order (smallest with dense-grid median delta_m within 5 % of the best)"),
        "max_delta_f": Metric(float(np.max(cd.delta_f)), note="worst-case relative error of F_nom (Eq. 9)"),
        "max_delta_m": Metric(float(np.max(cd.dm_dense)), note="worst-case relative error of P_o (Eq. 10)"),
        "all_frfs_inside_set": Metric(float(d2["all_inside"]), note="1: every FRF in (1 + delta_m Delta) P_o"),
    }
    return PartResult(figures=ids, metrics=m)


# ----------------------------------------------------------------------- exact checks (hddlib.lti)
def _ss(sys):
    import control

    return control.ss(sys)


@functools.lru_cache(maxsize=1)
def exact_checks() -> dict:
    """Whole-circle certificates of the Fig. 4 loop by :mod:`hddlib.lti` (no grid).

    For the nominal loop ``L = P_o K``: stability (:func:`hddlib.lti.is_stable` of ``S``) and the
    exact peaks of ``|S|``, ``|T|``, ``|W T|`` for the relative-error (Fig. 4) and the
    control-relevant (Fig. 5) weight and its loosest optimal twin (:func:`loosest_member`,
    ``WT_loose``), each a :class:`hddlib.lti.PeakGain` over the whole unit
    circle (up to Nyquist, beyond the last measured line). For each of the 36 true units (ZOH
    models): closed-loop stability, exact peaks of ``|S|`` and ``|T|``, and the exact peak of
    ``|(P_l/P_o - 1) T|`` written as the stable product ``(P_l - P_o) K S_o`` (the small-gain
    test with the unit's true relative error). Arrays are over the units, in
    ``chapter_data().plants`` order.
    """
    import control

    from .. import lti
    from ..hardware.models import c2d_zoh

    cd = chapter_data(N_DESIGN)
    rc = robust_controller()
    Kc = _ss(rc["design"].K)
    Po = _ss(cd.P_o)
    L = Po * Kc
    S = lti.closed_loop(L)
    T = control.feedback(L, 1)
    W_rel = _ss(refined().result.weight())
    W_cr = _ss(refined(kind="control").result.weight())
    W_lo = _ss(loosest_member("control").weight())
    out = {"nominal_stable": lti.is_stable(S), "S": lti.peak_gain(S), "T": lti.peak_gain(T),
           "WT_rel": lti.peak_gain(W_rel * T), "WT_cr": lti.peak_gain(W_cr * T),
           "WT_loose": lti.peak_gain(W_lo * T), "S_sys": S, "T_sys": T}
    rows = []
    for p in cd.plants:
        Pl = _ss(c2d_zoh(p, cd.Ts))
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
    out.update({"unit_radius": r[:, 0], "unit_knife_edge": r[:, 1].astype(bool),
                "unit_S": r[:, 2], "unit_S_hz": r[:, 3], "unit_T": r[:, 4],
                "unit_T_hz": r[:, 5], "unit_dev_T": r[:, 6], "unit_dev_T_hz": r[:, 7]})
    return out


@functools.lru_cache(maxsize=4)
def loosest_member(kind: str = "control", order: int = W_ORDER, n_circle: int = 4097,
                   eps: float = 1e-3) -> OverboundResult:
    """The optimal weight *farthest* from ``delta_m`` (beyond the paper): the other end of the
    family whose tightest member :func:`refined` draws.

    Among the order-``order`` spectra ``beta/alpha`` (Eq. 16) that meet
    ``W_l^2 alpha <= beta <= W_u^2 alpha`` (Eq. 20) on **every** dense line at the drawn
    weight's own ``gamma`` (``refined(kind=kind).result.g``), with ``A_0 = 1`` (Eq. 21) and
    ``alpha >= eps``, ``beta >= eps s`` (``s`` the median of ``W_l^2``) on ``n_circle`` points of
    ``[0, pi]``, the one with the **largest** mean excess ``mean_k(beta_k/W_l^2 - alpha_k)`` over
    the dense lines: the library's tie-break rule (``overbound(..., tie_break=True)``) with
    the sign of its objective reversed, one linear program (HiGHS). Its spectra are then
    certified strictly positive on the whole circle
    (:func:`hddlib.overbound.spectral_factor_roots`), so :meth:`~OverboundResult.weight` is a
    stable, minimum-phase filter. ``eps`` is ten times the design's margin so that the LP's
    vertex stays positive between its circle points.

    Raises :class:`hddlib.overbound.OverboundError` if the LP fails or the answer is not
    positive on the circle.
    """
    import dataclasses

    from scipy.optimize import linprog

    from ..overbound import OverboundError, SpectralFactorError, spectral_factor_roots, trig_matrix

    cd = chapter_data(N_DESIGN)
    res0 = refined(order, N_DESIGN, "sdp", kind).result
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


def band_peak(sys, f_lo: float, f_hi: float, n_grid: int = 20_000) -> tuple[float, float]:
    """Largest ``|H|`` of a SISO discrete model over the band ``[f_lo, f_hi]`` Hz, and where:
    :func:`hddlib.lti.freqresp` on ``n_grid`` log-spaced points (and both ends), then each of
    the five largest local maxima refined by a bounded scalar search between its neighbours.
    For a band that holds the whole-circle peak, :func:`hddlib.lti.peak_gain` is the exact
    answer; this is for the part of the circle outside the measured lines."""
    from scipy.optimize import minimize_scalar

    from .. import lti

    f = np.geomspace(float(f_lo), float(f_hi), int(n_grid))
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
