"""Figures of Chen & Tomizuka (2016): reduced-complexity Youla parameterisation for DISO systems.

Drawing only: each function takes the results of :mod:`hddlib.experiments.chen` (which computes
and caches them) and returns the :class:`matplotlib.figure.Figure`; with ``ax`` (or ``axes``)
given it draws into the caller's axes instead of a new figure. No model or design is built here.

* :func:`fig01` - :func:`fig03` — block diagrams drawn in code (Figs. 1-3);
* :func:`fig04` (:class:`~hddlib.experiments.chen.Chapter`,
  :class:`~hddlib.experiments.chen.ModelChecks`) — the loop shape, drawn from the benchmark's
  own ``L``; :func:`fig_lhat` — ``L``, our ``Lhat`` and the printed one;
* :func:`fig05` (:class:`~hddlib.experiments.chen.PlantResponses`) — ``Pv``, ``Pm``;
  :func:`fig06` (``Chapter``) — ``P1 = Pv Nv``, ``P2 = Pm Nm`` and ``P1hat``, ``P2hat``;
  :func:`fig07` (:class:`~hddlib.experiments.chen.DecoupledSensitivity`) — ``S1o``, ``S2o``,
  ``S1o S2o`` and ``S0``;
* :func:`fig08` (three narrow bands), :func:`fig09` (two wide bands, S and open loops), both
  :class:`~hddlib.experiments.chen.BandDesign`; :func:`fig10`
  (:class:`~hddlib.experiments.chen.AudioPes`, PES spectra under audio vibration); :func:`fig11`
  (:class:`~hddlib.experiments.chen.SixBandComparison`, against peak filters);
* :func:`fig12` (:class:`~hddlib.experiments.chen.RroSimulation`, repetitive Q: PES trace and
  spectrum), :func:`fig13` (:class:`~hddlib.experiments.chen.RepetitiveFactor`,
  ``|1 - z^-m Q|``);
* :func:`fig_thm3` (:class:`~hddlib.experiments.chen.Theorem3Check`) — beyond the printed
  figures: Theorem 3 with stated weights.

:func:`reproduce` draws and saves them all, with Table I
(:func:`hddlib.experiments.chen.table1`), and returns the metrics of
:func:`hddlib.experiments.chen.metrics`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..experiments.chen import (
    F_MIN,
    NYQUIST,
    RC_ALPHA_N,
    RC_M,
    RC_N,
    THM3_KINDS,
    TS,
    AudioPes,
    BandDesign,
    Chapter,
    DecoupledSensitivity,
    ModelChecks,
    PlantResponses,
    RepetitiveFactor,
    RroSimulation,
    SixBandComparison,
    Theorem3Check,
)
from ..plotting import COLORS, ROLE, bode_axes, finish_freq_axis, mag_axes, plot_mag, plot_phase, use_style
from .diagrams import Diagram

__all__ = [
    "fig01", "fig02", "fig03", "fig04", "fig05", "fig06", "fig07", "fig_lhat", "fig08", "fig09", "fig10",
    "fig11", "fig12", "fig13", "fig_thm3", "reproduce",
]


def _hz_ticks(ax, lo, hi):
    """Plain-number ticks in Hz on a zoomed log axis (1-2-5 steps inside ``[lo, hi]``)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    t = [m * 10.0**e for e in range(0, 5) for m in (1, 1.5, 2, 3, 5, 7)]
    t = [x for x in t if lo <= x <= hi]
    ax.xaxis.set_major_locator(FixedLocator(t))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _mag_axes(ax, title: str):
    """A new magnitude figure (:func:`hddlib.plotting.mag_axes`), or the caller's ``ax`` set up
    the same way."""
    if ax is None:
        return mag_axes(title)
    ax.set_ylabel("Magnitude [dB]")
    finish_freq_axis(ax)
    ax.set_title(title)
    return ax.figure, ax


def _two_axes(axes, figsize, sharex: bool = False):
    """A new two-panel figure (house style), or the caller's pair of axes."""
    import matplotlib.pyplot as plt

    if axes is not None:
        a1, a2 = axes
        return a1.figure, (a1, a2)
    use_style()
    fig, (a1, a2) = plt.subplots(2, 1, sharex=sharex, figsize=figsize)
    return fig, (a1, a2)


def _bode_axes(axes, title: str):
    """A new Bode figure (:func:`hddlib.plotting.bode_axes`), or the caller's pair set up the same
    way (magnitude, phase)."""
    if axes is None:
        return bode_axes(title)
    am, ap = axes
    am.set_ylabel("Magnitude [dB]")
    ap.set_ylabel("Phase [deg]")
    finish_freq_axis(ap)
    am.set_xscale("log")
    am.set_xlabel("")
    am.set_title(title)
    return am.figure, (am, ap)


# ============================================================================ diagrams
def fig01():
    """Fig. 1: general DISO loop, SIDO controller ``[C1; C2]`` and plant ``[P1, P2]``."""
    d = Diagram()
    fig, ax = d.fig, d.ax
    d.junction(1.2, 2.0)
    ax.text(0.95, 2.2, "−", fontsize=12)
    d.wire([(0.2, 2.0), (1.08, 2.0)], "r = 0", (0.45, 2.05))
    d.wire([(1.32, 2.0), (2.2, 2.0)], "e", (1.75, 2.05))
    d.wire([(2.2, 2.0), (2.2, 3.0), (3.0, 3.0)])
    d.wire([(2.2, 2.0), (2.2, 1.0), (3.0, 1.0)])
    d.box(3.6, 3.0, 1.2, 0.7, "$C_1$")
    d.box(3.6, 1.0, 1.2, 0.7, "$C_2$")
    d.wire([(4.2, 3.0), (5.4, 3.0)], "$u_1$", (4.8, 3.05))
    d.wire([(4.2, 1.0), (5.4, 1.0)], "$u_2$", (4.8, 1.05))
    d.box(6.0, 3.0, 1.2, 0.7, "$P_1$ (VCM)")
    d.box(6.0, 1.0, 1.2, 0.7, "$P_2$ (MA)")
    d.junction(7.6, 2.0)
    d.wire([(6.6, 3.0), (7.6, 3.0), (7.6, 2.12)])
    d.wire([(6.6, 1.0), (7.6, 1.0), (7.6, 1.88)])
    d.junction(8.3, 2.0)
    d.wire([(8.3, 3.0), (8.3, 2.12)], "d", (8.45, 2.7))
    d.wire([(7.72, 2.0), (8.18, 2.0)])
    d.wire([(8.42, 2.0), (9.6, 2.0)], "y", (9.2, 2.05))
    d.wire([(8.9, 2.0), (8.9, 0.25), (1.2, 0.25), (1.2, 1.88)])
    ax.text(3.6, 3.7, "SIDO controller C", ha="center", fontsize=9)
    ax.text(6.0, 3.7, "DISO plant P", ha="center", fontsize=9)
    ax.set_title("Fig. 1: DISO feedback loop (drawn after Chen & Tomizuka)")
    return fig


def fig02():
    """Fig. 2: the SISO viewpoint, fictitious plant ``L = P1 C1 + P2 C2`` with unit feedback."""
    d = Diagram(h=2.4, ylim=(0, 3))
    fig, ax = d.fig, d.ax
    d.junction(1.5, 1.7)
    ax.text(1.25, 1.9, "−", fontsize=12)
    d.wire([(0.3, 1.7), (1.38, 1.7)], "r = 0", (0.7, 1.75))
    d.box(3.0, 1.7, 1.0, 0.7, "1")
    d.wire([(1.62, 1.7), (2.5, 1.7)], "e", (2.0, 1.75))
    d.box(5.5, 1.7, 2.6, 0.8, "$L = P_1C_1 + P_2C_2$")
    d.wire([(3.5, 1.7), (4.2, 1.7)])
    d.wire([(6.8, 1.7), (9.0, 1.7)], "y", (8.2, 1.75))
    d.wire([(8.5, 1.7), (8.5, 0.5), (1.5, 0.5), (1.5, 1.58)])
    ax.set_title("Fig. 2: SISO viewpoint of the DISO loop (identity controller)")
    return fig


def fig03():
    """Fig. 3: the add-on Youla box around the identity controller: ``u = e + Q (D e + N u)``."""
    d = Diagram(h=3.6, ylim=(0, 4.4))
    fig, ax = d.fig, d.ax
    d.junction(1.0, 3.2)
    ax.text(0.75, 3.4, "−", fontsize=12)
    d.wire([(0.1, 3.2), (0.88, 3.2)], "r = 0", (0.4, 3.25))
    d.wire([(1.12, 3.2), (3.88, 3.2)], "e", (1.6, 3.25))
    d.junction(4.0, 3.2)
    d.wire([(4.12, 3.2), (7.2, 3.2)], "u", (6.3, 3.25))
    d.box(8.0, 3.2, 1.6, 0.7, "$[C_1; C_2]$,\n$[P_1, P_2]$")
    d.wire([(8.8, 3.2), (9.8, 3.2)], "y", (9.4, 3.25))
    d.wire([(9.5, 3.2), (9.5, 0.15), (1.0, 0.15), (1.0, 3.08)])
    d.box(2.5, 1.9, 1.0, 0.6, "$D$")
    d.box(5.6, 1.9, 1.0, 0.6, "$N$")
    d.wire([(2.0, 3.2), (2.0, 2.5), (2.5, 2.5), (2.5, 2.2)])
    d.wire([(6.8, 3.2), (6.8, 2.5), (5.6, 2.5), (5.6, 2.2)])
    d.junction(4.0, 1.0)
    d.wire([(2.5, 1.6), (2.5, 1.0), (3.88, 1.0)])
    d.wire([(5.6, 1.6), (5.6, 1.0), (4.12, 1.0)])
    d.box(4.0, 2.05, 0.8, 0.55, "$Q$")
    d.wire([(4.0, 1.12), (4.0, 1.77)])
    d.wire([(4.0, 2.33), (4.0, 3.08)])
    import matplotlib.patches as mp

    ax.add_patch(mp.Rectangle((1.7, 0.55), 5.5, 2.95, fill=False, ls="--", lw=1.0, ec=COLORS["blue"]))
    ax.text(6.9, 0.65, "add-on, on/off", color=COLORS["blue"], fontsize=9, ha="right")
    ax.set_title("Fig. 3: reduced-complexity Youla add-on, C~ = (1 + DQ)/(1 − NQ) (Eq. 8)")
    return fig


def fig04(ch: Chapter, checks: ModelChecks, ax=None):
    """Fig. 4: general loop shape; drawn from the benchmark's own ``|L|`` with its regions marked.

    Parameters
    ----------
    ch : Chapter
        From :func:`hddlib.experiments.chen.chapter` (``f`` and ``R["L"]``).
    checks : ModelChecks
        From :func:`hddlib.experiments.chen.model_checks` (the crossover).
    ax : Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    Figure
    """
    fig, ax = _mag_axes(ax, "Fig. 4: loop shape |L| of the baseline design (benchmark)")
    plot_mag(ax, ch.f, ch.R["L"], role="design", label="|L| = |P1 C1 + P2 C2|")
    ax.axhline(0, color="black", lw=0.8)
    fx = checks.crossover_hz
    ax.axvline(fx, color=COLORS["grey"], ls=":", lw=1)
    ax.text(30, 25, "high gain:\ndisturbance rejection", fontsize=9)
    ax.text(fx * 1.1, 10, f"crossover\n≈ {fx:.0f} Hz", fontsize=9)
    ax.text(3900, 30, "roll-off:\nrobustness", fontsize=9)
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-20, 55)
    ax.legend(loc="lower left")
    return fig


def fig_lhat(ch: Chapter, axes=None):
    """Beyond the printed figures: ``|L|`` (22 states), our balanced truncation ``Lhat`` (4 states)
    and the printed ``Lhat = z^-1 Lm`` (top), and their relative errors ``|Lhat/L - 1|`` (bottom).

    Parameters
    ----------
    ch : Chapter
        From :func:`hddlib.experiments.chen.chapter`.
    axes : pair of Axes, optional
        Top and bottom axes to draw into (default: a new 7 x 5.6 in figure).

    Returns
    -------
    Figure
    """
    R = ch.R
    fig, (a1, a2) = _two_axes(axes, (7.0, 5.6), sharex=True)
    plot_mag(a1, ch.f, R["L"], role="true", lw=2.0, label=f"L ({ch.bench.L.nstates} states)")
    plot_mag(a1, ch.f, R["Lhat_bt"], role="design", ls="--", label="L̂, balanced truncation (4 states)")
    plot_mag(a1, ch.f, R["Lhat"], role="paper", label="L̂ printed (z⁻¹ Lm)")
    a1.set_ylabel("Magnitude [dB]")
    a1.legend(loc="lower left")
    a1.set_title("Nominal loop L̂ for the inverse factorisation (Eqs. 12-13)")
    plot_mag(a2, ch.f, R["Lhat_bt"] / R["L"] - 1, role="design", label="|L̂/L − 1|, balanced truncation")
    plot_mag(a2, ch.f, R["Lhat"] / R["L"] - 1, role="paper", label="|L̂/L − 1|, printed")
    a2.set_ylabel("Relative error [dB]")
    a2.set_ylim(-60, 10)
    a2.legend(loc="upper left")
    finish_freq_axis(a2, F_MIN, NYQUIST)
    a1.set_xscale("log")
    return fig


# ============================================================================ Figs. 5-7
def fig05(pr: PlantResponses, show_matched: bool = True, axes=None):
    """Fig. 5: continuous plant responses ``Pv(s)``, ``Pm(s)`` as printed (and ``Pv`` scaled by the
    VCM gain factor of :func:`hddlib.experiments.chen.model_checks`).

    Parameters
    ----------
    pr : PlantResponses
        From :func:`hddlib.experiments.chen.plant_responses`.
    show_matched : bool
        Draw the gain-matched ``Pv`` too.
    axes : pair of Axes, optional
        Magnitude and phase axes to draw into (default: a new Bode figure).

    Returns
    -------
    Figure
    """
    f = pr.f
    fig, (am, ap) = _bode_axes(axes, "Fig. 5: plant frequency responses (continuous)")
    plot_mag(am, f, pr.Pv_printed, role="true", label="Pv as printed")
    plot_phase(ap, f, pr.Pv_printed, role="true")
    if show_matched:
        plot_mag(am, f, pr.Pv_matched, role="design", label=f"Pv × {pr.vcm_gain_scale:.3g} (matched to P̂1)")
        plot_phase(ap, f, pr.Pv_matched, role="design", ls="--")
    plot_mag(am, f, pr.Pm, role="nominal", label="Pm")
    plot_phase(ap, f, pr.Pm, role="nominal")
    am.legend(loc="lower left")
    finish_freq_axis(ap, F_MIN, NYQUIST)
    return fig


def fig06(ch: Chapter, axes=None):
    """Fig. 6: notch-compensated plants ``P1 = Pv Nv`` (matched gain), ``P2 = Pm Nm`` and the
    printed nominal models ``P1hat``, ``P2hat``.

    Parameters
    ----------
    ch : Chapter
        From :func:`hddlib.experiments.chen.chapter`.
    axes : pair of Axes, optional
        Magnitude and phase axes to draw into (default: a new Bode figure).

    Returns
    -------
    Figure
    """
    f, R = ch.f, ch.R
    fig, (am, ap) = _bode_axes(axes, "Fig. 6: P1, P2 and their nominal models")
    plot_mag(am, f, R["P1"], role="true", label="P1 = Pv Nv (VCM gain matched)")
    plot_mag(am, f, R["P1hat"], role="nominal", ls="--", label="P̂1 (printed)")
    plot_mag(am, f, R["P2"], color=COLORS["blue"], label="P2 = Pm Nm")
    plot_mag(am, f, R["P2hat"], color=COLORS["orange"], ls="--", label="P̂2 = 0.3675 z⁻¹ (printed)")
    plot_phase(ap, f, R["P1"], role="true")
    plot_phase(ap, f, R["P1hat"], role="nominal", ls="--")
    plot_phase(ap, f, R["P2"], color=COLORS["blue"])
    plot_phase(ap, f, R["P2hat"], color=COLORS["orange"], ls="--")
    am.legend(loc="lower left")
    finish_freq_axis(ap, F_MIN, NYQUIST)
    return fig


def fig07(ds: DecoupledSensitivity, ax=None):
    """Fig. 7: decoupled sensitivities ``S1o = 1/(1+P1 Cv)``, ``S2o = 1/(1+P2 C2)``, their product
    and the true ``S0 = 1/(1+L)``, for the gain errors of ``ds``.

    Parameters
    ----------
    ds : DecoupledSensitivity
        From :func:`hddlib.experiments.chen.decoupled_sensitivity`.
    ax : Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    Figure
    """
    f, S1, S2 = ds.f, ds.S1o, ds.S2o
    fig, ax = _mag_axes(ax, "Fig. 7: decoupled-sensitivity design")
    plot_mag(ax, f, S1, color=COLORS["blue"], label="S1o = 1/(1 + P1 Cv)")
    plot_mag(ax, f, S2, color=COLORS["green"], label="S2o = 1/(1 + P2 C2)")
    plot_mag(ax, f, S1 * S2, role="baseline", label="S1o S2o")
    plot_mag(ax, f, ds.S0, role="nominal", lw=1.0, label="S0 = 1/(1 + L)")
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-80, 20)
    ax.legend(loc="lower right")
    return fig


# ============================================================================ band designs
def _sens_plot(title, c, centres, zoom, axes=None):
    """Two panels: the whole band (1 Hz to Nyquist) on top, the band region ``zoom`` below."""
    new = axes is None
    fig, axes = _two_axes(axes, (7.0, 6.4))
    for ax, (lo, hi) in zip(axes, ((F_MIN, NYQUIST), zoom)):
        plot_mag(ax, c.f, c.S0, role="baseline", label="S0 (baseline)")
        plot_mag(ax, c.f, c.S, role="design", label="S with add-on (true L)")
        plot_mag(ax, c.f, c.S_eq14, role="paper", lw=1.0, label="S0 (1 − z⁻¹Q), Eq. 14")
        for x in centres:
            ax.axvline(x, color=COLORS["grey"], lw=0.6, ls=":")
        finish_freq_axis(ax, lo, hi)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_ylim(-80, 20)
    _hz_ticks(axes[1], *zoom)
    axes[0].set_title(title)
    axes[0].text(0.01, 0.04, "whole band, 1 Hz to Nyquist", transform=axes[0].transAxes, fontsize=8)
    axes[1].legend(loc="lower right")
    if new:
        fig.tight_layout()
    return fig


def fig08(bd: BandDesign, axes=None):
    """Fig. 8: sensitivity with ``n = 3`` narrow bands (Eq. 21): whole band and a zoom.

    Parameters
    ----------
    bd : BandDesign
        From :func:`hddlib.experiments.chen.narrow_bands`.
    axes : pair of Axes, optional
        Top and bottom axes to draw into (default: a new 7 x 6.4 in figure).

    Returns
    -------
    Figure
    """
    centres = bd.centres
    lo, hi = 0.5 * min(centres), 2.0 * max(centres)
    return _sens_plot(f"Fig. 8: {len(centres)} narrow bands, α = {bd.alpha:g}", bd.curves, centres, (lo, hi), axes)


def fig09(bd: BandDesign, axes=None):
    """Fig. 9: two wide bands: (top) ``S0`` and ``S``; (bottom) open loops ``L`` and ``L C~``.

    Parameters
    ----------
    bd : BandDesign
        From :func:`hddlib.experiments.chen.wide_bands`.
    axes : pair of Axes, optional
        Top and bottom axes to draw into (default: a new 7 x 6 in figure).

    Returns
    -------
    Figure
    """
    c, centres = bd.curves, bd.centres
    fig, (a1, a2) = _two_axes(axes, (7.0, 6.0), sharex=True)
    for a in (a1, a2):
        a.set_ylabel("Magnitude [dB]")
        for x in centres:
            a.axvline(x, color=COLORS["grey"], lw=0.6, ls=":")
    plot_mag(a1, c.f, c.S0, role="baseline", label="S0")
    plot_mag(a1, c.f, c.S, role="design", label="S (add-on, true L)")
    a1.set_ylim(-60, 20)
    a1.legend(loc="lower right")
    a1.set_title(f"Fig. 9: two wide bands at {', '.join(f'{x:g}' for x in centres)} Hz, α = {bd.alpha:g}")
    plot_mag(a2, c.f, c.L, role="baseline", label="L")
    plot_mag(a2, c.f, c.LC, role="design", label="L C~ (with add-on)")
    a2.set_ylim(-40, 80)
    a2.legend(loc="lower left")
    finish_freq_axis(a2, F_MIN, NYQUIST)
    a1.set_xscale("log")
    return fig


# ============================================================================ audio PES (Fig. 10)
def fig10(ap: AudioPes, ax=None):
    """Fig. 10: PES spectra under the simulated audio vibration with and without the add-on
    (Welch spectra of the time-domain records, and the analytic ``|S|^2 Phi``).

    Parameters
    ----------
    ap : AudioPes
        From :func:`hddlib.experiments.chen.audio_pes`.
    ax : Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    Figure
    """
    an = ap.analytic
    f0, p0, p1 = ap.welch_f, ap.welch_base, ap.welch_addon
    fig, ax = _mag_axes(ax, "Fig. 10: PES spectra under audio vibration")
    ax.set_ylabel("PSD [dB re nm²/Hz]")
    k0 = f0 > 0
    ax.plot(f0[k0], 10 * np.log10(p0[k0]), **{**ROLE["baseline"], "lw": 0.8},
            label=f"baseline, 3σ = {ap.three_sigma_base:.3g} nm")
    ax.plot(f0[k0], 10 * np.log10(p1[k0]), **{**ROLE["design"], "lw": 0.8},
            label=f"with add-on, 3σ = {ap.three_sigma_addon:.3g} nm")
    ax.plot(an.f, 10 * np.log10(an.psd_base), color="black", lw=0.6, ls=":", label="|S0|² Φ (analytic)")
    ax.plot(an.f, 10 * np.log10(an.psd_addon), color=COLORS["red"], lw=0.6, ls=":", label="|S|² Φ (analytic)")
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-90, -10)
    ax.legend(loc="lower left")
    return fig


# ============================================================================ Fig. 11
def fig11(sb: SixBandComparison, axes=None):
    """Fig. 11: six wide bands, Youla add-on against six peak filters in the VCM path.

    Three designs: the full-depth band ``Q`` of Eq. 21, the same ``Q`` scaled to the peak filters'
    depth, and the peak filters. Top: the whole band; bottom: the band region, with the gap
    between the two band groups shaded.

    Parameters
    ----------
    sb : SixBandComparison
        From :func:`hddlib.experiments.chen.six_bands`.
    axes : pair of Axes, optional
        Top and bottom axes to draw into (default: a new 7 x 6.4 in figure).

    Returns
    -------
    Figure
    """
    gl, gh = sb.gap_hz
    new = axes is None
    fig, axes = _two_axes(axes, (7.0, 6.4))
    for ax, (x0, x1) in zip(axes, ((F_MIN, NYQUIST), (500.0, 4000.0))):
        plot_mag(ax, sb.f, sb.S0, role="baseline", label="baseline S0")
        plot_mag(ax, sb.f, sb.S_youla, role="design", lw=1.2, label=f"Youla, full depth (α = {sb.alpha:g})")
        plot_mag(ax, sb.f, sb.S_youla_matched, color=COLORS["green"], lw=1.4,
                 label=f"Youla, k = {sb.gain_matched:.3g}: depth {sb.depth_db:g} dB")
        lab = f"peak filters, depth {sb.depth_db:g} dB" + ("" if sb.rho_peak < 1 else " (UNSTABLE)")
        plot_mag(ax, sb.f_peak, sb.S_peak, role="nominal", lw=1.1, label=lab)
        for x in sb.centres:
            ax.axvline(x, color=COLORS["grey"], lw=0.6, ls=":")
        ax.axvspan(gl, gh, color=COLORS["gold"], alpha=0.12, lw=0)
        finish_freq_axis(ax, x0, x1)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_ylim(-60, 20)
    _hz_ticks(axes[1], 500.0, 4000.0)
    axes[0].set_title("Fig. 11: Youla add-on vs peak filters (six bands)")
    axes[0].text(0.01, 0.04, "whole band, 1 Hz to Nyquist", transform=axes[0].transAxes, fontsize=8)
    axes[1].text(gl * 1.02, 13, "gap between\nthe groups", fontsize=8)
    axes[1].legend(loc="lower right", fontsize=8)
    if new:
        fig.tight_layout()
    return fig


# ============================================================================ repetitive (Figs. 12-13)
def fig12(sim: RroSimulation, n_show_rev: int = 5, axes=None):
    """Fig. 12: PES time trace (top, the last ``n_show_rev`` revolutions) and its FFT amplitude
    spectrum over the evaluated revolutions (bottom), with and without the repetitive add-on.

    Parameters
    ----------
    sim : RroSimulation
        From :func:`hddlib.experiments.chen.simulate_rro`.
    n_show_rev : int
        Revolutions of the time trace.
    axes : pair of Axes, optional
        Top and bottom axes to draw into (default: a new 7 x 6 in figure).

    Returns
    -------
    Figure
    """
    ev = sim.eval_slice
    fig, (a1, a2) = _two_axes(axes, (7.0, 6.0))
    pb, pa = sim.pes_base[ev], sim.pes_addon[ev]
    k = n_show_rev * RC_N
    t = np.arange(k) * TS * 1e3
    a1.plot(t, pb[-k:], **{**ROLE["baseline"], "lw": 0.7}, label=f"baseline, 3σ = {sim.three_sigma_base:.3g} nm")
    a1.plot(t, pa[-k:], **{**ROLE["design"], "lw": 0.7}, label=f"with repetitive Q, 3σ = {sim.three_sigma_addon:.3g} nm")
    a1.set_xlabel(f"Time [ms] (last {n_show_rev} revolutions)")
    a1.set_ylabel("PES [nm]")
    a1.legend(loc="upper right")
    a1.set_title(f"Fig. 12: repeatable-runout rejection ($N$ = {RC_N}, $m$ = {RC_M}, "
                 f"$\\alpha^N$ = {RC_ALPHA_N:g})")
    a2.plot(sim.fft_hz, sim.fft_base, **{**ROLE["baseline"], "lw": 0.7}, label="baseline")
    a2.plot(sim.fft_hz, sim.fft_addon, **{**ROLE["design"], "lw": 0.7}, label="with repetitive Q")
    a2.set_ylabel("FFT amplitude [nm]")
    a2.set_xscale("log")
    a2.set_xlabel("Frequency [Hz]")
    a2.set_xlim(F_MIN, NYQUIST)
    a2.legend(loc="upper right")
    return fig


def fig13(rf: RepetitiveFactor, ax=None):
    """Fig. 13: magnitude of ``1 - z^-m Q`` for the repetitive ``Q``.

    Parameters
    ----------
    rf : RepetitiveFactor
        From :func:`hddlib.experiments.chen.repetitive_factor`.
    ax : Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    Figure
    """
    c = rf.curves
    fig, ax = _mag_axes(ax, f"Fig. 13: $|1 - z^{{-{rf.m}}}Q|$ ($N$ = {rf.N}, $\\alpha^N$ = {rf.alpha_N:g})")
    plot_mag(ax, c.f, c.one_minus_NQ, role="design", lw=0.8)
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-60, 10)
    return fig


# ============================================================================ Theorem 3
def fig_thm3(tc: Theorem3Check, ax=None):
    """Robust stability (Theorem 3, Eq. 18) of the baseline and add-on loops with weights W1, W2:
    the index on the log lines, its whole-circle peaks (circles) and the weights.

    Parameters
    ----------
    tc : Theorem3Check
        From :func:`hddlib.experiments.chen.theorem3_check`.
    ax : Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    Figure
    """
    c, scale = tc.curves, tc.scale
    eb, ea = tc.exact_base, tc.exact_addon
    fig, ax = _mag_axes(ax, f"Theorem 3: {THM3_KINDS[tc.Q_kind]}, weights × {scale:g}")
    plot_mag(ax, c.f, c.base, role="baseline",
             label=f"index, baseline: peak {tc.max_base_exact:.3g}")
    plot_mag(ax, c.f, c.addon, role="design",
             label=f"index, with add-on: peak {tc.max_addon_exact:.3g} "
                   f"(on the lines {c.max_addon:.3g})")
    for e, role in ((eb, "baseline"), (ea, "design")):
        ax.plot([e.freq_hz], [20 * np.log10(scale * e.value)], "o", mfc="none", ms=7,
                color=ROLE[role].get("color", "black"))
    plot_mag(ax, c.f, c.W1, role="weight", label="|W1| (VCM)")
    plot_mag(ax, c.f, c.W2, role="weight", color=COLORS["purple"], label="|W2| (MA)")
    ax.axhline(0, color="black", lw=0.8)
    ax.text(1.5, 2, "robustly stable below 0 dB (index < 1)", fontsize=8)
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-60, 20)
    ax.legend(loc="lower right", fontsize=8)
    return fig


# ============================================================================ reproduce
def reproduce(out_dir: Path):
    """Draw and save every figure of the chapter and Table I; return the metrics
    (``hddlib.reproduce.PartResult``) of :func:`hddlib.experiments.chen.metrics`."""
    from ..experiments import chen as CE
    from ..reproduce import PartResult, save_figure, save_table

    out_dir = Path(out_dir)
    ch = CE.chapter()
    figs = []
    for fid, fig in (("fig01", fig01()), ("fig02", fig02()), ("fig03", fig03())):
        figs.append(save_figure(fig, out_dir, fid))
    figs.append(save_figure(fig04(ch, CE.model_checks()), out_dir, "fig04"))
    figs.append(save_figure(fig05(CE.plant_responses()), out_dir, "fig05"))
    figs.append(save_figure(fig06(ch), out_dir, "fig06"))
    figs.append(save_figure(fig07(CE.decoupled_sensitivity()), out_dir, "fig07"))
    figs.append(save_figure(fig_lhat(ch), out_dir, "lhat"))
    figs.append(save_figure(fig08(CE.narrow_bands()), out_dir, "fig08"))
    figs.append(save_figure(fig09(CE.wide_bands()), out_dir, "fig09"))
    figs.append(save_figure(fig10(CE.audio_pes()), out_dir, "fig10"))
    figs.append(save_figure(fig11(CE.six_bands()), out_dir, "fig11"))
    figs.append(save_figure(fig12(CE.simulate_rro()), out_dir, "fig12"))
    figs.append(save_figure(fig13(CE.repetitive_factor()), out_dir, "fig13"))
    t1 = CE.table1()
    figs.append(save_table(t1.header, t1.rows, out_dir, "table1", title="Table I: normalised 3σ of the PES"))
    figs.append(save_figure(fig_thm3(CE.theorem3_check()), out_dir, "thm3"))
    return PartResult(figures=figs, metrics=CE.metrics())
