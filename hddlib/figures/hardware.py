"""Figures of the chapter "The simulated drive" (book/hardware/simulated_drive.ipynb).

Drawing only: each function takes a result of :mod:`hddlib.experiments.hardware` (which computes
and caches it) and returns the :class:`matplotlib.figure.Figure`. No model, rig or simulation runs
here.

* :func:`fig_actuators` (:class:`~hddlib.experiments.hardware.Actuators`) — the IEEJ benchmark VCM
  and PZT (continuous and ZOH at 50.4 kHz);
* :func:`fig_chen_fig05` (:class:`~hddlib.experiments.hardware.ChenFig05`) — Fig. 5 of Chen &
  Tomizuka: the printed VCM and MA models;
* :func:`fig_population` (:class:`~hddlib.experiments.hardware.Population`) — product variability:
  5 VCM + 5 PZT sets (Bagherieh chapter) and the 36 PZT suspensions (Kinney chapter);
* :func:`fig_disturbances` (:class:`~hddlib.experiments.hardware.DisturbanceSpectra`) — disturbance
  spectra and, on top, Welch spectra of their time series;
* :func:`fig_frf_measured` (:class:`~hddlib.experiments.hardware.FRFComparison`) — rig
  measurements (1 and 16 averages) against the true responses, with coherence and relative error;
* :func:`fig_baseline_loop` (:class:`~hddlib.experiments.hardware.BaselineLoop`) — sensitivities
  and open loop of the baseline controller;
* :func:`fig_pes` (:class:`~hddlib.experiments.hardware.PESSpectra`) — PES time trace and spectrum
  of the baseline loop under the IEEJ disturbances.

:func:`reproduce` draws and saves them all and returns the metrics of
:func:`hddlib.experiments.hardware.metrics`.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..experiments.hardware import (
    Actuators,
    BaselineLoop,
    ChenFig05,
    DisturbanceSpectra,
    FRFComparison,
    PESSpectra,
    Population,
)
from ..frequency import db
from ..plotting import COLORS, finish_freq_axis, plot_mag, plot_phase, use_style

__all__ = ["fig_actuators", "fig_chen_fig05", "fig_population", "fig_disturbances", "fig_frf_measured",
           "fig_baseline_loop", "fig_pes", "reproduce"]

#: Colour of each disturbance of :class:`~hddlib.experiments.hardware.DisturbanceSpectra`.
DISTURBANCE_COLORS = {
    "fan-induced vibration (IEEJ)": COLORS["blue"],
    "audio vibration": COLORS["orange"],
    "run-out R (Bagherieh shape)": COLORS["purple"],
    "sensor noise (NSS rule)": COLORS["green"],
    "measurement noise N (Bagherieh shape)": COLORS["cyan"],
    "rotational vibration (IEEJ)": COLORS["red"],
}


def fig_actuators(act: Actuators):
    """IEEJ benchmark actuators (room temperature, case 2): continuous model and its ZOH
    discretisation at Ts = 1/(120*420) s, magnitude and phase, up to the 25.2 kHz Nyquist
    frequency. Above Nyquist modes fold back: the ZOH PZT shows images of its 40-46 kHz modes."""
    use_style()
    fig, axes = plt.subplots(2, 2, sharex=True, figsize=(6.8, 5.8), gridspec_kw={"height_ratios": [3, 2]})
    fc, f = act.f_c, act.f
    for col, (name, c, d) in enumerate([("VCM", act.vcm_c, act.vcm_d), ("PZT", act.pzt_c, act.pzt_d)]):
        am, ap = axes[0, col], axes[1, col]
        plot_mag(am, fc, c, role="true", label="continuous model")
        plot_mag(am, f, d, role="design", label="ZOH at 50.4 kHz")
        plot_phase(ap, fc, c, role="true", unwrap=False)
        plot_phase(ap, f, d, role="design", unwrap=False)
        for a in (am, ap):
            a.axvline(0.5 / act.Ts, color=COLORS["grey"], ls=":", lw=0.8)
            finish_freq_axis(a, 10.0, 60000.0)
        am.set_xlabel("")
        am.set_title(f"IEEJ {name}" + (" [nm per input unit]" if name == "VCM" else " [nm per nm]"))
        am.set_ylabel("Magnitude [dB]" if col == 0 else "")
        ap.set_ylabel("Phase [deg]" if col == 0 else "")
        ap.set_yticks([-180, -90, 0, 90, 180])
    axes[0, 0].legend(loc="lower left")
    axes[0, 1].text(0.5 / act.Ts, 0.05, " Nyquist", transform=axes[0, 1].get_xaxis_transform(), fontsize=8)
    fig.tight_layout()
    return fig


def fig_chen_fig05(chen: ChenFig05):
    """Fig. 5 of Chen & Tomizuka: magnitude responses of the printed VCM ``Pv(s)`` and micro-actuator
    ``Pm(s)`` (continuous), with their ZOH discretisation at the printed Ts = 0.04 ms (Nyquist
    12.5 kHz). ``Pv`` is drawn with its printed gain (see the chapter's note)."""
    use_style()
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(6.8, 5.6))
    for ax, (name, c, d) in zip(axes, [("VCM $P_v$", chen.Pv, chen.Pv_d), ("micro-actuator $P_m$", chen.Pm, chen.Pm_d)]):
        plot_mag(ax, chen.f_c, c, role="true", label="continuous (printed)")
        plot_mag(ax, chen.f_d, d, role="design", label="ZOH, $T_s$ = 0.04 ms")
        ax.axvline(0.5 / chen.Ts, color=COLORS["grey"], ls=":", lw=0.8)
        finish_freq_axis(ax, 10.0, 20000.0)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(name)
    axes[0].set_xlabel("")
    axes[1].legend(loc="lower left")
    fig.tight_layout()
    return fig


def fig_population(pop: Population):
    """Product variability: 5 VCM and 5 PZT units (ZOH, IEEJ rate) around the nominal model and,
    when ``pop`` holds them, the 36 PZT suspensions (4 arms × 9, continuous rig models) coloured by
    E-block arm."""
    with_suspensions = pop.susp is not None
    f = pop.f
    use_style()
    if with_suspensions:  # the two unit sets side by side, the suspensions below across the width
        fig = plt.figure(figsize=(6.8, 6.4))
        gs = fig.add_gridspec(2, 2)
        axes = [fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, :])]
    else:
        fig, axes = plt.subplots(1, 2, figsize=(6.8, 3.4))
    for ax, units, nominal, title in [(axes[0], pop.vcm, pop.vcm_nominal, "5 VCMs (ZOH)"),
                                      (axes[1], pop.pzt, pop.pzt_nominal, "5 PZTs (ZOH)")]:
        plot_mag(ax, f, units, role="population", label="units")
        plot_mag(ax, f, nominal, role="nominal", lw=1.0, label="nominal")
        finish_freq_axis(ax, 100.0, 0.5 / pop.Ts)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(title)
    axes[1].set_ylim(-40, 30)
    axes[0].legend(loc="lower left")
    if with_suspensions:
        fs, H, k = pop.f_susp, pop.susp, pop.n_per_arm
        ax = axes[2]
        cols = [COLORS["blue"], COLORS["red"], COLORS["green"], COLORS["orange"]]
        for arm in range(pop.n_arms):
            plot_mag(ax, fs, H[k * arm:k * arm + k], color=cols[arm], lw=0.6, alpha=0.6, label=f"arm {arm + 1}")
        finish_freq_axis(ax, 100.0, 49000.0)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(f"{H.shape[0]} PZT suspensions on the LDV rig")
        ax.legend(loc="lower left", fontsize=8, ncol=2)
    fig.tight_layout()
    return fig


def fig_disturbances(dist: DisturbanceSpectra):
    """Disturbance spectra (one-sided PSD, dB re 1 nm²/Hz) with the Welch spectra of seeded time
    series drawn from each (thin lines): at the head — IEEJ fan-induced vibration, IEEJ-like RRO
    (a line spectrum: dots = each harmonic's power divided by the 12.3 Hz Welch bin), audio vibration,
    Bagherieh-shaped run-out R; at the sensor — NSS-rule sensor noise and Bagherieh-shaped N; at
    the VCM input — IEEJ rotational vibration (benchmark input units²/Hz)."""
    use_style()
    fig, axes = plt.subplots(2, 1, figsize=(6.8, 7.6), gridspec_kw={"height_ratios": [2.2, 1]})
    for name, psd in dist.psd.items():
        col = DISTURBANCE_COLORS[name]
        fw, pw = dist.welch[name]
        ax = axes[1 if name in dist.at_vcm_input else 0]
        ax.plot(fw[1:], 10 * np.log10(pw[1:]), color=col, lw=0.5, alpha=0.45)
        ax.plot(dist.f, 10 * np.log10(psd), color=col, lw=1.4, label=name)
    df_w = dist.welch_bin_hz
    axes[0].plot(dist.rro_f, 10 * np.log10(dist.rro_power), ls="none", marker=".", ms=2.5,
                 color=COLORS["grey"], label=f"RRO lines (IEEJ-like), power per {df_w:.3g} Hz")
    axes[0].set_ylim(-90, 30)
    axes[0].set_title("at the head and at the sensor [nm²/Hz]")
    axes[1].set_title("at the VCM input [unit²/Hz]")
    axes[1].set_ylim(-260, -180)
    for ax in axes:
        finish_freq_axis(ax, 10.0, 0.5 / dist.Ts)
        ax.set_ylabel("PSD [dB]")
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def fig_frf_measured(cmp: FRFComparison, coherence: bool = True):
    """Rig measurements against the true ZOH responses: magnitude (top), coherence (middle),
    relative error |Ĝ/G - 1| (bottom) for the VCM (closed loop) and the PZT (open loop), one curve
    per number of averages of ``cmp``; noise = fan vibration + sensor noise. ``coherence=False``
    draws the lighter widget version (magnitude and error only, fixed margins)."""
    f_true = cmp.f_true
    styles = [dict(color=COLORS["orange"], lw=0.9, alpha=0.9), dict(color=COLORS["blue"], lw=1.1)]
    use_style()
    if coherence:
        fig, axes = plt.subplots(3, 2, sharex=True, figsize=(6.8, 7.4),
                                 gridspec_kw={"height_ratios": [3, 1.4, 1.8]})
    else:  # the lighter widget version: magnitude and error only
        fig, ax2 = plt.subplots(2, 2, sharex=True, figsize=(6.8, 5.2), gridspec_kw={"height_ratios": [3, 1.8]})
        axes = np.array([ax2[0], [None, None], ax2[1]], dtype=object)
    for col, (key, true) in enumerate((("vcm", cmp.vcm_true), ("pzt", cmp.pzt_true))):
        ax = axes[0, col]
        plot_mag(ax, f_true, true, role="true", lw=1.6, label="true (ZOH model)")
        for i, n in enumerate(cmp.n_avgs):
            m = cmp.measurements[n]
            frf = m.vcm if key == "vcm" else m.pzt
            err = m.errors.vcm if key == "vcm" else m.errors.pzt
            st = styles[min(i, 1)]
            plot_mag(ax, frf.freq_hz, frf.response, label=f"measured, {n} avg.", **st)
            if coherence:
                axes[1, col].plot(frf.freq_hz, frf.coherence, **st)
            axes[2, col].plot(frf.freq_hz, db(err), **st)
        ax.set_title("VCM, closed loop (in-drive)" if key == "vcm" else "PZT, open loop")
        ax.set_ylabel("Magnitude [dB]")
        if coherence:
            axes[1, col].set_ylabel("Coherence")
            axes[1, col].set_ylim(0, 1.05)
        axes[2, col].set_ylabel("|Ĝ/G - 1| [dB]")
        axes[2, col].set_ylim(-80, 20)
        col_axes = [a for a in axes[:, col] if a is not None]
        for a in col_axes:
            finish_freq_axis(a, 10.0, 20000.0)
        for a in col_axes[:-1]:
            a.set_xlabel("")
    axes[0, 1].set_ylim(-30, 25)
    axes[0, 0].legend(loc="lower left", fontsize=8)
    if coherence:
        fig.tight_layout()
    else:  # fixed margins: tight_layout costs more than the drawing itself in a widget callback
        fig.subplots_adjust(left=0.11, right=0.98, top=0.94, bottom=0.1, hspace=0.12, wspace=0.34)
    return fig


def fig_baseline_loop(loop: BaselineLoop):
    """Baseline controller on the nominal IEEJ plant, 1 Hz to Nyquist: dual-stage sensitivity |S|
    and the decoupled factors |S_v| (VCM loop alone, the single-stage loop) and |S_m| (PZT loop
    alone), the fan-mode frequencies marked; and the dual-stage open loop |L| = |1/S - 1|."""
    f = loop.f
    use_style()
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(6.8, 6.6))
    ax = axes[0]
    plot_mag(ax, f, loop.Sv, role="baseline", label="$S_v$ (VCM loop alone)")
    plot_mag(ax, f, loop.Sm, role="weight", label="$S_m$ (PZT loop alone)")
    plot_mag(ax, f, loop.S, role="design", label="$S$ dual stage")
    for fk in loop.fan_modes_hz:
        ax.axvline(fk, color=COLORS["grey"], ls=":", lw=0.7)
    ax.axhline(0, color=COLORS["grey"], lw=0.6)
    ax.set_ylim(-80, 15)
    ax.set_title("sensitivity (dotted: strongest fan modes)")
    ax.legend(loc="lower right", fontsize=8)
    ax = axes[1]
    plot_mag(ax, f, loop.L, role="design", label="dual-stage open loop $L = 1/S - 1$")
    plot_mag(ax, f, loop.vcm_path, role="baseline", label="VCM path")
    plot_mag(ax, f, loop.pzt_path, role="weight", label="PZT path")
    ax.axhline(0, color=COLORS["grey"], lw=0.6)
    ax.set_ylim(-60, 140)
    ax.set_title("open loop, 1 Hz to Nyquist")
    ax.legend(loc="upper right", fontsize=8)
    for ax in axes:
        finish_freq_axis(ax, 1.0, 0.5 / loop.Ts)
        ax.set_ylabel("Magnitude [dB]")
    axes[0].set_xlabel("")
    fig.tight_layout()
    return fig


def fig_pes(pes: PESSpectra, revolutions: int = 3):
    """Baseline PES under the IEEJ disturbances (fan vibration + RRO at the head, rotational
    vibration at the VCM input, sensor noise): time trace of the first ``revolutions`` revolutions
    (dual stage and single-stage VCM loop) and the Welch spectrum of the dual-stage PES with the
    prediction ``Σ |closed-loop response|² × disturbance PSD`` of the random parts and the RRO
    harmonics through ``|S|²`` (a line's peak in a Hann-window Welch estimate is its power over the
    window's noise bandwidth, 1.5 bins)."""
    k = revolutions * pes.samples_per_rev
    t = np.arange(k) * pes.Ts
    use_style()
    fig, axes = plt.subplots(2, 1, figsize=(6.8, 6.6))
    ax = axes[0]
    ax.plot(t * 1e3, pes.pes_single[:k], color=COLORS["grey"], lw=0.7,
            label=f"single stage (VCM), 3σ = {pes.three_sigma_single:.3g} nm")
    ax.plot(t * 1e3, pes.pes[:k], color=COLORS["blue"], lw=0.8,
            label=f"dual stage, 3σ = {pes.three_sigma:.3g} nm")
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel("PES [nm]")
    ax.set_title(f"position error, first {revolutions} revolutions")
    ax.legend(loc="lower left", fontsize=8)
    ax = axes[1]
    # the Welch estimate is light and below; the prediction is drawn solid on top, so that it stays
    # visible where the dense bins of a log axis merge into a band (above about 5 kHz)
    ax.plot(pes.f[1:], 10 * np.log10(pes.psd[1:]), color=COLORS["blue"], lw=0.5, alpha=0.45,
            label="simulated PES (Welch)")
    ax.plot(pes.f_pred, 10 * np.log10(pes.psd_pred), color=COLORS["red"], lw=1.3, zorder=4,
            label="Σ |closed loop|² × PSD")
    ax.plot(pes.rro_f, 10 * np.log10(pes.rro_pred), ls="none", marker=".", ms=3, color=COLORS["orange"], zorder=5,
            label="RRO lines × |S|²")
    finish_freq_axis(ax, 10.0, 0.5 / pes.Ts)
    ax.set_ylabel("PSD [dB re nm²/Hz]")
    ax.set_ylim(-70, 10)
    ax.set_title("PES spectrum, dual stage")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------------------------
def reproduce(out_dir: Path):
    """Draw and save every figure of the chapter; return the metrics (``hddlib.reproduce.PartResult``)
    of :func:`hddlib.experiments.hardware.metrics`."""
    from ..experiments import hardware as HX
    from ..reproduce import PartResult, save_figure

    out_dir = Path(out_dir)
    ids = [save_figure(fig_actuators(HX.actuators()), out_dir, "actuators"),
           save_figure(fig_chen_fig05(HX.chen_fig05()), out_dir, "chen_fig05"),
           save_figure(fig_population(HX.population()), out_dir, "population"),
           save_figure(fig_disturbances(HX.disturbances()), out_dir, "disturbances"),
           save_figure(fig_frf_measured(HX.frf_comparison()), out_dir, "frf_measured"),
           save_figure(fig_baseline_loop(HX.baseline_loop()), out_dir, "baseline_loop"),
           save_figure(fig_pes(HX.pes_spectra()), out_dir, "pes")]
    return PartResult(figures=ids, metrics=HX.metrics())
