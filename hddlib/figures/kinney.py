"""Figures of Kinney, de Callafon & de Oliveira (2007): spectral over-bounding of FRF data.

Drawing only: each function takes the results of :mod:`hddlib.experiments.kinney` (which
computes and caches them) and returns the :class:`matplotlib.figure.Figure`; with ``ax`` (or
``axes``) given it draws into the caller's axes instead of a new figure. No solver runs here.

* :func:`fig2` (:class:`~hddlib.experiments.kinney.ChapterData`) — the 36 FRFs; nominal model
  ``P_o``, ``delta_m`` and the uncertainty set;
* :func:`fig3` (:class:`~hddlib.experiments.kinney.LpSdpComparison`) — ``delta_m``, the LP
  over-bound (breaks where its spectrum is negative, drawn on the dense grid) and the SDP
  over-bound;
* :func:`fig4` (:class:`~hddlib.experiments.kinney.RobustController`) — ``|T|``, ``|S|`` and
  ``|W T|`` for the robustly stabilising controller designed from the relative-error bound,
  1 Hz to Nyquist, with the 36 true loops;
* :func:`fig5` (:class:`~hddlib.experiments.kinney.ControlRelevantComparison`) — relative-error
  against control-relevant over-bound, with the loosest weight of the same optimal family beside
  the drawn tightest one;
* :func:`fig_refine` — beyond the paper: the SDP bound before and after grid refinement;
* :func:`fig_po_order` — the nominal-model order sweep used to choose ``P_o``'s order.

:func:`reproduce` draws and saves them all and returns the metrics of
:func:`hddlib.experiments.kinney.metrics`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..experiments.kinney import (
    S_MAX_DB,
    T_MAX_DB,
    W_ORDER,
    ChapterData,
    ControlRelevantComparison,
    LpSdpComparison,
    RobustController,
    check_grid_fine,
)
from ..frequency import db, evaluate
from ..plotting import COLORS, ROLE, finish_freq_axis, mag_axes, plot_mag, use_style

__all__ = ["shade_no_data", "fig2", "fig3", "fig4", "fig5", "fig_refine", "fig_po_order", "reproduce"]


def shade_no_data(ax, cd: ChapterData, label: bool = True):
    """Grey bands over the frequencies outside the measured lines (1 Hz .. first line, last line
    .. Nyquist) and the axis limits 1 Hz to Nyquist."""
    nyq = 0.5 / cd.Ts
    kw = dict(color=COLORS["grey"], alpha=0.15, lw=0)
    ax.axvspan(1.0, cd.freq_dense[0], **kw, label="no measured lines" if label else None)
    ax.axvspan(cd.freq_dense[-1], nyq, **kw)
    finish_freq_axis(ax, 1.0, nyq)


def _full_grid(cd: ChapterData) -> np.ndarray:
    return np.union1d(check_grid_fine(cd.Ts), cd.freq_dense)


def _mag_axes(ax, title: str):
    """A new magnitude figure (:func:`hddlib.plotting.mag_axes`), or the caller's ``ax`` set up
    the same way."""
    if ax is None:
        return mag_axes(title)
    ax.set_ylabel("Magnitude [dB]")
    finish_freq_axis(ax)
    ax.set_title(title)
    return ax.figure, ax


def _delta_m_lines(ax, cd: ChapterData, design_points: bool = True) -> None:
    """The measured ``delta_m``: on every dense line (thin grey) and, optionally, at the design
    points (markers); the background of Figs. 3 and 5 and of the refinement figure."""
    ax.plot(cd.freq_dense, db(cd.dm_dense), color=COLORS["grey"], lw=0.6, label=r"$\delta_m$ (dense grid)")
    if design_points:
        ax.plot(cd.freq, db(cd.dm), **ROLE["data"], label=r"$\delta_m$ (design points)")


def _finish_bound_axes(ax, cd: ChapterData) -> None:
    """The no-data shading and the legend of the over-bound figures."""
    shade_no_data(ax, cd)
    ax.legend(loc="upper left", fontsize=8)


def _new_axes(ax, figsize):
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax.figure, ax
    use_style()
    return plt.subplots(figsize=figsize)


def fig2(cd: ChapterData, axes=None):
    """Fig. 2: top, the 36 FRFs; bottom, ``P_o`` (1 Hz to Nyquist), ``delta_m`` and the set
    ``|P_o| (1 +- delta_m)`` on the measured lines.

    Parameters
    ----------
    cd : ChapterData
        From :func:`hddlib.experiments.kinney.chapter_data`.
    axes : pair of Axes, optional
        Top and bottom axes to draw into (default: a new 6.8 x 6.4 in figure).

    Returns
    -------
    Figure
    """
    import matplotlib.pyplot as plt

    if axes is None:
        use_style()
        fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(6.8, 6.4))
    else:
        a1, a2 = axes
        fig = a1.figure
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
    if axes is None:
        fig.tight_layout()
    return fig


def fig3(cmp: LpSdpComparison, ax=None):
    """Fig. 3: ``delta_m`` (dense and design lines), LP and SDP relative-error over-bounds drawn
    from 1 Hz to Nyquist (breaks where the LP spectrum is negative).

    Parameters
    ----------
    cmp : LpSdpComparison
        From :func:`hddlib.experiments.kinney.lp_vs_sdp`.
    ax : Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    Figure
    """
    cd, lp, sdp = cmp.data, cmp.lp, cmp.sdp
    # log-spaced requests snap to the dense grid's lines, where neighbours can coincide
    got = f"{cd.idx.size} design lines" + (f" ({cd.n_design} requested)" if cd.idx.size != cd.n_design else "")
    fig, ax = _mag_axes(ax, f"Fig. 3: relative-error over-bounds, order {cmp.order}, {got}")
    ff = _full_grid(cd)
    _delta_m_lines(ax, cd)
    ax.plot(ff, db(lp.magnitude(ff)), color=COLORS["orange"], lw=1.5,
            label=f"LP (grid positivity), $\\gamma$ = {lp.gamma:.3g}")
    ax.plot(ff, db(sdp.magnitude(ff)), color=COLORS["green"], lw=1.5,
            label=f"SDP (Theorem 1), $\\gamma$ = {sdp.gamma:.3g}")
    neg = np.isnan(lp.magnitude(ff))
    if np.any(neg):
        ax.plot(ff[neg], np.full(neg.sum(), ax.get_ylim()[0] + 2), "|", color=COLORS["red"], ms=8,
                label="LP spectrum negative")
    _finish_bound_axes(ax, cd)
    return fig


def fig4(rc: RobustController, ax=None):
    """Fig. 4: ``|T|``, ``|S|`` and ``|W T|`` of the controller designed from the relative-error
    bound, 1 Hz to Nyquist; the 36 true loops' ``|T|`` and ``|S|`` in thin lines.

    Parameters
    ----------
    rc : RobustController
        From :func:`hddlib.experiments.kinney.robust_controller`.
    ax : Axes, optional
        Axes to draw into (default: a new 6.8 x 4.2 in figure).

    Returns
    -------
    Figure
    """
    cd = rc.data
    fig, ax_ = _new_axes(ax, (6.8, 4.2))
    ff = rc.freq_fine
    for i, (St, Tt) in enumerate(zip(rc.true_S_fine, rc.true_T_fine)):
        ax_.plot(ff, db(Tt), color=COLORS["blue"], lw=0.3, alpha=0.4,
                 label="36 true units" if i == 0 else None)
        ax_.plot(ff, db(St), color=COLORS["orange"], lw=0.3, alpha=0.4)
    plot_mag(ax_, ff, rc.T_fine, role="design", label="$|T|$ (nominal)")
    ax_.plot(ff, db(rc.S_fine), color=COLORS["orange"], lw=1.4, label="$|S|$ (nominal)")
    band = rc.band_mask
    WT = np.where(band, np.abs(rc.WT_fine), np.nan)
    ax_.plot(ff, db(WT), color=COLORS["red"], lw=1.4, label=r"$|\hat W T|$ (measured band)")
    ax_.plot(ff, db(np.where(band, np.nan, np.abs(rc.WT_fine))), color=COLORS["red"], lw=1.0,
             ls="--", label=r"$|\hat W T|$, $\hat W$ extrapolated")
    ax_.axhline(0, color=COLORS["grey"], lw=0.8, ls=":")
    ax_.axhline(S_MAX_DB, color=COLORS["orange"], lw=0.8, ls=":",
                label=f"limits: $|S|$ {S_MAX_DB:g} dB, $|T|$ {T_MAX_DB:g} dB")
    ax_.axhline(T_MAX_DB, color=COLORS["blue"], lw=0.8, ls=":")
    ax_.set_ylim(-60, 12)
    ax_.set_ylabel("Magnitude [dB]")
    ax_.set_title(f"Fig. 4: robust stability, order-{W_ORDER} SDP weight refined to {rc.weight_lines} points")
    shade_no_data(ax_, cd)
    ax_.legend(loc="lower center", fontsize=8, ncol=2)
    if ax is None:
        fig.tight_layout()
    return fig


def fig5(cmp: ControlRelevantComparison, ax=None):
    """Fig. 5: relative-error vs control-relevant SDP over-bounds (``T`` of Fig. 4), drawn from
    1 Hz to Nyquist, with the upper bound ``gamma/|T|`` and, when the result has it, the loosest
    member of the control-relevant family dashed.

    Parameters
    ----------
    cmp : ControlRelevantComparison
        From :func:`hddlib.experiments.kinney.control_relevant`.
    ax : Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    Figure
    """
    cd, rel, cr, loose = cmp.data, cmp.relative, cmp.control, cmp.loosest
    if cmp.refine:
        npts = f"{cd.idx.size} + refinement ({rel.freq_hz.size} / {cr.freq_hz.size}) points"
    else:
        npts = f"{cd.idx.size} points"
    fig, ax = _mag_axes(ax, f"Fig. 5: relative-error vs control-relevant bound, order {cmp.order}")
    fd, ff = cd.freq_dense, _full_grid(cd)
    _delta_m_lines(ax, cd)
    ax.plot(ff, db(rel.magnitude(ff)), color=COLORS["green"], lw=1.5,
            label=f"relative error, $\\gamma$ = {rel.gamma:.3g}")
    ax.plot(ff, db(cr.magnitude(ff)), color=COLORS["blue"], lw=1.5,
            label=f"control relevant, $\\gamma$ = {cr.gamma:.3g} (tightest)")
    if loose is not None:
        ax.plot(ff, db(loose.magnitude(ff)), color=COLORS["red"], lw=1.1, ls="--",
                label=r"control relevant, same $\gamma$, loosest")
    ax.plot(fd, db(cr.gamma / np.abs(cmp.T_dense)), color=COLORS["blue"], lw=0.8, ls=":",
            label=r"its upper bound $\gamma/|T|$")
    ax.set_ylim(-40, 30)
    _finish_bound_axes(ax, cd)
    ax.text(0.99, 0.02, npts, transform=ax.transAxes, ha="right", va="bottom", fontsize=8)
    return fig


def fig_refine(ref, cd: ChapterData, ax=None):
    """Beyond the paper: SDP relative-error bound before and after dense-grid refinement.

    Parameters
    ----------
    ref : RefinementResult
        From :func:`hddlib.experiments.kinney.refined`.
    cd : ChapterData
        The data it was computed on (:func:`hddlib.experiments.kinney.chapter_data` with the
        same ``n_design``).
    ax : Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    Figure
    """
    (r0, c0), (r1, c1) = ref.rounds[0], ref.rounds[-1]
    fig, ax = _mag_axes(ax, f"Refinement: order {ref.result.order}, {cd.idx.size} -> {r1.freq_hz.size} points "
                            f"({len(ref.rounds)} rounds)")
    fd, ff = cd.freq_dense, _full_grid(cd)
    _delta_m_lines(ax, cd, design_points=False)
    ax.plot(ff, db(r0.magnitude(ff)), color=COLORS["green"], lw=1.2, ls="--",
            label=f"SDP on the design grid, worst violation {c0.worst_violation_db:.2g} dB")
    ax.plot(ff, db(r1.magnitude(ff)), color=COLORS["blue"], lw=1.4,
            label=f"after refinement, worst violation {c1.worst_violation_db:.2g} dB")
    v = c0.violating
    ax.plot(fd[v], db(cd.dm_dense[v]), ".", color=COLORS["red"], ms=3, label="violations before")
    added = np.setdiff1d(ref.design_idx, cd.idx)
    ax.plot(fd[added], db(cd.dm_dense[added]), "x", color=COLORS["purple"], ms=5, label="added points")
    _finish_bound_axes(ax, cd)
    return fig


def fig_po_order(cd: ChapterData, ax=None):
    """Nominal-model order sweep: median and max ``delta_m`` against the order of ``P_o``.

    Parameters
    ----------
    cd : ChapterData
        From :func:`hddlib.experiments.kinney.chapter_data` (its ``po_sweep``).
    ax : Axes, optional
        Axes to draw into (default: a new 6.4 x 3.6 in figure).

    Returns
    -------
    Figure
    """
    rows = np.array([r[:5] for r in cd.po_sweep], float)
    ok = np.array([r[5] for r in cd.po_sweep], bool)
    fig, ax_ = _new_axes(ax, (6.4, 3.6))
    ax_.semilogy(rows[ok, 0], rows[ok, 2], "o-", color=COLORS["blue"], label=r"median $\delta_m$")
    ax_.semilogy(rows[ok, 0], rows[ok, 3], "s--", color=COLORS["red"], label=r"max $\delta_m$")
    if not ok.all():  # fits that did not converge are not determined by the data: no values drawn
        for n in rows[~ok, 0]:
            ax_.axvspan(n - 0.4, n + 0.4, color=COLORS["grey"], alpha=0.25, lw=0)
        ax_.plot([], [], "s", color=COLORS["grey"], alpha=0.4, label="fit did not converge")
    ax_.axhline(float(np.median(cd.delta_f)), color=COLORS["grey"], ls=":",
                label=r"median $\delta_f$ of $F_{nom}$ (Eq. 9, design grid)")
    ax_.axvline(cd.po_order, color=COLORS["green"], lw=0.8)
    ax_.set_xlabel("Order of $P_o$")
    ax_.set_ylabel(r"Relative error ($\delta_m$ on the dense grid)")
    ax_.set_title("Choice of the nominal-model order")
    ax_.legend(fontsize=8)
    if ax is None:
        fig.tight_layout()
    return fig


# -------------------------------------------------------------------------------------- reproduce
def reproduce(out_dir: Path):
    """Draw and save every figure of the part; return the metrics (``hddlib.reproduce.PartResult``)
    of :func:`hddlib.experiments.kinney.metrics`."""
    from ..experiments import kinney as KE
    from ..reproduce import PartResult, save_figure
    from .diagrams import kinney_fig01

    out_dir = Path(out_dir)
    cd = KE.chapter_data()
    ids = []
    fig = kinney_fig01()
    ids.append(save_figure(fig, out_dir, "fig01"))
    ids.append(save_figure(fig2(cd), out_dir, "fig02"))
    ids.append(save_figure(fig3(KE.lp_vs_sdp()), out_dir, "fig03"))
    ids.append(save_figure(fig4(KE.robust_controller()), out_dir, "fig04"))
    ids.append(save_figure(fig5(KE.control_relevant()), out_dir, "fig05"))
    ids.append(save_figure(fig_refine(KE.refined(), cd), out_dir, "refinement"))
    ids.append(save_figure(fig_po_order(cd), out_dir, "po_order"))
    return PartResult(figures=ids, metrics=KE.metrics())
