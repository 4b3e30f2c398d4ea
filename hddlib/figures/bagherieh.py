"""Figures of Bagherieh & Horowitz, *Mixed H2/H-infinity data-driven control design for hard disk
drives*, reproduced on the simulated drive.

Drawing only: each function takes the results of :mod:`hddlib.experiments.bagherieh` (which
computes and caches them) and returns the :class:`matplotlib.figure.Figure`; with ``ax`` (or
``axes``) given it draws into the caller's axes instead of a new figure. No solver runs here.

* :func:`fig04` (:class:`~hddlib.experiments.bagherieh.ChapterData`) — the measured FRFs;
* :func:`fig05` (:class:`~hddlib.experiments.bagherieh.NoiseModels`) — ``|R|`` and ``|N|``;
* :func:`fig06`, :func:`fig08`, :func:`fig09`, :func:`fig14`
  (:class:`~hddlib.experiments.bagherieh.IterationHistory`) — the H2 quantities over the iterations;
* :func:`fig07`, :func:`fig10`, :func:`fig_weights` (:class:`~hddlib.experiments.bagherieh.ScenarioLoops`,
  :class:`~hddlib.experiments.bagherieh.WeightBound`) — closed loops, and against their weights
  (Figs. 16-21);
* :func:`fig11` (:class:`~hddlib.experiments.bagherieh.Compensators`) — ``K_v`` and ``K_m``;
* :func:`fig12` (:class:`~hddlib.experiments.bagherieh.Reduction`) — the order reduction;
* :func:`fig13` (:class:`~hddlib.experiments.bagherieh.Fig13Experiment`) — SIMO against sequential;
* :func:`closed_loop_view` (:class:`~hddlib.experiments.bagherieh.ClosedLoopView`) — the widget's frame.

:func:`reproduce` computes the results, draws and saves every figure and table of the part, and
returns the metrics of :func:`hddlib.experiments.bagherieh.metrics`.
"""

from __future__ import annotations

import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..experiments.bagherieh import (
    F_MAX,
    SCENARIOS,
    TF_LABELS,
    ChapterData,
    ClosedLoopView,
    Fig13Experiment,
    NoiseModels,
)
from ..frequency import db
from ..plotting import COLORS, ROLE, finish_freq_axis, mag_axes, plot_mag, use_style

__all__ = [
    "SC_COLORS", "fig04", "fig05", "fig06", "fig07", "fig08", "fig09", "fig10", "fig11", "fig12", "fig13",
    "fig14", "fig_weights", "closed_loop_view", "reproduce",
]

#: The colour of each scenario of Table I.
SC_COLORS = {"SIMO1": COLORS["blue"], "SIMO2": COLORS["green"], "SIMO3": COLORS["orange"],
             "SIMO4": COLORS["purple"], "SISO1": COLORS["red"]}
#: Figs. 16-21: (loop, closed loops, title).
_FIG_GROUPS = {
    "fig16": ("single", ["S", "U_r_u0", "E_w0_e", "U_w0_u0"], "Single-stage loop, Eq. 45"),
    "fig17": ("dual", ["S", "T", "Y_r_y0", "Y_r_y1"], "Dual-stage loop: closed loops"),
    "fig18": ("dual", ["S", "E_w_e", "U_r_u", "U_w_u"], "Dual-stage loop, Eq. 46 (σ̄ for MIMO)"),
    "fig19": ("dual", ["E_w0_e", "E_w1_e"], "Dual-stage loop, Eq. 48"),
    "fig20": ("dual", ["U_r_u0", "U_r_u1"], "Dual-stage loop, Eq. 49 (from r)"),
    "fig21": ("dual", ["U_w0_u0", "U_w0_u1", "U_w1_u0", "U_w1_u1"], "Dual-stage loop, Eq. 49 (from w)"),
}


# ------------------------------------------------------------------------------------ helpers
def _mag_axes(ax, title: str, figsize=None):
    """A new magnitude figure (:func:`hddlib.plotting.mag_axes`), or the caller's ``ax`` set up
    the same way."""
    if ax is None:
        return mag_axes(title, figsize=figsize) if figsize else mag_axes(title)
    ax.set_ylabel("Magnitude [dB]")
    finish_freq_axis(ax)
    ax.set_title(title)
    return ax.figure, ax


def _subplots(axes, nrows, ncols, **kw):
    """New axes (house style), or the caller's ``axes`` in the same shape."""
    if axes is None:
        use_style()
        return plt.subplots(nrows, ncols, **kw)
    axs = np.asarray(axes, dtype=object)
    if kw.get("squeeze", True) is False:
        axs = axs.reshape(nrows, ncols)
    return axs.flat[0].figure, (axs if axs.size > 1 else axs.flat[0])


def _mark_band(ax, Ts: float, label=True):
    """Dotted lines where the H2 band ends (19 kHz; above: extra lines, H-infinity only) and at
    Nyquist; the x axis from 1 Hz to Nyquist (the data start at the first line, 9.8 Hz)."""
    fn = 0.5 / Ts
    for x in (F_MAX, fn):
        ax.axvline(x, color=COLORS["grey"], lw=0.8, ls=":")
    if label:
        ax.text(F_MAX, 0.02, " H∞ only ", transform=ax.get_xaxis_transform(), fontsize=7,
                color=COLORS["grey"], ha="left")
    finish_freq_axis(ax, 1.0, fn * 1.02)


def _legend_sc(ax, names):
    for n in names:
        ax.plot([], [], color=SC_COLORS[n], marker=SCENARIOS[n][2], ls="-", label=n)
    ax.legend(fontsize=8, ncol=2)


def _marked(n, f):
    """Line style of scenario ``n`` with its Table I marker at 12 log-spaced points of the grid
    ``f`` (as in the legend)."""
    f = np.asarray(f, float)
    idx = np.unique(np.searchsorted(f, np.geomspace(f[0], f[-1], 12)).clip(0, f.size - 1))
    return {"color": SC_COLORS[n], "marker": SCENARIOS[n][2], "markevery": idx.tolist(), "ms": 5}


# ------------------------------------------------------------------------------------ figures
def fig04(ch: ChapterData, axes=None):
    """Fig. 4: the 5 VCM and 5 MA FRFs measured by the rig (design lines and the extra lines).

    Parameters
    ----------
    ch : ChapterData
        From :func:`hddlib.experiments.bagherieh.chapter_data`.
    axes : 2 x 2 array of Axes, optional
        Magnitude (top) and phase (bottom) of the VCM (left) and the MA (right).

    Returns
    -------
    Figure
    """
    fv, v, m = ch.vcm_frf.freq_hz, ch.vcm_response, ch.ma_frf.response
    fig, axs = _subplots(axes, 2, 2, figsize=(7.5, 5.8), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    for col, (H, name, unit) in enumerate([(v, "VCM  $G_v$", "nm/V"), (m, "MA  $G_m$", "nm/nm")]):
        plot_mag(axs[0, col], fv, H, role="population")
        axs[0, col].axvline(F_MAX, color=COLORS["grey"], lw=0.8, ls=":")
        axs[0, col].set_title(f"{name} [{unit}]")
        ref = None
        for h in H:
            ph = np.degrees(np.unwrap(np.angle(h)))
            if ref is None:  # the first drive starts in (-270, 90], the others on its branch
                ref = ph[0] - 360.0 * np.ceil((ph[0] - 90.0) / 360.0)
            ph -= 360.0 * np.round((ph[0] - ref) / 360.0)
            axs[1, col].plot(fv, ph, **ROLE["population"])
        axs[0, col].set_ylabel("Magnitude [dB]")
        axs[1, col].set_ylabel("Phase [deg]")
        finish_freq_axis(axs[1, col], fv[0], fv[-1])
    if axes is None:
        fig.tight_layout()
    return fig


def fig05(nm: NoiseModels, ax=None):
    """Fig. 5: magnitudes |R| and |N| of the noise models (units of 10 nm, as in the paper).

    Parameters
    ----------
    nm : NoiseModels
        From :func:`hddlib.experiments.bagherieh.noise_models`.
    ax : Axes, optional

    Returns
    -------
    Figure
    """
    fig, ax = _mag_axes(ax, "Noise models R (run-out) and N (measurement noise), units of 10 nm")
    plot_mag(ax, nm.f, nm.R, role="design", label="R")
    plot_mag(ax, nm.f, nm.N, role="baseline", label="N")
    ax.legend()
    return fig


def _iter_plot(ax, q, histories, title, bound=None, show_bound=True):
    for h in histories:
        if q not in h.rms:
            continue
        n = h.name
        v, b = h.rms[q], h.bound.get(q)
        it = np.arange(1, v.size + 1)
        ax.plot(it, v, color=SC_COLORS[n], marker=SCENARIOS[n][2], label=n)
        if show_bound and b is not None:
            ax.plot(it, b, color=SC_COLORS[n], marker="s", mfc="none", ls="none", ms=6)
    if bound is not None:
        ax.axhline(bound, **ROLE["bound"], label="constraint")
    ax.set_xlabel("Iteration")
    ax.set_title(title, fontsize=9)
    ax.set_yscale("log")
    ax.legend(fontsize=8, ncol=2)


def fig06(histories, axes=None):
    """Fig. 6: single-stage loop over the iterations: (a) error RMS (nm), (b) VCM input RMS (V).
    Squares: the Theorem IV.2 upper bound, where the quantity is in the program.

    Parameters
    ----------
    histories : sequence of IterationHistory
        From :func:`hddlib.experiments.bagherieh.history`, one per scenario.
    axes : pair of Axes, optional

    Returns
    -------
    Figure
    """
    histories = list(histories)
    fig, axs = _subplots(axes, 2, 1, figsize=(6.8, 6.0), sharex=True)
    _iter_plot(axs[0], "e_single", histories, "(a) single stage: RMS of e [nm]")
    axs[0].set_xlabel("")
    _iter_plot(axs[1], "uv_single", histories, "(b) single stage: RMS of $u_v$ [V]", bound=2.0)
    if axes is None:
        fig.tight_layout()
    return fig


def fig08(histories, axes=None):
    """Fig. 8: dual-stage loop over the iterations: (a) VCM input RMS (V), (b) MA output RMS (nm).

    Parameters
    ----------
    histories : sequence of IterationHistory
        One per scenario.
    axes : pair of Axes, optional

    Returns
    -------
    Figure
    """
    histories = list(histories)
    fig, axs = _subplots(axes, 2, 1, figsize=(6.8, 6.0), sharex=True)
    _iter_plot(axs[0], "uv_dual", histories, "(a) dual stage: RMS of $u_v$ [V]", bound=2.0)
    axs[0].set_xlabel("")
    _iter_plot(axs[1], "ym", histories, "(b) dual stage: RMS of $y_m$ [nm]")
    for h in histories:
        axs[1].axhline(SCENARIOS[h.name][1], color=SC_COLORS[h.name], lw=0.8, ls=":")
    if axes is None:
        fig.tight_layout()
    return fig


def fig09(histories, ax=None):
    """Fig. 9: dual-stage error RMS over the iterations (nm).

    Parameters
    ----------
    histories : sequence of IterationHistory
        One per scenario.
    ax : Axes, optional

    Returns
    -------
    Figure
    """
    fig, ax_ = _subplots(ax, 1, 1, figsize=(6, 3.6))
    _iter_plot(ax_, "e_dual", list(histories), "dual stage: RMS of e [nm]")
    if ax is None:
        fig.tight_layout()
    return fig


def fig07(loops, ax=None):
    """Fig. 7: single-stage sensitivity |E^s r->e| for every scenario and data set, on every
    measured line; grey: the true models on a dense grid from 1 Hz to Nyquist.

    Parameters
    ----------
    loops : sequence of ScenarioLoops
        From :func:`hddlib.experiments.bagherieh.loops`, one per scenario.
    ax : Axes, optional

    Returns
    -------
    Figure
    """
    fig, ax = _mag_axes(ax, "Single-stage sensitivity $E^s_{r\\to e}$ (5 data sets per scenario)")
    loops = list(loops)
    for i, lp in enumerate(loops):
        plot_mag(ax, lp.f_true, lp.true_S_single, color=COLORS["grey"], lw=0.5, alpha=0.5,
                 label="true models (dense)" if i == 0 else None)
        plot_mag(ax, lp.f, lp.lines["single"]["S"], lw=0.8, label=lp.name, **_marked(lp.name, lp.f))
    _mark_band(ax, loops[0].Ts)
    ax.set_ylim(-90, 15)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def fig10(loops, axes=None):
    """Fig. 10: dual-stage closed loops: (a) |E r->e|, (b) |Y r->y_v| and |Y r->y_m|.

    Parameters
    ----------
    loops : sequence of ScenarioLoops
        One per scenario.
    axes : pair of Axes, optional

    Returns
    -------
    Figure
    """
    loops = list(loops)
    fig, axs = _subplots(axes, 2, 1, figsize=(7.5, 6.4), sharex=True)  # the text column's width
    for i, lp in enumerate(loops):
        n, f = lp.name, lp.f
        plot_mag(axs[0], lp.f_true, lp.true_S_dual, color=COLORS["grey"], lw=0.5, alpha=0.5,
                 label="true models (dense)" if i == 0 else None)
        d = lp.lines["dual"]
        plot_mag(axs[0], f, d["S"], lw=0.8, label=n, **_marked(n, f))
        plot_mag(axs[1], f, d["Y_r_y0"], color=SC_COLORS[n], lw=1.4, label=f"{n} $y_v$")
        plot_mag(axs[1], f, d["Y_r_y1"], color=SC_COLORS[n], lw=0.7, ls="--", label=f"{n} $y_m$")
    axs[0].set_title("(a) $E_{r\\to e}$", fontsize=9)
    axs[1].set_title("(b) $Y_{r\\to y_v}$ (solid), $Y_{r\\to y_m}$ (dashed)", fontsize=9)
    for ax in axs:
        _mark_band(ax, loops[0].Ts, label=ax is axs[0])
        ax.set_ylabel("Magnitude [dB]")
    axs[0].set_ylim(-90, 15)
    axs[0].legend(fontsize=8, loc="lower right", ncol=2)
    axs[0].set_xlabel("")
    if axes is None:
        fig.tight_layout()
    return fig


def fig11(compensators, axes=None):
    """Fig. 11: compensators K_v (thick, V/nm) and K_m (thin, nm/nm), magnitude and phase.

    Parameters
    ----------
    compensators : sequence of Compensators
        From :func:`hddlib.experiments.bagherieh.compensators`, one per scenario.
    axes : pair of Axes, optional

    Returns
    -------
    Figure
    """
    compensators = list(compensators)
    fig, axs = _subplots(axes, 2, 1, figsize=(7, 5.4), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    for c in compensators:
        for K, lw in ((c.kv, 1.8), (c.km, 0.8)):
            axs[0].plot(c.f, db(K), lw=lw, **_marked(c.name, c.f))
            axs[1].plot(c.f, np.degrees(np.angle(K)), lw=lw, **_marked(c.name, c.f))
    _legend_sc(axs[0], [c.name for c in compensators])
    axs[0].set_ylabel("Magnitude [dB]")
    axs[1].set_ylabel("Phase [deg]")
    axs[0].set_title("Compensators: $K_v$ thick, $K_m$ thin")
    finish_freq_axis(axs[1], 10, 25000)
    if axes is None:
        fig.tight_layout()
    return fig


def fig12(reductions, axes=None):
    """Fig. 12: Hankel singular values of K_v (integrator removed) and K_m of every scenario, and
    the full against the reduced responses of the first (the reduction of
    :func:`hddlib.experiments.bagherieh.reduction`).

    Parameters
    ----------
    reductions : sequence of Reduction
        One per scenario, with the same orders; the first is drawn in the bottom panels.
    axes : 2 x 2 array of Axes, optional

    Returns
    -------
    Figure
    """
    reductions = list(reductions)
    fig, axs = _subplots(axes, 2, 2, figsize=(7.5, 5.6))
    for r in reductions:
        n = r.name
        hv, hm = r.hsv_kv, r.hsv_km
        axs[0, 0].semilogy(np.arange(1, hv.size + 1), hv, color=SC_COLORS[n], marker=SCENARIOS[n][2], label=n)
        axs[0, 1].semilogy(np.arange(1, hm.size + 1), hm, color=SC_COLORS[n], marker=SCENARIOS[n][2], label=n)
    r = reductions[0]
    for ax, o, nm in ((axs[0, 0], r.order_kv, "$K_v$ (without integrator)"), (axs[0, 1], r.order_km, "$K_m$")):
        ax.axvspan(o + 0.5, ax.get_xlim()[1], color=COLORS["grey"], alpha=0.2, label="eliminated")
        ax.set_xlabel("Index")
        ax.set_ylabel("Hankel singular value")
        ax.set_title(nm, fontsize=9)
        ax.legend(fontsize=8)
    f = r.f
    for ax, a, b, nm in ((axs[1, 0], r.kv_full_frf, r.kv_reduced_frf,
                          f"$K_v$: {r.kv_full.nstates + 1} vs {r.kv.nstates + 1} states"),
                         (axs[1, 1], r.km_full_frf, r.km_reduced_frf,
                          f"$K_m$: {r.km_full.nstates} vs {r.km.nstates} states")):
        plot_mag(ax, f, a, role="design", label="full")
        plot_mag(ax, f, b, role="bound", label="reduced")
        finish_freq_axis(ax, 10, 25000)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(f"{r.name}, {nm}", fontsize=9)
        ax.legend(fontsize=8)
    if axes is None:
        fig.tight_layout()
    return fig


def fig13(exp: Fig13Experiment, axes=None):
    """Fig. 13 experiment: (a) ``U_{wv->um}`` of SIMO1 designed with the stringent bound, the two
    bounds, and the smallest ``max_i |U_{wv->um}|`` that *any* ``K_m`` can reach with SISO1's
    fixed ``K_v`` while meeting the other dual-stage bounds; (b) ``mu(f)`` for the two ``K_v``:
    above 1, no ``K_m`` value meets every dual-stage bound at that frequency.

    Parameters
    ----------
    exp : Fig13Experiment
        From :func:`hddlib.experiments.bagherieh.fig13_experiment`.
    axes : pair of Axes, optional

    Returns
    -------
    Figure
    """
    f = exp.f
    pw = exp.pointwise
    fs = pw["SISO1"].freq_hz
    fig, axs = _subplots(axes, 2, 1, figsize=(6.8, 7.6))
    ax = axs[0]
    if exp.simo_ok:
        for i, row in enumerate(exp.simo_curve):
            ax.semilogx(f, db(row), color=SC_COLORS["SIMO1"], lw=0.9,
                        label="SIMO1, stringent set (5 drives)" if i == 0 else None)
    fl = pw["SISO1"].floor_db
    ax.semilogx(fs, np.where(np.isfinite(fl), fl, np.nan), color=SC_COLORS["SISO1"], lw=1.2, ls="--",
                marker="o", ms=4, label="lowest any $K_m$ reaches with SISO1's $K_v$ (data lines)")
    ax.semilogx(f, exp.loose_bound_db, color=COLORS["cyan"], ls=":", lw=1.8, label="less stringent $1/|W|$")
    ax.semilogx(f, exp.tight_bound_db, color=COLORS["red"], ls=":", lw=1.8, label="more stringent $1/|W|$")
    finish_freq_axis(ax, 10, 25000)
    ax.set_ylabel("Magnitude [dB]")
    ax.set_title("(a) $U_{w_v\\to u_m}$", fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    ax = axs[1]
    for n, r in pw.items():
        ax.semilogx(r.freq_hz, r.mu, color=SC_COLORS["SISO1" if n == "SISO1" else "SIMO1"], marker="o", ms=3,
                    label=f"$K_v$ of {n}")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlim(fs[0], fs[-1])
    ax.set_xlabel("Frequency [Hz]")
    ax.set_ylabel("$\\mu$ = min over $K_m$ of the worst $\\bar\\sigma(WH)$")
    ax.set_title("(b) dual-stage bounds reachable by some $K_m$ value? ($\\mu \\leq 1$)", fontsize=9)
    ax.legend(fontsize=8)
    if axes is None:
        fig.tight_layout()
    return fig


#: Fig. 14: marker size and line style per condition.
_CONDITION_STYLE = {"I": (8, "-"), "II": (4, "--")}


def fig14(histories, ax=None):
    """Fig. 14: dual-stage error RMS over the iterations, condition I (large markers) against
    condition II (small markers).

    Parameters
    ----------
    histories : sequence of IterationHistory
        The SIMO designs, conditions I and II, in the order of the legend.
    ax : Axes, optional

    Returns
    -------
    Figure
    """
    fig, ax_ = _subplots(ax, 1, 1, figsize=(6.5, 3.8))
    for h in histories:
        n = h.name
        ms, ls = _CONDITION_STYLE[h.condition]
        v = h.rms["e_dual"]
        ax_.plot(np.arange(1, v.size + 1), v, color=SC_COLORS[n], marker=SCENARIOS[n][2], ms=ms, ls=ls,
                 label=f"{n} cond. {h.condition}")
        if h.converged:
            ax_.plot([v.size], [v[-1]], color=SC_COLORS[n], marker="*", ms=10, ls="none")
    ax_.axvline(10, color=COLORS["grey"], lw=0.8, ls=":")
    ax_.text(10, 0.97, " paper stops at 10", transform=ax_.get_xaxis_transform(), fontsize=7, va="top",
             color=COLORS["grey"])
    ax_.set_yscale("log")
    ax_.set_xlabel("Iteration")
    ax_.set_ylabel("RMS of e [nm]")
    ax_.set_title("Condition I (solid, large) vs condition II (dashed, small); ★ stopping rule met", fontsize=9)
    ax_.legend(fontsize=8, ncol=2)
    if ax is None:
        fig.tight_layout()
    return fig


def fig_weights(fig_id: str, loops, bounds: dict, axes=None):
    """Figs. 16-21: closed loops (sigma_max for the MIMO ones) of every scenario and data set
    against the inverse of their H-infinity weights (dotted).

    Parameters
    ----------
    fig_id : str
        ``"fig16"`` ... ``"fig21"``.
    loops : sequence of ScenarioLoops
        One per scenario.
    bounds : dict
        :func:`hddlib.experiments.bagherieh.weight_bounds`.
    axes : array of Axes, optional
        One per panel (2 columns).

    Returns
    -------
    Figure

    Raises
    ------
    ValueError
        An unknown ``fig_id``.
    """
    if fig_id not in _FIG_GROUPS:
        raise ValueError(f"fig_id must be one of {', '.join(_FIG_GROUPS)}, got {fig_id!r}")
    loop, tfs, title = _FIG_GROUPS[fig_id]
    loops = list(loops)
    ncol = 2
    nrow = (len(tfs) + 1) // 2
    fig, axs = _subplots(axes, nrow, ncol, figsize=(7.5, 2.9 * nrow + 0.4), squeeze=False)  # column width
    for ax, tf in zip(axs.ravel(), tfs):
        for lp in loops:
            plot_mag(ax, lp.f, lp.response(loop, tf), color=SC_COLORS[lp.name], lw=0.8, label=lp.name)
        if (loop, tf) in bounds:
            wb = bounds[(loop, tf)]
            ax.plot(wb.f, wb.inv_min_db, color=COLORS["cyan"], ls=":", lw=1.8,
                    label="$1/\\underline{\\sigma}(W)$" if wb.mimo else "$1/|W|$")
            if wb.mimo:
                ax.plot(wb.f, wb.inv_max_db, color=COLORS["cyan"], ls="-.", lw=1.2,
                        label="$1/\\bar\\sigma(W)$")
                ax.legend(fontsize=8, loc="lower right")
        _mark_band(ax, loops[0].Ts, label=False)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(f"{'single' if loop == 'single' else 'dual'}: {TF_LABELS.get(tf, tf)}", fontsize=9)
    axs.ravel()[0].legend(fontsize=8, ncol=2)
    for ax in axs.ravel()[len(tfs):]:
        ax.axis("off")
    if axes is None:
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
    return fig


def closed_loop_view(view: ClosedLoopView, ax=None):
    """The widget's frame: one closed loop of a scenario after a chosen iteration, with its bound.

    Parameters
    ----------
    view : ClosedLoopView
        From :func:`hddlib.experiments.bagherieh.closed_loop_at`.
    ax : Axes, optional

    Returns
    -------
    Figure
    """
    if not view.feasible:
        fig, _ = _mag_axes(ax, f"{view.name}: no design")
        return fig
    fig, ax = _mag_axes(ax, f"{view.name}, iteration {view.k}: {view.loop} loop, {TF_LABELS.get(view.tf, view.tf)}",
                        figsize=(6.4, 3.6))
    plot_mag(ax, view.f, view.H, color=SC_COLORS[view.name], lw=0.9)
    if view.bound_db is not None:
        ax.plot(view.f, view.bound_db, color=COLORS["cyan"], ls=":", lw=1.8, label="$1/|W|$")
        ax.legend(fontsize=8)
    _mark_band(ax, view.Ts)
    ax.set_ylim(-60, 20) if view.tf == "S" else None
    return fig


# -------------------------------------------------------------------------------------- reproduce
def reproduce(out_dir: Path):
    """Compute, draw and save every figure and table of the part; return the metrics
    (``hddlib.reproduce.PartResult``) of :func:`hddlib.experiments.bagherieh.metrics`."""
    from ..experiments import bagherieh as BE
    from ..reproduce import Metric, PartResult, save_figure, save_table
    from . import diagrams

    out_dir = Path(out_dir)
    figs = []
    t0 = time.perf_counter()
    ch = BE.chapter_data()
    for fn, fid in ((diagrams.bagherieh_fig01, "fig01"), (diagrams.bagherieh_fig02, "fig02"),
                    (diagrams.bagherieh_fig03, "fig03"), (diagrams.bagherieh_fig15, "fig15")):
        figs.append(save_figure(fn(), out_dir, fid))
    figs.append(save_figure(fig04(ch), out_dir, "fig04"))
    figs.append(save_figure(fig05(BE.noise_models()), out_dir, "fig05"))
    t_designs = time.perf_counter()
    BE.precompute_designs()
    designs_seconds = time.perf_counter() - t_designs
    names = [n for n in BE.SCENARIOS if BE.design_outcome(n).feasible]
    simo = [n for n in ("SIMO1", "SIMO2", "SIMO3", "SIMO4") if n in names]
    hist = [BE.history(n) for n in names]
    loops = [BE.loops(n) for n in names]
    hist14 = [BE.history(n, c) for n in simo for c in ("I", "II") if BE.design_outcome(n, c).feasible]
    for draw, fid in ((lambda: fig06(hist), "fig06"), (lambda: fig07(loops), "fig07"),
                      (lambda: fig08(hist), "fig08"), (lambda: fig09(hist), "fig09"),
                      (lambda: fig10(loops), "fig10"), (lambda: fig11([BE.compensators(n) for n in names]), "fig11"),
                      (lambda: fig12([BE.reduction(n) for n in simo]), "fig12"), (lambda: fig14(hist14), "fig14")):
        figs.append(save_figure(draw(), out_dir, fid))
    figs.append(save_figure(fig13(BE.fig13_experiment()), out_dir, "fig13"))
    bounds = BE.weight_bounds()
    for fid in _FIG_GROUPS:
        figs.append(save_figure(fig_weights(fid, loops, bounds), out_dir, fid))
    for tab, tid, title in ((BE.table1, "table1", "Table I: design scenarios"),
                            (BE.table2, "table2", "Table II: single-stage worst-case margins (paper | ours)"),
                            (BE.table3, "table3", "Table III: dual-stage worst-case margins (paper | ours)")):
        h, r = tab()
        figs.append(save_table(h, r, out_dir, tid, title=title))
    metrics = BE.metrics(designs_seconds)
    metrics["total_seconds"] = Metric(time.perf_counter() - t0, None, "s", "")
    return PartResult(figures=figs, metrics=metrics)
